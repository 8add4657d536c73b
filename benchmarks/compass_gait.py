"""Race our compass-gait limit against Drake's C++ CompassGait.

    pip install drake          # not a project dependency; the script skips without it
    python benchmarks/compass_gait.py [--steps 25] [--out benchmarks/results/compass_gait.json]

Drake's ``pydrake.examples.CompassGait`` (default parameters: m_h = 10, m = 5, l = 1,
a = b = 0.5, g = 9.81, slope 0.0525 rad) is the point-mass compass gait: state [stance, swing,
stancedot, swingdot], a continuous 2-DOF ODE, and a heel-strike reset fired by a witness
function ("foot collision", 2 slope - stance - swing) that Drake's Simulator isolates in time.
The same walker in exuwalker: knees locked, point feet, hip mass 10 (inertia 0), each leg's
mass 5 split 2.5 / 2.5 into a thigh (length 0.5, COM at the knee) and a shank (length 0.5, COM
at the knee), so that each leg is a point mass 5 at 0.5 m from the hip with zero inertia,
exactly Drake's model (no small parasitic masses); slope -0.0525 rad (our slope < 0 descends
along +x); scuffing ignored (the legs have equal length, the swing foot passes through the
ground at mid-stance, which Drake's witness ignores too).

State conversion (checked against Drake's source, examples/compass_gait/compass_gait.cc): Drake
puts the hip at toe + l (sin stance, cos stance) and a swing-leg point at hip - b (sin swing,
cos swing), i.e. both angles are world angles of the foot -> hip direction from the upward
vertical, positive clockwise (towards +x, the walking direction). Ours are world angles of the
hip -> foot direction from the downward vertical, counter-clockwise positive, so
theta1 = -stance, theta2 = -swing, psi = 0, rates negated; both models then satisfy
theta1 + theta2 = 2 slope_ours at heel strike.

Measured:
1. Drake's limit cycle: Runge-Kutta 5 at accuracy 1e-12 from Drake's example initial state
   (stance = swing = 0, stancedot 0.4, swingdot -2) iterated until the post-impact state
   repeats to 1e-10 (Poincare section just after the reset: AdvanceTo stopped by a monitor at
   the isolated collision, then AdvancePendingEvents applies the reset).
2. Drake wall time per step: a fresh Simulator without a monitor started on the limit cycle,
   AdvanceTo to the mid-step times (k + 1/2) T, the median chunk time over --steps steps after
   --warmup steps; for Drake's default integrator (RK3, accuracy 1e-4, as in Drake's example
   simulate.cc) and for tighter accuracies; each with its one-step error against the
   reference cycle.
3. Ours: the step map started at the converted Drake cycle state; the one-step error against
   Drake's reference (post-impact state, period); the median wall time per step walking
   --steps steps after warm-up. The five-body configurations integrate with FIXED steps
   (solver.tolerance: null): "default_h1e-3" is h = 1e-3, the default before the
   error-controlled step map (2026-12-15; today's default is solver.tolerance 3e-5 with
   steps of at most step_size), "h<h>" the finer (5e-4, 2.5e-4) and coarser (2e-3, 5e-3,
   1e-2) fixed steps, the coarser ones also without the fine restart window (useless here:
   no kneecap). The stored benchmarks/results/compass_gait.json (2026-12-14) predates the
   error control, so it holds fixed-step results under these names. "tree_tol<tol>": the
   tree formulation's adaptive DOPRI5 at tree_tolerance tol.
4. The reference formulation (exuwalker.reference, scipy) on the same walker.
5. A cProfile of our step: Exudyn's C++ stepping vs the Python per-step callback vs event
   location.
"""
import argparse
import cProfile
import io
import platform
import pstats
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.io import write_json              # noqa: E402
from exuwalker.walker.params import load_model          # noqa: E402
from exuwalker.exudyn import make_step_map  # noqa: E402

SLOPE = 0.0525          # Drake's default slope [rad] (> 0 descends in Drake's convention)
X0_DRAKE = [0.0, 0.0, 0.4, -2.0]     # Drake's example initial state (simulate.cc)
AGREE = 1e-6            # a step agrees if the post-impact state and period match to this


def compass_params(step_size=1e-3, **solver):
    """Drake's default compass gait (models/compass_gait.yaml), on the five-body model unless
    ``solver`` asks for the tree formulation; fixed steps of ``step_size`` (solver.tolerance:
    null, as when benchmarks/results/compass_gait.json was measured, before the error-controlled
    map) unless ``solver`` passes a ``tolerance``."""
    over = {"solver.formulation": "bodies", "solver.step_size": step_size, "solver.tolerance": None}
    over.update({f"solver.{k}": v for k, v in solver.items()})
    return load_model(ROOT / "models" / "compass_gait.yaml", **over)


def drake_to_ours(xd):
    st, sw, std, swd = xd
    return np.array([-st, 0.0, -sw, 0.0, -std, 0.0, -swd, 0.0])


# ---------------------------------------------------------------------------------- Drake
def _drake_sim(scheme, accuracy, max_step=0.1):
    from pydrake.examples import CompassGait
    from pydrake.systems.analysis import Simulator, ResetIntegratorFromFlags
    cg = CompassGait()
    sim = Simulator(cg)
    if scheme:
        ResetIntegratorFromFlags(sim, scheme, max_step)
    ctx = sim.get_mutable_context()
    if accuracy:
        # both are needed: with the context accuracy alone, the error control of a reset
        # integrator stays loose (measured: RK3 at 1e-8 as inaccurate as at 1e-4)
        ctx.SetAccuracy(accuracy)
        sim.get_mutable_integrator().set_target_accuracy(accuracy)
    return cg, sim, ctx


def _witness(x):
    """Drake's foot-collision witness (compass_gait.cc FootCollision)."""
    return max(2 * SLOPE - x[0] - x[1], x[1] - x[0])


def drake_poincare(x0, n, scheme="runge_kutta5", accuracy=1e-12):
    """n post-impact states (t, x) of Drake's CompassGait from x0 at t = 0."""
    from pydrake.systems.framework import EventStatus
    cg, sim, ctx = _drake_sim(scheme, accuracy)
    ctx.SetTime(0.0)
    ctx.SetContinuousState(list(x0))
    armed = {"on": False}

    def monitor(c):
        w = _witness(c.get_continuous_state_vector().CopyToVector())
        if w > 1e-3:
            armed["on"] = True
        elif armed["on"] and w <= 0.0:       # the witness isolated the collision: stop here
            armed["on"] = False
            return EventStatus.ReachedTermination(cg, "heel strike")
        return EventStatus.DidNothing()

    sim.set_monitor(monitor)
    sim.Initialize()
    out = []
    for _ in range(n):
        sim.AdvanceTo(1e3)
        sim.AdvancePendingEvents()          # x-(t) -> x+(t): the collision reset
        out.append((ctx.get_time(), ctx.get_continuous_state_vector().CopyToVector()))
    return out


def drake_limit_cycle(tol=1e-10, max_steps=200):
    """Post-impact state x*, period T of Drake's limit cycle (RK5, accuracy 1e-12)."""
    pts = drake_poincare(X0_DRAKE, max_steps)
    for k in range(1, len(pts)):
        (t0, x0), (t1, x1) = pts[k - 1], pts[k]
        if np.max(np.abs(x1 - x0)) < tol:
            return x1, t1 - t0, k
    raise RuntimeError("Drake's compass gait did not converge to its limit cycle")


def drake_step_error(xstar, T, x_next, scheme, accuracy):
    """One step of Drake at (scheme, accuracy) from x*: max |x+ - x_ref+|, |T - T_ref|."""
    (t1, x1), = drake_poincare(xstar, 1, scheme, accuracy)
    return float(np.max(np.abs(x1 - x_next))), float(abs(t1 - T))


def drake_time_per_step(xstar, T, n, warmup, scheme, accuracy):
    """Median wall time per step of Drake's Simulator (no monitor) on the limit cycle."""
    cg, sim, ctx = _drake_sim(scheme, accuracy)
    ctx.SetTime(0.0)
    ctx.SetContinuousState(list(xstar))
    sim.Initialize()
    sim.AdvanceTo(0.5 * T)
    ts = []
    for k in range(1, warmup + n + 1):
        t0 = time.perf_counter()
        sim.AdvanceTo((k + 0.5) * T)
        dt = time.perf_counter() - t0
        if k > warmup:
            ts.append(dt)
    steps = sim.get_num_unrestricted_updates()
    assert steps == warmup + n, (steps, warmup + n)      # one collision per chunk
    return statistics.median(ts), ts, sim.get_num_steps_taken() / (warmup + n + 0.5)


# ---------------------------------------------------------------------------------- ours
def ours_error(P, x, x_ref, T_ref):
    r = P(x, record=False)
    assert r.ok, r.reason
    return float(np.max(np.abs(r.x_end - x_ref))), float(abs(r.period - T_ref)), r


def time_walk(step, x, n, warmup):
    """Median wall time of step(x) over n successive steps after warm-up steps."""
    ts = []
    for k in range(warmup + n):
        t0 = time.perf_counter()
        r = step(x)
        dt = time.perf_counter() - t0
        assert r.ok, r.reason
        x = r.x_end
        if k >= warmup:
            ts.append(dt)
    return statistics.median(ts), ts


def profile_step(P, x, n=5):
    """Where our step spends its time: cumulative seconds per step of the main parts."""
    pr = cProfile.Profile()
    P(x, record=False)
    pr.enable()
    for _ in range(n):
        P(x, record=False)
    pr.disable()
    st = pstats.Stats(pr)
    tot = sum(v[2] for v in st.stats.values()) / n          # total internal time per step

    def cum(pred):
        return sum(v[3] for k, v in st.stats.items() if pred(k)) / n

    def own(pred):
        return sum(v[2] for k, v in st.stats.items() if pred(k)) / n

    def is_(fname, func):
        return lambda k: k[0].replace("\\", "/").endswith(fname) and k[2] == func

    def cum_called_from(pred, caller):
        """cumulative time of the functions ``pred`` when called by functions ``caller``"""
        return sum(c[3] for k, v in st.stats.items() if pred(k)
                   for ck, c in v[4].items() if caller(ck)) / n

    # the step map's Python work (both formulations): the phase integrator and its per-step
    # callback and event location live in exuwalker/hybrid/phase.py (run_phase, its nested
    # post_step, _locate's nested trial: one trial step and its witness), the heel-strike
    # impact in exuwalker/formulations/bodies.py (StepMap.impact; the tree map calls it too),
    # the local error control in exuwalker/hybrid/error_control.py (called per step from
    # exuwalker/model.py's post-Newton and accepted-step callbacks)
    phase = "exuwalker/hybrid/phase.py"
    solve = own(lambda k: "SolveSteps" in k[2] or "SolveStep" in k[2])   # Exudyn C++ time step
    calls = sum(v[1] for k, v in st.stats.items() if is_(phase, "post_step")(k)) / n
    out = {"total_s": tot, "time_steps": calls,
           "exudyn_cpp_solve_steps_s": solve,
           "exudyn_initialize_solver_s": own(lambda k: "InitializeSolverInitialConditions" in k[2]),
           "post_step_callback_s": cum(is_(phase, "post_step")),
           "error_control_s": cum_called_from(lambda k: k[0].replace("\\", "/").endswith("exuwalker/hybrid/error_control.py"),
                                              lambda k: k[0].replace("\\", "/").endswith("exuwalker/model.py")),
           "event_location_trials_s": cum(is_(phase, "trial")),
           "impact_s": cum(is_("exuwalker/formulations/bodies.py", "impact")),
           "integrate_phase_s": cum(is_(phase, "run_phase"))}
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(12)
    return out, s.getvalue()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=25, help="timed steps (>= 20)")
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "compass_gait.json"))
    a = ap.parse_args()
    try:
        import pydrake
    except ImportError:
        print("pydrake not installed: `pip install drake` to run this benchmark; skipped.")
        return 0
    res = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
           "drake": getattr(pydrake, "__version__", "?"), "steps": a.steps, "warmup": a.warmup,
           "agree_tolerance": AGREE}

    # 1. Drake's limit cycle (the reference), one step of it
    xs, T, k = drake_limit_cycle()
    (t1, x1), = drake_poincare(xs, 1)
    res["drake_limit_cycle"] = {"x_post_impact": xs, "period": T, "steps_to_converge": k,
                                "integrator": "runge_kutta5, accuracy 1e-12",
                                "one_step_residual": float(np.max(np.abs(x1 - xs)))}
    print(f"Drake limit cycle (RK5, 1e-12): x+ = {np.array2string(xs, precision=10)}, T = {T:.10f} s "
          f"({k} steps from the example state)")

    # 2. Drake timing
    res["drake"] = {}
    for name, scheme, acc in [("default_rk3_1e-4", None, 1e-4), ("rk3_1e-6", "runge_kutta3", 1e-6),
                              ("rk3_1e-8", "runge_kutta3", 1e-8), ("rk5_1e-8", "runge_kutta5", 1e-8),
                              ("rk5_1e-10", "runge_kutta5", 1e-10)]:
        ex, et = drake_step_error(xs, T, x1, scheme, acc)
        med, ts, nint = drake_time_per_step(xs, T, a.steps, a.warmup, scheme, acc)
        res["drake"][name] = {"median_s": med, "min_s": min(ts), "all_s": ts, "integrator_steps_per_step": nint,
                              "state_error": ex, "period_error": et}
        print(f"Drake {name:17s}: {1e3 * med:8.3f} ms/step, {nint:7.1f} integrator steps/step, "
              f"one-step error state {ex:.1e}, period {et:.1e}")

    # 3. ours
    x = drake_to_ours(xs)
    x_ref = drake_to_ours(x1)
    res["ours"] = {}
    # five bodies on fixed steps h (compass_params: solver.tolerance None); "default_h1e-3" keeps
    # the name of the stored results: h = 1e-3 was the default before the error control
    configs = [("default_h1e-3", 1e-3, {}), ("h0.0005", 5e-4, {}), ("h0.00025", 2.5e-4, {})]
    for h in (2e-3, 5e-3, 1e-2):
        configs.append((f"h{h:g}", h, {}))
        configs.append((f"h{h:g}_no_restart_window", h, {"restart_window": 0.0}))
    # the minimal-coordinate fast path (exuwalker.exudyn.tree): explicit adaptive DOPRI5
    for tol in (1e-10, 1e-8, 1e-6):
        configs.append((f"tree_tol{tol:g}", None, {"formulation": "tree", "tree_tolerance": tol}))
    Ps = {}
    for name, h, extra in configs:
        p = compass_params(h or 1e-3, **extra)
        P = make_step_map(p)
        ex, et, r = ours_error(P, x, x_ref, T)
        med, ts = time_walk(lambda z: P(z, record=False), x, a.steps, a.warmup)
        Ps[name] = P
        e = np.abs(r.x_end - x_ref)
        res["ours"][name] = {"step_size": h, "tolerance": p.solver.tolerance, **extra,
                             "median_s": med, "min_s": min(ts), "all_s": ts,
                             "state_error": ex, "period_error": et,
                             "angle_error": float(e[:4].max()), "rate_error": float(e[4:].max()),
                             "agrees": bool(max(ex, et) <= AGREE)}
        print(f"ours  {name:26s}: {1e3 * med:8.3f} ms/step, one-step error vs Drake: angles "
              f"{e[:4].max():.1e}, rates {e[4:].max():.1e}, period {et:.1e}{'' if max(ex, et) <= AGREE else '  (> %g)' % AGREE}")
    agreeing = [n for n, v in res["ours"].items() if v["agrees"]]
    fastest = min(agreeing, key=lambda n: res["ours"][n]["median_s"]) if agreeing else None
    res["ours_fastest_agreeing"] = fastest

    # 4. reference formulation
    try:
        from exuwalker.reference import ReferenceWalker
        R = ReferenceWalker(compass_params())
        r = R.step(x)
        assert r.ok, r.reason
        med, ts = time_walk(R.step, x, a.steps, a.warmup)
        res["reference"] = {"median_s": med, "min_s": min(ts), "all_s": ts,
                            "state_error": float(np.max(np.abs(r.x_end - x_ref))),
                            "period_error": float(abs(r.period - T))}
        print(f"reference (scipy)   : {1e3 * med:8.3f} ms/step, one-step error vs Drake state "
              f"{res['reference']['state_error']:.1e}, period {res['reference']['period_error']:.1e}")
    except ImportError as e:
        print(f"reference formulation not available: {e}")

    # ratios
    d_def = res["drake"]["default_rk3_1e-4"]["median_s"]
    d_acc = min((v for v in res["drake"].values() if max(v["state_error"], v["period_error"]) <= AGREE),
                key=lambda v: v["median_s"], default=None)
    ratios = {"ours_default_over_drake_default": res["ours"]["default_h1e-3"]["median_s"] / d_def,
              "ours_tree_1e-10_over_drake_default": res["ours"]["tree_tol1e-10"]["median_s"] / d_def,
              "ours_tree_1e-10_over_drake_rk5_1e-10": res["ours"]["tree_tol1e-10"]["median_s"]
              / res["drake"]["rk5_1e-10"]["median_s"],
              "ours_tree_1e-6_over_drake_default": res["ours"]["tree_tol1e-06"]["median_s"] / d_def}
    if d_acc is not None:
        ratios["ours_default_over_drake_agreeing"] = res["ours"]["default_h1e-3"]["median_s"] / d_acc["median_s"]
    if fastest:
        ratios["ours_fastest_agreeing_over_drake_default"] = res["ours"][fastest]["median_s"] / d_def
        if d_acc is not None:
            ratios["ours_fastest_agreeing_over_drake_agreeing"] = res["ours"][fastest]["median_s"] / d_acc["median_s"]
    if "reference" in res:
        ratios["reference_over_drake_default"] = res["reference"]["median_s"] / d_def
        # the reference (scipy rtol 1e-10) agrees with Drake to ~1e-10: compare like with like
        ratios["reference_over_drake_rk5_1e-10"] = res["reference"]["median_s"] / res["drake"]["rk5_1e-10"]["median_s"]
        ratios["reference_over_ours_default"] = res["reference"]["median_s"] / res["ours"]["default_h1e-3"]["median_s"]
    res["ratios"] = ratios
    for n, v in ratios.items():
        print(f"ratio {n}: {v:.1f}")

    # 5. profile
    prof, text = profile_step(Ps["default_h1e-3"], x)
    res["profile_default_per_step_s"] = prof
    if fastest:
        res["profile_fastest_per_step_s"], _ = profile_step(Ps[fastest], x)
    print("profile of our default step (s per step): " +
          ", ".join(f"{k} {v * 1e3:.2f} ms" if k != "time_steps" else f"{k} {v:.0f}"
                    for k, v in prof.items()))
    print(text)
    write_json(a.out, res)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
