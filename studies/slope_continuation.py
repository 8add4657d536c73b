"""Continuation of the nominal gait over the slope (paper Sec. II-D: the range of slopes with a
stable period-one gait).

From the stable gait of MODEL (default models/nominal_stop.yaml) at its slope, the branch is followed
with ``ew.continue_gait(model, "slope_deg", ...)`` toward steeper and toward shallower slopes
in steps of ``--step`` degrees (it runs in slope-normal coordinates: the leg angles of eq. (6)
measured from the slope normal, so that each fixed point is a good guess at the next slope). In each direction the branch is followed until it ends (no gait found,
reason printed) or loses stability; a failing point is retried with the step halved down to
``--min-step``, and the stability boundary is refined by bisection to ``--min-step``.

Prints a table (slope, stable, max |lambda|, period, step length, speed, COT) and writes
``slope_continuation.json`` and ``slope_continuation.png`` (max |lambda| and step length vs
slope) into ``--out`` (default out/slope_continuation).

    python studies/slope_continuation.py [MODEL] [--step 0.1] [--min-step 0.0125] [--out DIR]

Uses only the public API (``import exuwalker as ew``) and runs from any folder.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

import exuwalker as ew


def write_json(path: Path, obj) -> None:
    """Write ``obj`` as JSON atomically (a temporary file, then renamed)."""
    import json
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    tmp.replace(path)


def branch(g, targets, log=None):
    """The gait branch from the gait ``g`` (its model at its slope) over the slopes ``targets``
    [deg]: ew.continue_gait's points."""
    return ew.continue_gait(g.model, "slope_deg", targets, x0=g.fixed_point, on_point=log)


def _row(bp):
    g = bp.gait
    m = g.metrics
    return _plain_dict(slope_deg=float(bp.value), converged=bool(g.converged), stable=bool(g.stable),
                max_abs_multiplier=float(g.max_multiplier) if g.converged else None,
                multipliers=None if g.multipliers is None else [[float(z.real), float(z.imag)]
                                                                 for z in g.multipliers],
                period=m.get("period"), step_length=m.get("step_length"), speed=m.get("speed"),
                cot=m.get("cot"), cot_energy=m.get("cot_energy"), min_clearance=m.get("min_clearance"),
                knee_strike_time=m.get("knee_strike_time"), bifurcation=bp.bifurcation,
                reason=g.reason,
                fixed_point=None if g.fixed_point is None else [float(v) for v in g.fixed_point])


def _plain_dict(**d):
    """Plain JSON values (NaN and inf as None)."""
    def plain(v):
        if isinstance(v, (float, np.floating)):
            return float(v) if math.isfinite(v) else None
        return v
    return {k: plain(v) for k, v in d.items()}


def follow(g0, start, direction, step, min_step, limit, past, log):
    """Follow the branch from the gait g0 at ``start`` deg in
    ``direction`` (+1 shallower for a downhill slope, -1 steeper), in chunks of four slopes;
    stops ``past`` points after stability is lost, or where the branch ends (no gait, or a gait
    whose multipliers cannot be computed because a perturbed step fails, e.g. grazing of the
    swing foot) with the step halved down to ``min_step``. Returns (points, why)."""
    pts = []
    g, v, h = g0, float(start), float(step)
    unstable = 0
    while True:
        targets = [round(v + direction * h * i, 6) for i in range(1, 5)]
        targets = [t for t in targets if abs(t - start) <= limit + 1e-9 and t < 0]
        if not targets:
            return pts, "slope limit reached"
        br = branch(g, targets, log)
        failed = None
        for bp in br:
            if not bp.gait.converged or bp.gait.multipliers is None:
                failed = bp
                break
            pts.append(bp)
            g, v = bp.gait, bp.value
            unstable += not bp.gait.stable
            if unstable >= past:
                return pts, "stopped after loss of stability"
        if failed is not None:
            if h / 2 < min_step - 1e-12:
                return pts, f"branch ends at {failed.value:.4f} deg: {failed.gait.reason}"
            h /= 2


def refine(pts, min_step, log):
    """Bisection on the slope at the first change from stable to unstable along ``pts``."""
    for a, b in zip(pts, pts[1:]):
        if a.gait.stable and not b.gait.stable:
            return _bisect(a, b, min_step, log)
    return []


def _bisect(lo, hi, min_step, log):
    """Bisection on the slope between a stable point lo and an unstable point hi."""
    out = []
    while abs(hi.value - lo.value) > min_step + 1e-12:
        mid = round(0.5 * (lo.value + hi.value), 6)
        bp = branch(lo.gait, [mid])[0]
        if log:
            log(bp)
        if not bp.gait.converged:
            break
        out.append(bp)
        if bp.gait.stable:
            lo = bp
        else:
            hi = bp
    return out


def plot(rows, png, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = sorted((x for x in rows if x["converged"]), key=lambda x: x["slope_deg"])
    s = np.array([x["slope_deg"] for x in r])
    lam = np.array([x["max_abs_multiplier"] for x in r])
    sl = np.array([x["step_length"] for x in r])
    st = np.array([x["stable"] for x in r])
    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax[0].plot(s, lam, "-", color="#555555", lw=1)
    ax[0].plot(s[st], lam[st], "o", color="#1f77b4", ms=4, label="stable")
    ax[0].plot(s[~st], lam[~st], "x", color="#d62728", ms=6, label="unstable")
    ax[0].axhline(1.0, color="k", lw=0.8, ls="--")
    ax[0].set_ylabel(r"max $|\lambda|$")
    ax[0].legend(frameon=False, fontsize=8)
    ax[0].grid(True, lw=0.4, alpha=0.5)
    ax[1].plot(s, sl, "o-", color="#2ca02c", ms=3, lw=1)
    ax[1].set_ylabel("step length [m]")
    ax[1].set_xlabel("slope [deg]")
    ax[1].grid(True, lw=0.4, alpha=0.5)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=130)
    plt.close(fig)
    return png


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", default="nominal_stop", help="model file or shipped model "
                                                                    "(default: nominal_stop)")
    ap.add_argument("--step", type=float, default=0.1, help="continuation step [deg]")
    ap.add_argument("--min-step", type=float, default=0.0125, help="smallest step / bisection resolution [deg]")
    ap.add_argument("--limit", type=float, default=6.0, help="largest distance from the start slope [deg]")
    ap.add_argument("--past", type=int, default=3, help="unstable points followed past a loss of stability")
    ap.add_argument("--out", default="out/slope_continuation")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    p = ew.load_model(a.model)
    start = math.degrees(p.slope)
    g0 = ew.find_gait(p)
    if not (g0.converged and g0.stable):
        print(f"no stable gait at the start slope {start:.3f} deg: {g0.reason}", file=sys.stderr)
        return 1

    def log(bp):
        g = bp.gait
        print(f"  {bp.value:8.4f} deg: " + (f"stable {g.stable!s:5} max|lambda| {g.max_multiplier:.4f}"
                                            + (f" [{bp.bifurcation}]" if bp.bifurcation else "")
                                            if g.converged else f"no gait ({g.reason})"), flush=True)

    pts = [ew.BranchPoint(start, g0)]
    ends = {}
    for direction, name in ((-1, "steeper"), (+1, "shallower")):
        print(f"{name}:")
        more, why = follow(g0, start, direction, a.step, a.min_step, a.limit, a.past, log)
        pts += more + refine([pts[0]] + more, a.min_step, log)
        ends[name] = why
    rows = sorted((_row(bp) for bp in pts), key=lambda r: r["slope_deg"])
    print(f"\n{'slope':>8} {'stable':>6} {'max|l|':>7} {'period':>8} {'step':>7} {'speed':>7} {'COT':>8} "
          f"{'COT_E':>8} {'clear.':>7}")
    print(f"{'[deg]':>8} {'':>6} {'':>7} {'[s]':>8} {'[m]':>7} {'[m/s]':>7} {'':>8} {'':>8} {'[mm]':>7}")
    f = lambda v, spec, scale=1.0: format(v * scale, spec) if v is not None else format("-", spec[:-2].rstrip(".") + "s")  # noqa: E731
    for r in rows:
        print(f"{r['slope_deg']:8.4f} {('yes' if r['stable'] else 'no'):>6} {f(r['max_abs_multiplier'], '7.4f')} "
              f"{f(r['period'], '8.5f')} {f(r['step_length'], '7.4f')} {f(r['speed'], '7.4f')} {f(r['cot'], '8.5f')} "
              f"{f(r['cot_energy'], '8.5f')} {f(r['min_clearance'], '7.2f', 1e3)}")
    stable = [r["slope_deg"] for r in rows if r["stable"]]
    rng = (min(stable), max(stable)) if stable else None
    print(f"\nstable period-one gait for slopes {rng[0]:.4f} .. {rng[1]:.4f} deg "
          f"(|slope| {abs(rng[1]):.3f} .. {abs(rng[0]):.3f} deg; resolution {a.min_step:g} deg)")
    for k, v in ends.items():
        print(f"  {k}: {v}")
    out = Path(a.out)
    wall = time.perf_counter() - t0
    write_json(out / "slope_continuation.json",
               {"model": str(a.model), "start_slope_deg": start, "step_deg": a.step, "min_step_deg": a.min_step,
                "stable_range_deg": rng, "ends": ends, "points": rows, "wall_time_s": wall})
    plot(rows, out / "slope_continuation.png", f"{p.name}: period-one gait vs slope "
                                                 f"(stable {rng[0]:.2f} .. {rng[1]:.2f} deg)")
    print(f"wrote {out / 'slope_continuation.json'} and {out / 'slope_continuation.png'} ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
