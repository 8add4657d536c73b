"""The walker's guards (witness functions with a direction) and failure rules of a walking step.

A *witness* is a dict of plain floats computed from the state after every time step by the
formulation (``psi1``, ``psi2`` [rad] relative to psi0, ``gap`` [m] of the swing foot, ``ahead``
[m] of the swing foot over the stance foot, ``hip_y`` [m], ``hip_vx`` [m/s], ``F1``/``F2``
(tangential, normal) ground forces [N], ``double``, and ``arc1``/``arc2`` margins [rad] of arc
chains). Guards read it; they hold no state of their own.

============  =========================  =========  ========  =========================
guard         value                      direction  terminal  action
============  =========================  =========  ========  =========================
cap1, cap2    psi_i - psi0 (eq. 2)       by branch  no        switch_cap (a hybrid mode)
arc1, arc2    arc margin of the sole     down       no        switch_arc
toe_off       trailing-foot normal force down       no        release_foot
touchdown     swing-foot gap             down       yes       impact (heel strike)
============  =========================  =========  ========  =========================

The generic :class:`~exuwalker.hybrid.guards.Guard` is the hybrid core's; this module holds
the walker's guards and failure rules.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

from ..hybrid.guards import DOWN, UP, Guard
from ..hybrid.stepmap import StepFailure

__all__ = ["cap_guard", "arc_guard", "toe_off_guard", "touchdown_guard", "FailureRules",
           "LIFT_TOL", "DIP", "classify_touchdown", "touchdown_action", "MONITORS", "PASSING", "clearance_watched"]

LIFT_TOL = 1e-7      # [m] a foot counts as touching down only after it was this far up
                     # (a foot released at toe off grazes the ground at ~1e-12 m)
DIP = 1e-4           # [m] the swing foot's clearance is watched once its gap has fallen this
                     # far below the highest it reached since lift-off (see clearance_watched)
PASSING = 0.25       # [leg lengths] with locked knees the clearance is watched until the swing
                     # foot is PASSING L ahead of the stance foot (see clearance_watched)

#: constraint monitors of a step (:class:`FailureRules`), each the margin of one failure rule,
#: with the boundary a gait family meets where it reaches zero: ``clearance`` [m] the smallest
#: swing-foot gap in single stance while it is watched (:func:`clearance_watched`; the
#: ``min_clearance`` metric; a touch-down there, a scuff or a heel strike before the knee
#: strike, makes it <= 0), ``knee_margin`` [rad] the smallest stance-knee angle above the
#: collapse limit psi0 - ``solver.knee_collapse_deg``
MONITORS = {"clearance": "scuffing", "knee_margin": "knee_collapse"}


def clearance_watched(gap: float, gap_max: float, ahead: float, leg_length: float, swing_flexed: bool,
                      knee_struck: bool) -> bool:
    """Whether the swing foot's gap [m] counts for the clearance: once the foot is coming down
    again, its gap DIP below ``gap_max`` [m], the highest it reached since lift-off (the
    lift-off itself, the gap rising from 0 at toe off, is not a clearance: a window opening at
    a fixed distance behind the stance foot read it as one where steps are short, and put
    spurious scuffing ends 0.1-0.2 deg inside gaits whose foot cleared the ground by 6 mm),
    until the swing knee strikes its cap (the descent to the heel strike follows), or, for a
    swing knee that never flexed (locked knees), until PASSING L ahead of the stance foot.
    ``ahead`` [m] of the swing foot over the stance foot."""
    if not gap < gap_max - DIP:
        return False
    if swing_flexed:
        return not knee_struck
    return ahead < PASSING * leg_length


def cap_guard(leg: int, engaged: bool) -> Guard:
    """Kneecap of leg ``leg`` (0, 1) leaving its branch of eq. (2): the engaged branch ends
    when psi < psi0, the free one when psi > psi0 (strict, so that a restart exactly at psi0
    on the new branch does not fire again)."""
    key = f"psi{leg + 1}"
    return Guard(f"cap{leg + 1}", lambda w: w[key], DOWN if engaged else UP, "switch_cap")


def arc_guard(leg: int) -> Guard:
    """The contact of an arc-chain sole passing to the neighbouring arc (margin < 0)."""
    key = f"arc{leg + 1}"
    return Guard(f"arc{leg + 1}", lambda w: w[key], DOWN, "switch_arc")


def toe_off_guard(locate_value: Optional[Callable] = None) -> Guard:
    """Double stance ends when the trailing foot's normal force falls to zero (watched
    outside the restart window; located on ``locate_value``, e.g. consistent multipliers)."""
    return Guard("toe_off", lambda w: w["F2"][1], DOWN, "release_foot", inclusive=True,
                 armed=lambda w: w["F2"][1] > 0, settled_only=True, locate_value=locate_value)


def touchdown_guard() -> Guard:
    """The swing foot reaching the ground (gap <= 0) after it was up (gap > LIFT_TOL at some
    earlier witness of the phase, not necessarily the last one: on the short steps near a
    touch-down the last witness can lie within LIFT_TOL of the ground); what the
    touch-down is (heel strike, scuffing or a graze) is decided by :func:`classify_touchdown`."""
    return Guard("touchdown", lambda w: w["gap"], DOWN, "impact", terminal=True, inclusive=True,
                 armed=lambda w: w["gap"] > LIFT_TOL)


def classify_touchdown(w: dict, hs_min_distance: float, scuff_fails: bool) -> Optional[str]:
    """A touch-down at witness w: "heel_strike" (the swing foot came down at least
    ``hs_min_distance`` [m] ahead of the stance foot), "scuffing" (beside or behind it, when
    that is a failure) or None (a graze: scuffing ignored, the swing goes on)."""
    if w["ahead"] > hs_min_distance:
        return "heel_strike"
    return "scuffing" if scuff_fails else None


def touchdown_action(w: dict, hs_min_distance: float, scuff_fails: bool, t: float) -> Optional[str]:
    """The action of a located touch-down at witness w (time ``t`` [s]): "heel_strike" or None
    (a graze, see :func:`classify_touchdown`); raises StepFailure for scuffing, and for a
    touch-down behind the stance foot (``ahead`` <= 0) with the swing foot moving backward
    (witness ``swing_vx`` [m/s] < 0) where scuffing is ignored: the walker falls back onto it
    (issue 33)."""
    kind = classify_touchdown(w, hs_min_distance, scuff_fails)
    if kind == "scuffing":
        raise StepFailure("scuffing", f"swing foot touched the ground {1e3 * w['ahead']:.1f} mm "
                                      "from the stance foot", t)
    if kind is None and w["swing_vx"] < 0.0 and w["ahead"] <= 0.0:
        raise StepFailure("fall", f"heel strike {1e3 * -w['ahead']:.1f} mm behind the stance foot "
                                  f"with the swing foot moving backward ({w['swing_vx']:.3f} m/s)", t)
    return kind


class FailureRules:
    """The failure rules of a phase (paper: the walker falls, its stance knee collapses, the
    stance foot lifts off or slips, the swing foot scuffs). ``check(w, t, forces)`` returns
    ``(code, reason)`` or None. Contact-force rules need two successive witnesses (index-3
    multipliers spike for one step after a restart at a switching of eq. (2); measured: -250 N
    for one step at a knee strike), so the rules remember the previous witness of the phase:
    call :meth:`start_phase` at every restart. Along the way they keep the constraint
    ``monitors`` of the step (:data:`MONITORS`, those of the rules in force: ``clearance``
    where scuffing fails, ``knee_margin`` for free knees; inf where never observed): call
    :meth:`start_step` when a step starts."""

    def __init__(self, params, pen_tol: float):
        s = params.solver
        self.fall_y = s.fall_height * params.leg_length
        self.fall_height = s.fall_height
        self.knee_free = not params.knee_locked
        self.psi0 = params.psi0
        self.psi_collapse = params.psi0 - math.radians(s.knee_collapse_deg)
        self.mu = params.contact.friction
        self.scuff_fails = params.contact.scuffing == "fail"
        self.hs_min_distance = s.hs_min_distance
        self.pen_tol = pen_tol
        self.leg_length = params.leg_length
        self.start_step()

    def start_step(self):
        self._prev = None
        self._up = False
        # the monitors of the rules in force (a clearance where scuffing is ignored, e.g.
        # Garcia's walker whose foot passes through the ground, bounds nothing)
        self.monitors = {k: math.inf for k, on in (("clearance", self.scuff_fails),
                                                   ("knee_margin", self.knee_free)) if on}
        self._swing_flexed = self._knee_struck = False
        self._gap_max = 0.0                 # the swing foot's highest gap since lift-off [m]

    def start_phase(self, w: Optional[dict] = None):
        """A restart at witness ``w`` (the phase's start state)."""
        self._prev = None
        self._up = w is not None and w["gap"] > LIFT_TOL     # the touch-down guard's latch

    def watch(self, w: dict) -> None:
        """Update the constraint monitors with the witness w."""
        mon = self.monitors
        if self.knee_free:              # the swing knee's knee strike: on its cap after flexing
            if w["psi2"] < 0.0:
                self._swing_flexed = True
            elif self._swing_flexed:
                self._knee_struck = True
        if w["double"]:
            self._gap_max = 0.0
        elif self.scuff_fails:
            gap = w["gap"]
            if gap < mon["clearance"] and clearance_watched(gap, self._gap_max, w["ahead"], self.leg_length,
                                                            self._swing_flexed, self._knee_struck):
                mon["clearance"] = gap
            self._gap_max = max(self._gap_max, gap)
        if self.knee_free:
            km = w["psi1"] + self.psi0 - self.psi_collapse
            if km < mon["knee_margin"]:
                mon["knee_margin"] = km

    def check(self, w: dict, forces: bool = True):
        """(code, reason) of the first rule the witness w breaks, or None (the monitors are
        updated first)."""
        self.watch(w)
        if w["hip_y"] < self.fall_y:
            return "fall", f"hip height {w['hip_y']:.3f} m below {self.fall_height:g} L"
        if w["hip_vx"] < 0:
            return "fall", "hip moving backwards"
        if self.knee_free and w["psi1"] + self.psi0 < self.psi_collapse:
            return "knee_collapse", f"stance knee flexed to {math.degrees(w['psi1'] + self.psi0):.1f} deg"
        if self.scuff_fails and not w["double"] and w["gap"] < -self.pen_tol:
            if w["ahead"] <= self.hs_min_distance:
                return "scuffing", f"swing foot dragged {1e3 * -w['gap']:.2f} mm into the ground " \
                                   f"{1e3 * w['ahead']:.1f} mm from the stance foot"
            if not self._up:
                # below the ground ahead of the stance foot without having been up in this
                # phase: the touch-down guard is not armed, a heel strike was not located
                return "solver_failure", f"swing foot {1e3 * -w['gap']:.2f} mm below the ground " \
                    f"{1e3 * w['ahead']:.1f} mm ahead of the stance foot since a restart (heel strike not located)"
        self._up = self._up or w["gap"] > LIFT_TOL
        prev, self._prev = self._prev, w
        if prev is None or not forces:
            return None
        if w["F1"][1] < 0 and prev["F1"][1] < 0:
            return "stance_liftoff", f"stance foot normal force {w['F1'][1]:.2f} N"
        if self.mu is not None:
            for i, key in ((0, "F1"), (1, "F2")):
                if i == 1 and not w["double"]:
                    continue
                F, Fp = w[key], prev[key]
                if abs(F[0]) > self.mu * F[1] and abs(Fp[0]) > self.mu * Fp[1]:
                    return "slip", f"foot {i + 1} needs friction {abs(F[0]) / max(F[1], 1e-12):.3f} > {self.mu:g}"
        return None
