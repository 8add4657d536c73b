"""Local error control for integrators that have none of their own (Exudyn's generalized-alpha).

After every time step [t_n, t_n + h] the displacement error of the step is estimated by the
difference between the integrator's q_{n+1} and the cubic that matches q_n, v_n and the end
accelerations a_n, a_{n+1} (Zienkiewicz and Xie, 1991: the local truncation error of Newmark-
type schemes is O(h^3) in q; here it is formed from the states, so it needs no knowledge of the
scheme's parameters):

    e_{n+1} = || q_{n+1} - q_n - h v_n - h^2 (2 a_n + a_{n+1}) / 6 ||_inf        [m or rad]

A step is rejected and repeated with a smaller h when e_{n+1} > tol * h ("error per unit
step": the local errors of a step map of duration T then add to at most ~tol * T); the new
step is h * max(0.2, 0.9 (tol h / e)^(1/2)) (e ~ h^3, tol h ~ h; Exudyn takes at most 0.75 h).

The control also proposes every next step (``next_h``, set by the integrator): the step is
held for runs of ``GROWTH_RUN`` accepted steps and then grown by SAFETY (tol h / e_max)^(1/2),
at most 2x, from the largest error of the run (a change of step makes generalized-alpha's
estimate oscillate for some steps: measured, period 2-3 at up to 1.6x the mean when h changed
every step, which shrank the steps down to 29 us where runs keep them at 0.5 ms). A growth
below 5 % keeps the step; after ``STALL_RUNS`` such runs the step is doubled anyway (a probe,
rejected if too long): the estimate has a floor (~1e-12 m, the Newton tolerance) below which
it does not shrink with h, and with a tight tolerance the steps stayed at 0.8 us without it.
Exudyn's own rule, kept before 2026-12-21, doubled the step blindly after 10 steps, and a
too long step was rejected and repeated at 0.75 of it. On 2 x 24 random stable gaits of the
first design's Fig. 7 study this rule takes 0.98 and 0.91 of the step solves and 1.02 and 0.95
of the accepted steps, for the same error of the step (median 1.87e-5 and 1.88e-5 against
1.83e-5, against tolerance / 64; benchmarks/step_control.py); on 24 of its converged gaits,
steeper and faster, 0.82 of the solves at 1.07 of the error.

Velocities are not measured: index-3 generalized-alpha velocities carry a first-order
contribution of the position constraint's Newton tolerance that does not shrink with h
(measured: 1e-8 rad/s at h = 1e-7 s), so a velocity estimate would drive h to its minimum.
The velocity error is checked afterwards, globally: :func:`exuwalker.analysis.accuracy` compares
the step map with one at a tighter tolerance.
"""
from __future__ import annotations

import numpy as np

__all__ = ["LocalErrorControl", "RecordingControl", "ScheduledControl"]


def growth_factor(ratio: float, safety: float) -> float:
    """Factor of the next step after a run whose largest error was ``ratio`` of the limit
    (e ~ h^3 against tol h: the step that just meets the limit is h ratio^(-1/2)), at most 2."""
    return 2.0 if ratio <= 0.0 else min(2.0, safety * ratio ** -0.5)


class LocalErrorControl:
    """Accept/reject rule for one integration run: ``tol`` [m/s or rad/s] local displacement
    error per unit step, ``h_min`` [s] the smallest step it asks for. :meth:`accept` with every
    accepted state (the integrator's report of its start state included), :meth:`check` on every
    tentative step (returns None to accept or the step size to repeat it with). ``n_rejected``
    and ``n_accepted`` count the steps. ``needs_state``: the integrator passes the states
    (q, v, a); a control without it is called with None for them (it decides by time alone).
    The integrator sets ``h_max`` [s] (the run's largest step) and takes ``initial_step`` (None:
    h_max) and, after every accepted step, ``next_h`` [s] as its next step (None: its own
    choice); a control proposes them (:class:`ScheduledControl` too). ``needs_check``: the
    integrator calls :meth:`check` on its tentative steps (it may stop and start calling it
    within a run, at an accepted step)."""

    needs_state = True
    needs_check = True
    #: accepted steps of one size before the step may grow (a change of step excites the
    #: estimate: a run lets it settle)
    GROWTH_RUN = 10
    #: the growth factor's safety factor on (tol h / e_max)^(1/2)
    SAFETY = 0.9
    #: runs without growth after which the step is doubled anyway (the estimate's floor)
    STALL_RUNS = 2

    def __init__(self, tol: float, h_min: float = 1e-6):
        self.tol, self.h_min = float(tol), float(h_min)
        self._prev = None
        self.n_rejected = 0
        self.n_accepted = 0
        self.h_max = float("inf")      # the run's largest step (set by the integrator)
        self.initial_step = None        # the run's first step (None: h_max)
        self.next_h = None              # the step proposed after the last accepted one
        self._since = 0                 # accepted steps since the step last changed
        self._h_run = None              # the step size proposed for the current run of steps
        self._ratio = 0.0               # error / limit of the step last checked and accepted
        self._ratio_max = 0.0           # ... the largest in the current run
        self._stalls = 0                # runs in a row that did not grow the step

    def local_error(self, t, q, a) -> tuple[float, float]:
        """(estimated displacement error of the step ending at t, its length h)."""
        t0, q0, v0, a0 = self._prev
        h = t - t0
        e = np.asarray(q) - q0 - h * v0 - (h * h / 6.0) * (2.0 * a0 + np.asarray(a))
        return float(np.max(np.abs(e))), h

    def check(self, t, q, a):
        """None to accept the tentative step ending at t, else the step size to repeat it with."""
        if self._prev is None:
            return None
        e, h = self.local_error(t, q, a)
        if h <= self.h_min * 1.0001:
            self._ratio = 1.0
            return None
        limit = self.tol * h
        if e <= limit:
            self._ratio = e / limit
            return None
        self.n_rejected += 1
        return max(h * max(0.2, 0.9 * (limit / e) ** 0.5), self.h_min)

    def accept(self, t, q, v, a):
        self.n_accepted += 1
        if self._prev is not None and t > self._prev[0]:
            self.next_h = self._propose(t - self._prev[0])
        self._prev = (t, np.array(q), np.array(v), np.array(a))

    def _propose(self, h):
        """The next step [s] after an accepted step h [s] (see the module docstring): h, or
        at the end of a run of GROWTH_RUN steps the grown step (at most ``h_max``). A step
        shorter than the one proposed was a repeated one (rejected here, or a failed Newton
        solve): a new run starts with it."""
        if self._h_run is None or h < self._h_run * (1.0 - 1e-9):
            self._since, self._ratio_max = 0, 0.0
        self._since += 1
        self._ratio_max = max(self._ratio_max, self._ratio)
        h_next = h
        if self._since >= self.GROWTH_RUN:
            f = growth_factor(self._ratio_max, self.SAFETY)
            if f > 1.05:
                h_next, self._stalls = f * h, 0
            elif self._stalls >= self.STALL_RUNS:
                h_next, self._stalls = 2.0 * h, 0
            else:
                self._stalls += 1
            self._since, self._ratio_max = 0, 0.0
        self._h_run = h_next = min(self.h_max, h_next)
        return h_next


class RecordingControl(LocalErrorControl):
    """:class:`LocalErrorControl` that records its accepted steps [s], in order, as a schedule
    (appended to ``schedule``)."""

    def __init__(self, tol: float, schedule: list, h_min: float = 1e-6):
        super().__init__(tol, h_min)
        self.schedule = schedule

    def accept(self, t, q, v, a):
        if self._prev is not None and t > self._prev[0]:
            self.schedule.append(t - self._prev[0])
        super().accept(t, q, v, a)


class ScheduledControl:
    """Replays a recorded schedule by step number: the i-th step of the phase is at most the
    schedule's i-th step (a longer proposal of the integrator is repeated with it). Independent
    of the state, so that the step map is a smooth function of its start state while the
    schedule is frozen (Newton shooting, Jacobians): an adaptive step sequence would jump with x
    where a step is just accepted or rejected. (By step number, not by time: a lookup by time
    flips where a replayed grid point falls within rounding of a recorded one.)

    The control proposes the schedule's next step after every accepted one (``next_h``, and
    ``initial_step`` the first), so the integrator takes the recorded steps and no step is
    repeated (the integrator's own growth, doubling after 10 steps, was rejected and repeated
    with the schedule's step: 56 of 1010 step solves of a walking step of the first design).
    A step that is still shorter (a failed Newton solve halves it) leaves the schedule; the
    later steps follow it by number, off it by the integration error (~1e-4 in the walker's
    map, measured). ``n_off_schedule`` counts accepted steps that differ from the schedule's
    (relative ``REL_TOL``); the step map reports them.
    It decides by time alone (``needs_state`` False: the integrator does not read the states
    for it, 3 us of a 35 us time step), and while it replays it needs no check of the
    tentative steps (``needs_check`` False: the integrator takes the proposed steps, cut
    only at a run's end or halved by a failed Newton solve, never longer; the check is ~5 us
    of a time step, in the Python call from Exudyn's solver). :meth:`check` still repeats a
    longer step with the schedule's, for an integrator that checks anyway; a longer step
    accepted unchecked would count in ``n_off_schedule``.

    **Past the schedule's end** (the phase runs longer than the one recorded: an event moved
    later, or a start state far from the one frozen, whose phases differ) the schedule's last
    step is replayed for ``TAIL_STEPS`` more steps (finite-difference perturbations of a
    converged gait need at most 3, measured), then, with a ``tol``, the rest of the phase is
    under :class:`LocalErrorControl` (``needs_state`` turns True; ``n_tail_controlled`` counts
    those steps). Replaying the last step for the rest of the phase was exact but could cost
    thousands of steps: the last step of a phase that ended in a kneecap transient is ~1e-5 s
    (measured: 31,000 steps in one call, 1.4 s instead of 0.1 s; 93 % of the time of a
    low-damping value whose Newton iterates fall far from their schedules). Without ``tol``
    the last step is replayed to the end."""

    REL_TOL = 1e-9
    #: steps past the schedule's end replayed with its last step before error control takes over
    TAIL_STEPS = 10

    def __init__(self, schedule: list, tol: float | None = None, h_min: float = 1e-6):
        self.steps = list(schedule)
        self._t = None
        self.i = 0
        self.n_rejected = 0
        self.n_off_schedule = 0
        self.n_tail_controlled = 0
        self.needs_state = False
        self.needs_check = False        # True from the tail on (error control checks every step)
        self._tol, self._h_min = tol, h_min
        self._tail = None               # the LocalErrorControl past the schedule's end
        self.h_max = float("inf")       # the run's largest step (set by the integrator)
        self.initial_step = self.steps[0] if self.steps else None
        self.next_h = self.initial_step

    def _h_s(self):
        return self.steps[min(self.i, len(self.steps) - 1)]

    def check(self, t, q, a):
        if self._tail is not None:
            r = self._tail.check(t, q, a)
            self.n_rejected += r is not None
            return r
        if self._t is None or not self.steps:
            return None
        h, h_s = t - self._t, self._h_s()
        if h > h_s * (1.0 + self.REL_TOL):
            self.n_rejected += 1
            return h_s
        return None

    def accept(self, t, q, v, a):
        if self._tail is None and self.needs_state:     # the first state read: error control
            self._tail = LocalErrorControl(self._tol, self._h_min)     # from here on
            self._tail.h_max = self.h_max
            self.needs_check = True
        elif self._tail is not None and t > self._t:
            self.n_tail_controlled += 1
        if self._tail is not None:
            self._tail.accept(t, q, v, a)
            self.next_h = self._tail.next_h
            self._t = t
            return
        if self._t is not None and t > self._t:
            if self.i < len(self.steps):
                h_s = self.steps[self.i]
                if abs(t - self._t - h_s) > self.REL_TOL * h_s:
                    self.n_off_schedule += 1
            self.i += 1
        self._t = t
        self.next_h = self._h_s() if self.steps else None
        if self._tol is not None and self.steps and self.i >= len(self.steps) + self.TAIL_STEPS - 1:
            self.needs_state = True     # the next accepted step passes its state
