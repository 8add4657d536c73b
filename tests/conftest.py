import copy
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
NOMINAL = ROOT / "models" / "nominal.yaml"


@pytest.fixture
def nominal_dict():
    """The nominal model file as a dict (a fresh copy per test)."""
    return copy.deepcopy(yaml.safe_load(NOMINAL.read_text()))
