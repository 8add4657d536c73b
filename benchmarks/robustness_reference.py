"""Independent robustness figures of the classical walkers (issue 33's checks).

    python benchmarks/robustness_reference.py [--out benchmarks/results/robustness_reference.json]

The compass gait of models/compass_gait.yaml (Drake's CompassGait on its shipped slope) and
Garcia's simplest walker (gamma = 0.009, L = g = M = 1), both from
exuwalker.reference.classical (closed-form equations, numba RK4; nothing of exuwalker's
Exudyn model or of exuwalker.analysis.robustness is used). The survival test, the edge search
and the gait sensitivity norm are written out here again from issue 33's definitions:

* survival: the disturbed step from x*, then 50 undisturbed steps without a failure, ending
  within 1e-4 (infinity norm) of x*;
* d_max, u_max, I_max, I_min: a scan outward from 0 (steps of --scan of the edge's scale)
  to the first non-surviving value, bisected to 1e-4 relative (issue: 0.5 %), then the scan
  continued to 3 x the edge for survival islands beyond it;
* GSN: step-down e at the heel strike ending step 0; dT_k/de (and dL_k/de, step length) by
  central differences at e = 1e-4 m and 5e-5 m, summed while (dT_k/de)^2 >= 1e-8 (at most
  200 steps);
* MFPT: exuwalker.analysis.rough_terrain's Monte Carlo (its sampler, on this walker) at
  sigma = 4 mm, 2000 walks, seed 0;
* basin: the fraction of a 41 x 41 slice over (theta1_dot, theta2_dot) +-0.5 rad/s about x*
  converging within 1e-4 in at most 50 steps (a plain double loop here).
"""
import argparse
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.io import write_json  # noqa: E402
from exuwalker.reference.classical import CompassGaitWalker, Disturbance, SimplestWalker  # noqa: E402
from exuwalker.walker.params import load_model  # noqa: E402

N_AFTER, TOL = 50, 1e-4


def survives(P, xs, d):
    r = P(xs, disturbance=d)
    if not r.ok:
        return False
    x = r.x_end
    for _ in range(N_AFTER):
        r = P(x)
        if not r.ok:
            return False
        x = r.x_end
    return bool(np.max(np.abs(x - xs)) < TOL)


def edge(P, xs, make, step, rel=1e-4, beyond=3.0):
    """The edge of the surviving interval starting at 0 along make(v), v > 0."""
    v = 0.0
    while survives(P, xs, make(v + step)):
        v += step
        if v > 1e3 * step:
            return {"value": None, "reason": "no edge within 1000 scan steps"}
    lo, hi = v, v + step
    while hi - lo > rel * hi:
        m = 0.5 * (lo + hi)
        lo, hi = (m, hi) if survives(P, xs, make(m)) else (lo, m)
    r = P(xs, disturbance=make(hi))
    fail_at = "step 0: " + r.failure if not r.ok else "later step"
    islands = [float(w) for w in np.arange(hi + step, beyond * hi, step) if survives(P, xs, make(w))]
    return {"value": 0.5 * (lo + hi), "bracket": [lo, hi], "scan_step": step, "first_failure": fail_at,
            "islands_beyond": bool(islands), "island_values": islands[:10], "scanned_to": beyond * hi}


def gsn(P, xs, e, n_max=200):
    def series(ee):
        r = P(xs, disturbance=Disturbance(step_down=ee))
        T, L, x = [r.period], [r.step_length], r.x_end
        for _ in range(n_max):
            r = P(x)
            T.append(r.period)
            L.append(r.step_length)
            x = r.x_end
        return np.array(T), np.array(L)
    Tp, Lp = series(e)
    Tm, Lm = series(-e)
    dT, dL = (Tp - Tm) / (2 * e), (Lp - Lm) / (2 * e)
    n = int(np.argmax(dT ** 2 < 1e-8)) if (dT ** 2 < 1e-8).any() else len(dT)
    nl = int(np.argmax(dL ** 2 < 1e-8)) if (dL ** 2 < 1e-8).any() else len(dL)
    return {"e": e, "gsn": float(math.sqrt(np.sum(dT[:n] ** 2))), "n_terms": n,
            "gsn_step_length": float(math.sqrt(np.sum(dL[:nl] ** 2))), "n_terms_step_length": nl,
            "dT_de_first": dT[:5].tolist(), "dL_de_first": dL[:5].tolist()}


def basin_fraction(P, xs, n=41, span=0.5):
    a0 = xs[4] + np.linspace(-span, span, n)
    a1 = xs[6] + np.linspace(-span, span, n)
    conv = 0
    for v0 in a0:
        for v1 in a1:
            x = xs.copy()
            x[4], x[6] = v0, v1
            for _ in range(N_AFTER):
                r = P(x)
                if not r.ok:
                    break
                x = r.x_end
                if np.max(np.abs(x - xs)) <= TOL:
                    conv += 1
                    break
    return {"coords": ["theta1_dot", "theta2_dot"], "ranges": [[-span, span]] * 2, "resolution": [n, n],
            "converged_fraction": conv / n ** 2}


def card(P, xs, scale_d, scale_i, mfpt_sigma=None):
    t0 = time.perf_counter()
    out = {"fixed_point": xs.tolist(), "period": P(xs).period, "step_length": P(xs).step_length}
    out["d_max"] = edge(P, xs, lambda v: Disturbance(step_down=v), scale_d)
    out["u_max"] = edge(P, xs, lambda v: Disturbance(step_down=-v), scale_d)
    out["I_max"] = edge(P, xs, lambda v: Disturbance(push_impulse=v), scale_i)
    out["I_min"] = edge(P, xs, lambda v: Disturbance(push_impulse=-v), scale_i)
    if out["I_min"]["value"] is not None:
        out["I_min"] = {**out["I_min"], "value": -out["I_min"]["value"],
                        "bracket": [-b for b in out["I_min"]["bracket"]][::-1]}
    out["gsn"] = gsn(P, xs, 1e-4)
    out["gsn_half_step"] = gsn(P, xs, 5e-5)
    if mfpt_sigma:
        from exuwalker.analysis.rough_terrain import RoughTerrainOptions, mfpt_monte_carlo
        r = mfpt_monte_carlo(P, xs, RoughTerrainOptions(sigma=mfpt_sigma, n_walks=2000, max_steps=5000))
        out["mfpt"] = {k: v for k, v in r.to_dict().items() if k != "detail"}
    out["basin"] = basin_fraction(P, xs)
    out["wall_s"] = time.perf_counter() - t0
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "robustness_reference.json"))
    a = ap.parse_args()
    res = {"python": platform.python_version(), "definitions": __doc__.split("\n\n", 2)[2].strip()}
    p = load_model(ROOT / "models" / "compass_gait.yaml")
    W = CompassGaitWalker.from_model(p)
    xs = W.fixed_point(p.x0)
    # the integrator's own error: the same figures' fixed point at half the step
    xs_half = CompassGaitWalker.from_model(p, step_size=W.step_size / 2).fixed_point(p.x0)
    res["compass_gait"] = {"model": "models/compass_gait.yaml", "slope_deg": math.degrees(p.slope),
                           "step_size_s": W.step_size, "fixed_point_vs_drake": float(np.max(np.abs(xs - p.x0))),
                           "fixed_point_half_step": float(np.max(np.abs(xs - xs_half))),
                           **card(W, xs, 5e-4, 0.05, mfpt_sigma=0.004)}
    c = res["compass_gait"]
    print(f"compass gait: d_max {c['d_max']['value']:.6f} m, u_max {c['u_max']['value']:.6f} m, I_max "
          f"{c['I_max']['value']:.5f} N s, I_min {c['I_min']['value']:.5f} N s, GSN {c['gsn']['gsn']:.5f} s/m "
          f"({c['gsn_half_step']['gsn']:.5f}), GSN_L {c['gsn']['gsn_step_length']:.5f}, MFPT(4 mm) "
          f"{c['mfpt']['mean']:.2f} +- {c['mfpt']['stderr']:.2f}, basin {c['basin']['converged_fraction']:.4f} "
          f"({c['wall_s']:.0f} s)", flush=True)
    S = SimplestWalker()
    th, thd = 0.2003, -0.1998
    xs = S.fixed_point([th + S.slope, 0, -th + S.slope, 0, thd, 0, thd * math.cos(2 * th), 0])
    res["simplest_walker"] = {"gamma": -S.slope, "units": "L = g = M = 1 (lengths in L, impulses in M sqrt(gL))",
                              **card(S, xs, 2e-5, 2e-4, mfpt_sigma=3e-4)}
    c = res["simplest_walker"]
    print(f"simplest walker: d_max {c['d_max']['value']:.6g}, u_max {c['u_max']['value']:.6g}, I_max "
          f"{c['I_max']['value']:.6g}, I_min {c['I_min']['value']:.6g}, GSN {c['gsn']['gsn']:.5g}, MFPT(3e-4) "
          f"{c['mfpt']['mean']:.2f} +- {c['mfpt']['stderr']:.2f}, basin {c['basin']['converged_fraction']:.4f}",
          flush=True)
    write_json(a.out, res)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
