"""Continuation of a gait branch over a parameter (paper Sec. IV): warm-started Newton solves
along the values, with the loss of stability flagged (fold, period doubling, Neimark-Sacker),
and the slope frame in which a gait is the same at every slope to first order.

A step map is any callable ``P(x, record=False) -> StepResult``; continuation needs a factory
``value -> step map``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from ..hybrid.stepmap import capability
from ..hybrid.results import StepResult
from .shooting import GaitResult, _freeze_through, find_fixed_point

__all__ = ["BranchPoint", "continue_branch", "SlopeFrameMap"]


@dataclass
class BranchPoint:
    """One point of a continuation: parameter ``value``, the gait found there, and flags."""
    value: float
    gait: GaitResult
    bifurcation: str = ""       # "", "period_doubling", "fold", "neimark_sacker", "end"


def continue_branch(make_map: Callable[[float], Callable], x0, values: Sequence[float],
                    tol: float = 1e-9, on_point=None, **solve_options) -> list[BranchPoint]:
    """Follow a gait branch over parameter ``values`` (e.g. slopes), warm-starting each Newton
    solve from a linear extrapolation of the last two fixed points (the first two from x0
    and the first fixed point) and reusing the last Jacobian. Flags loss of stability: a real
    multiplier crossing -1 (period doubling), +1 (fold) or a complex pair leaving the unit
    circle (Neimark-Sacker); a point whose multipliers could not be computed is flagged
    "stability_unknown"; ends at the first value where no gait is found (flag "end").
    ``solve_options`` go to :func:`find_fixed_point` (e.g. ``k=2``, ``stability_eps``).
    For slope continuation wrap the step maps in :class:`SlopeFrameMap`, so that the state
    (angles from the slope normal) keeps the feet on the new ground.
    ``on_point(BranchPoint)`` is called as points arrive."""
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
    """The step map ``P`` seen in slope-normal coordinates: the absolute leg angles of eq. (6)
    (``theta1``, ``theta2``, indices ``angle_index``) measured from the slope normal instead
    of the vertical, z = x - slope * e, with ``slope`` = ``P.p.slope`` [rad] (negative
    downhill). Rotating the walker and the ground together leaves the gait unchanged, so a
    fixed point z* of this map is the same gait at every slope to first order; that makes it
    the natural predictor for continuation in slope. Without it, the fixed point at one slope
    is not even an admissible state at a steeper one: the trailing foot sits ~L sin(2 theta)
    d(slope) below the new ground (0.8 mm for Garcia's walker from 0.009 to 0.011 rad, above
    the step map's 0.1 mm tolerance), so ``continue_branch`` on the bare map stops at once.

    Conjugation by a translation: the multipliers equal those of ``P``, the metrics are the
    same. ``to_world(z)`` / ``to_slope(x)`` convert fixed points. ``p`` is ``P.p``."""

    def __init__(self, P, slope: Optional[float] = None, angle_index=(0, 2)):
        self.P = P
        self.p = getattr(P, "p", None)
        self.slope = float(slope if slope is not None else self.p.slope)
        self._e = np.zeros(8)
        self._e[list(angle_index)] = 1.0

    def to_world(self, z):
        z = np.asarray(z, float)
        return z + self.slope * self._e[:len(z)]

    def to_slope(self, x):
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
