"""The plastic (rigid, perfectly inelastic) impact with one-sided contacts: heel strike.

Impulse balance and the post-impact constraints (paper Sec. II-B):

    M (v+ - v-) = -J^T Lambda,   J v+ = 0,

solved as the KKT system [M J^T; J 0] [v+; Lambda] = [M v-; 0] (Lambda has the sign of
Exudyn's Lagrange multipliers: the generalized impulse is -J^T Lambda). J holds the rows that always
take part (joints, the new stance foot) and a subset of one-sided rows (the trailing foot, and
kneecaps acting as rigid stops): a one-sided row may stay only if its impulse pushes, and one
that is left out must not be violated by v+. The largest consistent subset is taken (all
subsets of equal size in a fixed order). No consistent subset, or a singular system for every
subset, is an :class:`ImpactError`, never a silent fallback.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["OneSided", "ImpactResult", "ImpactError", "kkt_solve", "plastic_impact"]


class ImpactError(Exception):
    """No consistent impulse exists (message says why)."""


@dataclass(frozen=True, eq=False)
class OneSided:
    """One-sided rows J (k x n) named ``name``: kept if ``admissible(impulse_rows)``, released
    if ``separating(J @ v_plus)`` holds."""
    name: str
    J: np.ndarray
    admissible: Callable[[np.ndarray], bool]
    separating: Callable[[np.ndarray], bool]


@dataclass
class ImpactResult:
    """v_plus (n,), the kept one-sided rows' names, the impulses Lambda (all kept rows, in the
    order base rows, then kept one-sided rows) and ``impulses`` per kept one-sided name."""
    v_plus: np.ndarray
    kept: tuple
    Lambda: np.ndarray
    impulses: dict = field(default_factory=dict)


def kkt_solve(M, J, rhs, rhs_constraints=None):
    """Solve [M J^T; J 0] [v; Lambda] = [rhs; rhs_constraints (default 0)]; None if singular
    or not finite."""
    n, k = M.shape[0], J.shape[0]
    A = np.zeros((n + k, n + k))
    A[:n, :n] = M
    A[:n, n:] = J.T
    A[n:, :n] = J
    b = np.concatenate([rhs, np.zeros(k) if rhs_constraints is None else rhs_constraints])
    try:
        sol = np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(sol)):
        return None
    return sol[:n], sol[n:]


def plastic_impact(M, v_minus, J_base, one_sided=()) -> ImpactResult:
    """Plastic impact of a system with mass matrix M and pre-impact velocities v_minus: the
    rows J_base always hold after the impact, each :class:`OneSided` row set if consistent."""
    M = np.asarray(M, float)
    v_minus = np.asarray(v_minus, float)
    J_base = np.atleast_2d(np.asarray(J_base, float))
    rhs = M @ v_minus
    nb = J_base.shape[0]
    n_singular = 0
    for r in range(len(one_sided), -1, -1):
        for subset in itertools.combinations(one_sided, r):
            J = np.vstack([J_base] + [o.J for o in subset])
            sol = kkt_solve(M, J, rhs)
            if sol is None:
                n_singular += 1
                continue
            vp, Lam = sol
            k, imp, ok = nb, {}, True
            for o in subset:
                rows = o.J.shape[0]
                imp[o.name] = Lam[k:k + rows]
                k += rows
                ok = ok and bool(o.admissible(imp[o.name]))
            for o in one_sided:
                if all(o is not k_ for k_ in subset):
                    ok = ok and bool(o.separating(o.J @ vp))
            if ok:
                return ImpactResult(vp, tuple(o.name for o in subset), Lam, imp)
    n_sub = 2 ** len(one_sided)
    if n_singular == n_sub:
        raise ImpactError("singular impact system (every contact subset)")
    raise ImpactError(f"no consistent heel-strike impulse ({n_sub - n_singular} contact subsets "
                      f"solved, {n_singular} singular)")
