"""Disturbed walks from a gait's fixed point: the survival primitive of the robustness measures.

A disturbed walk *survives* if, after its disturbed steps, it takes up to ``n_steps`` steps
without a failure of the model's own rules and comes within ``tol`` (infinity norm of the
section state of eq. 6) of the fixed point; it stops early at that convergence and at a failure
(issue 33). The step after a step down stands its trailing foot on the floor it left
(:meth:`~exuwalker.walker.disturbance.Disturbance.after`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence, Union

import numpy as np

from ...walker.disturbance import Disturbance, DisturbanceUnsupported

__all__ = ["DisturbedWalk", "disturbed_walk", "step_sequence"]

#: a walk ends as "survived" when the section state is this close to the fixed point
#: (infinity norm, rad and rad/s: issue 33)
CONVERGED_TOL = 1e-4


@dataclass
class DisturbedWalk:
    """Outcome of one disturbed walk.

    Attributes
    ----------
    survived : bool or None
        True (converged to the fixed point), False (a failure of the model's rules, or no
        convergence within the steps), None (unknown: the step map cannot model the
        disturbance there, ``failure`` "unsupported").
    steps : int
        Steps completed (heel strikes).
    failure : str or None
        The failing step's code (:data:`~exuwalker.hybrid.results.FAILURES`),
        "not_converged" or "unsupported"; None if it survived.
    reason : str
        The real message.
    step_times : list of float
        The periods of the completed steps [s].
    step_lengths : list of float
        The lengths of the completed steps [m].
    distance : float
        The infinity norm of the last section state from the fixed point [rad, rad/s].
    x_end : numpy.ndarray or None
        That state (eq. 6 [rad, rad/s]).
    """
    survived: Optional[bool]
    steps: int
    failure: Optional[str] = None
    reason: str = ""
    step_times: list = field(default_factory=list)
    step_lengths: list = field(default_factory=list)
    distance: float = float("nan")
    x_end: Optional[np.ndarray] = None

    def to_dict(self) -> dict:
        """The walk as plain values.

        Returns
        -------
        dict
            Keys survived, steps, failure, reason, step_times [s], step_lengths [m], distance
            (``x_end`` left out).
        """
        return dict(survived=self.survived, steps=self.steps, failure=self.failure, reason=self.reason,
                    step_times=[float(t) for t in self.step_times],
                    step_lengths=[float(s) for s in self.step_lengths],
                    distance=float(self.distance))


def step_sequence(disturbances) -> list:
    """The per-step disturbances as a list.

    Parameters
    ----------
    disturbances : Disturbance, sequence of Disturbance or None, or None
        A single Disturbance (the first step), a sequence of them (None entries: undisturbed
        steps) or None.

    Returns
    -------
    list
        One entry (Disturbance or None) per disturbed step; empty for None.

    Raises
    ------
    TypeError
        An entry of the sequence is neither a Disturbance nor None.
    """
    if disturbances is None:
        return []
    if isinstance(disturbances, Disturbance):
        return [disturbances]
    seq = list(disturbances)
    for d in seq:
        if d is not None and not isinstance(d, Disturbance):
            raise TypeError(f"disturbances: expected Disturbance or None entries, got {type(d).__name__}")
    return seq


def disturbed_walk(step_map, x_star, disturbances: Union[Disturbance, Sequence, None],
                   n_steps: int = 50, tol: float = CONVERGED_TOL, converge_early: bool = True) -> DisturbedWalk:
    """Walk from the fixed point ``x_star`` with ``disturbances``.

    The disturbances are those of :func:`step_sequence`; the walk goes on for at most
    ``n_steps`` steps after the last disturbed one (module description).

    Parameters
    ----------
    step_map : callable
        ``P(x, record=False, disturbance=None) -> StepResult`` of the gait's model.
    x_star : array_like
        The fixed point (eq. 6) [rad, rad/s].
    disturbances : Disturbance, sequence of Disturbance or None, or None
        The first step's disturbance, or one per step.
    n_steps : int, optional
        Steps after the disturbed ones before the walk counts as not converged.
    tol : float, optional
        Convergence [rad, rad/s]: infinity norm of ``x_k - x_star``.
    converge_early : bool, optional
        Stop at the first step within ``tol`` after the disturbed ones (else walk all steps,
        e.g. for the gait sensitivity norm's step times).

    Returns
    -------
    DisturbedWalk
        The walk's outcome; a failing step or a disturbance the map cannot model ends it
        (``failure``, ``reason`` naming the step).

    Raises
    ------
    ValueError
        ``n_steps`` < 1.
    TypeError
        A bad entry in ``disturbances`` (:func:`step_sequence`).
    """
    if n_steps < 1:
        raise ValueError(f"disturbed_walk: n_steps must be >= 1, got {n_steps}")
    x_star = np.asarray(x_star, float)
    seq = step_sequence(disturbances)
    total = len(seq) + int(n_steps)
    x = x_star.copy()
    out = DisturbedWalk(survived=False, steps=0)
    prev: Optional[Disturbance] = None
    for k in range(total):
        d = seq[k] if k < len(seq) else None
        if prev is not None:
            d = prev.after(d)
        try:
            r = step_map(x, record=False, disturbance=d)
        except DisturbanceUnsupported as e:
            out.survived, out.failure, out.reason = None, "unsupported", f"step {k + 1}: {e}"
            return out
        if not r.ok:
            out.failure, out.reason = r.failure, f"step {k + 1}: {r.reason}"
            return out
        out.steps += 1
        out.step_times.append(float(r.period))
        out.step_lengths.append(float(r.step_length))
        x = np.asarray(r.x_end, float)
        out.x_end = x
        out.distance = float(np.max(np.abs(x - x_star)))
        prev = d if (d is not None and d.step_down != 0.0) else None
        if converge_early and k + 1 >= len(seq) and out.distance < tol:
            out.survived = True
            return out
    if out.distance < tol:
        out.survived = True
    else:
        out.failure = "not_converged"
        out.reason = f"{out.steps} steps without coming within {tol:g} of the fixed point " \
                     f"(distance {out.distance:.3g})"
    return out
