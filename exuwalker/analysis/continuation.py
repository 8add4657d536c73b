"""Continuation of a gait branch over a parameter (paper Sec. IV [1]_).

Warm-started Newton solves along the values, with the loss of stability flagged (fold, period
doubling, Neimark-Sacker), and the slope frame in which a gait is the same at every slope to
first order.

A step map is any callable ``P(x, record=False) -> StepResult``; continuation needs a factory
``value -> step map``.

References
----------
.. [1] *Modeling, Validation, and Design Investigation of a Passive Biped Walker with Knees
   and Biomimetic Feet*, Sec. IV.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from ..hybrid.stepmap import capability
from ..hybrid.results import StepResult
from .error_estimates import _freeze_through
from .shooting import GaitResult, find_fixed_point

__all__ = ["BranchPoint", "continue_branch", "SlopeFrameMap"]


@dataclass
class BranchPoint:
    """One point of a continuation: parameter ``value``, the gait found there, and flags.

    Attributes
    ----------
    value : float
        The parameter value (e.g. a slope [rad]).
    gait : GaitResult
        The gait found at ``value`` (``converged=False`` at the branch's end).
    bifurcation : str
        "" (none), "period_doubling", "fold", "neimark_sacker" (max ``|lambda|`` crossed 1
        between the last point with multipliers and this one), "stability_unknown" (the
        multipliers could not be computed) or "end" (no gait found).
    """
    value: float
    gait: GaitResult
    bifurcation: str = ""       # "", "period_doubling", "fold", "neimark_sacker", "end"


def continue_branch(make_map: Callable[[float], Callable], x0, values: Sequence[float],
                    tol: float = 1e-9, on_point=None, **solve_options) -> list[BranchPoint]:
    """Follow a gait branch over parameter ``values`` (e.g. slopes).

    Each Newton solve is warm-started from a linear extrapolation of the last two fixed points
    (the first two from x0 and the first fixed point) and reuses the last Jacobian; where
    that solve fails after two points, it is repeated once from the last fixed point without
    the Jacobian. Flags loss of stability: a real multiplier crossing -1 (period doubling), +1
    (fold) or a complex pair leaving the unit circle (Neimark-Sacker); a point whose
    multipliers could not be computed is flagged "stability_unknown"; ends at the first value
    where no gait is found (flag "end"). For slope continuation wrap the step maps in
    :class:`SlopeFrameMap`, so that the state (angles from the slope normal) keeps the feet on
    the new ground.

    Parameters
    ----------
    make_map : callable
        ``value -> step map`` (a callable ``P(x, record=False) -> StepResult``).
    x0 : array_like
        Initial guess of the fixed point at ``values[0]`` (the step map's section state, eq.
        6 [rad, rad/s]).
    values : sequence of float
        The parameter values, in the order followed.
    tol : float, optional
        Newton's tolerance on ``|P(x) - x|`` (2-norm, rad and rad/s).
    on_point : callable, optional
        ``on_point(BranchPoint)`` is called as points arrive.
    **solve_options
        Go to :func:`~exuwalker.analysis.shooting.find_fixed_point` (e.g. ``k=2``,
        ``stability_eps``).

    Returns
    -------
    list of BranchPoint
        One per value followed, the last flagged "end" where the branch ended.
    """
    out: list[BranchPoint] = []
    solved: list[np.ndarray] = []
    J = None
    for v in values:
        P = make_map(v)
        if not solved:
            guess = np.asarray(x0, float)
        elif len(solved) == 1:
            guess = solved[-1]
        else:
            guess = solved[-1] + (solved[-1] - solved[-2]) * _ratio(out, v)
        g = find_fixed_point(P, guess, tol=tol, jacobian0=J, **solve_options)
        if not g.converged and len(solved) >= 2:
            g = find_fixed_point(P, solved[-1], tol=tol, **solve_options)
        if not g.converged:
            bp = BranchPoint(v, g, "end")
            out.append(bp)
            if on_point:
                on_point(bp)
            break
        flag = ""
        if g.multipliers is None:
            flag = "stability_unknown"
        else:
            last = next((b_ for b_ in reversed(out) if b_.gait.multipliers is not None), None)
            if last is not None:
                flag = _classify(last.gait.multipliers, g.multipliers)
        bp = BranchPoint(v, g, flag)
        out.append(bp)
        if on_point:
            on_point(bp)
        solved.append(g.fixed_point)
        if g.jacobian is not None:
            J = g.jacobian
    return out


def _ratio(out, v):
    if len(out) < 2:
        return 1.0
    d1 = out[-1].value - out[-2].value
    return (v - out[-1].value) / d1 if d1 else 1.0


def _classify(lam_a, lam_b) -> str:
    """Kind of stability change between two multiplier sets (sorted by modulus)."""
    a, b = np.max(np.abs(lam_a)), np.max(np.abs(lam_b))
    if (a < 1) == (b < 1):
        return ""
    z = lam_b[0] if b >= 1 else lam_a[0]
    if abs(z.imag) > 1e-6:
        return "neimark_sacker"
    return "period_doubling" if z.real < 0 else "fold"


class SlopeFrameMap:
    """The step map ``P`` seen in slope-normal coordinates.

    The absolute leg angles of eq. (6) (``theta1``, ``theta2``, indices ``angle_index``) are
    measured from the slope normal instead of the vertical, ``z = x - slope * e``, with
    ``slope`` = ``P.p.slope`` [rad] (negative downhill). Rotating the walker and the ground
    together leaves the gait unchanged, so a fixed point ``z*`` of this map is the same gait at
    every slope to first order; that makes it the natural predictor for continuation in
    slope. Conjugation by a translation: the multipliers equal those of ``P``, the metrics are
    the same. ``to_world(z)`` / ``to_slope(x)`` convert fixed points.

    Parameters
    ----------
    P : callable
        The step map in eq. (6)'s coordinates, ``P(x, record=False) -> StepResult``.
    slope : float, optional
        The slope [rad] (negative downhill); default ``P.p.slope``.
    angle_index : tuple of int, optional
        Indices of theta1 and theta2 in the section state.

    Attributes
    ----------
    P : callable
        The wrapped step map.
    p : WalkerParams or None
        ``P.p``.
    slope : float
        The slope [rad].

    Notes
    -----
    Without this frame, the fixed point at one slope is not even an admissible state at a
    steeper one: the trailing foot sits ``~L sin(2 theta) d(slope)`` below the new ground
    (0.8 mm for Garcia's walker from 0.009 to 0.011 rad, above the step map's 0.1 mm
    tolerance), so ``continue_branch`` on the bare map stops at once.
    """

    def __init__(self, P, slope: Optional[float] = None, angle_index=(0, 2)):
        self.P = P
        self.p = getattr(P, "p", None)
        self.slope = float(slope if slope is not None else self.p.slope)
        self._e = np.zeros(8)
        self._e[list(angle_index)] = 1.0

    def to_world(self, z):
        """The section state in eq. (6)'s coordinates, ``x = z + slope * e``.

        Parameters
        ----------
        z : array_like
            A state in slope-normal coordinates [rad, rad/s].

        Returns
        -------
        numpy.ndarray
            The state with theta1, theta2 measured from the vertical [rad].
        """
        z = np.asarray(z, float)
        return z + self.slope * self._e[:len(z)]

    def to_slope(self, x):
        """The section state in slope-normal coordinates, ``z = x - slope * e``.

        Parameters
        ----------
        x : array_like
            A state in eq. (6)'s coordinates [rad, rad/s].

        Returns
        -------
        numpy.ndarray
            The state with theta1, theta2 measured from the slope normal [rad].
        """
        x = np.asarray(x, float)
        return x - self.slope * self._e[:len(x)]

    def _in_slope_frame(self, r, z):
        return dataclasses.replace(r, x_start=np.asarray(z, float).copy(),
                                   x_end=None if r.x_end is None else self.to_slope(r.x_end))

    def __call__(self, z, record: bool = False) -> StepResult:
        return self._in_slope_frame(self.P(self.to_world(z), record=record), z)

    @property
    def frozen_at(self):
        """The wrapped map's ``frozen_at`` in slope coordinates (None if it has none)."""
        return _freeze_through(self.P, self.to_world, self._in_slope_frame)

    @property
    def finer(self):
        """The wrapped map's ``finer`` in slope coordinates (None if it has none)."""
        inner = capability(self.P, "finer")
        if inner is None:
            return None

        def finer():
            Pf, factor = inner()
            return SlopeFrameMap(Pf, self.slope), factor
        return finer
