"""Cross-field rules of a model file: values that are each in range but together describe a
walker that cannot be built or cannot start (docs/model.md, "Valid region").

Each rule raises :class:`~exuwalker.walker.params.ModelError` with one line naming the field,
its value and the bound it breaks, before any computation. The rules, in the shank frame
(origin at the knee, y along the shank from ankle to knee, the ankle at (0, -L_b)):

* ``thigh.com <= thigh.length`` and ``shank.com <= shank.length``: a centre of mass lies on
  its segment.
* ``segment.inertia <= mass * length^2`` (about the COM): no rigid body of that mass and
  length has more.
* ``shank.com_offset`` lies within the shank-and-foot body across the shank: between
  ``-max(L_b / 2, heel reach)`` and ``max(L_b / 2, toe reach)``, where the reaches are how far
  the sole extends behind and ahead of the shank axis (a segment no wider than half its
  length, the foot part of it).
* the sole below an upright shank (the contact point of ``Foot.contact(0)``) lies below the
  knee and within one shank length of the ankle: ``p_y < 0`` and ``|p - ankle| <= L_b`` (a
  foot that is part of the shank, not a second leg).
* an arc sole contains the point below an upright shank: ``heel_deg <= 0 <= toe_deg``.
* ``initial_state``: a free knee at most max(5 deg, weight torque / knee.stiffness) beyond its
  cap psi0 (:func:`check_knees_behind_caps`); the hip and both knees above the ground, the hip above
  ``solver.fall_height * leg length`` (below it the step map's first check is a fall at
  t = 0), and the swing foot not below the ground by more than ``PENETRATION_TOL``.

Geometry only (numpy); nothing here integrates the walker.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["check_segments", "check_shank_and_foot", "check_initial_state"]


def _error(msg: str):
    from .errors import ModelError
    return ModelError(msg)


def check_segments(spec) -> None:
    """COM on its segment, inertia at most mass * length^2, a free knee with a stiffness."""
    for seg in ("thigh", "shank"):
        b = getattr(spec, seg)
        if b.com > b.length:
            raise _error(f"{seg}.com must be <= {seg}.length ({b.length:g} m), got {b.com:g}")
    for seg in ("thigh", "shank"):
        b = getattr(spec, seg)
        if b.inertia > b.mass * b.length ** 2:
            raise _error(f"{seg}.inertia must be <= {seg}.mass * {seg}.length^2 "
                         f"({b.mass * b.length ** 2:.6g} kg m^2), got {b.inertia:g}")
    if spec.knee.locked is False and spec.knee.stiffness <= 0:
        raise _error(f"knee.stiffness must be > 0 for a free knee, got {spec.knee.stiffness}")


def _sole_points(foot) -> np.ndarray:
    """(n, 2) points of the sole, shank frame [m]."""
    return np.atleast_2d(np.asarray(foot.outline(), float))


def check_shank_and_foot(p, foot) -> None:
    """The foot below the knee and within one shank length of the ankle, the shank's COM
    within the shank-and-foot body (module docstring)."""
    check_arc_sole(p)
    L_b = p.L_b
    px, py, _ = (round(v, 12) + 0.0 for v in foot.contact(0.0))
    where = _foot_field(p)
    if not py < 0.0:
        raise _error(f"{where}: the sole below an upright shank must lie below the knee (y < 0 in the shank "
                     f"frame), got ({px:.4g}, {py:.4g}) m")
    reach = math.hypot(px, py + L_b)
    if reach > L_b * (1 + 1e-12):
        raise _error(f"{where}: the sole below an upright shank must lie within shank.length ({L_b:g} m) of the "
                     f"ankle (0, {-L_b:g}), got ({px:.4g}, {py:.4g}) m, {reach:.4g} m away")
    P = _sole_points(foot)
    lo = min(-L_b / 2, float(P[:, 0].min()))
    hi = max(L_b / 2, float(P[:, 0].max()))
    if not lo <= p.l_bx <= hi:
        raise _error(f"shank.com_offset must lie within the shank and foot, {lo:.4g} .. {hi:.4g} m "
                     f"(half the shank length or the sole's reach), got {p.l_bx:g}")


def check_arc_sole(p) -> None:
    """An arc sole contains the point below an upright shank (as a point set must):
    ``heel_deg <= 0 <= toe_deg``."""
    f = p.foot
    if f.type == "arc" and not f.heel_deg <= 0.0 <= f.toe_deg:
        raise _error(f"foot.heel_deg must be <= 0 <= foot.toe_deg (the sole contains the point below an upright "
                     f"shank), got heel_deg {f.heel_deg:g}, toe_deg {f.toe_deg:g}")


def _foot_field(p) -> str:
    f = p.foot
    return {"point": "foot.position", "arc": "foot.center", "rollover": "foot.scale"}.get(
        f.type, "foot.file" if getattr(f, "file", None) is not None else "foot.points")


def check_initial_state(p, foot, x0) -> None:
    """Hip and knees above the ground, the hip above the fall height, the swing foot not in
    the ground (module docstring); ``x0`` the section state (rad, rad/s)."""
    from .kinematics import PENETRATION_TOL, pose
    P = pose(p, foot, x0[:4])
    L = p.leg_length
    h = float(P.hip[1])
    deg = [f"{math.degrees(v):.4g}" for v in x0[:4]]
    if not h > 0.0:
        raise _error(f"initial_state.theta1_deg {deg[0]} (psi1_deg {deg[1]}) puts the hip {-h * 1e3:.1f} mm "
                     f"below the ground")
    y = float(P.knee[0][1])
    if not y > 0.0:
        raise _error(f"initial_state.psi1_deg {deg[1]} (theta1_deg {deg[0]}) puts the stance knee (leg 1) "
                     f"{-y * 1e3:.1f} mm below the ground")
    y = float(P.knee[1][1])
    if not y > 0.0:
        raise _error(f"initial_state.theta2_deg {deg[2]} puts the swing knee (leg 2) {-y * 1e3:.1f} mm below "
                     f"the ground")
    fall = p.solver.fall_height * L
    if not h >= fall:
        raise _error(f"initial_state.theta1_deg {deg[0]} (psi1_deg {deg[1]}) puts the hip {h:.4g} m above the "
                     f"ground, below solver.fall_height x leg length ({fall:.4g} m): the walker starts fallen")
    gap = float(P.foot_low[1][1])
    if gap < -PENETRATION_TOL:
        raise _error(f"initial_state: swing foot (leg 2) is {-gap * 1e3:.3f} mm below the ground "
                     f"(tolerance {PENETRATION_TOL * 1e3:g} mm)")
    check_knees_behind_caps(p, x0)


#: a start may put a free knee this far beyond its cap at least [deg] (the nominal's x* has
#: the swing knee 0.11 deg into its cap)
CAP_MARGIN_DEG = 5.0


def check_knees_behind_caps(p, x0) -> None:
    """A free knee starts at most max(CAP_MARGIN_DEG, W / k) beyond its cap psi0, W = (M +
    2 m_a + 2 m_b) g L the walker's weight torque over its leg length [N m], k the cap
    stiffness: further in, the cap would have to hold more than the walker's weight can press
    into it (a knee through its kneecap)."""
    if p.knee_locked or p.k <= 0:
        return
    W = (p.M + 2 * p.m_a + 2 * p.m_b) * p.g * p.leg_length
    limit = max(math.radians(CAP_MARGIN_DEG), W / p.k)
    for i, name in ((1, "psi1_deg"), (3, "psi2_deg")):
        beyond = x0[i] - p.psi0
        if beyond > limit:
            raise _error(f"initial_state.{name} {math.degrees(x0[i]):.4g} is {math.degrees(beyond):.3g} deg beyond "
                         f"the kneecap (knee.psi0_deg {math.degrees(p.psi0):.4g}): at most "
                         f"{math.degrees(limit):.3g} deg (max({CAP_MARGIN_DEG:g} deg, the weight's torque / "
                         f"knee.stiffness))")
