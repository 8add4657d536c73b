"""Cost of ``method: boundaries`` against a fine grid, side by side in one run.

For a few values of the Fig. 7 study (studies/fig7_boundaries.yaml, first design), each value
is computed twice, interleaved (machines are noisy): (a) as a boundaries task (its coarse 1 deg
scan, located window ends, error estimates), (b) as grid tasks on a measured sub-grid: 21
slopes at 0.05 deg around the nominal slope, as the grid method ships (with error estimates)
and without them (the cheapest grid). The grid's cost per value at 0.05 deg over the study's
slope range (111 slopes) is extrapolated from the sub-grid's cost per point. Prints the
ratio boundaries / grid per value and the projected wall time of all 124 values of Fig. 7
on 2 worker processes; writes benchmarks/results/boundaries_vs_grid.json.

Run: python benchmarks/boundaries_vs_grid.py [--values N]   (default 4 values, ~6 min)
"""
import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from exuwalker.study import load_study
from exuwalker.study import worker
from exuwalker.study import scan
from exuwalker.study.schema import slope_count

ROOT = Path(__file__).resolve().parents[1]


def run_grid(study, task, slopes, estimate):
    """A grid task on ``slopes``; without ``estimate`` the scan skips the error estimates
    (what method: boundaries does in its coarse scan) and nothing is located."""
    sp = study.task_spec(task)
    sp.update(slopes=slopes, seed_every=len(slopes))
    t0 = time.perf_counter()
    if estimate:
        res = worker.run_task(dict(sp, method="grid"))
        rows = res["rows"]
    else:
        rows = scan.scan_task(dict(sp, method="boundaries")).rows
    return time.perf_counter() - t0, sum(1 for r in rows if r.get("attempted"))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--values", type=int, default=4)
    args = ap.parse_args(argv)
    study = load_study(ROOT / "studies" / "fig7_boundaries.yaml")
    s0 = math.degrees(study.base.slope)
    sub = [round(s0 + 0.5 - 0.05 * k, 10) for k in range(21)]
    full = slope_count(study.spec.slopes.model_copy(update=dict(step_deg=0.05)))
    # values near and away from the nominal, of different sweeps
    picks = [t for t in study.tasks if t["pos"][0] in (2, 4, 6)]
    picks = picks[:: max(1, len(picks) // args.values)][: args.values]
    rows = []
    for t in picks:
        t0 = time.perf_counter()
        res = worker.run_task(study.task_spec(t))
        t_b = time.perf_counter() - t0
        n_b = res["meta"]["points"] + len(res.get("extra_rows", []))
        t_g, n_g = run_grid(study, t, sub, True)
        t_q, n_q = run_grid(study, t, sub, False)
        rows.append(dict(task=t["id"], boundaries_s=t_b, boundaries_points=n_b, grid_s_per_point=t_g / max(n_g, 1),
                         grid_noest_s_per_point=t_q / max(n_q, 1), windows=len(res.get("windows", []))))
        r = rows[-1]
        print(f"{t['id']:34s} boundaries {t_b:6.1f} s ({n_b} points, {r['windows']} windows)   "
              f"grid {r['grid_s_per_point']:.2f} s/point, without estimates {r['grid_noest_s_per_point']:.2f} s/point",
              flush=True)
    b = float(np.mean([r["boundaries_s"] for r in rows]))
    g = float(np.mean([r["grid_s_per_point"] for r in rows])) * full
    q = float(np.mean([r["grid_noest_s_per_point"] for r in rows])) * full
    n_tasks = len(study.tasks)
    out = dict(values=rows, grid_slopes_per_value=full, boundaries_s_per_value=b, grid_s_per_value=g,
               grid_noest_s_per_value=q, ratio=b / g, ratio_noest=b / q,
               fig7_boundaries_min_2_workers=b * n_tasks / 2 / 60, fig7_grid_005_min_2_workers=g * n_tasks / 2 / 60,
               fig7_grid_005_noest_min_2_workers=q * n_tasks / 2 / 60,
               note="one process, interleaved per value; the 2-worker projections divide by 2 "
                    "(seed and closing passes not included)")
    print(f"per value: boundaries {b:.1f} s; 0.05 deg grid ({full} slopes) {g:.0f} s as shipped, {q:.0f} s "
          f"without error estimates; ratio {b / g:.3f} / {b / q:.3f}")
    print(f"Fig. 7 ({n_tasks} values, 2 workers): boundaries ~{out['fig7_boundaries_min_2_workers']:.1f} min, "
          f"0.05 deg grid ~{out['fig7_grid_005_min_2_workers']:.0f} min ({out['fig7_grid_005_noest_min_2_workers']:.0f} "
          "min without estimates)")
    res_dir = ROOT / "benchmarks" / "results"
    res_dir.mkdir(exist_ok=True)
    (res_dir / "boundaries_vs_grid.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
