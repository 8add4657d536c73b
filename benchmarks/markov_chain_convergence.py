"""The rough-terrain Markov chain against Monte Carlo on Garcia's simplest walker.

    python benchmarks/markov_chain_convergence.py [--out benchmarks/results/markov_chain_convergence.json]

exuwalker.reference.classical.SimplestWalker (gamma 0.009, L = g = M = 1, RK4 step 0.01) at
sigma = 3e-4: Monte Carlo (exuwalker.analysis.rough_terrain.mfpt_monte_carlo, 2000 walks,
seed 0) and mfpt_markov_chain on grids along theta1 - theta2, theta1 + theta2 (normalized)
and theta1_dot through x*, theta2_dot completed by the heel-strike relation of this walker
(theta2_dot = cos(theta1 - theta2) theta1_dot after every heel strike), of growing resolution:
how far the chain is from Monte Carlo, and how fast it approaches it. Wall times are of this
run (not comparable across machines or loads).
"""
import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.analysis.rough_terrain import RoughTerrainOptions, mfpt_markov_chain, mfpt_monte_carlo  # noqa: E402
from exuwalker.io import write_json  # noqa: E402
from exuwalker.reference.classical import SimplestWalker  # noqa: E402

SIGMA = 3e-4
GRIDS = [  # (resolution, ranges, stretch)
    ((21, 11, 21), (0.08, 0.008, 0.06), 0.0),
    ((21, 15, 21), (0.35, 0.15, 0.15), 3.0),
    ((41, 21, 41), (0.35, 0.15, 0.15), 3.0),
]


def complete(x):
    x = x.copy()
    x[6] = math.cos(x[0] - x[2]) * x[4]
    return x


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "markov_chain_convergence.json"))
    a = ap.parse_args()
    W = SimplestWalker(step_size=0.01)
    th, thd = 0.2003, -0.1998
    xs = W.fixed_point([th + W.slope, 0, -th + W.slope, 0, thd, 0, thd * math.cos(2 * th), 0])
    V = np.zeros((3, 8))
    V[0, [0, 2]] = (1, -1)
    V[1, [0, 2]] = (1, 1)
    V[2, 4] = 1
    V /= np.linalg.norm(V, axis=1)[:, None]
    t0 = time.perf_counter()
    mc = mfpt_monte_carlo(W, xs, RoughTerrainOptions(sigma=SIGMA, n_walks=2000, max_steps=5000))
    res = {"sigma": SIGMA, "walker": "SimplestWalker(step_size=0.01)",
           "monte_carlo": {**{k: v for k, v in mc.to_dict().items() if k != "detail"},
                           "wall_s": time.perf_counter() - t0}, "chains": []}
    print(f"Monte Carlo: {mc.mean:.2f} +- {mc.stderr:.2f}", flush=True)
    for n, R, c in GRIDS:
        t0 = time.perf_counter()
        r = mfpt_markov_chain(W, xs, SIGMA, ("theta1-theta2", "theta1+theta2", "theta1_dot"), [(-q, q) for q in R],
                              n, n_terrain=30, complete=complete, directions=V, stretch=c)
        res["chains"].append({"mean": r.mean, **r.detail, "wall_s": time.perf_counter() - t0})
        print(f"chain {n} ranges {R} stretch {c}: {r.mean:.2f} (metastable {r.detail['metastable_mean']:.2f}, "
              f"{r.detail['nodes_walked']} nodes walked, ends by leaving the grid "
              f"{r.detail['ends_by_leaving_grid']:.3f})", flush=True)
        write_json(a.out, res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
