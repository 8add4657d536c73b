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
from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from ..hybrid.stepmap import capability
from ..hybrid.results import StepResult, _plain
from .error_estimates import _Iterated, estimate_errors
from .jacobians import _iterate, checked_jacobian, jacobian, multipliers, tangent_jacobian
from .metrics import gait_metrics

__all__ = ["GaitResult", "ShootingOptions", "find_fixed_point", "multipliers", "estimate_errors",
           "find_period_two", "noise_floor", "ACCEPT_TOL"]


#: the one convergence rule of every gait solve (CLI, API, studies): Newton aims at ``tol``
#: and a solve that stops decreasing |P^k(x) - x| (or runs out of iterations) below ACCEPT_TOL
#: is a gait too, with the stall in its reason. Measured floors of the frozen error-controlled
#: maps lie at 1e-12 .. 3e-7 (machine and design dependent: a hidden free-cap model stalled at
#: 2.3e-9 on one machine and converged to 4e-12 on another); ACCEPT_TOL is ten times below the
#: fixed points' integration error (~1e-5 at the default solver.tolerance), so that the verdict
#: does not depend on where the floor lies on a machine
ACCEPT_TOL = 1e-6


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
    noise_floor : float or None
        The step map's noise floor at ``x*`` (:func:`noise_floor`), where measured.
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
    noise_floor: Optional[float] = None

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
             "residual": _plain(self.residual), "noise_floor": _plain(self.noise_floor),
             "iterations": self.iterations, "period_k": self.period_k,
             "metrics": {k: _plain(v) for k, v in m.items()},
             "events": [e.to_dict() for e in self.step.events] if self.step is not None else []}
        return d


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
        A Newton iteration that stops decreasing ``|P(x) - x|`` below it, or runs out of
        iterations there, counts as converged (the map's noise floor), with the stall in the
        reason; default :data:`ACCEPT_TOL`, the one rule of the CLI, the API and the studies;
        None: only ``tol`` counts.
    """
    k: int = 1
    tol: float = 1e-9
    max_iter: int = 25
    eps: float = 1e-7
    stability: Union[str, bool] = "central"
    stability_eps: float = 1e-5
    record: bool = True
    error_estimate: bool = True
    stall_tol: Optional[float] = ACCEPT_TOL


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


def noise_floor(P, x, J, k: int = 1, size: float = 1e-7, n: int = 2, seed: int = 0) -> Optional[float]:
    """The step map's noise floor at ``x``: the largest departure from linearity,
    ``|P^k(x + d) - P^k(x) - J d|`` (2-norm, rad and rad/s), over ``n`` random perturbations
    ``d`` of norm ``size`` (seeded). The smooth map's curvature adds ~|P''| size^2 (~1e-14)
    and a forward-difference ``J`` its error times ``size`` (~1e-10): floors below ~1e-10
    read as ~1e-10. A residual |P(x) - x| below the floor cannot be asked for; the verdict's
    rule (:data:`ACCEPT_TOL`) lies far above it. None if a perturbed step fails."""
    x = np.asarray(x, float)
    fx, _ = _iterate(P, x, k)
    if fx is None:
        return None
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(n):
        d = rng.standard_normal(len(x))
        d *= size / np.linalg.norm(d)
        fd, _ = _iterate(P, x + d, k)
        if fd is None:
            return None
        worst = max(worst, float(np.linalg.norm(fd - fx - np.asarray(J) @ d)))
    return worst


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
        Further options of :func:`find_fixed_point` (fields of :class:`ShootingOptions`);
        ``stall_tol`` defaults to None here (the studies' rule for P^2: converged only below
        ``tol``, measured P^2 residuals of Garcia's period-two gait 1e-9 where a stall rule
        would stop at 1.8e-7).

    Returns
    -------
    GaitResult
        The GaitResult of the k = 2 solve, with ``metrics["separation"]`` = ``|P(x) - x|``,
        ``metrics["period"]`` the sum of both steps [s] (the other metrics are those of the
        first step), ``metrics["step_length_2"]`` the second step's length [m].
    """
    kw.setdefault("stall_tol", None)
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
