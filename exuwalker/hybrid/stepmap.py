"""The step map: its failure type, its protocol and multi-step walks.

A step map P takes the section state x of eq. (6) just after a heel strike of leg 1 (leg 1 in
stance) and returns a :class:`~exuwalker.hybrid.results.StepResult` just after the next heel strike,
legs relabelled (leg 1 again in stance), or a failed result with its reason. Every formulation
implements :class:`StepMapProtocol`; :func:`exuwalker.exudyn.make_step_map` creates the
one a model asks for.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .results import StepResult, Trajectory

__all__ = ["StepFailure", "StepMapProtocol", "CAPABILITIES", "capability", "Walk", "walk", "finish_step"]


class StepFailure(Exception):
    """A physical or solver outcome that ends a step: ``code`` (a key of
    :data:`~exuwalker.hybrid.results.FAILURES`), ``reason`` (the real message) and time ``t`` [s] from
    the step start. Raised inside a step map and returned as a failed StepResult; programming
    errors are never turned into this."""

    def __init__(self, code: str, reason: str, t: float):
        super().__init__(f"{code}: {reason} at t = {t:.4f} s")
        self.code, self.reason, self.t = code, reason, t

    def result(self, x) -> StepResult:
        """The failed StepResult of a step from x."""
        return StepResult(x_start=x, ok=False, failure=self.code, reason=f"{self.reason} at t = {self.t:.4f} s")


@runtime_checkable
class StepMapProtocol(Protocol):
    """What analysis and studies need of a step map: the parameter record ``p`` and the call
    ``P(x, record=True) -> StepResult``.

    A step map may also offer the optional capabilities of :data:`CAPABILITIES`, each an
    attribute that is absent or None where the map lacks it; analyses read them through
    :func:`capability` (a plain callable is a step map without any)."""
    p: object

    def __call__(self, x, record: bool = True) -> StepResult: ...


#: the optional capabilities of a step map (:func:`capability`):
#:
#: - ``frozen_at(x, tangent=False)``: a context manager yielding P(x) computed with the map's
#:   error control, inside which the map replays that step schedule (smooth in x, for shooting);
#:   with ``tangent`` the result carries ``info["tangent_jacobian"]``;
#: - ``tangent_jacobian(x)``: DP(x) from the linearized step (one walking step) or None;
#: - ``finer()``: ``(P_fine, factor)``, the same map at a tolerance ``factor`` times smaller, for
#:   error estimates.
#: - ``step_levels(x, levels)``: the steps from x ending at each heel-strike level
#:   ``Disturbance(step_down=e)`` of ``levels``, a list of StepResults equal to one call per level
#:   (one integration for all; the reference walkers; the rough-terrain Markov chain uses it).
CAPABILITIES = ("frozen_at", "tangent_jacobian", "finer", "step_levels")


def capability(P, name: str):
    """The optional capability ``name`` (one of :data:`CAPABILITIES`) of step map ``P``, or
    None where ``P`` lacks it. Raises ``ValueError`` for a name that is not a declared capability."""
    if name not in CAPABILITIES:
        raise ValueError(f"{name!r} is not a step-map capability (one of {', '.join(CAPABILITIES)})")
    return getattr(P, name, None)


def finish_step(res, events, record, trajectory, monitors=None):
    """Attach the events, the constraint monitors (``info["monitors"]``, a dict of floats,
    inf where never observed) and, with ``record``, the trajectory (a callable) to a
    StepResult."""
    res.events = events
    if monitors is not None:
        res.info["monitors"] = dict(monitors)
    if record:
        res.trajectory = trajectory()
    return res


class Walk:
    """Several successive steps: ``steps`` (StepResults, the last one possibly failed),
    ``trajectory`` with physical leg identity (leg 1 = the stance leg of the first step) and
    time/position continued across steps, ``events`` as (time [s], label) per physical leg."""

    def __init__(self, steps, trajectory, events):
        self.steps, self.trajectory, self.events = steps, trajectory, events

    @property
    def completed(self):
        return [s for s in self.steps if s.ok]

    @property
    def outcome(self) -> dict:
        last = self.steps[-1] if self.steps else None
        if last is None or last.ok:
            return {"ok": True, "failure": None, "reason": f"walked {len(self.completed)} steps"}
        return {"ok": False, "failure": last.failure, "reason": last.reason, "step": len(self.steps)}


EVENT_LABELS = {"heel_strike": "HS", "knee_strike": "KS", "toe_off": "TO"}


def walk(P, x0, n_steps: int, record: bool = True, on_step=None) -> Walk:
    """Apply the step map n_steps times from x0 (stopping at a failure). Events are returned as
    (time [s], label) with labels like 'HS1', 'KS2' for the physical legs. ``on_step(k, r)`` is
    called after each step (e.g. to print progress)."""
    x = np.asarray(x0, float)
    steps, parts, events = [], [], []
    t0, x_off = 0.0, 0.0
    for k in range(n_steps):
        r = P(x, record=record)
        steps.append(r)
        if on_step is not None:
            on_step(k, r)
        stance_leg = 1 + (k % 2)                 # physical leg in stance during step k
        swing_leg = 3 - stance_leg
        if record and r.trajectory is not None:
            tr = r.trajectory if stance_leg == 1 else r.trajectory.swapped()
            parts.append(tr.shifted(t0, x_off))
        for e in r.events:
            leg = stance_leg if e.leg == 1 else swing_leg
            events.append((t0 + e.time, EVENT_LABELS[e.kind] + str(leg)))
        if not r.ok:
            break
        t0 += r.period
        x_off += r.step_length
        x = r.x_end
    traj = Trajectory.concatenate(parts) if parts else None
    return Walk(steps, traj, events)
