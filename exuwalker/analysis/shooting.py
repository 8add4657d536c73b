"""Periodic gaits on any step map (paper Sec. II-D, eqs. 6-7).

Poincare section: just after heel strike, legs relabelled so that leg 1 is the new stance leg;
the section state is x of eq. (6) [1]_. A period-one gait is a fixed point ``x* = P(x*)``, found by
Newton shooting on ``F(x) = P(x) - x`` with a finite-difference Jacobian (then Broyden updates);
its stability follows from the eigenvalues (Floquet multipliers) of ``DP(x*)``: stable iff every
non-trivial ``|lambda| < 1`` (the trivial ones, ~0, come from the impact constraints on the
post-impact state). Period-k gaits use P^k.

A step map is any callable ``P(x, record=False) -> StepResult``; this module never knows what
a thigh is. Continuation is :mod:`exuwalker.analysis.continuation`.

References
----------
.. [1] *Modeling, Validation, and Design Investigation of a Passive Biped Walker with Knees
   and Biomimetic Feet*, Sec. II-D, eqs. (6)-(7).
"""
from __future__ import annotations

import dataclasses
import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from ..hybrid.stepmap import capability
from ..hybrid.results import StepResult, _plain
from .metrics import gait_metrics

__all__ = ["GaitResult", "ShootingOptions", "find_fixed_point", "multipliers", "estimate_errors",
           "find_period_two"]


@dataclass
class GaitResult:
    """A periodic gait (or why none was found).

    The result of :func:`find_fixed_point` (and :func:`shoot`, :func:`find_period_two`): the
    fixed point ``x*`` of P^k, its multipliers and stability verdict, the gait's metrics and,
    when no gait was found, the reason.

    Attributes
    ----------
    converged : bool
        Newton converged to a fixed point of P^k.
    fixed_point : numpy.ndarray or None
        ``x*`` (eq. 6: theta1, psi1, theta2, psi2 [rad], their rates [rad/s]).
    multipliers : numpy.ndarray or None
        Eigenvalues of DP^k(x*), sorted by modulus (largest first).
    stable : bool or None
        All ``|lambda| < 1``; None when unknown or uncertain (see ``stability``).
    stability : str
        ``stable``, ``unstable``, ``uncertain`` (max ``|lambda|`` within its estimated error
        of 1), ``unknown`` (multipliers not computed) or ``no_gait``.
    metrics : dict
        Gait metrics (:func:`gait_metrics`): period [s], step_length [m], speed [m/s], cot,
        clearance, friction need, ...
    error_estimate : dict or None
        Estimated errors of the step map, the fixed point and the leading multiplier.
    residual : float
        ``|P^k(x*) - x*|`` (2-norm, rad and rad/s).
    iterations : int
        Newton iterations.
    reason : str
        Why no gait was found (empty on success).
    period_k : int
        Steps per period.
    step : StepResult or None
        The step from ``x*`` (its events, and its trajectory when recorded).
    jacobian : numpy.ndarray or None
        ``DP^k(x*)``.
    model : WalkerParams or None
        The model of the gait (set by :func:`exuwalker.find_gait`).
    """
    converged: bool
    fixed_point: Optional[np.ndarray] = None
    multipliers: Optional[np.ndarray] = None
    stable: Optional[bool] = None
    residual: float = float("nan")
    iterations: int = 0
    reason: str = ""
    period_k: int = 1
    metrics: dict = field(default_factory=dict)
    step: Optional[StepResult] = None
    jacobian: Optional[np.ndarray] = None
    error_estimate: Optional[dict] = None
    stability: str = "no_gait"
    model: Optional[object] = field(default=None, repr=False, compare=False)

    @property
    def period(self) -> float:
        """Step period [s] (NaN without a gait)."""
        return self.metrics.get("period", float("nan"))

    @property
    def step_length(self) -> float:
        """Step length along the slope [m] (NaN without a gait)."""
        return self.metrics.get("step_length", float("nan"))

    @property
    def speed(self) -> float:
        """Mean walking speed along the slope [m/s] (NaN without a gait)."""
        return self.metrics.get("speed", float("nan"))

    @property
    def cot(self) -> float:
        """Cost of transport of the passive gait, ``sin|slope|`` (NaN without a gait)."""
        return self.metrics.get("cot", float("nan"))

    def judge(self):
        """Set ``stability`` and ``stable`` of a converged gait from its multipliers.

        ``stability`` becomes "stable", "unstable", "uncertain" (max ``|lambda|`` within its
        error estimate ``error_estimate["multipliers"]`` of 1) or "unknown" (no multipliers, or
        a non-finite error estimate); ``stable`` becomes True, False, or None unless stable or
        unstable. A gait that was not found keeps ``stability`` "no_gait".
        """
        if self.multipliers is None:
            self.stability, self.stable = "unknown", None
            return
        lam = self.max_multiplier
        err = (self.error_estimate or {}).get("multipliers")
        if err is not None and not math.isfinite(err):
            self.stability, self.stable = "unknown", None
        elif err is not None and abs(lam - 1.0) <= err:
            self.stability, self.stable = "uncertain", None
        else:
            self.stable = bool(lam < 1.0)
            self.stability = "stable" if self.stable else "unstable"

    @property
    def max_multiplier(self) -> float:
        """Largest modulus of the multipliers, max ``|lambda|`` (NaN without multipliers)."""
        return float(np.max(np.abs(self.multipliers))) if self.multipliers is not None else float("nan")

    def to_dict(self, slope_deg=None) -> dict:
        """The gait as plain JSON values.

        Parameters
        ----------
        slope_deg : float or None, optional
            Slope [deg] written as ``slope_deg``; None: the model's slope (None without a
            model).

        Returns
        -------
        dict
            Keys converged, stable, stability, error_estimate, fixed_point, multipliers
            (``[re, im]`` pairs), max_abs_multiplier, period [s], step_length [m], speed [m/s],
            cot, slope_deg [deg], reason, residual, iterations, period_k, metrics and the events
            of the step from ``x*``.
        """
        if slope_deg is None and self.model is not None:
            slope_deg = math.degrees(self.model.slope)
        m = self.metrics
        d = {"converged": self.converged, "stable": self.stable, "stability": self.stability,
             "error_estimate": None if self.error_estimate is None else
             {k: _plain(v) for k, v in self.error_estimate.items()},
             "fixed_point": _plain(self.fixed_point),
             "multipliers": None if self.multipliers is None else
             [[float(z.real), float(z.imag)] for z in self.multipliers],
             "max_abs_multiplier": _plain(self.max_multiplier),
             "period": m.get("period"), "step_length": m.get("step_length"), "speed": m.get("speed"),
             "cot": m.get("cot"), "slope_deg": slope_deg, "reason": self.reason,
             "residual": _plain(self.residual), "iterations": self.iterations, "period_k": self.period_k,
             "metrics": {k: _plain(v) for k, v in m.items()},
             "events": [e.to_dict() for e in self.step.events] if self.step is not None else []}
        return d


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


#: stage one of a frozen-schedule solve stops at this multiple of ``tol``: the fixed point moves
#: by the integration error (~1e-5 for the walkers at their default tolerance) when the
#: schedule chosen at it replaces the guess's, so stage two redoes any closer convergence,
#: from its tangent Jacobian. At 1000 (1e-4 with the studies' tol 1e-7) instead of 100, 10
#: tasks of the first design's Fig. 7 study took 0.92 of the walking steps for the same
#: windows and types (2026-12-21)
FIRST_STAGE_TOL_FACTOR = 1000.0

#: a stability Jacobian computed at stage two's start is reused for the multipliers when
#: Newton moved x by at most this (relative to max(1, |x|)); beyond, it is computed again
STABILITY_REUSE_STEP = 1e-4


#: a Newton solve recomputes a Jacobian that stopped giving descent at most this often: a
#: fresh Jacobian whose step then stalls again marks a guess outside Newton's reach, not a
#: stale estimate (measured on the default Fig. 7 study's tasks, 2026-12-20: no converging
#: solve recomputed it twice; failing ones up to 6 times, 8 walking steps each, the
#: low-damping values' gaits at ~2500 time steps per walking step)
MAX_JACOBIAN_REFRESHES = 1
#: and, for period-one gaits, never after a line search in which a trial step failed (the
#: step map's failure rules: the Newton direction runs into a constraint), only after one
#: whose steps all succeeded without descent (a stale warm-start or Broyden Jacobian).
#: Measured on 34 tasks of the first design's Fig. 7 study (the l_a, l_bx, k and c sweeps,
#: 2026-12-21): 10 period-one solves reached a gait after a refresh, none of them with a
#: failed trial step; 131 refreshes after failed trial steps (scuffing, knee collapse, a foot
#: below the ground, fall) led to no gait and took 13 % of the tasks' time. A period-two
#: solve keeps the refresh: Garcia's period-two gait past its period doubling is found only
#: after one (tests/test_boundaries_walker.py)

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


@dataclass(frozen=True)
class ShootingOptions:
    """Options of a Newton shooting solve for P^k(x) = x (:func:`find_fixed_point`, :func:`shoot`).

    A frozen dataclass: derive variants with :func:`dataclasses.replace`, or pass the fields
    as keyword overrides to :func:`find_fixed_point`.

    Attributes
    ----------
    k : int
        Steps per period (1: a period-one gait).
    tol : float
        Convergence: ``|P^k(x) - x| < tol`` (2-norm of the section state, rad and rad/s).
    max_iter : int
        Newton iterations at most.
    eps : float
        Relative finite-difference step of Newton's Jacobian.
    stability : {"central", "forward", "tangent", False}
        How the multipliers' Jacobian is computed (True means "central"; False: no
        multipliers); see :func:`shoot`.
    stability_eps : float
        Relative finite-difference step of the multipliers' Jacobian.
    record : bool
        Record the final step's trajectory (metrics with forces).
    error_estimate : bool
        Estimate the errors of the fixed point and the leading multiplier (maps with ``finer``).
    stall_tol : float or None
        A Newton iteration that stops decreasing ``|P(x) - x|`` below it counts as converged
        (the map's noise floor); None: only ``tol`` counts.
    """
    k: int = 1
    tol: float = 1e-9
    max_iter: int = 25
    eps: float = 1e-7
    stability: Union[str, bool] = "central"
    stability_eps: float = 1e-5
    record: bool = True
    error_estimate: bool = True
    stall_tol: Optional[float] = None


def find_fixed_point(P, x0, options: Optional[ShootingOptions] = None, *, jacobian0=None,
                     predictor: bool = False, **overrides) -> GaitResult:
    """Newton shooting for P^k(x) = x, on a frozen step schedule where the map has one.

    On an error-controlled step map (one with ``frozen_at(x)``, whose step schedule depends on
    x and would make it jump where a step is just accepted or rejected), the solve runs on a
    frozen step schedule in two stages (see Notes); on any other map it is one :func:`shoot`.

    Parameters
    ----------
    P : callable
        The step map, ``P(x, record=False) -> StepResult``, with optional capabilities
        (``frozen_at``, ``tangent_jacobian``, ``finer``: :mod:`exuwalker.hybrid.stepmap`).
    x0 : array_like
        Initial guess of the section state (eq. 6: theta1, psi1, theta2, psi2 [rad], their
        rates [rad/s]).
    options : ShootingOptions, optional
        The solve's options (default ``ShootingOptions()``).
    jacobian0 : numpy.ndarray, optional
        A warm-start Jacobian of P^k (recomputed when it stops giving descent).
    predictor : bool, optional
        With ``stability=False``: stage one only, a guess for a later solve (a continuation
        substep), not a gait to report: its residual is below ``FIRST_STAGE_TOL_FACTOR * tol``
        on the schedule chosen at x0.
    **overrides
        Replace fields of ``options``, e.g. ``tol=1e-7``.

    Returns
    -------
    GaitResult
        The gait, or ``converged=False`` and the reason (a failing step never raises).

    Raises
    ------
    ValueError
        ``predictor=True`` with ``stability`` other than False.

    Notes
    -----
    The two stages on a frozen schedule: first the one chosen at x0 (converged to
    ``FIRST_STAGE_TOL_FACTOR * tol`` only), then the one chosen at the found point, to
    ``tol``, from which the final fixed point, multipliers and error estimates are computed.
    With ``stability="forward"`` stage two starts from the forward-difference Jacobian at its
    start point (the multipliers' own, reused if Newton moves x by at most
    ``STABILITY_REUSE_STEP``): stage one's Broyden estimate took ~3 iterations there, this one
    takes one. ``stability="tangent"`` does the same with the tangent Jacobian.
    """
    o = dataclasses.replace(options or ShootingOptions(), **overrides)
    k, stability = o.k, o.stability
    if predictor and stability is not False:
        raise ValueError("find_fixed_point: predictor=True is a solve without multipliers (stability=False)")
    freeze = capability(P, "frozen_at")
    if freeze is None:
        return shoot(P, x0, o, jacobian0=jacobian0)
    x0 = np.asarray(x0, float)
    # stage one: to FIRST_STAGE_TOL_FACTOR * tol, without multipliers, record or error estimate
    o1 = dataclasses.replace(o, tol=FIRST_STAGE_TOL_FACTOR * o.tol, stability=False, record=False,
                             error_estimate=False)

    # with the tangent, each stage's controlled step (the one recording its schedule) carries
    # the tangent along where a Jacobian is wanted there: stage one's Newton Jacobian without a
    # warm start, stage two's multipliers
    use_tangent = stability == "tangent" and k == 1 and capability(P, "tangent_jacobian") is not None

    def frozen(x, want):
        return freeze(x, tangent=True) if use_tangent and want else freeze(x)

    def stage_two(x, J, r):
        return shoot(P, x, o, jacobian0=J, first=r if k == 1 else None,
                     stability_first=stability in ("forward", "tangent"), newton_tangent=use_tangent)
    with frozen(x0, jacobian0 is None) as r0:
        J0 = jacobian0 if jacobian0 is not None else r0.info.get("tangent_jacobian")
        g = shoot(P, x0, o1, jacobian0=J0, first=r0 if k == 1 else None, newton_tangent=use_tangent)
        if g.converged and np.array_equal(g.fixed_point, x0) and not predictor:
            return stage_two(x0, g.jacobian, r0)   # no iteration: x0's schedule is the found point's
    if not g.converged or predictor:
        return g
    with frozen(g.fixed_point, True) as r1:
        return stage_two(g.fixed_point, g.jacobian, r1)


def shoot(P, x0, options: ShootingOptions = ShootingOptions(), *, jacobian0=None, first=None,
          stability_first: bool = False, newton_tangent: Optional[bool] = None) -> GaitResult:
    """Newton shooting for P^k(x) = x from the guess x0, on the step map as it is.

    The Jacobian is computed by finite differences at the start (or taken from
    ``jacobian0``), updated by Broyden's rank-one formula, and recomputed when it stops giving
    descent (at most ``MAX_JACOBIAN_REFRESHES`` times; for k = 1 only where every trial step
    succeeded). The function is long because its branches share the Newton state: the
    iterate, the last step computed, the Broyden matrix and its refresh count.

    Parameters
    ----------
    P : callable
        The step map, ``P(x, record=False) -> StepResult``.
    x0 : array_like
        Initial guess of the section state (eq. 6: theta1, psi1, theta2, psi2 [rad], their
        rates [rad/s]).
    options : ShootingOptions, optional
        The options k, tol, max_iter, eps, stability, stability_eps, record, error_estimate,
        stall_tol, as described in Notes.
    jacobian0 : numpy.ndarray, optional
        A warm-start Jacobian of P^k, recomputed when it stops giving descent.
    first : StepResult, optional
        The StepResult P(x0) if already computed, e.g. by ``frozen_at``, whose controlled step
        differs from the frozen replay by ~1e-12.
    stability_first : bool, optional
        With ``stability="forward"``: the multipliers' Jacobian is computed at x0 and drives
        Newton (``jacobian0`` only if a perturbed step fails); it is the multipliers' if Newton
        moves x by at most ``STABILITY_REUSE_STEP``, else it is computed again at the fixed
        point. With ``stability="tangent"`` that Jacobian is ``first.info["tangent_jacobian"]``
        where the step at x0 carried the tangent (``frozen_at(x, tangent=True)``).
    newton_tangent : bool or None, optional
        Newton's own Jacobians from the tangent (None, the default: when
        ``stability="tangent"``).

    Returns
    -------
    GaitResult
        The gait; never raises for a failing step: returns a GaitResult with
        ``converged=False`` and the reason.

    Notes
    -----
    The multipliers come from a central-difference Jacobian with the relative step
    ``stability_eps``: large against the map's tiny jumps when an event crosses a point of the
    fixed time grid (~1e-10 for the nominal walker, ~1e-7 for Garcia's at h = 0.01), small
    against its curvature. ``stability``: "central" (2n steps, default; True means the same),
    "forward" (n steps, error ~1e-3 in the multipliers), "tangent" (as "forward", the Jacobian
    from the step map's tangent where it has one, :func:`tangent_jacobian`: ~4 walking steps
    instead of 8) or False (no multipliers; ``jacobian`` is then the last Broyden estimate).

    ``record=False`` skips the trajectory of the final step (metrics without forces).
    ``error_estimate``: with the multipliers, estimate the errors of the fixed point and the
    leading multiplier (:func:`estimate_errors`, step maps with a ``finer`` map) and judge a
    multiplier within its error of the unit circle "uncertain" (:meth:`GaitResult.judge`).
    ``stall_tol``: a Newton iteration that stops decreasing ``|P(x) - x|`` below it (but above
    ``tol``: the map's non-smoothness on a frozen schedule, ~1e-7, sets a floor) counts as
    converged, with the stall in ``reason``; None: only ``tol`` counts.
    """
    o = options
    k, tol, max_iter, eps, stability = o.k, o.tol, o.max_iter, o.eps, o.stability
    stability_eps, record, error_estimate, stall_tol = o.stability_eps, o.record, o.error_estimate, o.stall_tol
    x = np.asarray(x0, float).copy()
    if first is not None and k == 1:
        fx, res = (first.x_end if first.ok else None), [first]
    else:
        fx, res = _iterate(P, x, k)
    last = (x.copy(), res[-1]) if k == 1 else None       # the last step computed (reused below)
    if fx is None:
        r = res[-1]
        return GaitResult(False, reason=f"initial guess: {r.failure}: {r.reason}", period_k=k, step=r)
    F = fx - x
    x_start, J_start = x.copy(), None
    if stability_first and stability == "forward":
        J_start = jacobian(P, x, k, eps=stability_eps, fx=fx)
    elif stability_first and stability == "tangent":
        J_start = first.info.get("tangent_jacobian") if first is not None and k == 1 else None
        if J_start is None:
            J_start = tangent_jacobian(P, x, k, eps=stability_eps, fx=fx)
    # Newton's own Jacobians: from the tangent too when the multipliers' come from it
    if newton_tangent is None:
        newton_tangent = stability == "tangent"
    newton_jacobian = tangent_jacobian if newton_tangent else jacobian
    J = J_start if J_start is not None else jacobian0 if jacobian0 is not None else newton_jacobian(P, x, k, eps, fx=fx)
    if J is None:
        return GaitResult(False, reason="a perturbed step failed while computing the Jacobian", period_k=k)
    A = J - np.eye(len(x))
    it = 0
    fresh = jacobian0 is None
    refreshes = 0
    last_fail = ""
    for it in range(1, max_iter + 1):
        if np.linalg.norm(F) < tol:
            break
        try:
            dx = -np.linalg.solve(A, F)
        except np.linalg.LinAlgError:
            return GaitResult(False, fixed_point=x, reason="singular Newton matrix (fold?)", iterations=it,
                              period_k=k)
        lam, accepted, trial_failed = 1.0, False, False
        while lam >= 0.1:      # damped Newton: shorten the step until |P(x) - x| decreases
            xn = x + lam * dx
            fxn, res = _iterate(P, xn, k)
            last = (xn.copy(), res[-1]) if k == 1 else None
            if fxn is not None and np.linalg.norm(fxn - xn) < np.linalg.norm(F):
                accepted = True
                break
            if fxn is None:
                last_fail = f"{res[-1].failure}: {res[-1].reason}"
                trial_failed = True
            lam *= 0.5
        if not accepted:
            if stall_tol is not None and np.linalg.norm(F) < stall_tol:
                break           # stalled on the map's noise floor, below stall_tol: converged
            if not fresh and refreshes < MAX_JACOBIAN_REFRESHES and not (trial_failed and k == 1):
                # Broyden Jacobian gone stale: recompute it at x and retry
                J = newton_jacobian(P, x, k, eps, fx=x + F)
                if J is None:
                    return GaitResult(False, fixed_point=x, reason="a perturbed step failed", iterations=it,
                                      period_k=k)
                A, fresh, refreshes = J - np.eye(len(x)), True, refreshes + 1
                continue
            spent = "" if fresh or not refreshes else f"; the Jacobian was recomputed {refreshes}x already"
            return GaitResult(False, fixed_point=x, residual=float(np.linalg.norm(F)), iterations=it,
                              reason=f"Newton step failed ({last_fail or 'no decrease of |P(x) - x|'}{spent})",
                              period_k=k)
        Fn = fxn - xn
        s_ = xn - x
        A = A + np.outer(Fn - F - A @ s_, s_) / (s_ @ s_)      # Broyden update of (DP - I)
        fresh = False
        x, F = xn, Fn
    res_norm = float(np.linalg.norm(F))
    stalled = not res_norm < tol and stall_tol is not None and res_norm < stall_tol
    if not res_norm < tol and not stalled:
        return GaitResult(False, fixed_point=x, residual=res_norm, iterations=it,
                          reason=f"no convergence to {tol:g} after {it} iterations (|P(x)-x| = {res_norm:.2e})",
                          period_k=k)
    if not record and last is not None and np.array_equal(last[0], x):
        r = last[1]
    else:
        r = P(x, record=record)
    if not r.ok:        # the map is not deterministic at x (it stepped before): say so, no gait
        return GaitResult(False, fixed_point=x, residual=res_norm, iterations=it, period_k=k, step=r,
                          reason=f"the step from the converged x failed: {r.failure}: {r.reason}")
    out = GaitResult(True, fixed_point=x, residual=res_norm, iterations=it, period_k=k,
                     reason=f"Newton stalled at |P(x)-x| = {res_norm:.1e} (tol {tol:g}, accepted below {stall_tol:g})"
                     if stalled else "")
    out.step = r
    out.metrics = gait_metrics(P, r)
    if stability is False or stability is None:
        out.jacobian = A + np.eye(len(x))
    else:
        fwd = stability in ("forward", "tangent")
        moved = float(np.max(np.abs(x - x_start) / np.maximum(1.0, np.abs(x_start))))
        reuse = J_start if J_start is not None and moved <= STABILITY_REUSE_STEP else None
        # (J_start is at x_start, within `moved` of x: below the forward difference's error)
        Jc, note, unknown = checked_jacobian(P, x, k, x + F, stability_eps, central=not fwd, first=reuse,
                                             tangent=stability == "tangent")
        if note:
            out.reason = note + (f"; {out.reason}" if out.reason else "")
        if Jc is None:
            out.reason = unknown + (f"; {out.reason}" if out.reason else "")
        else:
            out.jacobian = Jc
            out.multipliers = multipliers(Jc)
            if error_estimate and capability(P, "finer") is not None:
                Pk = P if k == 1 else _Iterated(P, k)
                rk = r if k == 1 else dataclasses.replace(r, x_end=x + F)
                out.error_estimate = estimate_errors(Pk, x, rk, Jc)
    out.judge()
    return out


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


def find_period_two(P, x_star, multipliers_=None, jacobian_=None, delta: float = 1e-2,
                    tol: float = 1e-9, max_iter: int = 40, min_separation: float = 1e-6,
                    **kw) -> GaitResult:
    """A period-two gait born in a period doubling of the period-one gait ``x_star``.

    Newton on P^2(x) = x from ``x_star`` displaced by +- ``delta`` (relative to
    ``|x_star|``) along the eigenvector of the multiplier nearest -1 of DP(x*), the direction
    in which the new orbit opens (its two points sit at ``x* +- a v``, with
    ``a ~ sqrt(parameter distance past the bifurcation)``). The + side is tried first.

    Parameters
    ----------
    P : callable
        The step map, ``P(x, record=False) -> StepResult``.
    x_star : array_like
        The period-one fixed point (eq. 6 [rad, rad/s]).
    multipliers_ : array_like, optional
        Not used (the multiplier nearest -1 is taken from the eigenvalues of DP(x*)).
    jacobian_ : numpy.ndarray, optional
        DP(x*); computed if not given (central differences at the relative step
        ``kw["stability_eps"]``, default 1e-5).
    delta : float, optional
        Displacement along the eigenvector, relative to ``max(1, |x_star|)`` (2-norm).
    tol : float, optional
        Newton's convergence tolerance on ``|P^2(x) - x|`` (2-norm, rad and rad/s).
    max_iter : int, optional
        Newton iterations at most.
    min_separation : float, optional
        A converged solution with ``|P(x) - x| < min_separation`` is the period-one gait again
        and is rejected (reason "converged back to the period-one gait").
    **kw
        Further options of :func:`find_fixed_point` (fields of :class:`ShootingOptions`).

    Returns
    -------
    GaitResult
        The GaitResult of the k = 2 solve, with ``metrics["separation"]`` = ``|P(x) - x|``,
        ``metrics["period"]`` the sum of both steps [s] (the other metrics are those of the
        first step), ``metrics["step_length_2"]`` the second step's length [m].
    """
    x_star = np.asarray(x_star, float)
    J = jacobian_
    if J is None:
        J = jacobian(P, x_star, 1, eps=kw.get("stability_eps", 1e-5), central=True)
        if J is None:
            return GaitResult(False, reason="a perturbed step failed while computing DP(x*)", period_k=2)
    lam, V = np.linalg.eig(J)
    i = int(np.argmin(np.abs(lam + 1.0)))
    v = np.real(V[:, i])
    v /= np.linalg.norm(v)
    scale = delta * max(1.0, float(np.linalg.norm(x_star)))
    last = None
    for sign in (1.0, -1.0):
        g = find_fixed_point(P, x_star + sign * scale * v, k=2, tol=tol, max_iter=max_iter, **kw)
        if not g.converged:
            last = g
            continue
        r1 = P(g.fixed_point, record=False)
        sep = float(np.linalg.norm(r1.x_end - g.fixed_point)) if r1.ok else float("nan")
        g.metrics["separation"] = sep
        r2 = P(r1.x_end, record=False) if r1.ok else None
        if r2 is not None and r2.ok:
            g.metrics["period"] = r1.period + r2.period
            g.metrics["step_length_2"] = r2.step_length
        if sep > min_separation:
            return g
        g.converged = False
        g.reason = "converged back to the period-one gait"
        last = g
    return last
