"""The accuracy panel: the default step map of each case (``make_step_map``: the arc-foot fast
path ``arc_tree`` for circular feet with free knees, the five-body map ``bodies`` at
``solver.tolerance`` otherwise, ``tree`` for the compass gait; nothing overridden) on the cases
a design map reaches, one row per case (``formulation`` says which ran):

  - validate: max |difference| of theta1, psi1, theta2, psi2 [deg] over 10 steps from the
    case's own fixed point against the independent reference formulation (scipy DOP853);
  - fixed point: max |x* - x*_fine| [rad, rad/s] against the five-body map at tolerance/64
    (a much finer solution; for the fast path an independent formulation, itself ~2e-6 off
    through its fixed-step restart windows), and the estimate the default map reports for it
    (``error_estimate.fixed_point``); the same for the leading multiplier;
  - cost: ms per walking step at the default, at the fixed step the five-body map used before
    (h = 1 ms with the 1 ms restart window), and, for the fast path, of the five-body map at
    its default, timed side by side.

    python benchmarks/accuracy.py [--cases nominal,free,...] [--tolerance TOL] [--out benchmarks/results/accuracy.json]
"""
import argparse
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.exudyn import make_step_map       # noqa: E402
from exuwalker.exudyn import formulation_of             # noqa: E402
from exuwalker.exudyn.arc_tree import ArcTreeStepMap    # noqa: E402
from exuwalker.exudyn.bodies import StepMap      # noqa: E402
from exuwalker.analysis.shooting import find_fixed_point            # noqa: E402
from exuwalker.io import write_json                    # noqa: E402
from exuwalker.walker.params import load_model                # noqa: E402
from exuwalker.validation import validate_model          # noqa: E402

NOMINAL = ROOT / "models" / "nominal_stop.yaml"
FREE = {"knee.cap_in_impact": "free"}
# the free-cap gait of the nominal parameters (reference formulation): the guess for free caps
X_FREE = [0.1525548984, 2.67063e-05, -0.3886916739, 0.0007737924, -3.5301133328, 3.7474215034,
          -0.5650115035, -1.9774152527]
# Newton tolerance 1e-9 (find_fixed_point's default); a Newton that stalls on the frozen map's
# noise floor below STALL counts as converged (the fixed points' integration errors are ~1e-5)
STALL = 1e-7
# name -> (model file, overrides)
CASES = {
    "nominal": (NOMINAL, {}),
    "free_caps": (NOMINAL, FREE),
    "damping_1.5": (NOMINAL, {"knee.damping": 1.5}),
    "damping_8": (NOMINAL, {"knee.damping": 8.0}),
    "stiffness_800": (NOMINAL, {"knee.stiffness": 800.0}),
    "stiffness_5000": (NOMINAL, {"knee.stiffness": 5000.0}),
    "l_bx_+0.02": (NOMINAL, {"shank.com_offset": 0.02}),
    "l_bx_-0.02": (NOMINAL, {"shank.com_offset": -0.02}),
    "unstable_-3.4deg": (NOMINAL, {"slope_deg": -3.4}),
    "noncircular_sole": (ROOT / "models" / "noncircular_sole.yaml", {}),
    "compass_gait": (ROOT / "models" / "compass_gait.yaml", {}),
    "nominal_free_design": (ROOT / "models" / "nominal.yaml", {}),
}


def _guess(P, p, p0, n_steps=6):
    """The shipped fixed point, continued in slope to the case's slope (0.2 deg steps, in
    slope-normal coordinates: ``ew.continue_gait``), then walked a few steps on the case's
    map (towards its gait, which may differ: free caps)."""
    import exuwalker as ew
    x = np.array(X_FREE if p.cap_in_impact == "free" and p0.cap_in_impact != "free" else p0.x0, float)
    s0, s1 = math.degrees(p0.slope), math.degrees(p.slope)
    n = int(math.ceil(abs(s1 - s0) / 0.2 - 1e-9))
    if n:
        at_s0 = p.replace(slope_deg=s0, x0=None)
        pts = ew.continue_gait(at_s0, "slope_deg", [s0 + (s1 - s0) * k / n for k in range(1, n + 1)], x0=x,
                               stability=False, error_estimate=False, stall_tol=STALL)
        good = [bp.gait.fixed_point for bp in pts if bp.gait.converged]
        x = good[-1] if good else x + math.radians(s1 - s0) * np.array([1.0, 0, 1, 0, 0, 0, 0, 0])
    for _ in range(n_steps):
        r = P(x, record=False)
        if not r.ok:
            break
        x = r.x_end
    return x


def _ms_per_step(P, x, n=3):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        P(x, record=False)
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def run_case(name, tolerance=None):
    path, over = CASES[name]
    if tolerance is not None:                      # --tolerance: the panel at another solver.tolerance
        over = {**over, "solver.tolerance": tolerance}
    p0 = load_model(path)
    p = load_model(path, **over)
    P = make_step_map(p)
    t0 = time.perf_counter()
    x = _guess(P, p, p0)
    # continuation from the shipped model in the overridden parameters (4 substeps)
    numeric = {k: v for k, v in over.items() if isinstance(v, float) and k != "slope_deg"}   # (slope: _guess)
    if numeric:
        for f in (0.25, 0.5, 0.75):
            pk = load_model(path, **{k: p0.get(k) + f * (v - p0.get(k)) for k, v in numeric.items()},
                            **{k: v for k, v in over.items() if k not in numeric})
            gk = find_fixed_point(make_step_map(pk), x, stability=False, error_estimate=False, stall_tol=STALL)
            if gk.converged:
                x = gk.fixed_point
    g = find_fixed_point(P, x, stall_tol=STALL)
    wall = time.perf_counter() - t0
    row = {"case": name, "converged": g.converged, "reason": g.reason, "gait_s": wall}
    if not g.converged:
        return row
    x = g.fixed_point
    row.update(stability=g.stability, max_abs_multiplier=g.max_multiplier, error_estimate=g.error_estimate)
    tol = p.solver.tolerance
    row["formulation"] = formulation_of(p)
    if isinstance(P, (StepMap, ArcTreeStepMap)) and tol is not None:
        # the fine solution: the five-body map at tolerance/64, for the five-body map and for the
        # arc-foot fast path alike (for the latter an independent formulation)
        Pf = StepMap(p, tolerance=tol / 64.0)
        gf = find_fixed_point(Pf, x, error_estimate=False, stall_tol=STALL)
        row["fine_converged"] = gf.converged
        if gf.converged:
            row["fixed_point_error"] = float(np.max(np.abs(x - gf.fixed_point)))
            row["multiplier_error"] = abs(g.max_multiplier - gf.max_multiplier)
            row["fine_max_abs_multiplier"] = gf.max_multiplier
        Pfix = StepMap(p, step_size=1e-3)
        row["ms_per_step_fixed_1ms"] = _ms_per_step(Pfix, x)
        if isinstance(P, ArcTreeStepMap):     # the five-body map it replaces, side by side
            row["ms_per_step_bodies"] = _ms_per_step(StepMap(p), x)
    row["ms_per_step"] = _ms_per_step(P, x)
    rep = validate_model(p, n_steps=10, perturb=0.0, x0=x)
    d = rep["max_abs_diff"]
    row["validate_max_deg"] = max(d[k] for k in ("theta1", "psi1", "theta2", "psi2"))
    row["validate_outcomes"] = [rep["exudyn"]["outcome"]["reason"], rep["reference"]["outcome"]["reason"]] \
        if "exudyn" in rep else None
    return row


def _finite(v):
    """NaN and inf as None (JSON has neither)."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "accuracy.json"))
    ap.add_argument("--tolerance", type=float, default=None, help="solver.tolerance of every case (default: the model's)")
    a = ap.parse_args()
    rows = []
    print(f"{'case':18s} {'verdict':9s} {'max|l|':>7s} {'val. deg':>9s} {'x* err':>8s} {'x* est':>8s} "
          f"{'l err':>8s} {'l est':>8s} {'ms/step':>8s} {'fixed ms':>8s}")
    for name in a.cases.split(","):
        r = run_case(name, a.tolerance)
        rows.append(r)
        e = r.get("error_estimate") or {}

        def f(v, fmt):
            return format(v, fmt) if isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v)) else "-"
        print(f"{name:18s} {r.get('stability', 'no gait'):9s} {f(r.get('max_abs_multiplier'), '7.4f')} "
              f"{f(r.get('validate_max_deg'), '9.4f')} {f(r.get('fixed_point_error'), '8.1e')} "
              f"{f(e.get('fixed_point'), '8.1e')} {f(r.get('multiplier_error'), '8.1e')} "
              f"{f(e.get('multipliers'), '8.1e')} {f(r.get('ms_per_step'), '8.1f')} "
              f"{f(r.get('ms_per_step_fixed_1ms'), '8.1f')}", flush=True)
        write_json(Path(a.out), {"rows": [_finite(r) for r in rows]})


if __name__ == "__main__":
    main()
