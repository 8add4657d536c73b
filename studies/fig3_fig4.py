"""Fig. 3 (stick-figure frames of one step) and Fig. 4 (phase planes over 10 steps from
off-orbit initial conditions) of the nominal gait (paper Sec. II-D).

The periodic gait is found by Newton shooting from the model's ``initial_state``
(:func:`exuwalker.analysis.shooting.find_fixed_point`); Fig. 3 shows one step of it, Fig. 4 the walker started
5 % off the orbit (stance-leg rate theta1_dot x 1.05, as ``exuwalker render``) and its
convergence back to the cycle, with HS and KS of leg 1 and HS of leg 2 marked. Writes
``fig3_gait_frames.png``, ``fig4_phase_planes.png`` and ``gait.json`` into ``--out``
(default out/figs).

    python studies/fig3_fig4.py [MODEL] [--out DIR] [--steps 10] [--slope DEG]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from exuwalker import render
from exuwalker.analysis.shooting import find_fixed_point
from exuwalker.io import write_json
from exuwalker.walker.params import load_model
from exuwalker.exudyn.bodies import StepMap
from exuwalker.hybrid.stepmap import walk

ROOT = Path(__file__).resolve().parent.parent


def off_orbit(x_star, factor=1.05):
    """Initial conditions off the periodic orbit: the stance-leg rate scaled by ``factor``."""
    x = np.array(x_star, float)
    x[4] *= factor
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", default=str(ROOT / "models" / "nominal.yaml"))
    ap.add_argument("--out", default="out/figs")
    ap.add_argument("--steps", type=int, default=10, help="steps from the off-orbit state in Fig. 4")
    ap.add_argument("--slope", type=float, help="slope [deg] (overrides the model)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    p = load_model(a.model) if a.slope is None else load_model(a.model, slope_deg=a.slope)
    P = StepMap(p)
    g = find_fixed_point(P, p.x0)
    if not g.converged:
        print(f"no periodic gait: {g.reason}", file=sys.stderr)
        return 1
    lam = ", ".join(f"{abs(z):.4f}" for z in g.multipliers[:3])
    m = g.metrics
    print(f"{p.name} on {math.degrees(p.slope):.2f} deg: stable {g.stable}, |lambda| {lam}; period "
          f"{m['period']:.4f} s, step {m['step_length']:.4f} m, speed {m['speed']:.4f} m/s, "
          f"COT {m['cot']:.4f} (energy {m.get('cot_energy', float('nan')):.4f})")
    out = Path(a.out)
    one = walk(P, g.fixed_point, 1)
    f3 = render.gait_frames(p, one.trajectory, out / "fig3_gait_frames.png",
                            title=f"Fig. 3: one step of the {p.name} gait on {math.degrees(p.slope):.1f}° "
                                  f"(period {m['period']:.3f} s)")
    x_off = off_orbit(g.fixed_point)
    w = walk(P, x_off, a.steps)
    # Fig. 4 marks HS and KS of leg 1 and HS of leg 2 (as in the paper)
    events = [(t, lab) for t, lab in w.events if lab in ("HS1", "KS1", "HS2")]
    f4 = render.phase_planes(p, w.trajectory, events, out / "fig4_phase_planes.png",
                             title=f"Fig. 4: {len(w.completed)} steps from off-orbit initial conditions "
                                   f"(theta1_dot x 1.05), {p.name} gait")
    d0 = float(np.linalg.norm(x_off - g.fixed_point))
    dists = [float(np.linalg.norm(s.x_end - g.fixed_point)) for s in w.completed]
    print(f"off-orbit start |x - x*| = {d0:.4f}; after each step: " + ", ".join(f"{d:.4f}" for d in dists))
    print(f"walk: {w.outcome['reason']}")
    j = write_json(out / "gait.json", {**g.to_dict(slope_deg=math.degrees(p.slope)),
                                        "off_orbit": {"x0": x_off.tolist(), "distance_per_step": [d0] + dists,
                                                      "outcome": w.outcome}})
    for f in (f3, f4, j):
        print(f"wrote {f}")
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0 if w.outcome["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
