"""Accuracy against cost of the Exudyn step map: the nominal fixed point x* for several
generalized-alpha step sizes h (and fine restart steps), against

  - the independent reference formulation's x* (scipy DOP853 at rtol 1e-12, atol 1e-13:
    converged far below these differences), and
  - the finest Exudyn setting of the table ("a much finer step"),

with the median time per walking step (interleaved over the settings, 5 repetitions).

    python benchmarks/accuracy_step_size.py [--out benchmarks/results/accuracy_step_size.json]
"""
import argparse
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.walker.params import load_model          # noqa: E402
from exuwalker.exudyn.bodies import StepMap  # noqa: E402
from exuwalker.analysis.shooting import find_fixed_point      # noqa: E402
from exuwalker.io import write_json              # noqa: E402

# (step_size, restart_step_size, restart_window) [s]
SETTINGS = [(2e-3, 2e-5, 1e-3), (1e-3, 2e-5, 1e-3), (5e-4, 5e-6, 1e-3), (2.5e-4, 5e-6, 1e-3),
            (1.25e-4, 2e-6, 1e-3)]


def reference_fixed_point(p):
    from exuwalker.reference import ReferenceWalker
    R = ReferenceWalker(p, rtol=1e-12, atol=1e-13)
    g = find_fixed_point(lambda x, record=False: R.step(x, record=record), p.x0, tol=1e-11,
                         stability=False, record=False)
    assert g.converged, g.reason
    return g.fixed_point


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=str(ROOT / "models" / "nominal_stop.yaml"))
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "accuracy_step_size.json"))
    a = ap.parse_args()
    p = load_model(a.model)
    t0 = time.perf_counter()
    x_ref = reference_fixed_point(p)
    print(f"reference x* ({time.perf_counter() - t0:.0f} s): {np.array2string(x_ref, precision=9)}")
    rows, maps = [], []
    for h, hr, w in SETTINGS:
        P = StepMap(p.replace(**{"solver.step_size": h, "solver.restart_step_size": hr,
                                 "solver.restart_window": w}))
        g = find_fixed_point(P, x_ref, tol=1e-11, stability=False, record=False)
        assert g.converged, (h, g.reason)
        rows.append({"step_size": h, "restart_step_size": hr, "restart_window": w,
                     "fixed_point": g.fixed_point.tolist(),
                     "error_vs_reference": float(np.abs(g.fixed_point - x_ref).max())})
        maps.append((P, g.fixed_point))
    times = [[] for _ in maps]
    for _ in range(a.reps):
        for i, (P, x) in enumerate(maps):
            t0 = time.perf_counter()
            P(x, record=False)
            times[i].append(time.perf_counter() - t0)
    finest = np.array(rows[-1]["fixed_point"])
    print(f"{'h [s]':>9} {'restart h':>10} {'|x*-x*_ref|':>12} {'|x*-x*_finest|':>15} {'ms/step':>8}")
    for r, ts in zip(rows, times):
        r["error_vs_finest"] = float(np.abs(np.array(r["fixed_point"]) - finest).max())
        r["ms_per_step"] = 1e3 * statistics.median(ts)
        print(f"{r['step_size']:9.2e} {r['restart_step_size']:10.1e} {r['error_vs_reference']:12.2e} "
              f"{r['error_vs_finest']:15.2e} {r['ms_per_step']:8.1f}")
    write_json(a.out, {"model": a.model, "reference_fixed_point": x_ref.tolist(), "rows": rows,
                       "date": time.strftime("%Y-%m-%d")})
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
