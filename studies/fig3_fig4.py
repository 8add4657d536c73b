"""Fig. 3 (stick-figure frames of one step) and Fig. 4 (phase planes of leg 1 from off-orbit
initial conditions) of a model's gait (paper Sec. II-D), with the public API only.

The periodic gait is found by Newton shooting from the model's ``initial_state``
(``ew.find_gait``); Fig. 3 shows one step of it, Fig. 4 the walker started 5 % off the orbit
(stance-leg rate theta1_dot x 1.05, as ``exuwalker render``) converging back to the cycle,
which is drawn once with its heel and knee strikes. Writes ``fig3_gait_frames.png``,
``fig4_phase_planes.png`` and ``gait.json`` into ``--out`` (default out/figs). Runs from any
folder.

    python studies/fig3_fig4.py [MODEL] [--out DIR] [--steps 10] [--slope DEG]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import exuwalker as ew


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", default="nominal", help="model file or shipped model (default: nominal)")
    ap.add_argument("--out", default="out/figs", help="output folder (default: out/figs)")
    ap.add_argument("--steps", type=int, default=10, help="steps from the off-orbit state in Fig. 4 (default: 10)")
    ap.add_argument("--slope", type=float, help="slope [deg] (default: the model's)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    g = ew.find_gait(a.model, slope_deg=a.slope)
    if not g.converged:
        print(f"no periodic gait: {g.reason}", file=sys.stderr)
        return 1
    p = g.model
    lam = ", ".join(f"{abs(z):.4f}" for z in g.multipliers[:3])
    print(f"{p.name} on {math.degrees(p.slope):.2f} deg: {g.stability}, |lambda| {lam}; period {g.period:.4f} s, "
          f"step {g.step_length:.4f} m, speed {g.speed:.4f} m/s, COT {g.cot:.4f} "
          f"(energy {g.metrics.get('cot_energy', float('nan')):.4f})")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    ew.plot_frames(g, out / "fig3_gait_frames.png",
                   title=f"Fig. 3: one step of the {p.name} gait on {math.degrees(p.slope):.1f}° (period "
                         f"{g.period:.3f} s; frames spaced along the slope)")
    ew.plot_phase_planes(g, out / "fig4_phase_planes.png", steps=a.steps,
                         title=f"Fig. 4: the {p.name} gait, {a.steps} steps from 5 % off the orbit")
    # the off-orbit walk's distance to the fixed point, step by step (its convergence)
    x_off = np.array(g.fixed_point)
    x_off[4] *= 1.05
    w = ew.simulate(p, steps=a.steps, x0=x_off, record=False)
    d0 = float(np.linalg.norm(x_off - g.fixed_point))
    dists = [float(np.linalg.norm(s.x_end - g.fixed_point)) for s in w.steps if s.ok]
    print(f"off-orbit start |x - x*| = {d0:.4f}; after each step: " + ", ".join(f"{d:.4f}" for d in dists))
    print(f"walk: {w.outcome['reason']}")
    gait = {**g.to_dict(), "off_orbit": {"x0": x_off.tolist(), "distance_per_step": [d0] + dists,
                                         "outcome": w.outcome}}
    tmp = out / ".gait.json.tmp"
    tmp.write_text(json.dumps(gait, indent=2))
    tmp.replace(out / "gait.json")                 # atomically: a reader never sees half a file
    for f in ("fig3_gait_frames.png", "fig4_phase_planes.png", "gait.json"):
        print(f"wrote {out / f}")
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0 if w.outcome["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
