"""Model validation (paper Sec. III, Fig. 6): the Exudyn model against the independent
reference formulation, from identical initial conditions, step by step.

Both walk ``n_steps`` from the same section state (by default 5 % off the model's
initial_state in theta1_dot, like the paper's off-orbit comparison). The reference
trajectory is interpolated onto the Exudyn sample times with cubic Hermite interpolation
(it records q and its rates), so the comparison error is not the interpolation's.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .exudyn import make_step_map
from .hybrid.stepmap import walk
from .hybrid.results import hermite_resample

__all__ = ["validate_model", "validate_against_engine", "print_report",
           "print_engine_report"]

Q_NAMES = ("h_x", "h_y", "theta1", "psi1", "theta2", "psi2")


def _event_table(w):
    """Per step: dict of event kind -> time from the step start."""
    rows = []
    for r in w.steps:
        if r.ok:
            rows.append({e.kind: e.time for e in r.events})
    return rows


def validate_model(p, n_steps: int = 10, out_dir=None, perturb: float = 0.05, x0=None) -> dict:
    """Run the Exudyn model and the reference formulation from the same initial state and
    compare them. Returns a JSON-friendly report: max |difference| of every coordinate of
    eq. (1) (angles in deg, hip in mm), per-step differences of the event times (s), both
    outcomes, wall times, and the overlay figure path if ``out_dir`` is given."""
    from .reference import ReferenceWalker
    if x0 is None:
        if p.x0 is None:
            from .walker.params import ModelError
            raise ModelError(f"{p.source}: initial_state is required for validation")
        x0 = np.array(p.x0, float)
        x0[4] *= 1.0 + perturb
    t0 = time.perf_counter()
    wa = walk(make_step_map(p), x0, n_steps, record=True)
    t1 = time.perf_counter()
    R = ReferenceWalker(p)
    wb = walk(lambda x, record=True: R.step(x, record=record), x0, n_steps, record=True)
    t2 = time.perf_counter()
    A, B = wa.trajectory, wb.trajectory
    rep = {"model": p.source, "slope_deg": math.degrees(p.slope), "n_steps": n_steps,
           "initial_state": x0.tolist(), "perturbation_theta1_dot": perturb,
           "exudyn": {"outcome": wa.outcome, "steps": len(wa.completed), "wall_time_s": t1 - t0},
           "reference": {"outcome": wb.outcome, "steps": len(wb.completed), "wall_time_s": t2 - t1}}
    if A is None or B is None or len(A.t) < 2 or len(B.t) < 2:
        rep["error"] = "a model produced no trajectory"
        return rep
    t_end = min(A.t[-1], B.t[-1])
    sel = A.t <= t_end
    qa = A.q[sel]
    qb = hermite_resample(B.t, B.q, B.qd, A.t[sel])
    d = np.abs(qa - qb)
    k_max = int(np.argmax(d[:, 2:].max(axis=1)))
    rep["compared_until_s"] = float(t_end)
    rep["max_abs_diff"] = {n: float(np.degrees(d[:, i].max())) if i >= 2 else float(1e3 * d[:, i].max())
                           for i, n in enumerate(Q_NAMES)}
    rep["max_abs_diff_units"] = {"h_x": "mm", "h_y": "mm", "theta1": "deg", "psi1": "deg", "theta2": "deg",
                                 "psi2": "deg"}
    rep["max_angle_diff_deg"] = float(np.degrees(d[:, 2:].max()))
    rep["max_angle_diff_time_s"] = float(A.t[sel][k_max])
    ea, eb = _event_table(wa), _event_table(wb)
    steps = []
    for k in range(min(len(ea), len(eb))):
        row = {"step": k + 1}
        for kind in ("knee_strike", "heel_strike", "toe_off"):
            if kind in ea[k] and kind in eb[k]:
                row[kind] = ea[k][kind] - eb[k][kind]
            elif kind in ea[k] or kind in eb[k]:
                row[kind] = "only in " + ("exudyn" if kind in ea[k] else "reference")
        steps.append(row)
    rep["event_time_diff_s"] = steps
    num = [abs(r[k]) for r in steps for k in ("knee_strike", "heel_strike", "toe_off") if isinstance(r.get(k), float)]
    rep["max_event_time_diff_s"] = max(num) if num else None
    fa = [r.x_end for r in wa.steps if r.ok]
    fb = [r.x_end for r in wb.steps if r.ok]
    rep["section_state_diff_max"] = [float(np.abs(a - b).max()) for a, b in zip(fa, fb)]
    if out_dir:
        from .render import validation_overlay
        from .io import write_json
        out = Path(out_dir)
        png = validation_overlay(A.t, A.q, B.t, B.q, labels=("Exudyn", "reference (scipy)"),
                                 out_png=out / "fig6_validation.png")
        rep["figure"] = str(png)
        try:
            write_json(out / "validation.json", rep)
        except BaseException:
            Path(png).unlink(missing_ok=True)          # nothing partial: the figure and its report or neither
            raise
    return rep


def _print_differences(rep: dict, name: str, fmt: str) -> bool:
    """The max |difference| lines of a report; False (after its error line) if it has none."""
    if "max_abs_diff" not in rep:
        print("  " + rep.get("error", ""))
        return False
    m, u = rep["max_abs_diff"], rep["max_abs_diff_units"]
    print(f"  max |{name} - reference|: " + ", ".join(f"{n} {m[n]:{fmt}} {u[n]}" for n in Q_NAMES))
    print(f"  largest angle difference {rep['max_angle_diff_deg']:{fmt}} deg at t = {rep['max_angle_diff_time_s']:.4f} s")
    return True


def print_report(rep: dict) -> None:
    """Human-readable summary of :func:`validate_model`'s report."""
    print(f"validation of {rep['model']} on {rep['slope_deg']:.3f} deg, {rep['n_steps']} steps from the same "
          f"initial state (theta1_dot {100 * rep['perturbation_theta1_dot']:+.0f} % off initial_state)")
    for k in ("exudyn", "reference"):
        r = rep[k]
        print(f"  {k:9s}: {r['steps']} steps, {r['outcome']['reason']}, {r['wall_time_s']:.2f} s wall")
    if not _print_differences(rep, "Exudyn", ".2e"):
        return
    print("  event-time differences per step [s]:")
    for r in rep["event_time_diff_s"]:
        print("    step %2d: " % r["step"] + ", ".join(
            f"{k} {v:+.2e}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items() if k != "step"))
    if rep.get("figure"):
        print(f"  wrote {rep['figure']}")


# ---------------------------------------------------------------------- independent engine (Sec. III)
def validate_against_engine(p, engine: str = "mujoco", n_steps: int = 10, out_dir=None, perturb: float = 0.05,
                            x0=None, **engine_kw) -> dict:
    """The rigid reference formulation against an independent multibody engine with compliant
    ground contact (the paper's Adams check), from the same initial state (default
    initial_state with theta1_dot changed by ``perturb``). ``engine``: ``mujoco``
    (:mod:`exuwalker.engines.mujoco_walker`, the optional extra ``validation``);
    ``engine_kw``: its contact settings (``stiffness`` [N/m], ``damping_ratio``,
    ``friction``, ``timestep``, ...). Same report keys as :func:`validate_model`
    (``max_abs_diff`` in deg / mm, event-time differences, section states), plus the
    engine's settings, contact statistics and notes."""
    if engine != "mujoco":
        raise ValueError(f"unknown engine {engine!r} (available: mujoco)")
    from .engines.mujoco_walker import compare_with_engine
    if x0 is None:
        if p.x0 is None:
            from .walker.params import ModelError
            raise ModelError(f"{p.source}: initial_state is required for validation")
        x0 = np.array(p.x0, float)
        x0[4] *= 1.0 + perturb
    rep = compare_with_engine(p, np.asarray(x0, float), n_steps, **engine_kw)
    run, rigid = rep.pop("_runs", (None, None))
    rep = {"model": p.source, "slope_deg": math.degrees(p.slope), "n_steps": n_steps,
           "initial_state": np.asarray(x0, float).tolist(), "perturbation_theta1_dot": perturb, **rep}
    if out_dir and run is not None:
        from .render import validation_overlay
        from .io import write_json
        out = Path(out_dir)
        png = validation_overlay(rigid.trajectory.t, rigid.trajectory.q, run.t, run.q,
                                 labels=("reference (rigid)", "MuJoCo (compliant)"),
                                 out_png=out / "fig6_independent_engine.png")
        rep["figure"] = str(png)
        try:
            write_json(out / "validation_engine.json", rep)
        except BaseException:
            Path(png).unlink(missing_ok=True)          # nothing partial: the figure and its report or neither
            raise
    return rep


def print_engine_report(rep: dict) -> None:
    """Human-readable summary of :func:`validate_against_engine`'s report."""
    s = rep["engine"]["settings"]
    print(f"validation of {rep['model']} against {s['engine']} ({rep['n_steps']} steps, theta1_dot "
          f"{100 * rep['perturbation_theta1_dot']:+.1f} % off initial_state): contact K = "
          f"{s['contact_stiffness_N_per_m']:.3g} N/m, zeta = {s['damping_ratio']:g}, mu = {s['friction']:g}, "
          f"dt = {s['timestep_s']:.3g} s")
    r, e = rep["reference"], rep["engine"]
    need = "-" if r["friction_needed"] is None else f"{r['friction_needed']:.3f}"
    print(f"  reference: {r['steps']} steps, {r['outcome']['reason']}, {r['wall_time_s']:.1f} s wall "
          f"(cap_in_impact {r['cap_in_impact']}, friction needed {need})")
    print(f"  mujoco   : {e['steps']} heel strikes, {e['outcome']['reason']}, {e['wall_time_s']:.1f} s wall; "
          f"max |F_t|/F_n {e['contact']['max_friction_ratio']:.3f}, slip "
          f"{1e3 * max(e['contact']['slip_distance']):.3f} mm, contact outside the sole "
          f"{e['contact']['outside_sole_samples']} samples")
    for n in rep.get("notes", []):
        print(f"  note: {n}")
    if not _print_differences(rep, "mujoco", ".3g"):
        return
    print("  event-time differences per step [s]: " + "; ".join(
        f"{r['step']}: HS {r['heel_strike']:+.2e}" + (f", KS {r['knee_strike']:+.2e}" if "knee_strike" in r else "")
        for r in rep["event_time_diff_s"]))
    if rep.get("figure"):
        print(f"  wrote {rep['figure']}")
