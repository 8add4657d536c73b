"""YAML design studies: validation, identical results on 1 worker / 2 workers / Dask, resume
after an interrupted run, failed tasks, render-study. The small study (studies/ci_small.yaml:
2 values x 3 slopes at solver step 1.5 ms) keeps this file to ~40 s on 2 cores."""
import re
import json
import shutil
from pathlib import Path

import pytest
import yaml

from exuwalker.cli import main
from exuwalker.walker.params import ModelError
from exuwalker.study import load_results, load_study, run_study, task_rows

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "studies" / "ci_small.yaml"
FIG7 = ROOT / "studies" / "fig7_design_maps.yaml"


def write_study(tmp_path, **changes):
    d = yaml.safe_load(SMALL.read_text())
    d["model"] = str(ROOT / "models" / "nominal_stop.yaml")
    d.update(changes)
    f = tmp_path / "study.yaml"
    f.write_text(yaml.safe_dump(d))
    return f


def rows_of(out):
    """The rows of a results folder as canonical JSON (what must be identical between runs)."""
    return json.dumps(task_rows(load_results(out)), sort_keys=True)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("change, message", [
    (dict(bogus=1), "bogus unknown key"),
    (dict(slopes={"start_deg": -1, "stop_deg": -2, "step_deg": "abc"}), "slopes.step_deg must be a number, got 'abc'"),
    (dict(slopes={"start_deg": -1, "stop_deg": -2, "step_deg": 0}), "slopes.step_deg must be > 0, got 0"),
    (dict(sweeps=[{"parameter": "thigh.inertia", "values": [1.0], "colour": "red"}]), "sweeps.0.colour unknown key"),
    (dict(sweeps=[{"parameter": "thigh.inertia", "values": {"start": 1, "stop": 2, "num": "x"}}]),
     "sweeps.0.values.num must be"),
    (dict(sweeps=[{"parameter": "thigh.inertia", "values": {"start": -1, "stop": 2, "num": 3, "scale": "log"}}]),
     "sweeps.0.values log scale needs start and stop > 0"),
    (dict(sweeps=[{"parameter": "thigh.bogus", "values": [1.0]}]),
     "sweeps.0.parameter unknown model parameter, got 'thigh.bogus'"),
    (dict(grid2d=[{"x": {"parameter": "k", "values": [1.0]}, "y": {"parameter": "c", "values": [1.0]},
                   "color": "blue"}]), "grid2d.0.color must be one of"),
    # meaningless studies that used to run (found by a user's tour of bad inputs, 2026-12-21)
    (dict(name=" "), "name must not be empty, got ' '"),
    (dict(output=""), "output must not be empty, got ''"),
    (dict(sweeps=[]), "sweeps: a study needs at least one sweep (sweeps:) or 2-D sweep (grid2d:), got none"),
    (dict(sweeps=[{"parameter": "thigh.inertia", "values": [0.0125]}, {"parameter": "I_a", "values": [0.013]}]),
     "sweeps.1.parameter thigh.inertia is swept already by sweeps.0, got 'I_a'"),
    (dict(sweeps=[{"parameter": "thigh.inertia", "values": [0.0125, 0.0125]}]),
     "sweeps.0.values has 0.0125 twice"),
    (dict(sweeps=[{"parameter": "thigh.inertia", "values": {"start": 0.01, "stop": 0.012, "num": 1}}]),
     "sweeps.0.values num 1 gives the one value start (0.01) and ignores stop (0.012)"),
    (dict(sweeps=[{"parameter": "thigh.inertia", "values": {"start": 0.012, "stop": 0.012, "num": 3}}]),
     "sweeps.0.values start and stop are the same (0.012): num 3 would repeat one value"),
    (dict(slopes={"start_deg": -2.25, "stop_deg": -2.8, "step_deg": 0.25}),
     "slopes.stop_deg -2.8 is not on the grid from -2.25 deg in steps of 0.25 deg (it would end at -2.75 deg"),
    (dict(slopes={"start_deg": -2.25, "stop_deg": -2.75, "step_deg": 0.25, "seed_every_deg": 0.1}),
     "slopes.seed_every_deg must be a multiple of slopes.step_deg (0.25), got 0.1"),
    (dict(boundaries={"slope_tol_deg": 0.05}), "boundaries: settings of method: boundaries, but the study's method is grid"),
    (dict(method="boundaries", boundaries={"slope_tol_deg": 0.25}),
     "boundaries.slope_tol_deg must be smaller than the coarse slope step slopes.step_deg (0.25), got 0.25"),
    (dict(method="boundaries", boundaries={"arclength_types": ["fold", "fold"]}),
     "boundaries.arclength_types lists fold twice"),
    (dict(slopes={"start_deg": -2.25, "stop_deg": -2.75, "stepdeg": 0.25}),
     "slopes.step_deg is required (slopes has the unknown key 'stepdeg': a typo?)"),
    (dict(model="no_such_model"), "model: "),
])
def test_study_file_errors_are_one_line(tmp_path, change, message):
    f = write_study(tmp_path, **change)
    with pytest.raises(ModelError) as e:
        load_study(f)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(str(f) + ": ")
    assert message in msg


def test_study_model_may_be_a_shipped_name(tmp_path):
    """``model: nominal_stop`` (no such file beside the study) is the shipped model, as on the
    command line; a file of that name beside the study wins."""
    f = write_study(tmp_path, model="nominal_stop")
    assert load_study(f).base.source.endswith("nominal_stop.yaml")


def test_cli_reports_bad_study_in_one_line(tmp_path, capsys):
    f = write_study(tmp_path, bogus=1)
    assert main(["study", str(f), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"exuwalker: {f}: bogus unknown key, got 1"


@pytest.mark.parametrize("name", sorted(f.name for f in (ROOT / "studies").glob("*.yaml")))
def test_every_shipped_study_loads(name):
    assert load_study(ROOT / "studies" / name).tasks


def test_shipped_studies_load():
    small, fig7 = load_study(SMALL), load_study(FIG7)
    assert len(small.tasks) == 2 and len(small.slopes) == 3
    swept = {t["axes"][0]["parameter"] for t in fig7.tasks}
    assert {"hip.mass", "hip.inertia", "thigh.mass", "shank.mass", "thigh.inertia", "shank.inertia",
            "thigh.com", "shank.com", "shank.com_offset", "thigh.length", "shank.length", "knee.stiffness",
            "knee.damping", "knee.psi0_deg"} <= swept


# --------------------------------------------------------------------------- execution
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The small study run with 1 worker, 2 worker processes and a local Dask cluster."""
    base = tmp_path_factory.mktemp("study")
    st = load_study(SMALL)
    out = {}
    for name, kw in [("w1", dict(workers=1)), ("w2", dict(workers=2)),
                     ("dask", dict(workers=2, scheduler="local"))]:
        s = run_study(st, out=base / name, progress=False, **kw)
        assert sorted(s.computed) == sorted(t["id"] for t in st.tasks) and not s.failed, s
        out[name] = base / name
    return out


@pytest.mark.parametrize("kind", ["serial", "pool", "dask"])
def test_tasks_that_finish_returns_run_in_the_same_call(kind):
    """Every executor runs the task specs ``finish`` returns (a pass whose next tasks depend
    on earlier results: the closing probes, then the curve pieces), each after the task that
    asked for it; ``dict`` stands in for the worker (a copy of its spec)."""
    from exuwalker.study.executors import DaskExecutor, PoolExecutor, SerialExecutor
    if kind == "dask":
        pytest.importorskip("dask.distributed")
    ex = {"serial": SerialExecutor, "pool": lambda: PoolExecutor(2),
          "dask": lambda: DaskExecutor("local", workers=2)}[kind]()
    done = []

    def finish(res):
        i = res["task"]["id"]
        done.append(i)
        return [dict(task=dict(id=i + 10))] if i < 20 else None
    try:
        ex.run(dict, [dict(task=dict(id=i)) for i in range(3)], finish)
    finally:
        ex.close()
    assert sorted(done) == [0, 1, 2, 10, 11, 12, 20, 21, 22]
    assert all(done.index(i) < done.index(i + 10) for i in (0, 1, 2, 10, 11, 12))


def test_identical_results_on_1_and_2_workers_and_dask(runs):
    r1 = rows_of(runs["w1"])
    assert r1 == rows_of(runs["w2"]) == rows_of(runs["dask"])
    rows = task_rows(load_results(runs["w1"]))
    assert len(rows) == 2 * 3                                   # one row per (value, slope)
    assert all(r["converged"] and r["stable"] for r in rows)   # around the nominal gait
    r = rows[0]
    for k in ("multipliers", "max_abs_multiplier", "period", "step_length", "speed", "fixed_point", "reason"):
        assert k in r


def test_results_folder_has_manifest_and_study_copy(runs):
    out = runs["w1"]
    man = json.loads((out / "manifest.json").read_text())
    assert man["version"] and "git_revision" in man and man["n_tasks"] == 2
    assert (out / "study.yaml").read_text() == SMALL.read_text()
    assert (out / "model.yaml").exists()


def test_resume_recomputes_only_missing_tasks(runs, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(runs["w1"], out)
    files = sorted((out / "tasks").glob("*.json"))
    files[1].unlink()                                          # killed before this task finished ...
    (out / "tasks" / f".{files[1].name}.abc123.tmp").write_text('{"half": ')   # ... while writing it
    st = load_study(SMALL)
    with pytest.raises(ModelError, match="use --resume"):
        run_study(st, out=out, workers=1, progress=False)
    s = run_study(st, out=out, workers=1, progress=False, resume=True)
    assert s.computed == [files[1].stem]
    assert s.skipped == [files[0].stem]
    assert not list((out / "tasks").glob(".*.tmp"))
    assert rows_of(out) == rows_of(runs["w1"])
    s = run_study(st, out=out, workers=2, progress=False, resume=True)   # nothing left to do
    assert s.computed == [] and len(s.skipped) == 2


def test_a_resume_with_other_code_says_so_and_records_it(runs, tmp_path, capsys):
    """Results computed by another exuwalker revision are resumed (the digest is of the study),
    with one line on stderr, and manifest.json's code_history lists both revisions."""
    out = tmp_path / "other_code"
    shutil.copytree(runs["w1"], out)
    man = json.loads((out / "manifest.json").read_text())
    man.pop("code_history", None)                         # a manifest from before code_history
    man.update(version="0.0.1", git_revision="0123456789abcdef")
    (out / "manifest.json").write_text(json.dumps(man))
    capsys.readouterr()
    s = run_study(load_study(SMALL), out=out, workers=1, progress=False, resume=True)
    assert s.computed == []
    err = capsys.readouterr().err
    assert "resuming results of exuwalker 0.0.1 (0123456789)" in err and "another --out" in err, err
    hist = json.loads((out / "manifest.json").read_text())["code_history"]
    assert [h["git_revision"] for h in hist] == ["0123456789abcdef", man_revision(runs)]
    run_study(load_study(SMALL), out=out, workers=1, progress=False, resume=True)     # the same code again
    assert "resuming results" not in capsys.readouterr().err
    assert len(json.loads((out / "manifest.json").read_text())["code_history"]) == 2


def man_revision(runs):
    return json.loads((runs["w1"] / "manifest.json").read_text())["git_revision"]


def test_partial_run_then_resume(tmp_path):
    """A run stopped after the first task (only=...) resumes with the others; a different study
    in the same folder is refused."""
    f = write_study(tmp_path, slopes={"start_deg": -2.5, "stop_deg": -2.5, "step_deg": 0.25})
    st = load_study(f)
    ids = [t["id"] for t in st.tasks]
    s = run_study(st, out=tmp_path / "o", workers=1, progress=False, only=ids[:1])
    assert s.computed == ids[:1]
    s = run_study(st, out=tmp_path / "o", workers=2, progress=False, resume=True)
    assert s.computed == ids[1:] and s.skipped == ids[:1]
    other = load_study(write_study(tmp_path, slopes={"start_deg": -2.5, "stop_deg": -3.0, "step_deg": 0.25}))
    with pytest.raises(ModelError, match="different study"):
        run_study(other, out=tmp_path / "o", workers=1, progress=False, resume=True)


@pytest.mark.parametrize("workers", [1, 2])
def test_failed_task_is_recorded_and_study_goes_on(tmp_path, workers, monkeypatch):
    """A task whose computation raises is stored as failed with its reason and traceback (in
    the driver and in pool workers); the other task is computed; resume leaves it alone."""
    import study_faults
    from exuwalker.study import worker
    f = write_study(tmp_path, slopes={"start_deg": -2.5, "stop_deg": -2.5, "step_deg": 0.25})
    st = load_study(f)
    good, bad = (t["id"] for t in st.tasks)
    monkeypatch.setattr(worker, "run_task", study_faults.run_task_failing)
    s = run_study(st, out=tmp_path / "o", workers=workers, progress=False)
    assert list(s.failed) == [bad] and sorted(s.computed) == sorted([good, bad])
    res = load_results(tmp_path / "o")["tasks"]
    assert res[good]["status"] == "ok" and res[good]["rows"][0]["converged"]
    assert res[bad]["status"] == "failed" and res[bad]["reason"].startswith("RuntimeError: injected failure")
    assert "study_faults.py" in res[bad]["traceback"]
    # resume does not recompute failed tasks unless asked to
    s = run_study(st, out=tmp_path / "o", workers=1, progress=False, resume=True)
    assert s.computed == [] and list(s.failed) == [bad]


def test_cli_study_and_render_study(runs, tmp_path, capsys):
    out = tmp_path / "r"
    shutil.copytree(runs["w1"], out)
    assert main(["study", str(SMALL), "--out", str(out), "--resume", "--workers", "1", "--no-progress"]) == 0
    assert "0 tasks computed, 2 already done" in capsys.readouterr().out
    assert main(["render-study", str(out)]) == 0
    png = out / "design_maps.png"
    assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summ = json.loads((out / "summary.json").read_text())
    assert summ["sweeps"][0]["values"][0]["windows"] == [[-2.75, -2.25]]


def test_render_study_2d_map(tmp_path, monkeypatch):
    """A 2-D sweep renders via map_2d; a failed task is an unknown cell, not 'no stable gait'."""
    import study_faults
    from exuwalker.render import render_study
    from exuwalker.study import study_maps, worker
    f = write_study(tmp_path, sweeps=[], grid2d=[{"x": {"parameter": "thigh.inertia", "values": [0.0118, 0.0125]},
                                                  "y": {"parameter": "knee.damping", "values": [4.5]},
                                                  "color": "window_width"}],
                    slopes={"start_deg": -2.5, "stop_deg": -2.5, "step_deg": 0.25})
    st = load_study(f)
    monkeypatch.setattr(study_faults, "FAIL_SUFFIX", "-001-000")
    monkeypatch.setattr(worker, "run_task", study_faults.run_task_failing)
    s = run_study(st, out=tmp_path / "o", workers=1, progress=False)
    assert list(s.failed) == [st.tasks[1]["id"]]
    m = study_maps(tmp_path / "o")["maps"][0]
    assert m["unknown"].tolist() == [[False], [True]]
    assert m["z"][0, 0] == 0.25                                 # one stable slope of 0.25 deg
    files = [Path(p) for p in render_study(tmp_path / "o")]
    assert any(p.name.startswith("map2d_00") and p.exists() for p in files)


def test_exponent_without_dot_is_a_number_quoted_is_not(tmp_path):
    """YAML 1.2 reading of 1e-9 (PyYAML alone gives the string '1e-9'); a quoted number is
    still refused by the strict schema."""
    f = write_study(tmp_path, search={"substeps": 1})
    text = f.read_text().replace("  substeps: 1\n", "  substeps: 1\n  tol: 1e-9\n")
    assert "tol: 1e-9" in text
    f.write_text(text)
    assert load_study(f).spec.search.tol == 1e-9
    from exuwalker.study.tasks import study_from_text        # what render-study reads back
    assert study_from_text(text).search.tol == 1e-9
    f.write_text(text.replace("tol: 1e-9", "tol: '1e-9'"))
    with pytest.raises(ModelError, match=re.escape("search.tol must be a number (unquoted), got '1e-9'")):
        load_study(f)
