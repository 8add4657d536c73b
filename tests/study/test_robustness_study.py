"""Robustness measures in a YAML study (issue 33) on the compass gait (fast): the measures at
every stable gait point in the task records and points.csv, checked by walks at the edges of
their brackets; resumable; render-study draws them; bad robustness settings get one line."""
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from exuwalker.analysis.robustness import disturbed_walk
from exuwalker.cli import main
from exuwalker.exudyn import make_step_map
from exuwalker.walker.disturbance import Disturbance
from exuwalker.walker.params import load_model

ROOT = Path(__file__).resolve().parents[2]
CG = ROOT / "models" / "compass_gait.yaml"


def _study(tmp_path, robustness="{measures: [d_max], rel_tol: 0.05, recheck: false}", extra=""):
    f = tmp_path / "s.yaml"
    f.write_text(f"""name: cg_robust
model: {CG}
sweeps:
  - {{parameter: hip.mass, values: [10.0, 12.0]}}
slopes: {{start_deg: -3.0, stop_deg: -3.0, step_deg: 0.5}}
search: {{substeps: 1}}
robustness: {robustness}
{extra}output: {tmp_path / 'out'}
""")
    return f


def test_study_robustness_rows_resume_render(tmp_path, capsys):
    f = _study(tmp_path)
    assert main(["study", str(f), "--workers", "1", "--no-progress"]) == 0
    out = tmp_path / "out"
    rows = list(csv.DictReader((out / "points.csv").open()))
    assert len(rows) == 2 and all(r["stable"] == "True" for r in rows)
    assert all(float(r["d_max"]) > 0 for r in rows) and all(r["gsn"] == "" for r in rows)
    # the edges: a walk survives the bracket's lower end and fails at its upper end
    for tf in sorted((out / "tasks").glob("*.json")):
        rec = json.loads(tf.read_text())
        mass = rec["task"]["changes"]["hip.mass"]
        p = load_model(CG).replace(**{"hip.mass": mass, "slope_deg": -3.0})
        P = make_step_map(p)
        for row in rec["rows"]:
            lo, hi = row["robustness"]["d_max"]["bracket"]
            assert (hi - lo) <= 0.05 * lo
            xs = np.array(row["fixed_point"])
            assert disturbed_walk(P, xs, Disturbance(step_down=lo)).survived is True
            assert disturbed_walk(P, xs, Disturbance(step_down=hi)).survived is False
    before = (out / "points.csv").read_bytes()
    assert main(["study", str(f), "--workers", "1", "--no-progress", "--resume"]) == 0
    assert "0 tasks computed, 2 already done" in capsys.readouterr().out
    assert (out / "points.csv").read_bytes() == before
    assert main(["render-study", str(out)]) == 0
    assert (out / "robustness_d_max.png").stat().st_size > 1000
    best = json.loads((out / "summary.json").read_text())["robustness_best"]
    (entry,) = best["M"]["d_max"]
    assert entry["value"] in (10.0, 12.0) and entry["measure"] == max(float(r["d_max"]) for r in rows)


@pytest.mark.parametrize("robustness, extra, names", [
    ("{measures: []}", "", "robustness.measures"),
    ("{measures: [dmax]}", "", "robustness.measures"),
    ("{measures: [d_max, d_max]}", "", "d_max twice"),
    ("{measures: [d_max], rel_tol: 0}", "", "robustness.rel_tol"),
    ("{measures: [d_max]}", "record: {fixed_point: false}\n", "record.fixed_point"),
])
def test_bad_robustness_settings(tmp_path, capsys, robustness, extra, names):
    f = _study(tmp_path, robustness, extra)
    assert main(["study", str(f), "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and names in err[0], err
    assert not (tmp_path / "out" / "points.csv").exists()


def test_grid2d_robustness_map(tmp_path):
    f = tmp_path / "g.yaml"
    f.write_text(f"""name: cg_grid
model: {CG}
sweeps: []
grid2d:
  - x: {{parameter: hip.mass, values: [10.0, 12.0]}}
    y: {{parameter: thigh.mass, values: [2.5]}}
slopes: {{start_deg: -3.0, stop_deg: -3.5, step_deg: 0.5}}
search: {{substeps: 1}}
robustness: {{measures: [d_max], rel_tol: 0.05, recheck: false}}
output: {tmp_path / 'out'}
""")
    assert main(["study", str(f), "--workers", "1", "--no-progress"]) == 0
    out = tmp_path / "out"
    rows = list(csv.DictReader((out / "points.csv").open()))
    assert len(rows) == 4 and all(float(r["d_max"]) > 0 for r in rows)
    assert main(["render-study", str(out)]) == 0
    (png,) = out.glob("map2d_00_*_d_max.png")
    assert png.stat().st_size > 1000
    from exuwalker.study.maps import study_maps
    Z = study_maps(out)["maps"][0]["robustness"]["d_max"]
    for j, mass in enumerate((10.0, 12.0)):
        assert Z[j, 0] == max(float(r["d_max"]) for r in rows if float(r["value1"]) == mass)
