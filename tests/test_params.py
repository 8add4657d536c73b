"""Model-file validation: one clear line naming the field, through the library and the CLI."""
import subprocess
import sys

import numpy as np
import pytest
import yaml

from exuwalker.params import ModelError, load_model, model_from_dict
from exuwalker.cli import main
from conftest import NOMINAL


def test_nominal_loads_in_si_units():
    p = load_model(NOMINAL)
    assert p.M == 1.875 and p.L_a == 0.275
    assert p.slope == pytest.approx(np.radians(-2.6))
    assert p.x0.shape == (8,)
    assert p.replace(**{"thigh.inertia": 0.02}).I_a == 0.02
    assert p.replace(I_a=0.03).get("thigh.inertia") == 0.03


@pytest.mark.parametrize("path, value, message", [
    (("thigh", "mass"), -1, "thigh.mass must be > 0, got -1"),
    (("shank", "length"), 0, "shank.length must be > 0, got 0"),
    (("thigh", "inertia"), -0.1, "thigh.inertia must be >= 0, got -0.1"),
    (("hip", "mass"), "heavy", "hip.mass must be a number, got 'heavy'"),
    (("knee", "locked"), "perhaps", "knee.locked must be true or false"),
    (("hip", "colour"), "red", "hip.colour unknown key"),
    (("contact", "scuffing"), "maybe", "contact.scuffing must be one of"),
])
def test_bad_values_name_the_field(nominal_dict, path, value, message):
    nominal_dict[path[0]][path[1]] = value
    with pytest.raises(ModelError) as e:
        model_from_dict(nominal_dict)
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_unknown_top_level_key(nominal_dict):
    nominal_dict["wheels"] = 4
    with pytest.raises(ModelError, match="wheels unknown key"):
        model_from_dict(nominal_dict)


def test_missing_section(nominal_dict):
    del nominal_dict["thigh"]
    with pytest.raises(ModelError, match="thigh is required"):
        model_from_dict(nominal_dict)


def test_nonconvex_and_too_few_foot_points(nominal_dict):
    nominal_dict["foot"] = {"type": "points", "points": [[-0.05, -0.27], [0, -0.275], [0.05, -0.27]]}
    with pytest.raises(ModelError, match="at least 5 points, got 3"):
        model_from_dict(nominal_dict)
    nominal_dict["foot"]["points"] = [[-0.06, -0.26], [-0.03, -0.274], [0.0, -0.26], [0.03, -0.274], [0.06, -0.26]]
    with pytest.raises(ModelError, match="not convex at point"):
        model_from_dict(nominal_dict)


def test_initial_state_below_ground(nominal_dict):
    nominal_dict["initial_state"]["psi2_deg"] = 10.0      # hyperextended trailing knee: foot in the ground
    with pytest.raises(ModelError, match="initial_state: swing foot .* below the ground"):
        model_from_dict(nominal_dict)


def test_cli_bad_input_one_line_no_traceback(tmp_path, nominal_dict):
    nominal_dict["thigh"]["mass"] = -1
    f = tmp_path / "x.yaml"
    f.write_text(yaml.safe_dump(nominal_dict))
    r = subprocess.run([sys.executable, "-m", "exuwalker.cli", "simulate", str(f), "--steps", "1"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip() == f"exuwalker: {f}: thigh.mass must be > 0, got -1"
    assert "Traceback" not in r.stderr


def test_cli_invalid_yaml_and_missing_file(tmp_path, capsys):
    f = tmp_path / "broken.yaml"
    f.write_text("hip: {mass: 1\nthigh: [")
    assert main(["gait", str(f)]) == 2
    assert main(["gait", str(tmp_path / "none.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "invalid YAML" in err[0] and "cannot read" in err[1]
