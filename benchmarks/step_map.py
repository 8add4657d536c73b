"""Time the step map: median wall time per walking step (heel strike to heel strike) of the
nominal gait, measured in one run so that ratios are meaningful on a noisy machine.

    python benchmarks/step_map.py [--reps 7] [--out benchmarks/results/step_map.json]

Variants: Exudyn model with symbolic (C++) kneecap user functions, with Python kneecap user
functions, and the independent reference formulation (scipy) if importable; plus one
fixed-point solve (Newton shooting) from a 2 % off-orbit guess.
"""
import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from exuwalker.params import load_model          # noqa: E402
from exuwalker.step import StepMap               # noqa: E402
from exuwalker.gait import find_fixed_point      # noqa: E402
from exuwalker.io import write_json              # noqa: E402


def time_steps(P, x, reps):
    P(x, record=False)                            # warm-up
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        r = P(x, record=False)
        ts.append(time.perf_counter() - t0)
        assert r.ok, r.reason
    return statistics.median(ts), ts


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--model", default=str(ROOT / "models" / "nominal.yaml"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "step_map.json"))
    a = ap.parse_args()
    p = load_model(a.model)
    x = p.x0
    res = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
           "model": a.model, "reps": a.reps, "step_size": p.solver.step_size}
    general = p.replace(**{"solver.foot_constraint": "general"})
    variants = [("symbolic", "symbolic kneecap, C++ arc feet", p, "symbolic"),
                ("python", "Python kneecap, C++ arc feet", p, "python"),
                ("symbolic_pyfoot", "symbolic kneecap, Python foot constraints", general, "symbolic"),
                ("python_all", "Python kneecap and Python foot constraints", general, "python")]
    for key, label, pp, kc in variants:
        P = StepMap(pp, kneecap=kc)
        med, ts = time_steps(P, x, a.reps)
        res[f"exudyn_{key}_s"] = med
        res[f"exudyn_{key}_all_s"] = ts
        res[f"exudyn_{key}_foot_uf_calls_per_step"] = P.model.n_foot_calls / (a.reps + 1)
        print(f"Exudyn, {label:44s}: median {1e3 * med:7.1f} ms per walking step")
    try:
        from exuwalker.reference import ReferenceWalker
        R = ReferenceWalker(p)
        R.step(x)
        ts = []
        for _ in range(a.reps):
            t0 = time.perf_counter()
            R.step(x)
            ts.append(time.perf_counter() - t0)
        res["reference_s"] = statistics.median(ts)
        print(f"reference (scipy)       : median {1e3 * res['reference_s']:7.1f} ms per walking step")
    except ImportError as e:
        print(f"reference formulation not available: {e}")
    P = StepMap(p)
    guess = np.array(x, float)
    guess[4] *= 1.02
    t0 = time.perf_counter()
    g = find_fixed_point(P, guess)
    res["fixed_point_solve_s"] = time.perf_counter() - t0
    res["fixed_point_iterations"] = g.iterations
    print(f"fixed-point solve (incl. central-difference multipliers): {res['fixed_point_solve_s']:.2f} s, "
          f"{g.iterations} Newton iterations")
    base = res["exudyn_symbolic_s"]
    res["ratio_python_over_symbolic"] = res["exudyn_python_s"] / base
    res["ratio_python_all_over_fast"] = res["exudyn_python_all_s"] / base
    print(f"ratio Python / symbolic kneecap: {res['ratio_python_over_symbolic']:.2f}")
    print(f"ratio all-Python user functions / fast path: {res['ratio_python_all_over_fast']:.2f}")
    if "reference_s" in res:
        res["ratio_reference_over_symbolic"] = res["reference_s"] / base
        print(f"ratio reference / Exudyn symbolic: {res['ratio_reference_over_symbolic']:.2f}")
    write_json(a.out, res)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
