"""`exuwalker study` / `render-study` through the CLI: bad study input (one line naming the field
and the value, exit 2, before any work), results folders (unwritable, locked, corrupt, moved),
exit codes, points.csv, stability unknown, and real processes for Ctrl-C, SIGKILL and two
concurrent runs. Studies are ci_small-sized (seconds each)."""
import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from exuwalker.cli import main

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "studies" / "ci_small.yaml"
NOMINAL = ROOT / "models" / "nominal_stop.yaml"
EXE = [sys.executable, "-m", "exuwalker.cli"]


def small(**changes) -> dict:
    d = yaml.safe_load(SMALL.read_text())
    d["model"] = str(NOMINAL)
    d.update(changes)
    return d


def write(tmp_path, d, name="study.yaml") -> Path:
    f = tmp_path / name
    f.write_text(d if isinstance(d, str) else yaml.safe_dump(d))
    return f


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


ONE_SLOPE = {"start_deg": -2.5, "stop_deg": -2.5, "step_deg": 0.25}
SWEEP = {"parameter": "thigh.inertia", "values": [0.0118]}


def sweep(parameter, values):
    return {"sweeps": [{"parameter": parameter, "values": values}]}


# --------------------------------------------------------------------------- bad study input
BAD = [
    # (case, study changes or raw text, extra CLI args, expected text in the one line)
    ("unknown key", dict(bogus=1), [], "bogus unknown key, got 1"),
    ("parameter is a section", sweep("thigh", [1.0]), [], "sweeps.0.parameter is not a numeric model parameter"),
    ("parameter is a string", sweep("name", [1.0]), [], "sweeps.0.parameter is not a numeric model parameter"),
    ("parameter is a flag", sweep("knee.locked", [1.0]), [], "sweeps.0.parameter is not a numeric model parameter"),
    ("parameter is a list", sweep("foot.center", [1.0]), [], "got 'foot.center'"),
    ("unknown parameter", sweep("thigh.bogus", [1.0]), [], "sweeps.0.parameter unknown model parameter, got 'thigh.bogus'"),
    ("initial state sweep", sweep("initial_state.theta1_dot", [1.0]), [],
     "sweeps.0.parameter sweeping the initial state does nothing"),
    ("slope sweep", sweep("slope_deg", [-1.0]), [], "sweeps.0.parameter cannot sweep the slope, got 'slope_deg'"),
    ("slope sweep by symbol", sweep("slope", [-0.01]), [], "cannot sweep the slope, got 'slope'"),
    ("aliased 2-D axes", dict(sweeps=[], grid2d=[{"x": {"parameter": "I_a", "values": [0.01]},
                                                 "y": {"parameter": "thigh.inertia", "values": [0.02]}}]), [],
     "grid2d.0.y.parameter is the same parameter as x (thigh.inertia), got 'thigh.inertia'"),
    ("empty value list", sweep("thigh.inertia", []), [], "sweeps.0.values must not be empty, got []"),
    ("NaN value", sweep("thigh.inertia", [0.01, float("nan")]), [], "sweeps.0.values.1 must be a finite number, got nan"),
    ("inf range end", sweep("thigh.inertia", {"start": 0.01, "stop": float("inf"), "num": 3}), [],
     "sweeps.0.values.stop must be a finite number, got inf"),
    ("quoted number", sweep("thigh.inertia", ["0.01"]), [], "sweeps.0.values.0 must be a number (unquoted), got '0.01'"),
    ("boolean value", sweep("thigh.inertia", [True]), [], "sweeps.0.values.0 must be a number, got True"),
    ("value makes the model invalid", sweep("thigh.inertia", [0.0118, -1.0]), [],
     "sweeps.0.values.1 (thigh.inertia = -1): thigh.inertia must be >= 0 kg m^2, got -1.0"),
    ("value breaks a geometry rule", sweep("thigh.com", [0.9]), [], "sweeps.0.values.0 (thigh.com = 0.9): thigh.com must be <="),
    ("2-D pair makes the model invalid", dict(sweeps=[], grid2d=[{"x": {"parameter": "k", "values": [100.0, 0.0]},
                                                                  "y": {"parameter": "c", "values": [4.5]}}]), [],
     "grid2d.0 values x.1, y.0 (k = 0, c = 4.5): knee.stiffness must be > 0 for a free knee, got 0.0"),
    ("absurd slope grid", dict(slopes={"start_deg": -0.5, "stop_deg": -44.0, "step_deg": 1e-7}), [],
     "slopes 435000001 slopes from -0.5 to -44 deg in steps of 1e-07 deg exceed the limit of 100000 per task"),
    ("slope out of range", dict(slopes={"start_deg": -50.0, "stop_deg": -2.0, "step_deg": 1.0}), [],
     "slopes.start_deg must be > -45, got -50.0"),
    ("NaN slope step", dict(slopes={"start_deg": -2.0, "stop_deg": -3.0, "step_deg": float("nan")}), [],
     "slopes.step_deg must be a finite number, got nan"),
    ("too many values", sweep("thigh.inertia", {"start": 0.01, "stop": 0.02, "num": 10 ** 6}), [],
     "sweeps.0.values.num must be <= 10000, got 1000000"),
    ("log range through zero", sweep("k", {"start": 0.0, "stop": 10.0, "num": 3, "scale": "log"}), [],
     "sweeps.0.values log scale needs start and stop > 0"),
    ("NaN model override", dict(model_overrides={"knee.damping": float("nan")}), [],
     "model_overrides.knee.damping must be a finite number, got nan"),
    ("unknown model override", dict(model_overrides={"knee.bogus": 1.0}), [], "model_overrides: knee.bogus: unknown parameter"),
    ("float for an integer", dict(search={"substeps": 1.5}), [], "search.substeps must be an integer, got 1.5"),
    ("study is a list", "- 1\n- 2\n", [], "study file must be a YAML mapping"),
    ("invalid YAML", "name: [unclosed\n", [], "invalid YAML"),
    ("duplicate key", "name: a\nname: b\n", [], "line 2: duplicate key name (first on line 1)"),
    ("YAML alias", "a: &x [1, 2]\nb: *x\n", [], "line 2: YAML aliases are not allowed, got *x"),
    ("missing base model", dict(model="nowhere/model.yaml"), [], "nowhere/model.yaml: cannot read"),
    ("unknown method", dict(method="boundary"), [], "method must be one of 'grid' or 'boundaries', got 'boundary'"),
    ("zero location tolerance", dict(method="boundaries", boundaries={"slope_tol_deg": 0}), [],
     "boundaries.slope_tol_deg must be > 0, got 0"),
    ("period_two as a flag", dict(method="boundaries", boundaries={"period_two": True}), [],
     "boundaries.period_two must be one of 'all', 'nominal' or 'none', got True"),
    ("unknown boundaries key", dict(method="boundaries", boundaries={"tol": 0.01}), [],
     "boundaries.tol unknown key, got 0.01"),
    ("workers 0", {}, ["--workers", "0"], "--workers must be >= 1, got 0"),
    ("workers -1", {}, ["--workers", "-1"], "--workers must be >= 1, got -1"),
    ("empty --out", {}, ["--workers", "1", "--out", ""], "--out must name a folder, got ''"),
    ("tree formulation on a rollover walker", dict(model_overrides={"solver.formulation": "tree"}), [],
     "solver.formulation: tree needs point feet (foot.type: point), got foot.type rollover"),
    ("shipped model name misspelt", dict(model="nominal_stp"), [], "model: "),
]


@pytest.mark.parametrize("case, change, args, message", BAD, ids=[c[0] for c in BAD])
def test_bad_study_input_is_one_line_before_any_work(tmp_path, capsys, case, change, args, message):
    f = write(tmp_path, change if isinstance(change, str) else small(**change))
    out = tmp_path / "out"
    rc, stdout, err = run_cli(capsys, "study", f, "--out", out, "--no-progress", *(args or ["--workers", "1"]))
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("exuwalker: "), err
    assert message in lines[0], lines[0]
    assert not out.exists()                               # nothing written, no work started


def test_non_utf8_study_file(tmp_path, capsys):
    f = tmp_path / "study.yaml"
    f.write_bytes(b"name: caf\xe9\n")
    rc, _, err = run_cli(capsys, "study", f, "--workers", "1")
    assert rc == 2 and err.strip().startswith(f"exuwalker: {f}: not UTF-8 text (byte 0xe9")


@pytest.mark.parametrize("address, message", [("tcp://127.0.0.1:9", "cannot connect within 5 s ("),
                                              ("nohost", "not the address of a Dask scheduler (ValueError: ")])
def test_unreachable_scheduler_fails_fast(tmp_path, capsys, address, message):
    f = write(tmp_path, small())
    t0 = time.perf_counter()
    rc, _, err = run_cli(capsys, "study", f, "--out", tmp_path / "o", "--scheduler", address, "--no-progress")
    assert rc == 2 and time.perf_counter() - t0 < 20
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"exuwalker: --scheduler {address}: {message}"), err
    assert "Traceback" not in err and not (tmp_path / "o").exists()      # connected before the folder is made


# --------------------------------------------------------------------------- output folders
def test_out_naming_a_file(tmp_path, capsys):
    f = write(tmp_path, small())
    target = tmp_path / "taken"
    target.write_text("keep me")
    rc, _, err = run_cli(capsys, "study", f, "--out", target, "--workers", "1", "--no-progress")
    assert rc == 2 and err.strip() == f"exuwalker: {target}: exists and is not a folder (--out must name a folder)"
    assert target.read_text() == "keep me"


def test_out_that_cannot_be_created(tmp_path, capsys):
    f = write(tmp_path, small())
    rc, _, err = run_cli(capsys, "study", f, "--out", "/sys/exuwalker-results", "--workers", "1", "--no-progress")
    assert rc == 2 and err.strip().startswith("exuwalker: /sys/exuwalker-results: cannot write the results folder (")


def as_unprivileged(argv):
    """argv as it runs for an ordinary user: as is, or as 'nobody' when the tests run as root
    (root writes into read-only folders)."""
    if os.geteuid() != 0:
        return argv
    if not shutil.which("setpriv"):
        pytest.skip("running as root without setpriv")
    prefix = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]
    if not _NOBODY_CAN_IMPORT:
        probe = subprocess.run(prefix + [sys.executable, "-c", "import exuwalker.cli"], capture_output=True, cwd="/",
                               env=UNPRIVILEGED_ENV)
        _NOBODY_CAN_IMPORT.append(probe.returncode == 0)
    if not _NOBODY_CAN_IMPORT[0]:
        pytest.skip("the unprivileged user cannot import exuwalker from this checkout (a folder on its path "
                    "is not readable for others, e.g. a clone inside mktemp -d)")
    return prefix + argv


_NOBODY_CAN_IMPORT: list = []


#: the environment of as_unprivileged runs (a home matplotlib can write its cache into)
UNPRIVILEGED_ENV = dict(os.environ, HOME="/tmp", MPLCONFIGDIR="/tmp")


@pytest.mark.parametrize("sub", ["", "new"], ids=["read-only folder", "inside a read-only folder"])
def test_read_only_out(tmp_path, sub):
    import tempfile
    ro = Path(tempfile.mkdtemp(prefix="exuwalker-ro-"))
    try:
        ro.chmod(0o555)
        out = ro / sub if sub else ro
        r = subprocess.run(as_unprivileged(EXE + ["study", str(SMALL), "--out", str(out), "--workers", "1",
                                                  "--no-progress"]), capture_output=True, text=True, cwd="/",
                           env=UNPRIVILEGED_ENV)
        assert r.returncode == 2, r.stderr
        assert r.stderr.strip() == f"exuwalker: {out}: cannot write the results folder (Permission denied)"
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)
        shutil.rmtree(ro)


# --------------------------------------------------------------------------- a finished run
@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """ci_small run once through the CLI with 1 worker (a copy of its folder per test)."""
    base = tmp_path_factory.mktemp("cli")
    out = base / "out"
    assert main(["study", str(SMALL), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    return out


def copy_of(done, tmp_path) -> Path:
    out = tmp_path / "o"
    shutil.copytree(done, out)
    return out


def test_render_study_into_a_read_only_folder(done):
    import tempfile
    ro = Path(tempfile.mkdtemp(prefix="exuwalker-ro-"))
    out = ro / "o"
    try:
        shutil.copytree(done, out)
        for p in [out, out / "tasks"]:
            p.chmod(0o555)
        ro.chmod(0o755)
        r = subprocess.run(as_unprivileged(EXE + ["render-study", str(out)]), capture_output=True, text=True, cwd="/",
                           env=UNPRIVILEGED_ENV)
        assert r.returncode == 2 and r.stderr.strip() == f"exuwalker: {out}: cannot write the figures (Permission denied)"
        assert not (out / "design_maps.png").exists()
    finally:
        for p in [out, out / "tasks"]:
            p.chmod(0o755)
        shutil.rmtree(ro)


@pytest.mark.parametrize("png, message", [("maps.txt", "--png maps.txt: unknown file type .txt; use .png, .pdf, .svg"),
                                          ("adir.png", "--png adir.png: is a folder")])
def test_render_study_bad_png_is_one_line(done, tmp_path, capsys, monkeypatch, png, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "adir.png").mkdir()
    out = copy_of(done, tmp_path)
    rc, _, err = run_cli(capsys, "render-study", out, "--png", png)
    assert rc == 2 and err.strip() == f"exuwalker: {message}", err
    assert not (out / "design_maps.png").exists()


def test_render_study_of_an_interrupted_run_says_what_is_missing(done, tmp_path, capsys):
    """A folder with a task not computed yet (an interrupted run) is drawn, with one line on
    what is missing and how to continue; its summary says ``missing``, not ``failed``."""
    out = copy_of(done, tmp_path)
    gone = sorted((out / "tasks").glob("*.json"))[0]
    gone.unlink()
    rc, _, err = run_cli(capsys, "render-study", out)
    assert rc == 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{out}: 1 of 2 tasks not computed yet"), err
    assert f"--out {out} --resume" in lines[0]
    vals = json.loads((out / "summary.json").read_text())["sweeps"][0]["values"]
    assert [v["missing"] for v in vals].count(True) == 1 and not any(v["failed"] for v in vals)


def test_points_csv_is_one_tidy_row_per_point(done):
    with open(done / "points.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    tasks = {p.stem: json.loads(p.read_text()) for p in (done / "tasks").glob("*.json")}
    assert len(rows) == 2 * 3                                      # 2 values x 3 slopes
    for r in rows:
        t = tasks[r["task"]]
        row = next(x for x in t["rows"] if x["slope_deg"] == float(r["slope_deg"]))
        assert r["parameter1"] == "thigh.inertia" and float(r["value1"]) == t["task"]["changes"]["thigh.inertia"]
        assert r["parameter2"] == "" and r["value2"] == ""
        assert r["stable"] in ("True", "False", "") and r["stable"] == str(row["stable"])
        assert float(r["period"]) == row["period"] and float(r["speed"]) == row["speed"]
        mods = [float(r[f"multiplier_abs_{i}"]) for i in range(1, 9)]
        assert mods[0] == pytest.approx(float(r["max_abs_multiplier"]), rel=1e-12)
        assert mods == pytest.approx([math.hypot(*z) for z in row["multipliers"]], rel=1e-12)
        assert 0 < float(r["max_abs_multiplier"]) < 1                # the nominal gait is stable


def test_resume_after_moving_study_and_model(done, tmp_path, capsys):
    """The digest is the study's content: a copy of the study and model elsewhere resumes."""
    out = copy_of(done, tmp_path)
    moved = tmp_path / "elsewhere"
    (moved / "models").mkdir(parents=True)
    shutil.copy(NOMINAL, moved / "models" / "nominal_stop.yaml")
    d = yaml.safe_load(SMALL.read_text())
    d["model"] = "models/nominal_stop.yaml"
    f = write(moved, d)
    rc, stdout, err = run_cli(capsys, "study", f, "--out", out, "--resume", "--workers", "1", "--no-progress")
    assert rc == 0, err
    assert "0 tasks computed, 2 already done, 0 failed" in stdout
    # ... but a changed model is a different study
    (moved / "models" / "nominal_stop.yaml").write_text(NOMINAL.read_text().replace("damping: 4.5", "damping: 4.6"))
    rc, _, err = run_cli(capsys, "study", f, "--out", out, "--resume", "--workers", "1", "--no-progress")
    assert rc == 2 and "was made by a different study" in err


@pytest.mark.parametrize("content", ["{}", "", '{"id": "s00-thigh_inertia-001", "status": "ok", "rows": []}'])
def test_corrupt_task_file_is_recomputed_not_done(done, tmp_path, capsys, content):
    out = copy_of(done, tmp_path)
    tf = out / "tasks" / "s00-thigh_inertia-001.json"
    good = json.loads(tf.read_text())
    tf.write_text(content)
    rc, _, err = run_cli(capsys, "render-study", out)
    assert rc == 2 and str(tf) in err and "recompute with exuwalker study --resume" in err
    rc, stdout, err = run_cli(capsys, "study", SMALL, "--out", out, "--resume", "--workers", "1", "--no-progress")
    assert rc == 0 and "1 tasks computed, 1 already done" in stdout
    assert f"{tf}: " in err and "computed again" in err
    assert json.loads(tf.read_text())["rows"] == good["rows"]


def test_unreadable_manifest_is_refused(done, tmp_path, capsys):
    out = copy_of(done, tmp_path)
    (out / "manifest.json").write_text('{"study": ')
    rc, _, err = run_cli(capsys, "study", SMALL, "--out", out, "--resume", "--workers", "1", "--no-progress")
    assert rc == 2 and err.strip().startswith(f"exuwalker: {out / 'manifest.json'}: unreadable")
    rc, _, err = run_cli(capsys, "render-study", out)
    assert rc == 2 and "unreadable" in err and "--out" not in err       # render-study has no --out


def test_task_file_of_another_study_is_refused(done, tmp_path, capsys):
    """A folder with task files of two studies (what concurrent runs used to leave) is refused
    by --resume and render-study."""
    out = copy_of(done, tmp_path)
    tf = out / "tasks" / "s00-thigh_inertia-001.json"
    rec = json.loads(tf.read_text())
    rec["study_digest"] = "0" * 16
    tf.write_text(json.dumps(rec))
    for argv in (["study", SMALL, "--out", out, "--resume", "--workers", "1", "--no-progress"], ["render-study", out]):
        rc, _, err = run_cli(capsys, *argv)
        assert rc == 2 and f"{tf}: was made by a different study than manifest.json" in err


def test_existing_results_need_resume(done, tmp_path, capsys):
    """Refused, the run leaves the folder as it was, its lock file too (it names the last run)."""
    out = copy_of(done, tmp_path)
    (out / ".lock").write_text("12345\n")
    before = {f: f.read_bytes() for f in out.rglob("*") if f.is_file()}
    rc, _, err = run_cli(capsys, "study", SMALL, "--out", out, "--workers", "1", "--no-progress")
    assert rc == 2 and err.strip() == f"exuwalker: {out}: results exist; use --resume to continue, or another --out"
    assert {f: f.read_bytes() for f in out.rglob("*") if f.is_file()} == before


# --------------------------------------------------------------------------- failures and exit codes
def test_failed_tasks_exit_1_and_retry_failed(tmp_path, capsys, monkeypatch):
    import study_faults
    from exuwalker.study import worker
    f = write(tmp_path, small(slopes=ONE_SLOPE))
    out = tmp_path / "o"
    monkeypatch.setattr(worker, "run_task", study_faults.run_task_failing)
    rc, stdout, err = run_cli(capsys, "study", f, "--out", out, "--workers", "1", "--no-progress")
    assert rc == 1
    assert "failed s00-thigh_inertia-001: RuntimeError: injected failure" in stdout
    assert "exuwalker: 1 of 2 tasks failed" in err and "--resume --retry-failed" in err
    rc, stdout, _ = run_cli(capsys, "study", f, "--out", out, "--resume", "--workers", "1", "--no-progress")
    assert rc == 1 and "0 tasks computed, 2 already done, 1 failed" in stdout    # still failed
    monkeypatch.undo()                                                       # the cause is fixed
    rc, stdout, err = run_cli(capsys, "study", f, "--out", out, "--retry-failed", "--workers", "1", "--no-progress")
    assert rc == 0, err
    assert "1 tasks computed, 1 already done, 0 failed" in stdout
    rec = json.loads((out / "tasks" / "s00-thigh_inertia-001.json").read_text())
    assert rec["status"] == "ok" and rec["rows"][0]["converged"]


def test_stability_unknown_is_stored_and_drawn_as_unknown(tmp_path, capsys, monkeypatch):
    """A converged gait whose multipliers could not be computed is stable: null (not false),
    an empty cell in points.csv, code 0.5 in the map data and teal in the figure."""
    import numpy as np
    from matplotlib.image import imread
    from matplotlib.colors import to_rgb
    from exuwalker import render
    from exuwalker.study import scan, study_maps
    real = scan.find_fixed_point

    def no_multipliers_at_minus_2_25(P, x, **kw):
        g = real(P, x, **kw)
        if abs(math.degrees(P.p.slope) + 2.25) < 1e-9 and kw.get("stability"):
            g.multipliers, g.stable, g.reason = None, False, "stability unknown: a perturbed step failed"
        return g
    monkeypatch.setattr(scan, "find_fixed_point", no_multipliers_at_minus_2_25)
    f = write(tmp_path, small(sweeps=[SWEEP]))
    out = tmp_path / "o"
    rc, _, err = run_cli(capsys, "study", f, "--out", out, "--workers", "1", "--no-progress")
    assert rc == 0, err
    rows = json.loads(next((out / "tasks").glob("*.json")).read_text())["rows"]
    by_slope = {r["slope_deg"]: r for r in rows}
    assert by_slope[-2.25]["converged"] is True and by_slope[-2.25]["stable"] is None
    assert by_slope[-2.5]["stable"] is True
    with open(out / "points.csv", newline="") as fh:
        cells = {float(r["slope_deg"]): r["stable"] for r in csv.DictReader(fh)}
    assert cells == {-2.25: "", -2.5: "True", -2.75: "True"}
    panel = study_maps(out)["panels"][0]
    assert panel["stable"].tolist() == [[0.5, 1.0, 1.0]]
    rc, _, _ = run_cli(capsys, "render-study", out)
    img = imread(out / "design_maps.png")[..., :3]
    count = {c: int((np.abs(img - np.array(to_rgb(c))).max(axis=-1) < 0.02).sum())
             for c in (render.UNKNOWN_COLOR, render.STABLE_COLOR, render.UNSTABLE_COLOR)}
    assert rc == 0
    # one teal cell, two yellow cells (the legend patches are small), purple only in the legend
    assert 0.35 < count[render.UNKNOWN_COLOR] / count[render.STABLE_COLOR] < 0.65, count
    assert count[render.UNSTABLE_COLOR] < 0.1 * count[render.UNKNOWN_COLOR], count


def test_step_map_cache_key_includes_the_model_folder(tmp_path):
    """Two models with the same relative foot file name in different folders get their own
    step maps (WalkerParams compare equal: only the folder differs)."""
    import numpy as np
    from exuwalker.walker.params import load_model
    from exuwalker.study import process
    from conftest import wavy_sole_points
    pts = np.array(wavy_sole_points())
    d = yaml.safe_load(NOMINAL.read_text())
    d["foot"] = {"type": "points", "file": "sole.csv"}
    del d["initial_state"]
    models = []
    for name, shift in (("a", 0.0), ("b", 0.002)):
        (tmp_path / name).mkdir()
        np.savetxt(tmp_path / name / "sole.csv", pts + [shift, 0.0], delimiter=",")
        (tmp_path / name / "m.yaml").write_text(yaml.safe_dump(d))
        models.append(load_model(tmp_path / name / "m.yaml"))
    pa, pb = models
    assert pa == pb                                   # equal records: only the folder differs
    Pa, Pb = process.step_map(pa), process.step_map(pb)
    assert Pa is not Pb and process.step_map(pa) is Pa
    xa, xb = (P.model.foot.contact(0.0)[0] for P in (Pa, Pb))
    assert xb - xa == pytest.approx(0.002, abs=1e-4)  # each map rolls its own sole


# --------------------------------------------------------------------------- real processes
def slow_study(tmp_path, n_slopes=8, values=(0.011816,)):
    """One or more tasks of ~n_slopes/3 s each."""
    d = small(sweeps=[{"parameter": "thigh.inertia", "values": list(values)}],
              slopes={"start_deg": -1.5, "stop_deg": -1.5 - 0.125 * (n_slopes - 1), "step_deg": 0.125})
    return write(tmp_path, d, name=f"slow{len(values)}.yaml")


def start(argv, **kw):
    """The CLI as a foreground command of a terminal: SIGINT at its default (a shell without job
    control starts background commands, e.g. ``pytest ... &``, with SIGINT ignored, and Python
    keeps an ignored SIGINT ignored: the Ctrl-C tests then saw studies run to their end)."""
    return subprocess.Popen(EXE + [str(a) for a in argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kw)


def wait_for(cond, timeout=60.0, what="condition"):
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def descendants(pid):
    """Pids of all live descendants of pid (from /proc)."""
    kids = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            rest = stat.rsplit(")", 1)[1].split()
            if rest[0] != "Z":
                kids.setdefault(int(rest[1]), []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_ctrl_c_with_one_worker_stores_nothing_half_done(tmp_path):
    f = slow_study(tmp_path)
    out = tmp_path / "o"
    p = start(["study", f, "--out", out, "--workers", "1", "--no-progress"])
    wait_for(lambda: (out / "manifest.json").exists(), what="the study to start")
    time.sleep(1.5)                                               # inside the first (only) task
    p.send_signal(signal.SIGINT)
    stdout, err = p.communicate(timeout=30)
    assert p.returncode == 130, err
    assert err.strip().splitlines()[-1] == "exuwalker: interrupted" and "Traceback" not in err
    assert list((out / "tasks").iterdir()) == [] and not (out / "points.csv").exists()
    # resume computes the task (rows equal to any other run: test_study.py, determinism)
    rc = subprocess.run(EXE + ["study", str(f), "--out", str(out), "--resume", "--workers", "1", "--no-progress"],
                        capture_output=True, text=True, cwd=ROOT)
    assert rc.returncode == 0 and "1 tasks computed, 0 already done" in rc.stdout, rc.stderr


def start_pool_study(tmp_path, *args, min_kids=2, delay=1.0):
    """A 2-task study on 2 worker processes (or ``args``) in its own session, ``delay`` s
    after its manifest and ``min_kids`` child processes exist: (process, folder, child pids)."""
    f = slow_study(tmp_path, n_slopes=16, values=(0.011816, 0.0125))     # ~5 s per task
    out = tmp_path / "o"
    p = start(["study", f, "--out", out, "--workers", "2", "--no-progress", *args], start_new_session=True)
    wait_for(lambda: (out / "manifest.json").exists() and len(descendants(p.pid)) >= min_kids,
             what="the pool to start")
    time.sleep(delay)
    return p, out, descendants(p.pid)


@pytest.mark.parametrize("where, min_kids, delay", [([], 0, 0.0), ([], 3, 1.0), (["--scheduler", "local"], 2, 1.0)],
                         ids=["process pool starting", "process pool running", "dask local"])
def test_ctrl_c_with_worker_processes_stops_quietly(tmp_path, where, min_kids, delay):
    p, out, kids = start_pool_study(tmp_path, *where, min_kids=min_kids, delay=delay)
    os.killpg(p.pid, signal.SIGINT)                               # Ctrl-C: the whole process group
    stdout, err = p.communicate(timeout=30)
    assert p.returncode == 130, err
    assert err.strip().splitlines()[-1] == "exuwalker: interrupted" and "Traceback" not in err, err
    assert list((out / "tasks").iterdir()) == []
    wait_for(lambda: not any(alive(k) for k in kids), timeout=10, what="the workers to exit")


def test_sigkill_of_the_driver_kills_its_workers(tmp_path):
    p, out, kids = start_pool_study(tmp_path)
    p.kill()
    p.communicate(timeout=10)
    wait_for(lambda: not any(alive(k) for k in kids), timeout=10, what="the orphaned workers to exit")


def test_two_concurrent_runs_on_one_folder(tmp_path):
    """A second study (or a resume, or render-study) on a folder in use gets one line, exit 2,
    and writes nothing; the running study's folder stays its own."""
    fa = slow_study(tmp_path, n_slopes=40)
    fb = write(tmp_path, small(slopes=ONE_SLOPE), name="b.yaml")
    out = tmp_path / "o"
    a = start(["study", fa, "--out", out, "--workers", "1", "--no-progress"])
    wait_for(lambda: (out / "manifest.json").exists(), what="study A to start")
    manifest = (out / "manifest.json").read_text()
    others = [start(argv) for argv in (["study", fb, "--out", out, "--workers", "1", "--no-progress"],
                                       ["study", fb, "--out", out, "--resume", "--workers", "1", "--no-progress"],
                                       ["study", fa, "--out", out, "--resume", "--workers", "1", "--no-progress"],
                                       ["render-study", out])]
    for b in others:
        _, err = b.communicate(timeout=120)
        lines = err.strip().splitlines()
        assert b.returncode == 2, err
        assert len(lines) == 1 and lines[0].startswith(f"exuwalker: {out}: ") and f"(pid {a.pid})" in lines[0], err
        assert "in use by a running study" in lines[0] or "still running" in lines[0]
    assert a.poll() is None, "study A ended before the checks: make it longer"
    a.send_signal(signal.SIGINT)
    a.communicate(timeout=60)
    assert a.returncode == 130
    assert (out / "manifest.json").read_text() == manifest            # A's, untouched by the others
    assert list((out / "tasks").iterdir()) == [] and not (out / "design_maps.png").exists()


def test_a_study_can_select_the_fixed_step_map(tmp_path):
    """model_overrides: {solver.tolerance: null} (the expert override of docs/model.md) is
    accepted and reaches the base model; other non-scalar values are still refused."""
    from exuwalker.walker.params import ModelError
    from exuwalker.study import load_study
    st = load_study(write(tmp_path, small(model_overrides={"solver.tolerance": None})))
    assert st.base.solver.tolerance is None
    with pytest.raises(ModelError, match=r"model_overrides.knee.damping must be a number, true/false, a word or null"):
        load_study(write(tmp_path, small(model_overrides={"knee.damping": [1.0]}), "b.yaml"))
