"""Cost of a basin slice and of rough-terrain walks of the nominal walker (issue 33).

    python benchmarks/basin_nominal.py [--resolution 41] [--workers 2] [--walks 200] [--sigma 0.001]
        [--out benchmarks/results/basin_nominal.json] [--png benchmarks/results/basin_nominal.png]

The basin slice (exuwalker.analysis.basin) of models/nominal.yaml over (theta1_dot,
theta2_dot) +-0.5 rad/s about the fixed point, cells in rows on a process pool of --workers
(the CLI's PoolExecutor), early exit on failure and on convergence (1e-4, 50 steps); then
--walks rough-terrain walks (exuwalker.analysis.rough_terrain, cap 200 heel strikes) at
--sigma [m]. Wall times, cells per second, steps walked; where --resolution is below 41 the
41 x 41 time is extrapolated by the cell count (cells differ in cost: early failures are cheap,
converging cells walk ~10-50 steps; the extrapolation assumes the same mix). The load average
is recorded: on a shared machine the wall times scale with it; the CPU time per step of the
map (measured in this process) times the steps walked gives the time on idle cores.
"""
import argparse
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

from exuwalker.analysis.basin import BasinOptions, FactoryStepMap, basin_slice, save_basin_figure  # noqa: E402
from exuwalker.analysis.robustness import MapFactory  # noqa: E402
from exuwalker.analysis.rough_terrain import RoughTerrainOptions, mfpt_monte_carlo  # noqa: E402
from exuwalker.analysis.shooting import find_fixed_point  # noqa: E402
from exuwalker.exudyn import make_step_map  # noqa: E402
from exuwalker.io import write_json  # noqa: E402
from exuwalker.walker.params import load_model  # noqa: E402


def cpu_per_step(P, x, n=5):
    """CPU seconds per step of P walking n steps from x in this process (the machine's load
    does not enter, unlike the wall times)."""
    t = time.process_time()
    for _ in range(n):
        x = P(x, record=False).x_end
    return (time.process_time() - t) / n


def pool_map(workers):
    if workers <= 1:
        return map, None
    from exuwalker.study.executors import PoolExecutor
    from exuwalker.study.robustness import executor_map
    ex = PoolExecutor(workers)
    return executor_map(ex), ex


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=str(ROOT / "models" / "nominal.yaml"))
    ap.add_argument("--resolution", type=int, default=41)
    ap.add_argument("--span", type=float, default=0.5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--walks", type=int, default=200)
    ap.add_argument("--sigma", type=float, default=0.001)
    ap.add_argument("--max-steps", type=int, default=200)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "basin_nominal.json"))
    ap.add_argument("--png", default=str(ROOT / "benchmarks" / "results" / "basin_nominal.png"))
    a = ap.parse_args()
    p = load_model(a.model)
    t0 = time.perf_counter()
    P = make_step_map(p)
    g = find_fixed_point(P, p.x0)
    assert g.converged, g.reason
    res = {"model": Path(a.model).name, "fixed_point": g.fixed_point.tolist(), "stability": g.stability,
           "gait_s": time.perf_counter() - t0, "workers": a.workers, "cpus": os.cpu_count(),
           "load_average_at_start": os.getloadavg(), "cpu_s_per_step": cpu_per_step(P, g.fixed_point)}
    P = FactoryStepMap(MapFactory(make_step_map, (p,)))
    map_, ex = pool_map(a.workers)
    try:
        n = a.resolution
        o = BasinOptions(coords=("theta1_dot", "theta2_dot"), ranges=((-a.span, a.span),) * 2, resolution=(n, n))
        t0 = time.perf_counter()
        b = basin_slice(P, g.fixed_point, o, map=map_)
        wall = time.perf_counter() - t0
        res["basin"] = {**b.to_dict(), "wall_s": wall, "cells": n * n, "steps_walked": int(b.steps.sum()),
                        "s_per_cell": wall / (n * n),
                        "extrapolated_41x41_s": wall * 41 * 41 / (n * n),
                        # the same mix of cells on two otherwise idle cores: CPU per step x steps / 2
                        "estimated_41x41_idle_2_cores_s": res["cpu_s_per_step"] * b.steps.sum() * 41 * 41 / (n * n) / 2}
        print(f"basin {n}x{n}: {wall:.1f} s on {a.workers} workers, converged {b.converged_fraction:.3f}, "
              f"{b.counts()}, {int(b.steps.sum())} steps; 41x41 extrapolated {wall * 41 * 41 / (n * n):.0f} s",
              flush=True)
        save_basin_figure(b, a.png, title=f"{p.name}: basin slice, {100 * b.converged_fraction:.1f} % converge")
        write_json(a.out, res)
        if a.walks:
            t0 = time.perf_counter()
            r = mfpt_monte_carlo(P, g.fixed_point, RoughTerrainOptions(sigma=a.sigma, n_walks=a.walks,
                                                                       max_steps=a.max_steps), map=map_)
            wall = time.perf_counter() - t0
            steps = sum(r.detail["steps"]) + r.n_walks - r.censored
            res["rough_terrain"] = {**r.to_dict(), "wall_s": wall, "steps_walked": steps,
                                    "s_per_step": wall / max(steps, 1)}
            print(f"rough terrain sigma {a.sigma} m: MFPT {r.mean:.1f} +- {r.stderr:.1f} ({r.censored} censored "
                  f"at {a.max_steps}), {r.failures}; {wall:.1f} s for {steps} steps", flush=True)
    finally:
        if ex is not None:
            ex.close()
    res["load_average_at_end"] = os.getloadavg()
    write_json(a.out, res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
