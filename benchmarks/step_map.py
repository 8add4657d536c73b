"""Time the step map: median wall time per walking step (heel strike to heel strike) of the
nominal gait, all variants measured in one run and interleaved (every repetition times each
variant once, in turn), so that the ratios hold on a noisy machine.

    python benchmarks/step_map.py [--reps 9] [--out benchmarks/results/step_map.json]

Variants (all from the same section state x* of models/nominal_stop.yaml):
  fast         symbolic (C++) kneecap user functions, C++ arc-foot constraints (the default)
  python_cap   Python kneecap user functions, C++ arc-foot constraints
  python_foot  symbolic kneecaps, Python rolling-constraint user functions (general foot path)
  python_all   Python kneecaps and Python foot constraints ("the Python-user-function version")
  old_solver   the fast path with the solver settings of 2026-12-13 (full Newton, a Jacobian at
               every iteration, EXUdense LU): what the solver settings alone gain
  reference    the independent scipy formulation (exuwalker.reference, DOP853, rtol 1e-10)
plus the time per fixed-point solve (Newton shooting from a 2 % off-orbit guess, with the
central-difference multipliers) and per gait point of a slope continuation (5 points, 0.1 deg
apart, warm-started), and a profile of the fast path: time steps per walking step times
Exudyn's own cost per time step (``exudyn_floor``: the same system integrated for 0.3 s at
h = 1 ms with no Python callback, timed interleaved with the rest), against the median.
Writes a JSON file and prints the medians and ratios.
"""
import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.walker.params import load_model          # noqa: E402
from exuwalker.exudyn.bodies import StepMap  # noqa: E402
from exuwalker.analysis.continuation import SlopeFrameMap, continue_branch
from exuwalker.analysis.shooting import find_fixed_point   # noqa: E402
from exuwalker.io import write_json              # noqa: E402


class _OldSolverMap(StepMap):
    """The fast path with the 2026-12-13 solver settings (for the settings' share of the gain)."""

    def __init__(self, p):
        super().__init__(p.replace(**{"solver.jacobian_update": "every_iteration"}))
        import exudyn as exu
        m = self.model
        m.settings.linearSolver.solverType = exu.LinearSolverType.EXUdense
        m.solver.InitializeSolver(m.mbs, m.settings)


def make_variants(p):
    general = p.replace(**{"solver.foot_constraint": "general"})
    v = {"fast": StepMap(p, kneecap="symbolic"),
         "python_cap": StepMap(p, kneecap="python"),
         "python_foot": StepMap(general, kneecap="symbolic"),
         "python_all": StepMap(general, kneecap="python"),
         "old_solver": _OldSolverMap(p)}
    try:
        from exuwalker.reference import ReferenceWalker
        R = ReferenceWalker(p)
        v["reference"] = lambda x, record=False: R.step(x, record=record)
    except ImportError as e:                     # pragma: no cover
        print(f"reference formulation not available: {e}")
    return v


def time_interleaved(variants, x, reps):
    times = {k: [] for k in variants}
    for k, P in variants.items():                # warm-up
        r = P(x, record=False)
        assert r.ok, (k, r.reason)
    for _ in range(reps):
        for k, P in variants.items():
            t0 = time.perf_counter()
            r = P(x, record=False)
            times[k].append(time.perf_counter() - t0)
            assert r.ok, (k, r.reason)
    return times


class _Ok:
    ok, reason = True, ""


def exudyn_floor(P, x, seconds=0.3, h=1e-3):
    """Exudyn's own cost of the fast path's system: 0.3 s of single stance from x at h = 1 ms,
    with no Python callback (a callable timed like a step map; time per time step = t / 300)."""
    m = P.model

    def run(_x, record=False):
        q, v, _ = P.initial_coordinates(x)
        m.set_foot_active(0, True, q)
        m.set_foot_active(1, False)
        m.set_cap_engaged(0, True)
        m.set_cap_engaged(1, False)
        m.integrate(q, v, 0.0, seconds, h, None)
        return _Ok()
    return run


def count_time_steps(P, x):
    """Generalized-alpha time steps in one walking step (main steps, fine steps after
    restarts, event-location trials)."""
    m = P.model
    n = [0]
    orig = m.integrate

    def counting(q, v, t0, t1, h, post_step=None):
        def cb(t):
            n[0] += 1
            return post_step(t) if post_step else True
        return orig(q, v, t0, t1, h, cb)

    m.integrate = counting
    try:
        P(x, record=False)
    finally:
        m.integrate = orig
    return n[0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=9)
    ap.add_argument("--model", default=str(ROOT / "models" / "nominal_stop.yaml"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "step_map.json"))
    a = ap.parse_args()
    p = load_model(a.model)
    x = p.x0
    res = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
           "model": a.model, "reps": a.reps, "step_size": p.solver.step_size,
           "date": time.strftime("%Y-%m-%d")}
    variants = make_variants(p)
    variants["exudyn_floor"] = exudyn_floor(variants["fast"], x)
    times = time_interleaved(variants, x, a.reps)
    for k, ts in times.items():
        res[f"{k}_s"] = statistics.median(ts)
        res[f"{k}_all_s"] = ts
        print(f"{k:12s}: median {1e3 * res[f'{k}_s']:8.2f} ms per walking step "
              f"(min {1e3 * min(ts):.2f}, max {1e3 * max(ts):.2f})")
    for k in ("python_foot", "python_all"):
        res[f"{k}_foot_uf_calls_per_step"] = variants[k].model.n_foot_calls / (a.reps + 1)

    P = variants["fast"]
    ts = []
    for _ in range(3):
        guess = np.array(x, float)
        guess[4] *= 1.02
        t0 = time.perf_counter()
        g = find_fixed_point(P, guess)
        ts.append(time.perf_counter() - t0)
        assert g.converged, g.reason
    res["fixed_point_solve_s"] = statistics.median(ts)
    res["fixed_point_iterations"] = g.iterations
    print(f"fixed-point solve (incl. central-difference multipliers): {res['fixed_point_solve_s']:.2f} s, "
          f"{g.iterations} Newton iterations")

    base = p.replace(x0=None)
    slope0 = p.get("slope_deg")
    sm = lambda s: SlopeFrameMap(StepMap(base.replace(slope_deg=s)))      # noqa: E731
    z0 = sm(slope0).to_slope(g.fixed_point)
    values = [slope0 - 0.1 * i for i in range(5)]
    t0 = time.perf_counter()
    br = continue_branch(sm, z0, values)
    res["continuation_s_per_point"] = (time.perf_counter() - t0) / len(br)
    res["continuation_points"] = len(br)
    print(f"slope continuation: {res['continuation_s_per_point']:.2f} s per gait point ({len(br)} points)")

    n = count_time_steps(P, x)
    us = 1e6 * res["exudyn_floor_s"] / 300
    stepping = 1e-6 * us * n
    res.update(time_steps_per_walking_step=n, exudyn_us_per_time_step=us,
               exudyn_stepping_s_per_walking_step=stepping, exudyn_stepping_share=stepping / res["fast_s"])
    print(f"profile of the fast path: {n} time steps per walking step x {us:.1f} us of Exudyn C++ per "
          f"time step (no callbacks) = {1e3 * stepping:.1f} ms, {100 * stepping / res['fast_s']:.0f} % of "
          f"the median; the rest is our Python (witnesses, event location, impacts) and Exudyn restarts")

    f = res["fast_s"]
    for k in variants:
        if k not in ("fast", "exudyn_floor"):
            res[f"ratio_{k}_over_fast"] = res[f"{k}_s"] / f
            print(f"ratio {k:12s} / fast: {res[f'ratio_{k}_over_fast']:6.2f}")
    write_json(a.out, res)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
