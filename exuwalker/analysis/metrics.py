"""The metrics of a gait's step (paper Sec. IV [1]_).

Period, step length, speed, cost of transport, the friction the contacts need, the swing
foot's clearance, the knee strike's time.

References
----------
.. [1] *Modeling, Validation, and Design Investigation of a Passive Biped Walker with Knees
   and Biomimetic Feet*, Sec. IV, eq. (7).
"""
from __future__ import annotations

import math

import numpy as np

from ..hybrid.results import StepResult
from ..walker.guards import clearance_watched

__all__ = ["gait_metrics"]


def gait_metrics(P, r: StepResult) -> dict:
    """Metrics of one step of a gait.

    Parameters
    ----------
    P : callable
        The step map that took the step; its model ``P.p`` (if any) gives the slope, masses and
        gravity.
    r : StepResult
        The step (its events and monitors; its trajectory when recorded).

    Returns
    -------
    dict
        Keys period [s], step_length [m], speed [m/s];
        cot (eq. 7, ``sin|alpha|``; with a model);
        knee_strike_time [s] (NaN without a knee strike);
        double_stance_time [s] (the toe-off's time, 0 without one);
        min_clearance [m] (the smallest swing-foot gap in single stance from lift-off to the
        knee strike: the ``clearance`` monitor, :data:`~exuwalker.walker.guards.MONITORS`, also
        without a recorded trajectory; NaN if never observed);
        knee_collapse_margin_deg [deg] (the smallest stance-knee angle above the collapse
        limit);
        impact_energy_loss [J] (at the heel strike).
        With a recorded trajectory also: cot_energy (energy lost / (weight x distance); with
        a model);
        friction_needed (peak ``|F_t| / F_n`` of the stance foot); min_normal_force [N] (the
        stance foot's smallest normal force after the first sample).
    """
    p = getattr(P, "p", None)
    d = dict(period=r.period, step_length=r.step_length, speed=r.speed)
    if p is not None:
        d["cot"] = abs(math.sin(p.slope))
    d["knee_strike_time"] = r.event_time("knee_strike")
    to = r.event_time("toe_off")
    d["double_stance_time"] = 0.0 if math.isnan(to) else to
    mon = r.info.get("monitors") or {}
    if "clearance" in mon:
        d["min_clearance"] = mon["clearance"] if math.isfinite(mon["clearance"]) else float("nan")
    if "knee_margin" in mon and math.isfinite(mon["knee_margin"]):
        d["knee_collapse_margin_deg"] = math.degrees(mon["knee_margin"])
    hs = [e for e in r.events if e.kind == "heel_strike"]
    if hs:
        d["impact_energy_loss"] = hs[-1].info.get("energy_loss", float("nan"))
    tr = r.trajectory
    if tr is not None and len(tr.t) > 2:
        if p is not None:
            m_tot = p.M + 2 * (p.m_a + p.m_b)
            E_post = tr.energy[-1] - d.get("impact_energy_loss", 0.0)
            d["cot_energy"] = (tr.energy[0] - E_post) / (m_tot * p.g * r.step_length)
            if tr.gap is not None and "clearance" not in mon:
                # a formulation without monitors: the same definition on the recorded samples
                d["min_clearance"] = _trajectory_clearance(tr, p, d["knee_strike_time"])
        Fn, Ft = tr.force[:, 1], tr.force[:, 0]
        ok = Fn > 1e-9
        d["friction_needed"] = float(np.max(np.abs(Ft[ok]) / Fn[ok])) if np.any(ok) else float("nan")
        d["min_normal_force"] = float(np.min(Fn[1:]))
    return d


def _trajectory_clearance(tr, p, t_knee_strike) -> float:
    """The clearance monitor (:func:`~exuwalker.walker.guards.clearance_watched`) on recorded
    samples [m] (NaN if no sample is watched)."""
    rel = tr.contact_x[:, 1] - tr.contact_x[:, 0]
    flexed = np.maximum.accumulate(tr.q[:, 5] < p.psi0) & (not p.knee_locked)
    struck = tr.t >= t_knee_strike if math.isfinite(t_knee_strike) else np.zeros(len(tr.t), bool)
    single = tr.force[:, 3] == 0.0
    gap = tr.gap[:, 1]
    # the highest gap before each sample since lift-off (double stance: the foot on the ground)
    gap_max = np.r_[0.0, np.maximum.accumulate(np.where(single, gap, 0.0))[:-1]]
    watched = np.array([clearance_watched(g, gm, a, p.leg_length, f, k)
                        for g, gm, a, f, k in zip(gap, gap_max, rel, flexed, struck)])
    watched &= single
    return float(np.min(gap[watched])) if np.any(watched) else float("nan")
