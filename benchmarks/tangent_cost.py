"""What a tangent (sensitivity) Jacobian of the step map would cost, from its pieces.

The multipliers' Jacobian is now 8 forward-difference walking steps (plus 1-2 for its
eigenpair check). A tangent integration would linearize every generalized-alpha time step
along the frozen schedule instead: per time step the solver's Newton matrix at the converged
state, the Jacobians of the right-hand side (in q and q_t) and of the constraints, an LU
factorization and a solve for the 8 directions (saltation at the events not counted). This
times Exudyn's calls on the first design's walker and the linear algebra, against one frozen
walking step measured in the same run, and prints the projected cost of the tangent Jacobian
in walking steps. Nothing here computes a sensitivity: it bounds the cost of building one.

    python benchmarks/tangent_cost.py [--json benchmarks/results/tangent_cost.json]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from exuwalker.io import write_json
from exuwalker.params import load_model
from exuwalker.study.worker import step_map

ROOT = Path(__file__).resolve().parents[1]


def _time_us(f, n=1000, repeats=5) -> float:
    """Mean time of f() [us] over n calls, the least of ``repeats`` runs (other load on the
    machine only adds)."""
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            f()
        best = min(best, (time.perf_counter() - t) / n)
    return 1e6 * best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results" / "tangent_cost.json")
    a = ap.parse_args(argv)
    m = load_model(ROOT / "models" / "nominal_stop.yaml")
    P = step_map(m)
    x = np.array(m.x0)
    with P.frozen_at(x):
        n_ts = sum(len(s) for s in P._frozen.values())
        step_ms = 1e-3 * _time_us(lambda: P(x, record=False), n=3, repeats=5)
    W = P.model
    mbs, sol, st = W.mbs, W.solver, W.settings
    c = dict(newton_jacobian=_time_us(lambda: sol.ComputeNewtonJacobian(mbs, st)),
             get_jacobian=_time_us(lambda: sol.GetSystemJacobian()),
             ode2_rhs_jacobian=_time_us(lambda: sol.ComputeJacobianODE2RHS(mbs, 1.0, 0.0, 1.0)),
             ae_jacobian=_time_us(lambda: sol.ComputeJacobianAE(mbs, 1.0, 0.0, 1.0)))
    n = sol.GetSystemJacobian().shape[0]
    A = np.eye(n) + 0.1 * np.random.default_rng(0).standard_normal((n, n))   # an LU costs the same for any n x n
    B = np.ones((n, 8))
    c["lu_factor"] = _time_us(lambda: sla.lu_factor(A, check_finite=False))
    lu = sla.lu_factor(A, check_finite=False)
    c["lu_solve_8"] = _time_us(lambda: sla.lu_solve(lu, B, check_finite=False))
    per_ts = c["newton_jacobian"] + c["get_jacobian"] + 2 * c["ode2_rhs_jacobian"] + c["ae_jacobian"] \
        + c["lu_factor"] + c["lu_solve_8"]
    tangent_steps = per_ts * n_ts / 1e3 / step_ms
    print(f"walking step on a frozen schedule (first design): {step_ms:.1f} ms, {n_ts} time steps")
    for k, v in c.items():
        print(f"  {k:18s} {v:6.1f} us")
    print(f"per time step (Newton matrix, 2 RHS Jacobians, constraint Jacobian, LU, 8 directions): {per_ts:.0f} us")
    print(f"tangent Jacobian: 1 walking step + {tangent_steps:.2f} walking steps of linearization "
          f"(finite differences: 8, and 1-2 for the eigenpair check); saltations not counted")
    write_json(a.json, dict(walking_step_ms=step_ms, time_steps=n_ts, newton_matrix_size=n, calls_us=c,
                            per_time_step_us=per_ts, tangent_extra_walking_steps=tangent_steps,
                            note="pieces only; no sensitivity is computed; saltation at events not counted"))
    print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
