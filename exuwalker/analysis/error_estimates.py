"""Error estimates of a gait (docs/performance.md): the fixed point and the leading multiplier
from the same step map at a tighter integration tolerance (the ``finer`` capability), solved on
its own frozen step schedule."""
from __future__ import annotations

import dataclasses
from contextlib import contextmanager

import numpy as np

from ..hybrid.results import StepResult
from ..hybrid.stepmap import capability
from .jacobians import _iterate

__all__ = ["estimate_errors"]


def _freeze_through(P, to_inner, result):
    """``frozen_at`` of a map that wraps P: freezes P at to_inner(z) and yields result(r, z)
    (r: P's controlled step at to_inner(z)); None if P has no frozen_at."""
    inner = capability(P, "frozen_at")
    if inner is None:
        return None

    @contextmanager
    def freeze(z):
        with inner(to_inner(z)) as r:
            yield result(r, z)
    return freeze

class _Iterated:
    """P^k as a step map with P's ``finer`` (for the error estimates of period-k gaits)."""

    def __init__(self, P, k):
        self.P, self.k, self.p = P, k, getattr(P, "p", None)

    def __call__(self, x, record=False):
        xk, res = _iterate(self.P, x, self.k)
        return dataclasses.replace(res[-1], x_start=np.asarray(x, float), x_end=xk) if xk is not None else res[-1]

    def finer(self):
        Pf, factor = self.P.finer()
        return _Iterated(Pf, self.k), factor

    @property
    def frozen_at(self):
        return _freeze_through(self.P, lambda x: x, lambda r, x: self(x))

def estimate_errors(P, x, r: StepResult, J, eps: float = 1e-4) -> dict:
    """Error estimates of a gait found on step map P at x, against P's finer map.

    The finer map ``P.finer() -> (Pf, factor)`` gives the error of P as
    ``factor * |Pf - P|``. Where Pf has ``frozen_at``, its directional differences are taken
    on the schedule frozen at x (a smooth finer map).

    Parameters
    ----------
    P : callable
        The step map, with a ``finer`` capability.
    x : array_like
        The fixed point found on P (eq. 6 [rad, rad/s]).
    r : StepResult
        P(x).
    J : numpy.ndarray, shape (n, n)
        DP(x).
    eps : float, optional
        Relative step of the directional differences along the leading eigenvector (default
        1e-4; measured: 1e-3 is 60x too pessimistic with free caps, whose perturbed steps
        change their cap events; 3e-5..1e-4 agree).

    Returns
    -------
    dict
        ``step``: max ``|error|`` of P(x) [rad, rad/s];
        ``fixed_point``: max ``|x*_true - x*| = |(I - J)^-1 dP|`` [rad, rad/s], dP the map
        error at x;
        ``multipliers``: ``|d lambda|`` of the leading multiplier from first-order eigenvalue
        perturbation (see Notes).
        NaN where a finer step failed (then the verdict is "unknown"); a failed finer step at
        x also sets ``reason``.

    Notes
    -----
    The multiplier's error is ``w^H dJ v / w^H v`` with ``dJ v`` the directional difference
    of the map error along the (real, imaginary parts of the) leading eigenvector v (2-3
    extra finer steps), at the relative step ``eps``.
    """
    Pf, factor = P.finer()
    freeze = capability(Pf, "frozen_at")
    if freeze is None:
        return _estimate(P, Pf, factor, x, r, J, eps, Pf(x, record=False))
    with freeze(x) as rf:        # a smooth finer map for the directional differences
        return _estimate(P, Pf, factor, x, r, J, eps, rf)

def _estimate(P, Pf, factor, x, r, J, eps, rf):
    nan = float("nan")
    if not rf.ok:
        return {"step": nan, "fixed_point": nan, "multipliers": nan, "reason": f"finer step: {rf.reason}"}
    dP = factor * (rf.x_end - r.x_end)
    n = len(x)
    try:
        dx = np.linalg.solve(np.eye(n) - J, dP)
    except np.linalg.LinAlgError:
        dx = np.full(n, np.inf)
    lam, V = np.linalg.eig(J)
    k = int(np.argmax(np.abs(lam)))
    lam_t, W = np.linalg.eig(J.T)
    w = W[:, int(np.argmin(np.abs(lam_t - lam[k])))]
    v = V[:, k] / np.max(np.abs(V[:, k]))

    def dJ_along(u):
        """dJ u: directional difference of the map error along the real direction u."""
        xu = x + eps * u
        a, b = P(xu, record=False), Pf(xu, record=False)
        if not (a.ok and b.ok):
            return None
        return (factor * (b.x_end - a.x_end) - dP) / eps

    parts = [dJ_along(v.real)]
    if np.max(np.abs(v.imag)) > 1e-12:
        parts.append(dJ_along(v.imag))
    if any(p_ is None for p_ in parts):
        d_lam = nan
    else:
        dJv = parts[0] + (1j * parts[1] if len(parts) > 1 else 0.0)
        d_lam = float(abs(w @ dJv / (w @ v)))      # w^T J = lambda w^T (eig of J^T)
    return {"step": float(np.max(np.abs(dP))), "fixed_point": float(np.max(np.abs(dx))),
            "multipliers": d_lam}
