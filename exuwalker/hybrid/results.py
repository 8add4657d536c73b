"""Result records shared by every step map (Exudyn model and reference formulation).

A step map takes the section state x of eq. (6) just after a heel strike of leg 1 (leg 1 in
stance) and returns a :class:`StepResult`: the section state just after the next heel strike,
relabelled so that leg 1 is again the stance leg, or a failure with its reason.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Optional

import numpy as np

__all__ = ["Event", "Trajectory", "StepResult", "FAILURES", "EVENT_KINDS", "hermite_resample"]

#: event kinds: knee strike (swing knee reaches its cap), heel strike, toe off
EVENT_KINDS = ("knee_strike", "heel_strike", "toe_off")

#: failure codes -> short explanation
FAILURES = {
    "fall": "hip too low or moving backwards",
    "knee_collapse": "stance knee flexed away from its cap",
    "scuffing": "swing foot touched the ground before it was ahead of the stance foot",
    "stance_liftoff": "stance foot normal force became tensile in single stance",
    "slip": "tangential ground force exceeded friction",
    "no_heel_strike": "no heel strike within the step time limit",
    "solver_failure": "the integrator failed",
    "invalid_state": "the state is not admissible",
}


@dataclass
class Event:
    """A located event: ``kind`` in EVENT_KINDS, ``time`` [s] from the step start, ``leg``
    (1 = stance leg of this step, 2 = swing leg), ``info`` (e.g. impulses, energy loss)."""
    kind: str
    time: float
    leg: int
    info: dict = field(default_factory=dict)

    def to_dict(self):
        return {"kind": self.kind, "time": self.time, "leg": self.leg,
                **{k: _plain(v) for k, v in self.info.items()}}


@dataclass
class Trajectory:
    """Samples of one step. ``t`` [s] (n,); ``q`` (n, 6) = [h_x, h_y, theta1, psi1, theta2,
    psi2] of eq. (1) (hip in the ground frame [m], angles world [rad]); ``qd`` (n, 6) rates;
    ``force`` (n, 4) = ground forces on foot 1 (tangential, normal) and foot 2 [N] (normal > 0
    pushes the foot up, 0 when off the ground); ``contact_x`` (n, 2) ground-frame x of each
    foot's lowest point [m]; ``energy`` (n,) total mechanical energy [J]; ``gap`` (n, 2)
    height of each foot's lowest point above the ground [m]."""
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    force: np.ndarray
    contact_x: np.ndarray
    energy: np.ndarray
    gap: Optional[np.ndarray] = None

    def swapped(self) -> "Trajectory":
        """Same samples with legs 1 and 2 exchanged."""
        sq = [0, 1, 4, 5, 2, 3]
        return Trajectory(self.t, self.q[:, sq], self.qd[:, sq], self.force[:, [2, 3, 0, 1]],
                          self.contact_x[:, ::-1], self.energy,
                          None if self.gap is None else self.gap[:, ::-1])

    def shifted(self, t0: float, x0: float) -> "Trajectory":
        """Same samples with time and ground-frame x offsets added."""
        q = self.q.copy()
        q[:, 0] += x0
        return Trajectory(self.t + t0, q, self.qd, self.force, self.contact_x + x0, self.energy, self.gap)

    @staticmethod
    def concatenate(parts) -> "Trajectory":
        parts = list(parts)
        fields = ["t", "q", "qd", "force", "contact_x", "energy"]
        if all(p.gap is not None for p in parts):
            fields.append("gap")
        return Trajectory(*(np.concatenate([getattr(p, f) for p in parts]) for f in fields))


@dataclass
class StepResult:
    """Outcome of one walking step from the section state ``x_start`` (eq. 6).

    ``ok``: a heel strike ended the step; then ``x_end`` is the relabelled section state after
    it. Otherwise ``failure`` is a code of FAILURES and ``reason`` says what happened.
    ``period`` [s] heel strike to heel strike; ``step_length`` [m] along the ground between
    the stance contact points at successive heel strikes; ``speed`` [m/s] of the hip along the
    ground, averaged over the step; ``events`` in time order; ``trajectory`` if recorded."""
    x_start: np.ndarray
    ok: bool
    x_end: Optional[np.ndarray] = None
    failure: Optional[str] = None
    reason: str = ""
    period: float = float("nan")
    step_length: float = float("nan")
    speed: float = float("nan")
    events: list = field(default_factory=list)
    trajectory: Optional[Trajectory] = None
    info: dict = field(default_factory=dict)

    def event_time(self, kind: str, leg: Optional[int] = None) -> float:
        """Time of the first event of that kind (and leg), NaN if none."""
        for e in self.events:
            if e.kind == kind and (leg is None or e.leg == leg):
                return e.time
        return float("nan")

    def to_dict(self, trajectory: bool = False) -> dict:
        d = {"ok": self.ok, "failure": self.failure, "reason": self.reason,
             "x_start": _plain(self.x_start), "x_end": _plain(self.x_end),
             "period": self.period, "step_length": self.step_length, "speed": self.speed,
             "events": [e.to_dict() for e in self.events],
             **{k: _plain(v) for k, v in self.info.items()}}
        return d


def _plain(v):
    """JSON-friendly version of numbers, arrays and dicts (NaN and inf -> None)."""
    if v is None:
        return None
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return v


def hermite_resample(t_src, q_src, qd_src, t):
    """Cubic Hermite interpolation of samples (t_src, q_src, qd_src) at times t; zero-length
    intervals (impacts: the same time twice) are never interpolated across."""
    t_src = np.asarray(t_src)
    out = np.empty((len(t), q_src.shape[1]))
    idx = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, len(t_src) - 2)
    for k, (tk, i) in enumerate(zip(t, idx)):
        while i + 1 < len(t_src) - 1 and t_src[i + 1] <= tk and t_src[i + 1] == t_src[i]:
            i += 1
        h = t_src[i + 1] - t_src[i]
        if h <= 0:
            out[k] = q_src[i]
            continue
        s = min(max((tk - t_src[i]) / h, 0.0), 1.0)
        h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
        h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        out[k] = h00 * q_src[i] + h10 * h * qd_src[i] + h01 * q_src[i + 1] + h11 * h * qd_src[i + 1]
    return out
