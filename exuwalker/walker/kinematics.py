"""Walker kinematics from the minimal state x of eq. (6), pure numpy (no Exudyn).

Frames: the *ground frame* has x along the slope (downhill for slope < 0, the walking
direction) and y along the ground normal; the ground is the line y = 0. World angles (theta,
psi of eq. 1) become ground-frame angles by subtracting the slope: phi = theta - slope.
A thigh at ground-frame angle phi points from hip to knee along (sin phi, -cos phi).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: [m] how far a section state may put the trailing foot into the ground (numerical states:
#: fixed points of another foot representation, finite-difference perturbations)
PENETRATION_TOL = 1e-4

__all__ = ["PENETRATION_TOL", "Pose", "pose", "velocities", "swing_foot_gap", "rot", "cross_w"]


def rot(phi: float) -> np.ndarray:
    """2x2 rotation matrix [rad]."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


def cross_w(w: float, r) -> np.ndarray:
    """Planar omega x r: velocity of a point at r from the rotation centre [m/s]."""
    return np.array([-w * r[1], w * r[0]])


def _down(phi):
    return np.array([math.sin(phi), -math.cos(phi)])


@dataclass
class Pose:
    """Positions in the ground frame [m] and ground-frame angles [rad]; index 0 = leg 1."""
    hip: np.ndarray
    knee: list
    thigh_com: list
    shank_com: list
    phi_thigh: list
    phi_shank: list
    foot_low: list          # lowest point of each foot curve (contact point when on the ground)

    def bodies(self):
        """(x, y, phi) of the five bodies in the order hip, thigh1, shank1, thigh2, shank2."""
        return [(*self.hip, 0.0), (*self.thigh_com[0], self.phi_thigh[0]), (*self.shank_com[0], self.phi_shank[0]),
                (*self.thigh_com[1], self.phi_thigh[1]), (*self.shank_com[1], self.phi_shank[1])]


def pose(p, foot, x4, stance: int = 0, contact_x: float = 0.0) -> Pose:
    """Pose for angles x4 = [theta1, psi1, theta2, psi2] (world, rad) with leg ``stance``
    (0 or 1) touching the ground at (contact_x, 0)."""
    th = (x4[0] - p.slope, x4[2] - p.slope)
    sh = (x4[0] + x4[1] - p.slope, x4[2] + x4[3] - p.slope)
    knee = [None, None]
    s = stance
    r = np.array(foot.lowest(sh[s]))
    knee[s] = np.array([contact_x, 0.0]) - r
    hip = knee[s] - p.L_a * _down(th[s])
    o = 1 - s
    knee[o] = hip + p.L_a * _down(th[o])
    thigh_com = [hip + p.l_a * _down(th[i]) for i in range(2)]
    shank_com = [knee[i] + rot(sh[i]) @ np.array([p.l_bx, -p.l_b]) for i in range(2)]
    low = [knee[i] + np.array(foot.lowest(sh[i])) for i in range(2)]
    return Pose(hip, knee, thigh_com, shank_com, list(th), list(sh), low)


def velocities(p, foot, x, stance: int = 0, contact_x: float = 0.0):
    """Velocities (vx, vy, omega) of the five bodies (hip, thigh1, shank1, thigh2, shank2) for
    the state x of eq. (6), with the stance foot rolling (contact point at rest)."""
    P = pose(p, foot, x[:4], stance, contact_x)
    w_th = (x[4], x[6])
    w_sh = (x[4] + x[5], x[6] + x[7])
    s, o = stance, 1 - stance
    C = P.foot_low[s]
    v_knee = [None, None]
    v_knee[s] = cross_w(w_sh[s], P.knee[s] - C)
    v_hip = v_knee[s] + cross_w(w_th[s], P.hip - P.knee[s])
    v_knee[o] = v_hip + cross_w(w_th[o], P.knee[o] - P.hip)
    out = [(*v_hip, 0.0)]
    for i in range(2):
        v_t = v_hip + cross_w(w_th[i], P.thigh_com[i] - P.hip)
        v_s = v_knee[i] + cross_w(w_sh[i], P.shank_com[i] - P.knee[i])
        out += [(*v_t, w_th[i]), (*v_s, w_sh[i])]
    return out


def swing_foot_gap(p, foot, x4, stance: int = 0) -> float:
    """Height of the swing foot's lowest point above the ground [m] (negative = penetration)."""
    return float(pose(p, foot, x4, stance).foot_low[1 - stance][1])
