"""Disturbances of one walking step (issue 33): a step down (or up) at its heel strike and a
push on the hip. Every rigid step map takes ``P(x, record=..., disturbance=None)``; None or a
zero :class:`Disturbance` is the undisturbed map, bit for bit.

Ground of a disturbed step, along the slope, relative to the slope plane through the stance
contact (x along the slope from the stance contact, heights normal to the slope):

- behind the stance contact (swing foot's ``ahead`` <= 0) the floor is at ``trailing_floor``
  (the floor the trailing foot stands on: +d in the step after a step down of d, which
  :meth:`Disturbance.after` sets; 0 otherwise);
- ahead of it at ``-step_down``: the heel strike that ends the step happens at swing-foot
  height -step_down (negative: a step up, whose edge at the stance contact the swing foot can
  stub: a touch-down there is scuffing, or a graze where the model ignores scuffing).

The section state after the step (angles and rates, eq. 6) does not depend on positions: the
next step is the ordinary map on the slope through the new contact, with the old floor under
its trailing foot (:meth:`Disturbance.after`).

The push: a constant force F = push_impulse / push_duration [N] on the hip along the slope's
downhill tangent (+x, the walking direction, on slopes <= 0; -x on an uphill slope > 0), from
the first instant the hip is directly above the stance contact (along-slope offset 0; from the
start if it already is) for push_duration [s], stopped at heel strike if that comes first.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional

from ..hybrid.guards import UP, Guard

__all__ = ["Disturbance", "DisturbanceUnsupported", "active", "terrain_gap", "push_direction", "push_guard"]


class DisturbanceUnsupported(ValueError):
    """A disturbance the step map cannot model at this state (e.g. a double-stance start with
    the trailing foot on a floor of another height): an unknown outcome, not a failure."""


@dataclass(frozen=True)
class Disturbance:
    """The disturbance of one walking step.

    Parameters
    ----------
    step_down : float
        [m] the heel strike that ends this step happens at swing-foot height -step_down
        relative to the slope plane through the stance contact (negative: a step up).
    push_impulse : float
        [N s] impulse of the push on the hip (positive downhill, see the module docstring).
    push_duration : float
        [s] how long the constant push force acts (> 0).
    trailing_floor : float
        [m] height of the floor behind the stance contact (the trailing foot's), relative to
        the slope plane through the stance contact; set by :meth:`after` for the step after a
        step down.
    """
    step_down: float = 0.0
    push_impulse: float = 0.0
    push_duration: float = 0.1
    trailing_floor: float = 0.0

    def __post_init__(self):
        for name in ("step_down", "push_impulse", "push_duration", "trailing_floor"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"Disturbance.{name} must be a finite number, got {v!r}")
        if not self.push_duration > 0.0:
            raise ValueError(f"Disturbance.push_duration must be > 0 s, got {self.push_duration!r}")

    @property
    def is_zero(self) -> bool:
        """No step, no push, a level floor: the undisturbed step."""
        return self.step_down == 0.0 and self.push_impulse == 0.0 and self.trailing_floor == 0.0

    @property
    def has_terrain(self) -> bool:
        return self.step_down != 0.0 or self.trailing_floor != 0.0

    @property
    def push_force(self) -> float:
        """[N] magnitude (signed) of the push force."""
        return self.push_impulse / self.push_duration

    def after(self, nxt: Optional["Disturbance"] = None) -> "Disturbance":
        """The next step's disturbance ``nxt`` (None: none) on the floor this step left: its
        trailing foot stands on the floor this step started from, ``step_down`` above the new
        slope plane."""
        base = nxt if nxt is not None else Disturbance()
        return replace(base, trailing_floor=self.step_down) if self.step_down != 0.0 else base


def active(d: Optional[Disturbance]) -> Optional[Disturbance]:
    """``d`` if it disturbs the step, else None (the undisturbed code path)."""
    if d is None:
        return None
    if not isinstance(d, Disturbance):
        raise TypeError(f"disturbance must be a Disturbance or None, got {type(d).__name__}")
    return None if d.is_zero else d


def terrain_gap(gap: float, ahead: float, d: Disturbance) -> float:
    """The swing foot's gap [m] over the floor under it: ``gap`` over the slope plane through
    the stance contact, ``ahead`` [m] of the stance contact."""
    return gap + d.step_down if ahead > 0.0 else gap - d.trailing_floor


def push_direction(slope: float) -> float:
    """+1 (ground-frame +x) or -1: the slope's downhill tangent (+x on a level floor)."""
    return -1.0 if slope > 0.0 else 1.0


def push_guard() -> Guard:
    """The hip reaching the stance contact along the slope (``hip_ahead`` = hip x - stance
    contact x [m] crossing 0 upwards): the push of a disturbed step starts (action
    ``push_on``)."""
    return Guard("push", lambda w: w["hip_ahead"], UP, "push_on", inclusive=True)
