"""The public API (``import exuwalker as ew``): lazy loading, models, gaits, studies from a
mapping, results as a table, figures, and a script that uses only the API, run from an
empty folder.

Physics is checked against an independent source where the API computes it: Drake's
compass-gait limit cycle (benchmarks/compass_gait.py, RK5 at 1e-12 in Drake's own model).
The rest checks the API's wiring against the lower-level functions it wraps."""
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import exuwalker as ew

ROOT = Path(__file__).resolve().parent.parent

# Drake's CompassGait limit cycle just after the reset: [stance, swing, stancedot, swingdot]
# in Drake's convention, period [s] (as in tests/test_tree.py)
DRAKE_CYCLE = [-0.2187746179870398, 0.32377461798738677, 1.092866810604378, 0.3761345935646756]
DRAKE_PERIOD = 0.7344606212917917
DRAKE_SLOPE = 0.0525                      # rad, downhill


def _run(code: str, cwd=None, timeout=600):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


# --------------------------------------------------------------------------- lazy import
def test_import_loads_neither_exudyn_nor_matplotlib_nor_mujoco():
    r = _run("""
        import sys
        import exuwalker as ew
        assert ew.__version__
        names = sorted(ew.__all__)
        p = ew.load_model("nominal", slope_deg=-3.0)          # models need no engine either
        heavy = [m for m in ("exudyn", "matplotlib", "mujoco") if m in sys.modules]
        print(heavy, len(names))
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("]")[0] + "]" == "[]", r.stdout


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'find_gaits'"):
        ew.find_gaits
    assert "find_gait" in dir(ew)


def test_every_public_name_resolves():
    for name in ew.__all__:
        assert getattr(ew, name) is not None, name


# --------------------------------------------------------------------------- models
def test_shipped_models_are_the_model_files():
    ms = ew.shipped_models()
    assert {"nominal", "nominal_stop", "compass_gait", "noncircular_sole"} <= set(ms)
    assert all(Path(f).is_file() and Path(f).stem == n for n, f in ms.items())


def test_load_model_by_name_file_and_with_dotted_overrides():
    by_name = ew.load_model("nominal")
    by_file = ew.load_model(ROOT / "models" / "nominal.yaml")
    assert by_name == by_file
    assert by_name.cap_in_impact == "free"
    stop = ew.load_model("nominal", **{"knee.cap_in_impact": "stop"})
    assert stop.cap_in_impact == "stop"
    both = ew.load_model("nominal", {"knee.damping": 2.0}, slope_deg=-3.0)
    assert both.c == 2.0 and math.degrees(both.slope) == pytest.approx(-3.0)
    # a loaded model takes overrides too; paper symbols work
    assert ew.load_model(by_name, k=900.0).k == 900.0


@pytest.mark.parametrize("args, kw, message", [
    (("no_such_model",), {}, "MODEL no_such_model: no such file and no shipped model of that name (shipped: "),
    (("nominal",), {"knee.bogus": 1}, "knee.bogus: unknown parameter"),
    (("nominal",), {"thigh.mass": -1.0}, "thigh.mass must be > 0"),
])
def test_load_model_bad_input_is_one_line(args, kw, message):
    with pytest.raises(ew.ModelError) as e:
        ew.load_model(*args, **kw)
    assert message in str(e.value) and "\n" not in str(e.value)


# --------------------------------------------------------------------------- gaits
def _drake_to_ours(c):
    """Drake's [stance, swing, stancedot, swingdot] as our section state (eq. 6: the same
    angles from the vertical, counted the other way)."""
    st, sw, std, swd = c
    return np.array([-st, 0.0, -sw, 0.0, -std, 0.0, -swd, 0.0])


def test_find_gait_reproduces_drakes_compass_gait():
    """The compass gait's limit cycle from a 1 % off guess: Drake's fixed point and period
    (an independent integrator and model) to 1e-7."""
    guess = _drake_to_ours(DRAKE_CYCLE) * 1.01
    g = ew.find_gait("compass_gait", x0=guess)
    assert g.converged and g.stable and g.stability == "stable"
    assert np.abs(g.fixed_point - _drake_to_ours(DRAKE_CYCLE)).max() < 1e-7
    assert g.period == pytest.approx(DRAKE_PERIOD, abs=1e-7)
    assert g.period == g.metrics["period"] and g.speed == g.metrics["speed"]
    # point feet, legs of 1 m: the step is the chord between the feet at heel strike
    assert g.step_length == pytest.approx(2 * math.sin((DRAKE_CYCLE[1] - DRAKE_CYCLE[0]) / 2), abs=1e-7)
    assert g.speed == pytest.approx(g.step_length / g.period, rel=1e-9)
    assert g.cot == g.metrics["cot"]
    assert len(g.multipliers) == 8
    d = g.to_dict()
    assert d["slope_deg"] == pytest.approx(math.degrees(-DRAKE_SLOPE), abs=1e-9)
    json.dumps(d)


def test_find_gait_slope_argument_and_no_gait():
    g = ew.find_gait("compass_gait", slope_deg=-3.2, stability=False, error_estimate=False)
    assert g.converged and math.degrees(g.model.slope) == pytest.approx(-3.2)
    # uphill there is no passive gait: not converged, with its reason
    g = ew.find_gait("compass_gait", slope_deg=1.0, stability=False, error_estimate=False, max_iter=4)
    assert not g.converged and g.stability == "no_gait" and g.reason


def test_the_reference_formulation_walks_the_shipped_gait():
    """formulation="reference": one step of the independent reference formulation from the
    shipped initial state (the Exudyn fixed point at h = 1e-4 s) returns to it within 1e-5 in
    a period of 0.496035 s (docs/nominal.md: the two agree to 2.6e-6)."""
    x0 = ew.load_model("nominal").x0
    w = ew.simulate("nominal", steps=1, formulation="reference", record=False)
    (r,) = w.steps
    assert r.ok and np.abs(r.x_end - x0).max() < 1e-5
    assert r.period == pytest.approx(0.496035, abs=2e-6)
    with pytest.raises(ew.ModelError, match="formulation must be one of model, reference, got 'mujoco'"):
        ew.step_map("nominal", formulation="mujoco")


def test_simulate_walks_the_cycle():
    x = _drake_to_ours(DRAKE_CYCLE)
    w = ew.simulate("compass_gait", steps=3, x0=x)
    assert w.outcome["ok"] and len(w.steps) == 3
    assert w.trajectory.t[-1] == pytest.approx(3 * DRAKE_PERIOD, abs=1e-6)
    assert [lab for _, lab in w.events if lab.startswith("HS")] == ["HS2", "HS1", "HS2"]
    with pytest.raises(ew.ModelError, match="steps must be an integer >= 1, got 0"):
        ew.simulate("compass_gait", steps=0)


def test_continue_gait_over_the_slope_returns_world_fixed_points():
    """Slope continuation runs in slope-normal coordinates; the points come back in eq. (6)'s
    and agree with a direct solve at the same slope."""
    pts = ew.continue_gait("compass_gait", "slope_deg", [-3.008028424436822, -3.1, -3.2])
    assert [bp.bifurcation for bp in pts] == ["", "", ""] and all(bp.gait.stable for bp in pts)
    direct = ew.find_gait("compass_gait", slope_deg=-3.2, stability=False, error_estimate=False)
    assert np.abs(pts[-1].gait.fixed_point - direct.fixed_point).max() < 1e-7
    assert math.degrees(pts[-1].gait.model.slope) == pytest.approx(-3.2)


def test_continue_gait_unknown_parameter_is_one_line():
    with pytest.raises(ew.ModelError, match="knee.bogus: unknown parameter"):
        ew.continue_gait("compass_gait", "knee.bogus", [1.0])


def test_robustness_card_of_a_gait_is_the_analysis_card():
    """ew.robustness is robustness_card on the gait's step map (wiring; the card's physics is
    tested in tests/analysis)."""
    from exuwalker.analysis.robustness import CardOptions, MapFactory, robustness_card
    from exuwalker.exudyn import make_step_map
    g = ew.find_gait("compass_gait")
    card = ew.robustness(g, measures=["d_max"])
    ref = robustness_card(MapFactory(make_step_map, (g.model,)), g.fixed_point, CardOptions(measures=("d_max",)))
    assert card.d_max.value == ref.d_max.value and card.d_max.value > 0
    assert card.u_max is None
    unstable = ew.find_gait("compass_gait", slope_deg=1.0, stability=False, error_estimate=False, max_iter=2)
    with pytest.raises(ew.ModelError, match="needs a stable gait"):
        ew.robustness(unstable)


# --------------------------------------------------------------------------- studies
STUDY = {"name": "api_2x2", "model": "nominal_stop", "model_overrides": {"solver.step_size": 0.0015},
         "sweeps": [{"parameter": "thigh.inertia", "values": [0.011816, 0.0125]}],
         "slopes": {"start_deg": -2.5, "stop_deg": -2.75, "step_deg": 0.25}, "search": {"substeps": 1}}


def test_run_study_from_a_mapping_and_its_table(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = ew.run_study(STUDY, out=tmp_path / "r", workers=1)
    assert res.summary.points == 4 and not res.summary.failed
    rows = res.rows()
    assert len(rows) == 4 and {r["slope_deg"] for r in rows} == {-2.5, -2.75}
    assert all(r["parameter1"] == "thigh.inertia" for r in rows)
    # the same rows from the folder, and CSV export round-trips them
    again = ew.load_results(tmp_path / "r")
    assert again.rows() == rows
    csv_file = again.to_csv(tmp_path / "points_copy.csv")
    assert csv_file.read_text() == (tmp_path / "r" / "points.csv").read_text()
    # the stable points agree with the task records' multipliers
    for r in rows:
        if r["stable"]:
            assert r["max_abs_multiplier"] < 1.0
    pd = pytest.importorskip("pandas", reason="pandas is the optional extra 'dataframe'")
    df = again.to_dataframe()
    assert isinstance(df, pd.DataFrame) and len(df) == 4
    assert df["converged"].dtype == "boolean"
    pytest.importorskip("pyarrow", reason="Parquet export needs pyarrow (extra 'dataframe')")
    back = pd.read_parquet(again.to_parquet(tmp_path / "p.parquet"))
    assert back["max_abs_multiplier"].tolist() == df["max_abs_multiplier"].tolist()


def test_study_mapping_bad_input_is_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = dict(STUDY, slopes={"start_deg": -2.5, "stop_deg": -2.75, "step_deg": 0})
    with pytest.raises(ew.ModelError, match=r"study api_2x2: slopes.step_deg .*got 0"):
        ew.run_study(bad, out=tmp_path / "r")
    assert not (tmp_path / "r").exists()
    with pytest.raises(ew.ModelError, match="workers must be an integer >= 1, got 0"):
        ew.run_study(STUDY, out=tmp_path / "r", workers=0)
    for change, message in ((dict(model="nominal_stopp"), "study api_2x2: model nominal_stopp: no such file and "
                                                            "no shipped model of that name (shipped: "),
                            (dict(sweeps=[{"parameter": "thigh.bogus", "values": [0.01]}]),
                             "study api_2x2: sweeps.0.parameter unknown model parameter, got 'thigh.bogus'")):
        with pytest.raises(ew.ModelError) as e:
            ew.run_study(dict(STUDY, **change), out=tmp_path / "r")
        assert str(e.value).startswith(message), str(e.value)
    assert not (tmp_path / "r").exists()


def test_shipped_studies_and_their_output_under_the_current_folder(tmp_path, monkeypatch):
    studies = ew.shipped_studies()
    assert {"ci_small", "fig7_design_maps", "fig7_boundaries", "fig7_nominal_boundaries"} <= set(studies)
    monkeypatch.chdir(tmp_path)
    st = ew.load_study("fig7_nominal_boundaries")
    assert st.output == (tmp_path / "results" / "fig7_nominal_boundaries").resolve()
    assert len(st.tasks) > 100


def test_load_results_of_a_folder_that_is_none():
    with pytest.raises(ew.ModelError, match="not a study results folder"):
        ew.load_results(ROOT / "models")


# --------------------------------------------------------------------------- figures
def test_gait_figures_return_figures(tmp_path):
    from matplotlib.figure import Figure
    g = ew.find_gait("compass_gait", stability=False, error_estimate=False)
    f3 = ew.plot_frames(g)
    f4 = ew.plot_phase_planes(g, tmp_path / "f4.png", steps=3)
    gif = ew.animate(g, tmp_path / "walk.gif", steps=1, fps=10)
    assert all(isinstance(f, Figure) for f in (f3, f4, gif))
    assert (tmp_path / "f4.png").stat().st_size > 0 and (tmp_path / "walk.gif").stat().st_size > 0
    w = ew.simulate("compass_gait", steps=1)
    assert isinstance(ew.plot_frames(w), Figure)
    no = ew.find_gait("compass_gait", slope_deg=1.0, stability=False, error_estimate=False, max_iter=2)
    with pytest.raises(ew.ModelError, match="no gait to draw"):
        ew.plot_frames(no)


# --------------------------------------------------------------------------- a script, from an empty folder
SCRIPT = """
import exuwalker as ew

g = ew.find_gait("nominal", stability="tangent")
print("gait", g.converged, g.stability, round(g.period, 4), round(g.step_length, 4))
res = ew.run_study({"name": "two_by_two", "model": "nominal_stop",
                    "model_overrides": {"solver.step_size": 0.0015},
                    "sweeps": [{"parameter": "thigh.inertia", "values": [0.011816, 0.0125]}],
                    "slopes": {"start_deg": -2.5, "stop_deg": -2.75, "step_deg": 0.25},
                    "search": {"substeps": 1}}, out="study", workers=1)
try:
    df = res.to_dataframe()
    print("rows", len(df))
except ImportError:
    print("rows", len(res.rows()), "(no pandas)")
for name, fig in [("f3.png", ew.plot_frames(g)), ("f4.png", ew.plot_phase_planes(g, steps=4)),
                  ("f7.png", ew.plot_design_maps(res))]:
    fig.savefig(name)
ew.animate(g, "walk.gif", steps=1, fps=10)
print("done")
"""


def test_a_script_using_only_the_api_runs_from_an_empty_folder(tmp_path):
    (tmp_path / "script.py").write_text(SCRIPT)
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, "script.py"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.splitlines()
    assert lines[0] == "gait True stable 0.496 0.3206", r.stdout      # docs: the nominal gait
    assert lines[1].startswith("rows 4") and lines[-1] == "done"
    for f in ("f3.png", "f4.png", "f7.png", "walk.gif", "study/points.csv"):
        assert (tmp_path / f).stat().st_size > 0, f


# --------------------------------------------------------------------------- shipped scripts
def test_shipped_scripts_use_the_public_api_only():
    """studies/*.py import exuwalker only as ``import exuwalker as ew``; neither they nor the
    benchmarks edit sys.path or import a private name of exuwalker."""
    import ast
    bad = []
    for f in sorted((ROOT / "studies").glob("*.py")) + sorted((ROOT / "benchmarks").glob("*.py")):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            where = f"{f.relative_to(ROOT)}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.Attribute) and node.attr == "path" and getattr(node.value, "id", "") == "sys":
                bad.append(f"{where}: sys.path")
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("exuwalker"):
                if f.parent.name == "studies":
                    bad.append(f"{where}: from {node.module} import (studies use import exuwalker as ew)")
                bad += [f"{where}: private {a.name}" for a in node.names if a.name.startswith("_")]
                if any(part.startswith("_") for part in node.module.split(".")):
                    bad.append(f"{where}: private module {node.module}")
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("exuwalker") and f.parent.name == "studies" and (a.name, a.asname) != ("exuwalker", "ew"):
                        bad.append(f"{where}: import {a.name}")
    assert not bad, "\n".join(bad)
