"""Local error control for integrators that have none of their own (Exudyn's generalized-alpha).

After every time step [t_n, t_n + h] the displacement error of the step is estimated by the
difference between the integrator's q_{n+1} and the cubic that matches q_n, v_n and the end
accelerations a_n, a_{n+1} (Zienkiewicz and Xie, 1991: the local truncation error of Newmark-
type schemes is O(h^3) in q; here it is formed from the states, so it needs no knowledge of the
scheme's parameters):

    e_{n+1} = || q_{n+1} - q_n - h v_n - h^2 (2 a_n + a_{n+1}) / 6 ||_inf        [m or rad]

A step is rejected and repeated with a smaller h when e_{n+1} > tol * h ("error per unit
step": the local errors of a step map of duration T then add to at most ~tol * T); the new
step is h * max(0.2, 0.9 (tol h / e)^(1/2)) (e ~ h^3, tol h ~ h). Step growth is left to the
integrator (Exudyn doubles the step after a run of accepted steps, up to the window's h).

Velocities are not measured: index-3 generalized-alpha velocities carry a first-order
contribution of the position constraint's Newton tolerance that does not shrink with h
(measured: 1e-8 rad/s at h = 1e-7 s), so a velocity estimate would drive h to its minimum.
The velocity error is checked afterwards, globally: :func:`exuwalker.analysis.accuracy` compares
the step map with one at a tighter tolerance.
"""
from __future__ import annotations

import numpy as np

__all__ = ["LocalErrorControl", "RecordingControl", "ScheduledControl"]


class LocalErrorControl:
    """Accept/reject rule for one integration run: ``tol`` [m/s or rad/s] local displacement
    error per unit step, ``h_min`` [s] the smallest step it asks for. :meth:`accept` with every
    accepted state (the integrator's report of its start state included), :meth:`check` on every
    tentative step (returns None to accept or the step size to repeat it with). ``n_rejected``
    and ``n_accepted`` count the steps. ``needs_state``: the integrator passes the states
    (q, v, a); a control without it is called with None for them (it decides by time alone)."""

    needs_state = True

    def __init__(self, tol: float, h_min: float = 1e-6):
        self.tol, self.h_min = float(tol), float(h_min)
        self._prev = None
        self.n_rejected = 0
        self.n_accepted = 0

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
            return None
        limit = self.tol * h
        if e <= limit:
            return None
        self.n_rejected += 1
        return max(h * max(0.2, 0.9 * (limit / e) ** 0.5), self.h_min)

    def accept(self, t, q, v, a):
        self.n_accepted += 1
        self._prev = (t, np.array(q), np.array(v), np.array(a))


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

    The replay is exact only if the integrator proposes the recorded steps: Exudyn repeats a
    rejected step with min(0.75 h, requested), so a request above 0.75 h (a proposal just longer
    than the schedule's step) takes 0.75 h and every later step drifts off the schedule, by the
    integration error (~1e-4 in the walker's map, measured). ``n_off_schedule`` counts accepted
    steps that differ from the schedule's (relative ``REL_TOL``); the step map reports them.
    It decides by time alone (``needs_state`` False: the integrator does not read the states
    for it, 3 us of a 35 us time step).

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
        self._tol, self._h_min = tol, h_min
        self._tail = None               # the LocalErrorControl past the schedule's end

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
        elif self._tail is not None and t > self._t:
            self.n_tail_controlled += 1
        if self._tail is not None:
            self._tail.accept(t, q, v, a)
            self._t = t
            return
        if self._t is not None and t > self._t:
            if self.i < len(self.steps):
                h_s = self.steps[self.i]
                if abs(t - self._t - h_s) > self.REL_TOL * h_s:
                    self.n_off_schedule += 1
            self.i += 1
        self._t = t
        if self._tol is not None and self.steps and self.i >= len(self.steps) + self.TAIL_STEPS - 1:
            self.needs_state = True     # the next accepted step passes its state
