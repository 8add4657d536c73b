"""Whole commands through the CLI on the shipped models (successful runs; bad input is
tests/test_cli_bad_input.py), and library facts the commands rely on."""
import json

import exudyn as exu
import numpy as np
import pytest

from exuwalker.cli import main
from exuwalker.exudyn import formulation_of, make_step_map
from exuwalker.exudyn.bodies import StepMap
from exuwalker.exudyn.tree import TreeStepMap
from exuwalker.walker.params import load_model

from conftest import NOMINAL, ROOT


@pytest.mark.slow
def test_demo_writes_the_gait_and_its_figures(tmp_path, capsys):
    """`exuwalker demo`: the shipped nominal's gait (stable, with its error estimate) and the
    Fig. 3 / Fig. 4 / animation files, all non-empty."""
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "stability: stable" in text and "estimated error" in text
    for name in ("fig3_gait_frames.png", "fig4_phase_planes.png", "walk.gif", "gait.json"):
        assert (out / name).stat().st_size > 1000, name
    g = json.loads((out / "gait.json").read_text())
    assert g["stability"] == "stable" and g["max_abs_multiplier"] < 0.8
    assert g["error_estimate"]["fixed_point"] < 1e-4


def test_render_frames_of_a_shipped_model(tmp_path, capsys):
    f = tmp_path / "f3.png"
    assert main(["render", "nominal_stop", "--no-solve", "--frames", str(f)]) == 0
    assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 10_000


def test_gait_json_names_the_formulation_and_the_errors(capsys):
    assert main(["gait", "compass_gait", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["formulation"].startswith("tree") and d["stability"] == "stable"


def test_auto_formulation_picks_the_tree_only_where_it_is_valid():
    """Point feet with locked knees: the minimal-coordinate tree (Drake's compass gait runs 80x
    faster there); circular feet with free knees: the arc tree (tests/exudyn/test_arc_tree.py);
    anything else: the five bodies."""
    cg = load_model(ROOT / "models" / "compass_gait.yaml", **{"solver.formulation": "auto"})
    assert formulation_of(cg) == "tree" and isinstance(make_step_map(cg), TreeStepMap)
    nom = load_model(NOMINAL)
    assert nom.solver.formulation == "auto" and formulation_of(nom) == "arc_tree"
    bodies = load_model(NOMINAL, **{"solver.formulation": "bodies"})
    assert isinstance(make_step_map(bodies), StepMap)


def test_kneecap_mode_variables_do_not_accumulate():
    """Exudyn's symbolic variables are global and cannot be removed: the walkers of a long-lived
    study worker reuse the names of collected ones instead of adding two per walker."""
    import gc
    p = load_model(NOMINAL)
    StepMap(p)
    gc.collect()
    n0 = exu.symbolic.variables.NumberOfItems()
    for _ in range(5):
        StepMap(p)
        gc.collect()
    assert exu.symbolic.variables.NumberOfItems() == n0
    a, b = StepMap(p), StepMap(p)                      # alive at once: distinct modes
    assert a.model._mode_names != b.model._mode_names
    a.model.set_cap_engaged(1, False)
    assert b.model.cap_engaged[1] and np.isfinite(b(p.x0, record=False).period)
