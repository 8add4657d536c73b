"""The rigid model against an independent engine with compliant contact (paper Sec. III, like
its MSC Adams check): MuJoCo (exuwalker.engines.mujoco_walker) vs the reference formulation.

    pip install -e '.[validation]'
    python benchmarks/independent_engine.py                 # ~10 min on 2 cores
    python benchmarks/independent_engine.py --quick         # 3 steps, 3 stiffnesses (~1 min)

Model: models/nominal_stop.yaml with knee.cap_in_impact: free (eq. (2) is a finite torque, whose
rigid limit passes no impulse), started from its own free-cap fixed point x* (found here with
the reference formulation) with theta1_dot changed by --perturb. Prints and writes
(benchmarks/results/independent_engine.json):

1. convergence over the contact stiffness K: max |d theta1|, |d psi1| (and theta2, psi2, heel
   strike times) over --steps steps, mu = 3 (above the rigid gait's friction need, to separate
   the contact law from slip) and mu = the model's (0.8 when unset);
2. modelling choices at one stiffness: contact damping ratio, time step;
3. the engine's own limit cycle: 30 steps from x*, pre-impact section states step to step and
   against the rigid orbit;
4. docs/figures/fig6_independent_engine.png: theta1, psi1 of both models (stiffest mu = 3 run).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.engines.mujoco_walker import MujocoWalker, compare_runs, rigid_walk, DEFAULT_DAMPING_RATIO
from exuwalker.walker.params import load_model  # noqa: E402

MODEL = ROOT / "models" / "nominal_stop.yaml"
RESULTS = ROOT / "benchmarks" / "results" / "independent_engine.json"
FIGURE = ROOT / "docs" / "figures" / "fig6_independent_engine.png"


def free_cap_model(path):
    """The model with knee.cap_in_impact: free (the consistent rigid limit of eq. (2))."""
    return load_model(path, **{"knee.cap_in_impact": "free"})


def rigid_fixed_point(p):
    """Period-one fixed point of the reference formulation from the model's initial_state."""
    from exuwalker.analysis.shooting import find_fixed_point
    from exuwalker.reference import ReferenceWalker
    R = ReferenceWalker(p)
    g = find_fixed_point(lambda x, record=False: R.step(x, record=record), np.array(p.x0), tol=3e-9)
    if not g.converged:
        raise RuntimeError(f"no rigid fixed point: {g.reason}")
    return g


def _engine_job(args):
    """Worker: one MuJoCo run (picklable inputs and outputs)."""
    path, x0, n_steps, kw = args
    p = free_cap_model(path)
    t0 = time.perf_counter()
    W = MujocoWalker(p, **kw)
    run = W.run(np.array(x0), n_steps=n_steps)
    return run, W.settings(), time.perf_counter() - t0


def impact_summary(run):
    """Mean compression time after touch-down [s] and max penetration [m] over the heel strikes."""
    hs = run.heel_strikes
    if not hs:
        return None, None
    return (float(np.mean([s["t_end_compression"] - s["time"] for s in hs])),
            float(max(s["pen_max"] for s in hs)))


def row(label, run, settings, wall, rigid):
    c = compare_runs(run, rigid) if len(run.t) > 1 else {}
    t_imp, pen = impact_summary(run)
    m = c.get("max_abs_diff", {})
    return {"label": label, "K": settings["contact_stiffness_N_per_m"], "zeta": settings["damping_ratio"],
            "mu": settings["friction"], "dt": settings["timestep_s"], "engine_ok": run.ok, "engine_reason": run.reason,
            "heel_strikes": len(run.heel_strikes), "theta1_deg": m.get("theta1"), "psi1_deg": m.get("psi1"),
            "theta2_deg": m.get("theta2"), "psi2_deg": m.get("psi2"), "h_x_mm": m.get("h_x"), "h_y_mm": m.get("h_y"),
            "max_angle_diff_time_s": c.get("max_angle_diff_time_s"), "compared_until_s": c.get("compared_until_s"),
            "max_heel_strike_time_diff_s": max((abs(r["heel_strike"]) for r in c.get("event_time_diff_s", [])),
                                               default=None),
            "section_state_diff_max": c.get("section_state_diff_max"),
            "before_first_heel_strike_deg": c.get("max_abs_diff_before_first_heel_strike_deg"),
            "compression_time_s": t_imp, "max_penetration_m": pen,
            "max_friction_ratio": run.stats["max_friction_ratio"],
            "slip_distance_mm": [1e3 * v for v in run.stats["slip_distance"]],
            "outside_sole_samples": run.stats["outside_sole_samples"], "wall_s": wall}


def fmt(v, f="{:.4f}"):
    return "-" if v is None else f.format(v)


def print_table(title, rows):
    print(f"\n{title}")
    print(f"{'K [N/m]':>8} {'zeta':>5} {'mu':>4} {'dt [s]':>8} {'|dth1|':>8} {'|dps1|':>8} {'|dth2|':>8} "
          f"{'|dps2|':>8} {'HS dt [s]':>9} {'t_comp':>8} {'pen [um]':>8} {'Ft/Fn':>6} {'slip mm':>7}  engine")
    for r in rows:
        print(f"{r['K']:8.0e} {r['zeta']:5.0f} {r['mu']:4.1f} {r['dt']:8.1e} {fmt(r['theta1_deg'])} "
              f"{fmt(r['psi1_deg'])} {fmt(r['theta2_deg'])} {fmt(r['psi2_deg'])} "
              f"{fmt(r['max_heel_strike_time_diff_s'], '{:9.1e}')} {fmt(r['compression_time_s'], '{:8.1e}')} "
              f"{fmt(None if r['max_penetration_m'] is None else 1e6 * r['max_penetration_m'], '{:8.1f}')} "
              f"{r['max_friction_ratio']:6.3f} {max(r['slip_distance_mm']):7.3f}  {r['engine_reason']}")


def limit_cycle(run, rigid_step, x_star, n_last=5):
    """Pre-impact section states of the engine's run (striking leg = leg 1): step-to-step change
    and difference to the rigid orbit's pre-impact state (and angles to x*)."""
    xs = [MujocoWalker.section_state(s["q_touchdown"], s["qd_touchdown"], s["leg"]) for s in run.heel_strikes]
    qm, qdm = rigid_step.info["q_minus"], rigid_step.info["qd_minus"]
    x_rigid = np.concatenate([qm[[4, 5, 2, 3]], qdm[[4, 5, 2, 3]]])
    change = [float(np.abs(b - a).max()) for a, b in zip(xs[:-1], xs[1:])]
    last = xs[-1]
    periods = np.diff([0.0] + [s["time"] for s in run.heel_strikes])
    return {"n_heel_strikes": len(xs), "step_to_step_change": change,
            "last_change_max": max(change[-n_last:]) if change else None,
            "engine_pre_impact_state": last.tolist(), "rigid_pre_impact_state": x_rigid.tolist(),
            "diff_pre_impact": (last - x_rigid).tolist(),
            "rigid_x_star": np.asarray(x_star).tolist(),
            "engine_period_last_s": float(periods[-1]), "rigid_period_s": float(rigid_step.period)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=str(MODEL))
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--perturb", type=float, default=0.001,
                    help="relative change of theta1_dot from x* (default 0.1 %%: at >= 0.5 %% the rigid "
                         "free-cap nominal itself collapses in step 3)")
    ap.add_argument("--stiffness", default="1e5,1e6,1e7,1e8,1e9")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cycle-steps", type=int, default=30)
    ap.add_argument("--zeta", type=float, default=DEFAULT_DAMPING_RATIO,
                    help="contact damping ratio of the convergence runs (default %(default)s)")
    ap.add_argument("--convergence-only", action="store_true",
                    help="only the mu = 3 convergence table (printed, not written)")
    ap.add_argument("--quick", action="store_true", help="3 steps, K = 1e6, 1e7, 1e8, convergence only")
    args = ap.parse_args(argv)
    if args.quick:
        args.steps, args.stiffness, args.convergence_only = 3, "1e6,1e7,1e8", True
    Ks = [float(k) for k in args.stiffness.split(",")]
    p = free_cap_model(args.model)
    t0 = time.perf_counter()
    g = rigid_fixed_point(p)
    x_star = g.fixed_point
    x0 = x_star.copy()
    x0[4] *= 1.0 + args.perturb
    rigid = rigid_walk(p, x0, args.steps)
    rigid_cycle = rigid_walk(p, x_star, 1)
    mu_model = p.contact.friction if p.contact.friction is not None else 0.8
    print(f"rigid free-cap fixed point (reference formulation, {time.perf_counter() - t0:.0f} s): "
          f"max|lambda| = {g.max_multiplier:.4f}, friction needed {g.metrics.get('friction_needed'):.3f}; "
          f"rigid walk from x0: {rigid.outcome['reason']}")
    jobs = {}
    for K in Ks:
        jobs[("conv", 3.0, K)] = (args.model, x0.tolist(), args.steps,
                                  dict(stiffness=K, friction=3.0, damping_ratio=args.zeta))
    if not args.convergence_only:
        for K in Ks[:-1]:
            jobs[("conv", mu_model, K)] = (args.model, x0.tolist(), args.steps, dict(stiffness=K, friction=mu_model))
        for z in (1.0, 3.0, 30.0):
            jobs[("zeta", z, 1e7)] = (args.model, x0.tolist(), args.steps,
                                      dict(stiffness=1e7, friction=3.0, damping_ratio=z, timestep=min(1e-5, 0.5 / (2 * z * math.sqrt(1e7 / 6.0)))))
        for K, dt in ((1e6, 5e-6), (1e8, 3e-6)):
            jobs[("dt", dt, K)] = (args.model, x0.tolist(), args.steps, dict(stiffness=K, friction=3.0, timestep=dt))
        jobs[("nonoslip", 0, 1e7)] = (args.model, x0.tolist(), args.steps,
                                      dict(stiffness=1e7, friction=3.0, noslip_iterations=0))
        for K in (1e7, 1e8):
            jobs[("cycle", 3.0, K)] = (args.model, x_star.tolist(), args.cycle_steps, dict(stiffness=K, friction=3.0))
    order = sorted(jobs, key=lambda k: -k[2])           # stiffest (slowest) first
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        res = dict(zip(order, ex.map(_engine_job, [jobs[k] for k in order])))
    conv3 = [row("mu=3", *res[("conv", 3.0, K)], rigid) for K in Ks]
    out = {"model": str(args.model), "cap_in_impact": "free", "steps": args.steps, "perturb_theta1_dot": args.perturb,
           "initial_state": x0.tolist(), "rigid_fixed_point": x_star.tolist(),
           "rigid_multipliers_abs": [abs(z) for z in g.multipliers], "rigid_metrics": g.metrics,
           "rigid_outcome": rigid.outcome, "engine_damping_ratio": DEFAULT_DAMPING_RATIO,
           "convergence_mu3": conv3}
    print_table(f"convergence, mu = 3 (no slip), {args.steps} steps from x* with theta1_dot {100 * args.perturb:+.1f} %",
                conv3)
    if not args.convergence_only:
        convm = [row(f"mu={mu_model:g}", *res[("conv", mu_model, K)], rigid) for K in Ks[:-1]]
        out["convergence_mu_model"] = convm
        print_table(f"convergence, mu = {mu_model:g} (the model's; the rigid gait needs "
                    f"{g.metrics.get('friction_needed'):.3f})", convm)
        choice = [row(f"zeta={z:g}", *res[("zeta", z, 1e7)], rigid) for z in (1.0, 3.0)]
        choice += [r for r in conv3 if r["K"] == 1e7]
        choice += [row("zeta=30", *res[("zeta", 30.0, 1e7)], rigid)]
        choice += [row("noslip=0", *res[("nonoslip", 0, 1e7)], rigid)]
        choice += [row(f"dt={dt:g}", *res[("dt", dt, K)], rigid) for K, dt in ((1e6, 5e-6), (1e8, 3e-6))]
        out["modelling_choices"] = choice
        print_table("modelling choices (mu = 3): damping ratio at 1e7 N/m, noslip off, time step", choice)
        out["limit_cycle"] = {}
        for K in (1e7, 1e8):
            run, settings, wall = res[("cycle", 3.0, K)]
            lc = limit_cycle(run, rigid_cycle.steps[0], x_star)
            lc.update(K=K, engine_reason=run.reason, wall_s=wall)
            out["limit_cycle"][f"{K:.0e}"] = lc
            print(f"\nlimit cycle at K = {K:.0e} N/m, mu = 3, {lc['n_heel_strikes']} heel strikes from x*: "
                  f"last 5 step-to-step changes <= {lc['last_change_max']:.2e}; period {lc['engine_period_last_s']:.5f} s "
                  f"(rigid {lc['rigid_period_s']:.5f} s)")
            names = ("theta1", "psi1", "theta2", "psi2", "theta1_dot", "psi1_dot", "theta2_dot", "psi2_dot")
            print(f"  {'':10} {'engine x-':>12} {'rigid x-':>12} {'diff':>10}")
            for n, a, b in zip(names, lc["engine_pre_impact_state"], lc["rigid_pre_impact_state"]):
                print(f"  {n:10} {a:12.6f} {b:12.6f} {a - b:10.2e}")
        # Fig. 6 overlay: stiffest mu = 3 run of the range (<= 1e8)
        from exuwalker.render import validation_overlay
        Kf = max(k for k in Ks if k <= 1e8)
        run = res[("conv", 3.0, Kf)][0]
        png = validation_overlay(rigid.trajectory.t, rigid.trajectory.q, run.t, run.q,
                                 labels=("reference (rigid, free caps)", f"MuJoCo (K = {Kf:.0e} N/m, mu = 3)"),
                                 out_png=FIGURE, title=None)
        out["figure"] = str(Path(png).relative_to(ROOT))
        print(f"\nwrote {out['figure']}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    if not args.convergence_only:
        RESULTS.write_text(json.dumps(out, indent=1, default=float))
        print(f"wrote {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
