"""Guards: witness functions of the state with a direction, as ``solve_ivp`` events.

A guard reads a *witness*, a dict of plain floats the formulation computes from the state
after every time step; it holds no state of its own. The walker's guards (kneecaps, arcs of a
sole, toe off, touch-down) and its failure rules are in :mod:`exuwalker.walker.guards`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

__all__ = ["Guard", "UP", "DOWN"]

UP, DOWN = +1, -1


@dataclass(frozen=True)
class Guard:
    """A witness function with a direction, as a ``solve_ivp`` event.

    ``value(w)`` of a witness dict; ``direction`` UP (crossing when the value becomes > 0) or
    DOWN (< 0); ``inclusive`` also counts reaching 0; ``armed(w)`` must have held at some
    witness of the phase before the crossing (a latch: the swing foot was up; the phase
    integrator keeps it, the guard holds no state); ``settled_only``: not watched inside the
    fine restart window (force witnesses are noisy there); ``terminal``: the event ends the
    step; ``action``: what the formulation does at the located event; ``locate_value``: the
    function regula falsi works on, if not ``value`` (it may need the full state:
    ``locate_value(w, state)``)."""
    name: str
    value: Callable[[dict], float]
    direction: int
    action: str
    terminal: bool = False
    inclusive: bool = False
    armed: Optional[Callable[[dict], bool]] = None
    settled_only: bool = False
    locate_value: Optional[Callable] = None

    def crossed(self, w_prev: dict, w: dict, settled: bool = True, was_armed: Optional[bool] = None) -> bool:
        """Whether the guard fired between the witnesses w_prev and w; ``was_armed``: whether
        ``armed`` held at some earlier witness of the phase (default: at w_prev only)."""
        if self.settled_only and not settled:
            return False
        if self.armed is not None and not (was_armed if was_armed is not None else self.armed(w_prev)):
            return False
        return self.beyond(self.value(w))     # self.past(w), one call less (after every time step)

    def past(self, w: dict) -> bool:
        """Whether witness w lies beyond the switching surface (in the guard's direction)."""
        return self.beyond(self.value(w))

    def beyond(self, g: float) -> bool:
        """Whether a guard value g lies beyond the switching surface."""
        if self.direction == DOWN:
            return g <= 0 if self.inclusive else g < 0
        return g >= 0 if self.inclusive else g > 0
