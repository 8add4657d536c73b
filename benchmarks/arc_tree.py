"""The arc-foot fast path (``solver.formulation: arc_tree``, the default for circular-arc feet
with free knees) against the five-body map (``bodies``, the default before), side by side in
one run: every repetition times each variant once, in turn, so that the ratios hold on a busy
machine (this VM's timings drift by 1.7x within minutes; repeat the run and compare ratios).

Per model (default: the consistent nominal ``models/nominal.yaml`` and the first design
``models/nominal_stop.yaml``), from its shipped gait state:

  - ms per walking step of each map (median), their ratio, time steps per walking step;
  - each map's error at that step against a fine five-body map (tolerance/512, 2e-6 s restart
    steps) and its own estimate (factor |P_finer - P|);
  - Exudyn's floor for the fast path: the same single-stance tree integrated by DOPRI5 over the
    step's duration with the kneecaps fixed and only a counting callback, timed interleaved;
  - the gait solve (``find_fixed_point``: Newton shooting from the shipped state, central-
    difference multipliers, error estimates; what ``exuwalker gait`` runs) of each map.

Wall-clock medians and, beside them, this process's CPU time (``*_cpu_*``), which other
processes on the machine disturb less.

    python benchmarks/arc_tree.py [--reps 7] [--solves 3] [--models nominal,nominal_stop]
                                  [--out benchmarks/results/arc_tree.json]
"""
import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.analysis.shooting import find_fixed_point   # noqa: E402
from exuwalker.exudyn.arc_tree import ArcTreeStepMap        # noqa: E402
from exuwalker.exudyn.bodies import StepMap                 # noqa: E402
from exuwalker.io import write_json                         # noqa: E402
from exuwalker.walker.params import load_model              # noqa: E402


def count_steps(P, x):
    """Time steps of one walking step: accepted DOPRI5 steps (fast map) or the five-body map's
    integrator steps (post-step calls, fine windows included)."""
    if isinstance(P, ArcTreeStepMap):
        P(x, record=False)
        return sum(len(v) for v in P.last_schedule.values())
    m, n, orig = P.model, [0], P.model.integrate

    def counting(q, v, t0, t1, h, post_step=None, control=None):
        def cb(t):
            n[0] += 1
            return post_step(t) if post_step else True
        return orig(q, v, t0, t1, h, cb, control)
    m.integrate = counting
    try:
        P(x, record=False)
    finally:
        m.integrate = orig
    return n[0]


def tree_floor(A, x, duration):
    """Exudyn's own cost of the fast path's single stance: DOPRI5 over ``duration`` [s] from x
    with the kneecaps of the start fixed and a counting callback only (no witnesses, no events).
    A callable timed like a step map; returns the number of time steps."""
    T = A.tree
    q, v, _ = A.base.initial_coordinates(x)
    qt, vt, _ = T.from_bodies(q, v)
    n = [0]

    def count(t):
        n[0] += 1
        return True

    def run():
        n[0] = 0
        T.set_caps(-qt[2] >= A.p.psi0, False)
        T.integrate(qt, vt, 0.0, duration, count)
        return n[0]
    return run


def interleaved(fns, reps):
    """Wall and CPU (this process) times of each callable, interleaved."""
    times, cpu = {k: [] for k in fns}, {k: [] for k in fns}
    for f in fns.values():
        f()                                  # warm-up
    for _ in range(reps):
        for k, f in fns.items():
            c0, t0 = time.process_time(), time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    return times, cpu


def one_model(name, reps, solves):
    p = load_model(ROOT / "models" / f"{name}.yaml")
    x = p.x0
    A, B = ArcTreeStepMap(p), StepMap(p)
    ra, rb = A(x, record=False), B(x, record=False)
    assert ra.ok and rb.ok, (ra.reason, rb.reason)
    fine = StepMap(p.replace(**{"solver.restart_step_size": 2e-6}), tolerance=p.solver.tolerance / 512.0)
    rf = fine(x, record=False)
    row = {"model": name, "period_s": ra.period}
    for key, P, r in (("arc_tree", A, ra), ("bodies", B, rb)):
        Pf, factor = P.finer()
        row[f"{key}_error"] = float(np.max(np.abs(r.x_end - rf.x_end)))
        row[f"{key}_estimate"] = factor * float(np.max(np.abs(Pf(x, record=False).x_end - r.x_end)))
        row[f"{key}_time_steps"] = count_steps(P, x)
    floor = tree_floor(A, x, ra.period)
    row["floor_time_steps"] = floor()
    times, cpu = interleaved({"arc_tree": lambda: A(x, record=False), "bodies": lambda: B(x, record=False),
                              "floor": floor}, reps)
    for k, ts in times.items():
        row[f"{k}_ms"] = 1e3 * statistics.median(ts)
        row[f"{k}_all_ms"] = [1e3 * t for t in ts]
        row[f"{k}_cpu_ms"] = 1e3 * statistics.median(cpu[k])   # CPU time: less disturbed by other processes
    row["ratio_bodies_over_arc_tree"] = row["bodies_ms"] / row["arc_tree_ms"]
    row["floor_share_of_arc_tree"] = row["floor_ms"] / row["arc_tree_ms"]
    row["arc_tree_us_per_time_step"] = 1e3 * row["arc_tree_ms"] / row["arc_tree_time_steps"]
    row["bodies_us_per_time_step"] = 1e3 * row["bodies_ms"] / row["bodies_time_steps"]
    row["floor_us_per_time_step"] = 1e3 * row["floor_ms"] / row["floor_time_steps"]
    # gait solves, interleaved (fresh maps each time: a solve builds its finer maps once)
    gs, gc = {"arc_tree": [], "bodies": []}, {"arc_tree": [], "bodies": []}
    for _ in range(solves):
        for key, make in (("arc_tree", ArcTreeStepMap), ("bodies", StepMap)):
            P = make(p)
            c0, t0 = time.process_time(), time.perf_counter()
            g = find_fixed_point(P, x)
            gs[key].append(time.perf_counter() - t0)
            gc[key].append(time.process_time() - c0)
            assert g.converged, g.reason
            row[f"{key}_gait"] = {"max_abs_multiplier": g.max_multiplier, "error_estimate": g.error_estimate,
                                  "fixed_point": [float(v) for v in g.fixed_point]}
    for key, ts in gs.items():
        row[f"{key}_gait_s"] = statistics.median(ts)
        row[f"{key}_gait_all_s"] = ts
        row[f"{key}_gait_cpu_s"] = statistics.median(gc[key])
    row["gait_ratio_bodies_over_arc_tree"] = row["bodies_gait_s"] / row["arc_tree_gait_s"]
    row["gait_fixed_point_difference"] = float(np.max(np.abs(np.subtract(row["arc_tree_gait"]["fixed_point"],
                                                                          row["bodies_gait"]["fixed_point"]))))
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--solves", type=int, default=3)
    ap.add_argument("--models", default="nominal,nominal_stop")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "arc_tree.json"))
    a = ap.parse_args()
    res = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
           "date": time.strftime("%Y-%m-%d %H:%M"), "reps": a.reps, "solves": a.solves, "rows": []}
    for name in a.models.split(","):
        row = one_model(name, a.reps, a.solves)
        res["rows"].append(row)
        print(f"{name}: walking step {row['arc_tree_ms']:.1f} ms (arc_tree, {row['arc_tree_time_steps']} steps, "
              f"{row['arc_tree_us_per_time_step']:.0f} us each) against {row['bodies_ms']:.1f} ms (bodies, "
              f"{row['bodies_time_steps']} steps): {row['ratio_bodies_over_arc_tree']:.2f}x; Exudyn's floor for "
              f"the tree {row['floor_ms']:.1f} ms ({row['floor_time_steps']} steps, "
              f"{100 * row['floor_share_of_arc_tree']:.0f} %); CPU {row['arc_tree_cpu_ms']:.1f} / "
              f"{row['bodies_cpu_ms']:.1f} ms")
        print(f"  error vs fine five-body: arc_tree {row['arc_tree_error']:.1e} (estimate {row['arc_tree_estimate']:.1e}), "
              f"bodies {row['bodies_error']:.1e} (estimate {row['bodies_estimate']:.1e})")
        print(f"  gait solve: arc_tree {row['arc_tree_gait_s']:.2f} s (CPU {row['arc_tree_gait_cpu_s']:.2f}), bodies "
              f"{row['bodies_gait_s']:.2f} s (CPU {row['bodies_gait_cpu_s']:.2f}) "
              f"({row['gait_ratio_bodies_over_arc_tree']:.2f}x); fixed points {row['gait_fixed_point_difference']:.1e} "
              f"apart; estimates {row['arc_tree_gait']['error_estimate']} / {row['bodies_gait']['error_estimate']}",
              flush=True)
        write_json(a.out, res)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
