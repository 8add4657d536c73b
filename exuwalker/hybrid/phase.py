"""One phase integrator for every formulation: integrate, watch the guards and the failure
rules after every time step, locate the first guard that fires, hand the event back.

The formulation supplies the numerics through a :class:`PhaseBackend` (how to integrate from a
sample, how to read the solver's state as a sample, a trial step of given length, the witness
of a sample); samples are the formulation's own tuples with the time [s] first. The phase
integrator owns the event logic: which guard fired, regula falsi (Illinois) on the step length
of the crossing step until the bracket is shorter than ``event_tolerance``, the failure rules
at the located state. The integration then restarts at the event, so that the force law of
eq. (2) and the contact set never switch inside a time step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Protocol, Sequence

import numpy as np

from .guards import Guard
from .stepmap import StepFailure

__all__ = ["PhaseBackend", "PhaseEnd", "PhaseRules", "Window", "run_phase", "locate_crossing", "hermite3"]


class PhaseRules(Protocol):
    """The failure rules a phase is watched by (the walker's are
    :class:`exuwalker.walker.guards.FailureRules`): ``start_phase(w)`` at the phase's first
    witness; ``check(w, forces)`` after every time step and at a located event: ``(code, reason)``
    of the first rule the witness breaks, or None (``forces``: the force witnesses are
    settled and count)."""

    def start_phase(self, w: Optional[dict] = None) -> None: ...

    def check(self, w: dict, forces: bool = True): ...


@dataclass
class Window:
    """Integrate up to time ``t_end`` [s] with step ``h`` [s] (None: the backend's own adaptive
    step; with ``controlled`` the largest step of the backend's error control)."""
    t_end: float
    h: Optional[float]
    controlled: bool = True


@dataclass
class PhaseBackend:
    """The formulation's numerics for :func:`run_phase`.

    ``integrate(sample, t_end, h, post_step, controlled) -> bool`` integrates from a sample
    (``controlled``: under the backend's error control, if it has one); post_step(t) returns
    False to stop; False if the solver failed (a genuine solver failure: the backend
    raises programming errors and interrupts). ``current(t) -> sample`` reads the solver's
    state. ``trial(sample, dt) -> sample`` one trial step of length dt (raises StepFailure if
    it cannot be solved). ``witness(sample) -> dict``. ``error(t) -> str`` the solver's message
    after a failed integration. ``interpolate(a, b, t) -> sample`` (optional): the state at
    time t inside the time step from sample a to sample b (e.g. on :func:`hermite3`); with it an
    event is located on the step's interpolant instead of by trial steps."""
    integrate: Callable
    current: Callable
    trial: Callable
    witness: Callable
    error: Callable[[], str]
    interpolate: Optional[Callable] = None


@dataclass
class PhaseEnd:
    """How a phase ended: the ``guard`` that fired (None: the last window's end was reached),
    ``action`` (the guard's, ``graze``/the classification of a touch-down, or ``spurious``: the
    witness fired but the located value had not crossed, go on), the located
    ``sample`` and its witness ``w`` (the event state, appended to the samples), time ``t``."""
    guard: Optional[Guard]
    action: Optional[str]
    sample: tuple
    w: dict
    t: float


def run_phase(samples: list, backend: PhaseBackend, guards: Sequence[Guard], rules: PhaseRules,
              windows: Sequence[Window], event_tolerance: float, dt_min: float,
              classify: Optional[Callable] = None, bracket_from_previous: bool = True,
              max_steps: Optional[int] = None, end_ok: bool = False,
              settled_after: float = -math.inf, skip_start_report: bool = False) -> PhaseEnd:
    """Integrate from ``samples[-1]`` through the windows until a guard fires; samples are
    appended (the located event state last). ``classify(guard, w, t) -> action or None`` may
    refine a fired guard's action (None: not an event, go on; it may raise StepFailure).
    ``bracket_from_previous``: bracket the crossing from the sample before the crossing step's
    start, so that no trial step is much shorter than the step size (Exudyn's index-3 Newton
    fails for steps below ~1e-7 s). ``max_steps``: time steps per phase before the step size
    counts as collapsed. ``end_ok``: reaching the last window's end is a normal end (else
    StepFailure no_heel_strike). ``settled_after`` [s]: force witnesses (contact-force rules,
    settled-only guards) are trusted only after this time (index-3 multipliers oscillate,
    period 2, +-1800 N, for ~1 ms after a restart). ``skip_start_report``: ignore a post-step
    call at the start time (explicit solvers report their start). Failures raise
    StepFailure. The phase loop is one
    function (just above 80 lines) because its windows, the armed guards and the previous
    witness are shared state of the loop."""
    first = len(samples) - 1
    st = {"prev": backend.witness(samples[-1]), "hit": None, "n": 0}
    rules.start_phase(st["prev"])
    # latches of the guards' arming conditions (e.g. the swing foot has been up in this phase)
    was_armed = {g.name: g.armed(st["prev"]) for g in guards if g.armed is not None}
    t_start = samples[-1][0]

    def post_step(tt):
        if skip_start_report and tt <= samples[-1][0]:
            return True
        settled = tt > settled_after + 1e-12
        st["n"] += 1
        if max_steps is not None and st["n"] > max_steps:
            st["hit"] = StepFailure("solver_failure", f"more than {max_steps} time steps in one phase "
                                    "(step size collapsed)", tt)
            return False
        s_ = backend.current(tt)
        w = backend.witness(s_)
        samples.append(s_)
        f = rules.check(w, forces=settled)
        if f is not None:
            st["hit"] = StepFailure(f[0], f[1], tt)
            return False
        crossed = [g for g in guards if g.crossed(st["prev"], w, settled, was_armed.get(g.name))]
        # several guards can fire in one time step (seen: the swing knee leaving its cap
        # and the heel strike 0.14 and 0.74 of the way through one step): the earliest
        # crossing comes first (the located one is checked against the others, _locate)
        for g in sorted(crossed, key=lambda g: _crossing_fraction(g, st["prev"], w)):
            try:
                action = g.action if classify is None else classify(g, w, tt)
            except StepFailure as f:         # e.g. a touch-down beside the stance foot
                st["hit"] = f
                return False
            if action is None:
                was_armed[g.name] = False    # not an event (a graze): go on, re-arm when up
                break
            st["hit"], st["w"], st["action"] = g, w, action
            st["others"] = [o for o in crossed if o is not g]
            return False
        st["prev"] = w
        for g in guards:
            if g.armed is not None and not was_armed[g.name]:
                was_armed[g.name] = g.armed(w)
        return True

    ok = True
    for win in windows:
        if win.t_end <= samples[-1][0] + 1e-15:
            continue
        ok = backend.integrate(samples[-1], win.t_end, win.h, post_step, win.controlled)
        if not ok or st["hit"] is not None:
            break
    hit = st["hit"]
    if isinstance(hit, StepFailure):
        raise hit
    if hit is None:
        t_now = samples[-1][0]
        if not ok:
            raise StepFailure("solver_failure", backend.error() or "integrator failed", t_now)
        if end_ok:
            return PhaseEnd(None, None, samples[-1], st["prev"], t_now)
        raise StepFailure("no_heel_strike", f"no heel strike within {windows[-1].t_end - t_start:g} s", t_now)
    guard, action, others = hit, st["action"], st["others"]
    st["end"] = samples[-1]
    while True:
        end = _locate(samples, first, backend, guard, action, st["prev"], st["w"], rules,
                      event_tolerance, dt_min, classify, bracket_from_previous)
        if end.action == "spurious":
            return end
        earlier = [o for o in others if o.beyond(_located_value(o, end.w, end.sample))]
        if not earlier:
            return _checked(end, guard, rules, classify)
        # another guard of the step had crossed before the located event: locate that one
        # (from the step's end again)
        first_guard = earlier[0]
        first_action = first_guard.action if classify is None else classify(first_guard, st["w"], st["end"][0])
        if first_action is None:    # a graze first: the phase restarts at the located event
            return _checked(end, guard, rules, classify)
        samples[-1] = st["end"]
        others = [o for o in others if o is not first_guard]
        guard, action = first_guard, first_action


def _crossing_fraction(g: Guard, wa: dict, wb: dict) -> float:
    """Where in the time step from witness wa to wb the guard g crosses, on the secant of its
    value (0: at wa, 1: at wb), to order guards firing in one step."""
    ga, gb = g.value(wa), g.value(wb)
    return min(max(ga / (ga - gb), 0.0), 1.0) if ga != gb else 1.0


def _located_value(g: Guard, w: dict, s_) -> float:
    return g.locate_value(w, s_) if g.locate_value is not None else g.value(w)


def _checked(end: PhaseEnd, guard: Guard, rules, classify) -> PhaseEnd:
    """The located event after the failure rules at its state (and the classification of a
    touch-down there)."""
    f = rules.check(end.w)
    if f is not None and guard.action != "release_foot":
        raise StepFailure(f[0], f[1], end.t)
    action = end.action
    if classify is not None:
        action = classify(guard, end.w, end.t, located=True) or "graze"
    return PhaseEnd(guard, action, end.sample, end.w, end.t)


def _locate(samples, first, backend, guard, action, wa, wb, rules, tol, dt_min, classify, from_previous):
    """Locate the crossing of ``guard`` inside the last time step (regula falsi on its length):
    on the step's interpolant if the backend has one, else by trial steps. The located sample
    replaces the step's end in ``samples``; the failure rules are not yet checked there."""
    end = samples.pop()
    a = samples[-1]
    t_a, t_b = a[0], end[0]
    loc = guard.locate_value or (lambda w, s_: guard.value(w))
    ga, gb = loc(wa, a), loc(wb, end)
    if not guard.beyond(gb):
        # the witness fired but the located value (e.g. consistent multipliers instead of the
        # integrator's noisy ones) has not crossed: no event; the phase restarts from here
        samples.append(end)
        return PhaseEnd(guard, "spurious", end, wb, t_b)
    lo_off = 0.0
    k = len(samples) - 1
    if backend.interpolate is not None:
        # a step of zero length (a sample reported twice at one time): interpolate from the
        # last sample before it; none in this phase: trial steps (below)
        while samples[k][0] >= t_b and k > first:
            k -= 1
    if backend.interpolate is not None and samples[k][0] < t_b:
        if samples[k] is not a:
            a = samples[k]
            ga = loc(backend.witness(a), a)
        t_a = a[0]
        # the located state is a smooth function of the start state as long as the crossing
        # stays in this step, and continuous where it moves to the next (both interpolants pass
        # through the shared grid point); a trial step restarted from a sample jumped there by
        # the restart's error (measured: 3e-7 rad in the walker's map where a kneecap switch
        # moved across a 2e-5 s grid point), which spoilt finite-difference Jacobians
        dt_min = 0.0

        def trial(dt):
            s_ = backend.interpolate(a, end, t_a + dt)
            w = backend.witness(s_)
            g = loc(w, s_)
            return g, guard.beyond(g), (s_, w)
    else:
        if from_previous and len(samples) - 2 >= first and t_a > samples[first][0]:
            a = samples[-2]
            lo_off = t_a - a[0]
            t_a = a[0]

        def trial(dt):
            s_ = backend.trial(a, dt)
            w = backend.witness(s_)
            g = loc(w, s_)
            return g, guard.beyond(g), (s_, w)

    hi, res = locate_crossing(trial, lo_off, t_b - t_a, ga, gb, tol, dt_min)
    if hi <= 0.0:
        # the crossing was reported at the start state itself and no step of dt_min crosses:
        # a guard chattering on its switching surface (seen once in a design study: a stance
        # kneecap at psi = psi0 with psi_dot ~ 0)
        raise StepFailure("solver_failure", f"{guard.name} guard chattering at its switching surface", t_a)
    if res is None:
        res = trial(hi)[2]
    s_, w = res
    samples.append(s_)
    return PhaseEnd(guard, action, s_, w, t_a + hi)


def hermite3(t0, q0, v0, t1, q1, v1, t):
    """(q, dq/dt) at time t [s] in [t0, t1] on the cubic Hermite interpolant of q and its rate v
    at both ends (error O(h^4) in q, h = t1 - t0): dense output for an integrator without one."""
    h = t1 - t0
    s = (t - t0) / h
    b = (2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2)
    d = (6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s)
    terms = [np.asarray(q0, float), h * np.asarray(v0, float), np.asarray(q1, float), h * np.asarray(v1, float)]
    return sum(c * z for c, z in zip(b, terms)), sum(c * z for c, z in zip(d, terms)) / h


def locate_crossing(trial, lo, hi, f_lo, f_hi, tol, dt_min=0.0, max_iter=60):
    """Illinois regula falsi on a step length. ``trial(dt) -> (value, crossed, payload)``;
    the bracket has ``crossed`` False at ``lo`` and True at ``hi``. Stops when the bracket is
    shorter than ``tol`` [s]; trial steps are never shorter than ``dt_min``. Returns
    (hi, payload of the last trial if it was at hi, else None)."""
    side, res, res_dt = 0, None, None
    for _ in range(max_iter):
        dt = hi - (f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (hi - lo))
        if not (lo < dt < hi) or (hi - lo) < 4 * tol:
            dt = 0.5 * (lo + hi)
        dt = max(dt, dt_min)
        f, crossed, payload = trial(dt)
        if not crossed:
            lo, f_lo = dt, f
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi = dt, f
            res, res_dt = payload, dt
            if side == 1:
                f_lo *= 0.5
            side = 1
            if dt <= dt_min:
                break
        if hi - lo <= tol:
            break
    return hi, (res if res_dt == hi else None)
