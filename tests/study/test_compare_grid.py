"""studies/compare_grid_boundaries.py on hand-made results folders: a grid point is judged by
the traced windows of its value, except within one grid cell of a traced end."""
import csv
import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("compare_grid_boundaries", ROOT / "studies" / "compare_grid_boundaries.py")
cmp = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cmp)

HEADER = ["task", "task_status", "parameter1", "value1", "parameter2", "value2", "slope_deg", "attempted",
          "converged", "stable", "source"]


def _folders(tmp_path, stable_at, window=(-3.3, -1.5), value=2000.0):
    grid, traced = tmp_path / "grid", tmp_path / "traced"
    grid.mkdir()
    traced.mkdir()
    slopes = [round(-0.5 - 0.25 * k, 10) for k in range(23)]          # -0.5 .. -6 deg
    with open(grid / "points.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(HEADER)
        for s in slopes:
            st = stable_at(s)
            no_gait = s < -5.6                                          # no gait: not stable
            w.writerow(["t", "ok", "knee.stiffness", value, "", "", s, True, not no_gait,
                        "" if st is None or no_gait else st, "continuation"])
    doc = dict(study="x", method="boundaries", slope_tol_deg=0.01,
               summary=[dict(parameter="knee.stiffness", nominal=2000.0,
                             values=[dict(value=value, failed=False,
                                          windows=[[window[0], window[1], "period_doubling", "scuffing", False, ""]])])])
    (traced / "summary.json").write_text(json.dumps(doc))
    return grid, traced


def test_a_grid_that_matches_the_traced_window_agrees(tmp_path):
    grid, traced = _folders(tmp_path, lambda s: -3.3 <= s <= -1.5)
    out = cmp.compare(grid, traced)
    c = out["counts"]
    assert out["cell_deg"] == 0.25 and c["values"] == 1 and c["disagree"] == 0
    # within 0.25 deg of an end: -3.5, -3.25 and -1.75, -1.5, -1.25
    assert c["near_end"] == 5 and c["agree"] == 23 - 5
    assert cmp.main([str(grid), str(traced)]) == 0


def test_a_stable_grid_point_outside_every_window_is_a_disagreement(tmp_path):
    grid, traced = _folders(tmp_path, lambda s: -3.3 <= s <= -1.5 or s == -5.0)
    out = cmp.compare(grid, traced)
    assert out["counts"]["disagree"] == 1 and out["disagreements"][0]["slope"] == -5.0
    assert cmp.main([str(grid), str(traced)]) == 1


def test_a_point_within_one_cell_of_an_end_is_not_judged(tmp_path):
    # the grid calls -3.5 stable (the traced end is at -3.3: 0.2 deg, inside one cell)
    grid, traced = _folders(tmp_path, lambda s: -3.5 <= s <= -1.5)
    assert cmp.compare(grid, traced)["counts"]["disagree"] == 0


def test_unknown_grid_points_are_counted_apart(tmp_path):
    grid, traced = _folders(tmp_path, lambda s: None if s == -2.5 else -3.3 <= s <= -1.5)
    c = cmp.compare(grid, traced)["counts"]
    assert c["unknown"] == 1 and c["disagree"] == 0


def test_studies_without_a_common_value_fail(tmp_path):
    grid, traced = _folders(tmp_path, lambda s: -3.3 <= s <= -1.5)
    doc = json.loads((traced / "summary.json").read_text())
    doc["summary"][0]["values"][0]["value"] = 500.0
    (traced / "summary.json").write_text(json.dumps(doc))
    assert cmp.compare(grid, traced)["counts"]["values"] == 0
    assert cmp.main([str(grid), str(traced)]) == 1
