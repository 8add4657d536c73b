"""Search for the consistent nominal walker (``knee.cap_in_impact: free``): the path through
parameter space that gave ``models/nominal.yaml`` (docs/nominal.md).

Start: the first design's parameters (models/nominal_stop.yaml) with free caps, at -2.6 deg. Its
free-cap gait is stable but needs friction 1.04 (the kneecap catches the hyperextending new
stance knee within 1 ms of heel strike). The search follows that gait by continuation
(``ew.continue_gait``, warm-started Newton shooting), one parameter at a time:

1. ``shank.com_offset`` (l_bx) 0 -> 0.035 m in steps of 2.5 mm (friction need and |lambda| fall,
   but the knee strike moves toward heel strike);
2. ``knee.stiffness`` 2000 -> 750 N m/rad in steps of 125 at l_bx = 0.035 m (a softer cap
   catches the knee with a smaller torque peak; below ~900 the peak friction need drops
   under 0.5);
3. ``shank.com_offset`` back to 0.03 m (knee strike 51 ms before heel strike instead of 33: at
   0.035 m the Fig. 4 off-orbit start heel-strikes before its knee strike and collapses);
4. ``thigh.com`` (l_a) 0.17875 -> 0.1375 m, a uniform thigh (its inertia m L^2 / 12 was already
   that of a uniform rod): lower friction need, more clearance, faster recovery off the orbit;
5. (unless ``--quick``) the neighbourhood of the result: l_bx +-5 mm, k +-125 N m/rad, knee
   damping 4 / 5 N m s/rad and l_a 0.13 / 0.145 m, each from the final fixed point, to show the
   design is not on a knife edge.

Every gait is computed with the reference formulation (``formulation="reference"``: scipy DOP853 at
rtol 1e-10, events located exactly): it is far more accurate than the Exudyn step map on
its default error control (``solver.tolerance`` 3e-5, which places the nominal's fixed point to
~1e-5, docs/nominal.md). Newton tolerance 1e-6 (the
reference step map's noise is ~1e-7), multipliers from central differences with the relative
step 1e-4 (agrees with rtol 1e-12 to ~1e-5). Then (unless ``--no-verify``) the final design is
walked 10 steps from the Fig. 4 off-orbit start (theta1_dot x 1.05) with the reference
formulation and re-solved with the Exudyn model: on the default error-controlled step map (the
one the shipped model runs on) and, as a convergence check, with fixed steps (error control
off, ``solver.tolerance: null``) of h = 1e-4 and 5e-5 s.

Printed per point: |lambda|max, peak friction need |F_t|/F_n of the stance foot, heel-strike
impulse ratio |P_t|/P_n, min swing-foot clearance, max stance-knee flexion (deg below the cap)
and hyperextension (deg above it), period, step length, knee-strike time. Writes
``nominal_search.json`` into ``--out`` (default out/nominal_search); ``--write FILE`` writes the
final model file (``name: nominal``; initial_state = the Exudyn fixed point at fixed h = 1e-4 s);
the shipped ``models/nominal.yaml`` is this search's result (``--write models/nominal.yaml``).

    nice -n 15 python studies/nominal_search.py [--quick] [--no-verify] [--out DIR] [--write FILE]
    nice -n 15 python studies/nominal_search.py --write models/nominal.yaml

Runtime (one core, shared machine, nice 15): 15 min in full (measured 895 s), about 12 min
with --quick. Uses only the public API (``import exuwalker as ew``) and runs from any folder.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

import exuwalker as ew

#: the section state of eq. (6)
STATE_NAMES = ("theta1", "psi1", "theta2", "psi2", "theta1_dot", "psi1_dot", "theta2_dot", "psi2_dot")


def _plain(v):
    """A JSON value: numpy scalars and arrays as Python's, NaN and inf as None."""
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def write_json(path: Path, obj) -> None:
    """Write ``obj`` as JSON atomically (a temporary file, then renamed)."""
    import json
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    tmp.replace(path)

#: Newton and multiplier settings for the reference step map (see the module docstring)
SOLVE = dict(tol=1e-6, eps=1e-5, stability="central", stability_eps=1e-4)

FINAL = {"shank.com_offset": 0.03, "knee.stiffness": 750.0, "thigh.com": 0.1375}


def knee_extremes(p, r):
    """(max stance-knee flexion below the cap, max hyperextension above it) over the step [deg]."""
    psi = r.trajectory.q[:, 3] - p.psi0
    return float(np.degrees(max(0.0, -psi.min()))), float(np.degrees(max(0.0, psi.max())))


def row(label, value, p, g):
    """One table row (dict) of a gait found at parameter ``label`` = ``value``."""
    d = {"parameter": label, "value": float(value), "converged": bool(g.converged)}
    if not g.converged:
        d["reason"] = g.reason
        return d
    m = g.metrics
    flex, hyper = knee_extremes(p, g.step)
    P = g.step.events[-1].info["impulse"]
    d.update(max_abs_multiplier=g.max_multiplier, stable=bool(g.stable),
             friction_needed=m["friction_needed"], impulse_ratio=abs(P[0]) / P[1],
             min_clearance=m["min_clearance"], stance_flexion_deg=flex, hyperextension_deg=hyper,
             period=m["period"], step_length=m["step_length"], knee_strike_time=m["knee_strike_time"],
             fixed_point=[float(v) for v in g.fixed_point])
    return d


def print_row(d):
    head = f"{d['parameter']:>17s} {d['value']:9.4g}"
    if not d["converged"]:
        print(f"{head}  no gait: {d['reason']}", flush=True)
        return
    print(f"{head} {d['max_abs_multiplier']:6.3f} {d['friction_needed']:6.3f} {d['impulse_ratio']:6.3f} "
          f"{1e3 * d['min_clearance']:7.1f} {d['stance_flexion_deg']:6.2f} {d['hyperextension_deg']:6.2f} "
          f"{d['period']:6.3f} {d['step_length']:6.3f} {d['knee_strike_time']:6.3f}", flush=True)


HEADER = (f"{'parameter':>17s} {'value':>9s} {'|lam|':>6s} {'mu':>6s} {'P_t/Pn':>6s} {'clr_mm':>7s} "
          f"{'flex':>6s} {'hyper':>6s} {'T':>6s} {'L':>6s} {'t_KS':>6s}")


def follow(base, key, values, x0, rows):
    """Continuation of the gait of ``base`` in ``key`` over ``values`` from the guess x0; appends
    rows and returns the last fixed point."""
    def on_point(bp):
        d = row(key, bp.value, base.replace(**{key: bp.value}), bp.gait)
        rows.append(d)
        print_row(d)
    pts = ew.continue_gait(base, key, values, x0=x0, on_point=on_point, formulation="reference", **SOLVE)
    good = [bp for bp in pts if bp.gait.converged]
    if len(good) < len(values):
        raise SystemExit(f"branch ended at {key} = {pts[-1].value}: {pts[-1].gait.reason}")
    return good[-1].gait.fixed_point


def off_orbit_walk(p, x_star, n=10, factor=1.05):
    """From the Fig. 4 start (theta1_dot x factor): max|x_k - x*| after each step, the same for
    the angles only, and each step's time from knee strike to heel strike."""
    x = np.array(x_star, float)
    x[4] *= factor
    dev = [float(np.abs(x - x_star).max())]
    ev = {"angles": [float(np.abs(x - x_star)[:4].max())], "ks_margin": []}
    for r in ew.simulate(p, steps=n, x0=x, record=False, formulation="reference").steps:
        if not r.ok:
            return dev, f"{r.failure}: {r.reason}", ev
        x = r.x_end
        dev.append(float(np.abs(x - x_star).max()))
        ev["angles"].append(float(np.abs(x - x_star)[:4].max()))
        ev["ks_margin"].append(r.period - r.event_time("knee_strike"))
    return dev, "", ev


def exudyn_gait(p, x, h=None):
    """Fixed point and metrics of the Exudyn model from the guess x: on the model's default
    error-controlled step map (h None), or with fixed steps of h [s] (error control off; a
    ``solver.step_size`` alone would only cap the error-controlled steps)."""
    ph = p if h is None else p.replace(**{"solver.step_size": h, "solver.tolerance": None})
    return ew.find_gait(ph, x0=x)


def write_model(path, p, x_star, note, default_note="docs/nominal.md compares its fixed point with this one"):
    """The final model file (``name: nominal``), in the style of the shipped models/nominal.yaml."""
    s = p.to_dict()
    xs = [math.degrees(v) if i < 4 else v for i, v in enumerate(x_star)]
    init = "\n".join(f"  {n + ('_deg' if i < 4 else '')}: {v:.12f}" for i, (n, v) in enumerate(zip(STATE_NAMES, xs)))
    sh, kn = s["shank"], s["knee"]
    text = f"""# Nominal walker: robot scale (0.55 m legs, 6 kg), roll-over feet, eq. (2) kneecaps taken literally (free caps); stable at -2.6 deg
# viscoelastic kneecaps of eq. (2) taken literally in the heel-strike impulse (cap_in_impact: free).
# Found by studies/nominal_search.py (docs/nominal.md, "The consistent nominal (free caps)").
name: nominal
gravity: {s['gravity']}
slope_deg: {s['slope_deg']}
hip:   {{mass: {s['hip']['mass']}, inertia: {s['hip']['inertia']}}}
thigh: {{mass: {s['thigh']['mass']}, inertia: {s['thigh']['inertia']}, length: {s['thigh']['length']}, com: {s['thigh']['com']}}}
shank: {{mass: {sh['mass']}, inertia: {sh['inertia']}, length: {sh['length']}, com: {sh['com']}, com_offset: {sh['com_offset']}}}
knee:  {{stiffness: {kn['stiffness']}, damping: {kn['damping']}, psi0_deg: {kn['psi0_deg']}, locked: false, cap_in_impact: free}}
foot:  {{type: rollover}}
contact: {{scuffing: fail}}
initial_state:   # {note}
{init}
# no solver section: the model runs on the default error-controlled step map (solver.tolerance
# 3e-5); {default_note}
"""
    Path(path).write_text(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="nominal_stop", help="start model (default: the shipped nominal_stop)")
    ap.add_argument("--quick", action="store_true", help="skip the neighbourhood scans")
    ap.add_argument("--no-verify", action="store_true", help="skip the Exudyn check and the off-orbit walk")
    ap.add_argument("--out", default="out/nominal_search")
    ap.add_argument("--write", help="write the final model file here, e.g. models/nominal.yaml (needs the Exudyn check)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    start = ew.load_model(a.model, **{"knee.cap_in_impact": "free"})
    x_start = np.array(start.x0, float)
    base = start.replace(x0=None)
    rows: list = []
    print(HEADER)
    print("-- 0. start: the nominal parameters with free caps (guess: the stop-cap gait)")
    g = ew.find_gait(base, x0=x_start, formulation="reference", **SOLVE)
    d = row("start", 0.0, base, g)
    rows.append(d)
    print_row(d)
    if not g.converged:
        return 1
    x = g.fixed_point
    print("-- 1. shank COM forward (l_bx) [m]")
    x = follow(base, "shank.com_offset", list(np.round(np.arange(0.0025, 0.035 + 1e-9, 0.0025), 6)), x, rows)
    base = base.replace(**{"shank.com_offset": 0.035})
    print("-- 2. softer kneecap (k) [N m/rad] at l_bx = 0.035 m")
    x = follow(base, "knee.stiffness", [float(v) for v in np.arange(1875.0, 750.0 - 1e-9, -125.0)], x, rows)
    base = base.replace(**{"knee.stiffness": FINAL["knee.stiffness"]})
    print("-- 3. l_bx back to 0.03 m (knee strike earlier) at k = 750 N m/rad")
    x = follow(base, "shank.com_offset", [FINAL["shank.com_offset"]], x, rows)
    base = base.replace(**{"shank.com_offset": FINAL["shank.com_offset"]})
    print("-- 4. thigh COM closer to the hip (l_a) [m]")
    x = follow(base, "thigh.com", [0.165, 0.155, 0.145, FINAL["thigh.com"]], x, rows)
    final = base.replace(**{"thigh.com": FINAL["thigh.com"]})
    x_star = x
    if not a.quick:
        print("-- 5. neighbourhood of the result (each from its fixed point)")
        for key, vals in (("shank.com_offset", [0.025]), ("shank.com_offset", [0.035]),
                          ("knee.stiffness", [625.0]), ("knee.stiffness", [875.0]),
                          ("knee.damping", [4.0]), ("knee.damping", [5.0]),
                          ("thigh.com", [0.13]), ("thigh.com", [0.145])):
            try:
                follow(final, key, vals, x_star, rows)
            except SystemExit as err:
                print(f"   {err}")
    report = {"rows": [{k: _plain(v) for k, v in r.items()} for r in rows],
              "final_parameters": FINAL, "fixed_point_reference": [float(v) for v in x_star]}
    if not a.no_verify:
        print("-- 6. verification of the final design")
        dev, why, ev = off_orbit_walk(final, x_star)
        print("off-orbit start (theta1_dot x 1.05), reference formulation, per step:")
        print("   max|x_k - x*|: " + ", ".join(f"{v:.2e}" for v in dev) + (f"  ({why})" if why else ""))
        print("   angles only:   " + ", ".join(f"{v:.2e}" for v in ev["angles"]))
        print("   heel strike - knee strike [s]: " + ", ".join(f"{v:.3f}" for v in ev["ks_margin"]))
        report["off_orbit"] = {"deviation": dev, **ev, "failure": why}
        basin = {}
        for f in (0.9, 0.95, 0.97, 1.03, 1.05, 1.07):
            d_f, why_f, _ = off_orbit_walk(final, x_star, n=3, factor=f)
            basin[f] = why_f or f"walks, max|x_3 - x*| = {d_f[-1]:.2e}"
            print(f"   theta1_dot x {f:.2f}: {basin[f]}")
        report["off_orbit_basin"] = {str(k): v for k, v in basin.items()}
        ver = {}
        for h in (None, 1e-4, 5e-5):
            label = "default error-controlled map" if h is None else f"fixed h = {h:g} s"
            key = "exudyn_default" if h is None else f"exudyn_fixed_h{h:g}"
            ge = exudyn_gait(final, x_star, h)
            if not ge.converged:
                print(f"Exudyn, {label}: no gait ({ge.reason})")
                continue
            ver[h] = ge
            m = ge.metrics
            print(f"Exudyn, {label}: max|x* - x*_ref| = {np.abs(ge.fixed_point - x_star).max():.2e}, "
                  f"|lambda| {ge.max_multiplier:.4f}, friction {m['friction_needed']:.4f}, "
                  f"clearance {1e3 * m['min_clearance']:.2f} mm")
            report[key] = {"fixed_point": [float(v) for v in ge.fixed_point],
                           "max_abs_multiplier": ge.max_multiplier,
                           "metrics": {k: _plain(v) for k, v in m.items()}}
        if 1e-4 in ver and 5e-5 in ver:
            dx = float(np.abs(ver[1e-4].fixed_point - ver[5e-5].fixed_point).max())
            print(f"Exudyn fixed h = 1e-4 vs 5e-5 s: max|dx*| = {dx:.2e}")
            report["exudyn_fixed_h1e-4_vs_5e-5"] = dx
            if None in ver:
                dd = float(np.abs(ver[None].fixed_point - ver[1e-4].fixed_point).max())
                print(f"Exudyn default map vs fixed h = 1e-4 s: max|dx*| = {dd:.2e}")
                report["exudyn_default_vs_fixed_h1e-4"] = dd
            if a.write:
                kw = {}
                if None in ver:
                    kw["default_note"] = f"its fixed point is this one to {dd:.1e}"
                write_model(a.write, final, ver[1e-4].fixed_point,
                            "the stable period-one gait at -2.6 deg (Exudyn, fixed h = 1e-4 s; reference: "
                            f"{float(np.abs(ver[1e-4].fixed_point - x_star).max()):.1e})", **kw)
                print(f"wrote {a.write}")
    report["wall_s"] = time.perf_counter() - t0
    out = Path(a.out)
    write_json(out / "nominal_search.json", report)
    print(f"{len(rows)} gaits in {report['wall_s']:.0f} s; wrote {out / 'nominal_search.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
