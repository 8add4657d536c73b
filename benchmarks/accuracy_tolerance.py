"""What a tighter ``solver.tolerance`` buys: the leading multiplier and the fixed point of the
first design's gait (models/nominal_stop.yaml) at tolerances 3e-5 (the default), 1e-5 and
3e-6, each against a reference at 3e-6 / 16, with the cost per walking step measured side by
side in the same run (median of 3, interleaved). Writes benchmarks/results/accuracy_tolerance.json.

    python benchmarks/accuracy_tolerance.py [--model models/nominal_stop.yaml]   (~5 min)
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from exuwalker.exudyn.bodies import StepMap
from exuwalker.analysis.shooting import find_fixed_point
from exuwalker.walker.params import load_model

ROOT = Path(__file__).resolve().parents[1]
TOLERANCES = [3e-5, 1e-5, 3e-6]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=str(ROOT / "models" / "nominal_stop.yaml"))
    args = ap.parse_args(argv)
    p = load_model(args.model)
    ref_tol = TOLERANCES[-1] / 16
    ref = find_fixed_point(StepMap(p, tolerance=ref_tol), np.array(p.x0), tol=1e-9, stall_tol=1e-7, stability="central",
                           error_estimate=False, record=False)
    assert ref.converged, ref.reason
    rows = []
    maps = {}
    for tol in TOLERANCES:
        P = StepMap(p, tolerance=tol)
        g = find_fixed_point(P, ref.fixed_point, tol=1e-9, stall_tol=1e-7, stability="central", record=False)
        maps[tol] = (P, g.fixed_point)
        rows.append(dict(tolerance=tol, converged=g.converged, max_abs_multiplier=g.max_multiplier,
                         multiplier_error=abs(g.max_multiplier - ref.max_multiplier),
                         multiplier_error_estimate=(g.error_estimate or {}).get("multipliers"),
                         fixed_point_error=float(np.max(np.abs(g.fixed_point - ref.fixed_point))),
                         fixed_point_error_estimate=(g.error_estimate or {}).get("fixed_point")))
    times = {tol: [] for tol in TOLERANCES}
    for _ in range(3):                       # interleaved: the machine's speed drifts
        for tol in TOLERANCES:
            P, x = maps[tol]
            t0 = time.perf_counter()
            P(x, record=False)
            times[tol].append(time.perf_counter() - t0)
    for r in rows:
        r["ms_per_step"] = 1e3 * float(np.median(times[r["tolerance"]]))
    base = rows[0]["ms_per_step"]
    print(f"reference: tolerance {ref_tol:.3g}, max|lambda| {ref.max_multiplier:.6f}")
    print("| tolerance | max abs multiplier | error (vs reference) | its estimate | fixed-point error | its estimate | ms/step | cost ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['tolerance']:.0e} | {r['max_abs_multiplier']:.5f} | {r['multiplier_error']:.1e} | "
              f"{(r['multiplier_error_estimate'] or float('nan')):.1e} | {r['fixed_point_error']:.1e} | "
              f"{(r['fixed_point_error_estimate'] or float('nan')):.1e} | {r['ms_per_step']:.0f} | "
              f"{r['ms_per_step'] / base:.2f} |")
    out = ROOT / "benchmarks" / "results"
    out.mkdir(exist_ok=True)
    (out / "accuracy_tolerance.json").write_text(json.dumps(dict(model=args.model, reference_tolerance=ref_tol,
                                                                 reference_multiplier=ref.max_multiplier, rows=rows),
                                                            indent=1))


if __name__ == "__main__":
    main()
