"""Jacobians of a step map and their eigenvalues, the Floquet multipliers (paper Sec. II-D):
finite differences of P^k (forward or central), the step map's tangent where it has one, the
residual of the leading eigenpair that tells a sound Jacobian from a spoilt one, and the
checked Jacobian that retries with a smaller difference step."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..hybrid.stepmap import capability

__all__ = ["jacobian", "tangent_jacobian", "eigenpair_residual", "checked_jacobian", "multipliers",
           "EIGENPAIR_TOL"]

#: where a perturbed step of the multipliers' Jacobian fails (the gait clears a constraint by
#: less than the perturbation moves it: seen within 0.02 deg of a scuffing end, 53 um of
#: clearance), the Jacobian is computed once more with the difference step times this, if
#: that stays at or above MIN_STABILITY_EPS (the frozen map's ~1e-10 jumps over 1e-6 give
#: ~1e-4 in the multipliers)
SMALLER_STABILITY_EPS = 0.1
MIN_STABILITY_EPS = 1e-6

#: largest residual of the multipliers' leading eigenpair (:func:`eigenpair_residual`) that
#: passes: sound Jacobians measured at 5e-6..1e-3 (first design at -1.5, -2.6, -3.3 deg, the
#: free-cap nominal at -1, -2.6, -5 deg; differences 1e-5 and 1e-6), a spoilt one at 1.05
#: (first design with M = 3.15 kg at -3.5 deg: 0.72 for a leading multiplier of 1.20)
EIGENPAIR_TOL = 0.02


def _iterate(P, x, k, record=False):
    """P^k(x): returns (x_k, list of StepResults) or (None, results) on failure."""
    results = []
    for _ in range(k):
        r = P(x, record=record)
        results.append(r)
        if not r.ok:
            return None, results
        x = r.x_end
    return x, results

def jacobian(P, x, k=1, eps=1e-7, central=False, fx=None, failures=None):
    """Finite-difference Jacobian of P^k at x.

    Parameters
    ----------
    P : callable
        The step map, ``P(x, record=False) -> StepResult``.
    x : numpy.ndarray
        The section state (eq. 6 [rad, rad/s]).
    k : int, optional
        Steps per period.
    eps : float, optional
        Relative difference step (times ``max(1, |x_j|)``).
    central : bool, optional
        Central differences (2n steps) instead of forward ones (n steps).
    fx : numpy.ndarray, optional
        P^k(x) if already computed (forward differences).
    failures : list, optional
        The StepResult of a perturbed step that fails is appended to it.

    Returns
    -------
    numpy.ndarray or None
        The (n, n) Jacobian (8 x 8); None if a perturbed step fails.
    """
    n = len(x)
    J = np.empty((n, n))

    def failed(res):
        if failures is not None:
            failures.append(res[-1])
        return None
    if fx is None and not central:
        fx, res = _iterate(P, x, k)
        if fx is None:
            return failed(res)
    for j in range(n):
        dx = eps * max(1.0, abs(x[j]))
        xp = x.copy()
        xp[j] += dx
        fp, res = _iterate(P, xp, k)
        if fp is None:
            return failed(res)
        if central:
            xm = x.copy()
            xm[j] -= dx
            fm, res = _iterate(P, xm, k)
            if fm is None:
                return failed(res)
            J[:, j] = (fp - fm) / (2 * dx)
        else:
            J[:, j] = (fp - fx) / dx
    return J

def tangent_jacobian(P, x, k=1, eps=1e-7, fx=None, failures=None):
    """DP^k at x from the step map's tangent where it has one, else by forward differences.

    The tangent (``P.tangent_jacobian``: one walking step with its linearization,
    :mod:`exuwalker.exudyn.tangent`) is used where the map has one and k = 1 (call it on a
    frozen schedule); else, and where the step takes a path the tangent does not cover, the
    forward-difference :func:`jacobian`.

    Parameters
    ----------
    P : callable
        The step map, optionally with the ``tangent_jacobian`` capability.
    x : numpy.ndarray
        The section state (eq. 6 [rad, rad/s]).
    k : int, optional
        Steps per period.
    eps : float, optional
        Relative difference step of the forward differences.
    fx : numpy.ndarray, optional
        P^k(x) if already computed.
    failures : list, optional
        A failing StepResult is appended to it.

    Returns
    -------
    numpy.ndarray or None
        DP^k(x); None if the step or a perturbed step fails (appended to ``failures``).
    """
    tj = capability(P, "tangent_jacobian")
    if tj is not None and k == 1:
        r, DP, _ = tj(x)
        if DP is not None:
            return DP
        if r is not None and not r.ok:
            if failures is not None:
                failures.append(r)
            return None
    return jacobian(P, x, k, eps=eps, fx=fx, failures=failures)

def eigenpair_residual(P, x, k, J, fx, eps) -> Optional[float]:
    """The residual of the Jacobian's leading eigenpair against the step map.

    ``|P^k'(x) u - lambda u|`` for the leading eigenpair (lambda, u, ``|u| = 1``) of the
    Jacobian J, with ``P^k'(x) u`` by a forward difference along u (its real and imaginary
    parts: 1 or 2 steps) from fx = P^k(x), step ``eps * max(1, |x|_inf)``. A Jacobian column
    spoilt by a jump of the frozen map (seen: a ~1e-4 jump within a 1e-5 perturbation, the
    leading multiplier 0.72 instead of 1.2) leaves a residual of order 1; a sound one, the
    differencing error (~1e-3).

    Parameters
    ----------
    P : callable
        The step map.
    x : numpy.ndarray
        The section state (eq. 6 [rad, rad/s]).
    k : int
        Steps per period.
    J : numpy.ndarray
        The Jacobian of P^k at x.
    fx : numpy.ndarray
        P^k(x).
    eps : float
        Relative difference step.

    Returns
    -------
    float or None
        The residual (2-norm); None if a step fails.
    """
    lam, V = np.linalg.eig(J)
    i = int(np.argmax(np.abs(lam)))
    u = V[:, i] / np.linalg.norm(V[:, i])
    h = eps * max(1.0, float(np.max(np.abs(x))))
    Pu = np.zeros(len(x), complex)
    for part, unit in ((u.real, 1.0), (u.imag, 1j)):
        if np.linalg.norm(part) < 1e-12:
            continue
        fp, _ = _iterate(P, np.asarray(x, float) + h * part, k)
        if fp is None:
            return None
        Pu += unit * (fp - fx) / h
    return float(np.linalg.norm(Pu - lam[i] * u))

def checked_jacobian(P, x, k, fx, eps, central=False, first=None, tangent=False):
    """The multipliers' finite-difference Jacobian of P^k at x with its leading eigenpair checked.

    The check is :func:`eigenpair_residual` <= ``EIGENPAIR_TOL``; the Jacobian is computed at
    ``eps``, else at ``eps * SMALLER_STABILITY_EPS`` (if at least ``MIN_STABILITY_EPS``).

    Parameters
    ----------
    P : callable
        The step map.
    x : numpy.ndarray
        The section state (eq. 6 [rad, rad/s]).
    k : int
        Steps per period.
    fx : numpy.ndarray
        P^k(x).
    eps : float
        Relative difference step.
    central : bool, optional
        Central differences instead of forward ones.
    first : numpy.ndarray, optional
        A Jacobian already computed at ``eps``.
    tangent : bool, optional
        The first Jacobian from the step map's tangent (:func:`tangent_jacobian`), the
        smaller-step retry by forward differences.

    Returns
    -------
    J : numpy.ndarray or None
        The checked Jacobian, or None.
    note : str
        Says when the smaller step was needed and why (else empty).
    reason : str
        Why stability is unknown where J is None (else empty).
    """
    tried, fails = [], []
    for e in (eps, eps * SMALLER_STABILITY_EPS):
        if e != eps and e < MIN_STABILITY_EPS:
            break
        if first is not None and e == eps:
            J = first
        elif tangent and e == eps:
            J = tangent_jacobian(P, x, k, eps=e, fx=fx, failures=fails)
        else:
            J = jacobian(P, x, k, eps=e, central=central, fx=None if central else fx, failures=fails)
        if J is None:
            f = fails[-1] if fails else None
            tried.append(("a perturbed step failed" + (f" ({f.failure}: {f.reason})" if f else "")))
            continue
        res = eigenpair_residual(P, x, k, J, fx, e)
        if res is not None and res <= EIGENPAIR_TOL:
            note = "" if e == eps else f"multipliers with the difference step {e:g} (at {eps:g}: {tried[-1]})"
            return J, note, ""
        tried.append("a step along the leading eigenvector failed" if res is None
                     else f"the leading eigenpair is inconsistent (residual {res:.2g} > {EIGENPAIR_TOL:g})")
    return None, "", "stability unknown: " + tried[-1] + (f" (at {eps:g}: {tried[0]})" if len(tried) > 1 else "")

def multipliers(J) -> np.ndarray:
    """Eigenvalues of the step map's Jacobian, sorted by decreasing modulus.

    Parameters
    ----------
    J : array_like, shape (n, n)
        The Jacobian ``DP^k(x*)`` of the step map at the fixed point.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The multipliers (complex), largest modulus first.
    """
    lam = np.linalg.eigvals(J)
    return lam[np.argsort(-np.abs(lam))]
