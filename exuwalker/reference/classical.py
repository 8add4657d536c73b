"""Classical reference walkers for robustness checks: the compass gait and Garcia's simplest walker.

Written from the equations of motion (derived here, see below), independently of the Exudyn
model and of :mod:`exuwalker.reference`'s five-body formulation: nothing here imports
exuwalker's dynamics; only the parameter record (:func:`CompassGaitWalker.from_model`), the
result record :class:`~exuwalker.hybrid.results.StepResult` and the disturbance record are
shared, so that the robustness analyses run on these walkers unchanged.

Both walkers are step maps of the same protocol as :func:`exuwalker.exudyn.make_step_map`:
``P(x, record=False, disturbance=None)`` takes the section state x (eq. 6: the 8 entries of
:data:`~exuwalker.walker.params.STATE_NAMES` just after a heel strike, world angles [rad] and
rates [rad/s]; the knee angles psi are 0) and returns a StepResult (``ok``, ``x_end``,
``failure``, ``reason``, ``period`` [s], ``step_length`` [m], ``speed`` [m/s]).

Model (ground frame: x down the slope along the ground, y along its normal; the slope
``alpha`` < 0 descends along +x as in the model files). phi_i = theta_i - alpha is the angle of
leg i (hip -> foot) from the ground's downward normal, counter-clockwise positive; the stance
foot is at the origin, the hip at -L u(phi_1), u(phi) = (sin phi, -cos phi), w(phi) = u'(phi).

* Compass gait (Goswami et al. 1998; Drake's CompassGait): hip mass m_h, legs of length L,
  mass m at distance c from the hip, inertia I about it. Lagrange's equations give
  M(phi) phi'' = Q with M11 = m_h L^2 + m (L - c)^2 + m L^2 + I, M22 = m c^2 + I,
  M12 = -m L c cos(phi1 - phi2), Q1 = A g sin(phi1 + alpha) + m L c sin(phi1 - phi2) phi2'^2
  - F L cos(phi1), Q2 = -m c g sin(phi2 + alpha) - m L c sin(phi1 - phi2) phi1'^2, A = m_h L +
  m (L - c) + m L, F the push on the hip along +x. Heel strike: a perfectly plastic impact of
  the swing foot, the trailing foot released (KKT system of the floating 4-DOF walker).
* Simplest walker (Garcia et al. 1998, beta -> 0): hip mass M on massless legs with point feet
  of vanishing mass: phi1'' = (g/L) sin(phi1 + alpha) - F cos(phi1) / (M L) (the hip on its
  leg), phi2'' = phi1'' cos(phi) - phi1'^2 sin(phi) - (g/L) sin(phi2 + alpha), phi = phi1 -
  phi2 (the swing foot a pendulum hanging from the accelerating hip; with F = 0 these are
  Garcia's eqs. 2-3). Heel strike: the hip keeps its velocity normal to the new stance leg,
  the released foot its angular momentum about the hip: phi1+ = phi2-, phi2+ = phi1-,
  phi1'+ = c phi1'-, phi2'+ = c^2 phi1'-, c = cos(phi1- - phi2-) (Garcia's eq. 4 for a level
  heel strike).

The floor behind the stance contact (``Disturbance.trailing_floor``) is not modelled: these
walkers ignore scuffing and have point feet, so it could only matter for the rule below on a
touch-down behind the stance foot, which is applied at the heel-strike level.

Events and rules (issue 33's contract, the model files' defaults): the swing foot's height
above the slope plane through the stance contact is L (cos phi1 - cos phi2); a heel strike is
the first downward crossing of -d (``disturbance.step_down`` d, < 0 a step up) after the foot
was more than 1e-7 m above that level, at least ``hs_min_distance`` ahead of the stance foot
(crossings nearer, the foot passing through the ground beside the stance foot, are grazes and
ignored: scuffing is ignored); a crossing behind the stance foot with the foot moving backward
is a fall. A fall is also the hip below ``fall_height`` L or moving backwards; a stance normal
force < 0 is ``stance_liftoff``; no heel strike within ``max_step_time`` is
``no_heel_strike``. The push (``disturbance.push_impulse`` I over ``push_duration`` D): F =
I / D along +x on the hip from the first instant its along-slope offset from the stance contact
is 0 (phi1 = 0; from the start if it is >= 0 there), for D or until the heel strike.

Integration: classical fixed-step Runge-Kutta (RK4, compiled with numba), every event located
by regula falsi (Illinois) on a partial RK4 step from the step before it, the push switched on
at its located start and off at its end exactly. The default step (3.2e-3 sqrt(L/g): 1e-3 s for a 1 m leg at
9.81 m/s^2) reproduces Drake's compass-gait limit cycle to ~3e-11 (benchmarks/
robustness_reference.py halves it to show the error).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit

from ..hybrid.results import StepResult

from ..walker.disturbance import Disturbance

__all__ = ["CompassGaitWalker", "SimplestWalker", "Disturbance"]



def _compiled(fn):
    """``fn`` compiled by numba, cached on disk where a cache folder is writable (else
    compiled again in every process, ~15 s for this module)."""
    try:
        return njit(cache=True)(fn)
    except RuntimeError:                 # numba: "cannot cache function ...: no locator available"
        return njit(fn)


LIFT_TOL = 1e-7          # [m] the foot must have been this far above the heel-strike level

# status codes of the compiled step
_OK, _FALL_LOW, _FALL_BACK, _LIFTOFF, _NO_HS, _FALL_BEHIND, _TRAILING = range(7)
_FAILURES = {_FALL_LOW: "fall", _FALL_BACK: "fall", _LIFTOFF: "stance_liftoff",
             _NO_HS: "no_heel_strike", _FALL_BEHIND: "fall", _TRAILING: "fall"}


# ------------------------------------------------------------------------------ dynamics
@_compiled
def _accel4(kind, par, p1, p2, d1, d2, F):
    """phi1'', phi2'' and the stance foot's normal force [N] at the state (phi1, phi2, phi1',
    phi2') under the hip push F [N] along +x."""
    if kind == 0:
        mh, m, c, I, L, g, al = par[0], par[1], par[2], par[3], par[4], par[5], par[6]
        D = p1 - p2
        K = m * L * c
        A = mh * L + m * (L - c) + m * L
        M11 = mh * L * L + m * (L - c) ** 2 + m * L * L + I
        M22 = m * c * c + I
        M12 = -K * math.cos(D)
        Q1 = A * g * math.sin(p1 + al) + K * math.sin(D) * d2 * d2 - F * L * math.cos(p1)
        Q2 = -m * c * g * math.sin(p2 + al) - K * math.sin(D) * d1 * d1
        det = M11 * M22 - M12 * M12
        a1 = (M22 * Q1 - M12 * Q2) / det
        a2 = (M11 * Q2 - M12 * Q1) / det
        may = -A * (math.sin(p1) * a1 + math.cos(p1) * d1 * d1) \
            + m * c * (math.sin(p2) * a2 + math.cos(p2) * d2 * d2)
        fn = may + (mh + 2 * m) * g * math.cos(al)
    else:
        M, L, g, al = par[0], par[1], par[2], par[3]
        a1 = g / L * math.sin(p1 + al) - F * math.cos(p1) / (M * L)
        ph = p1 - p2
        a2 = a1 * math.cos(ph) - d1 * d1 * math.sin(ph) - g / L * math.sin(p2 + al)
        fn = M * (-L * (math.sin(p1) * a1 + math.cos(p1) * d1 * d1) + g * math.cos(al))
    return a1, a2, fn


@_compiled
def _rk4(kind, par, y, h, F):
    """One classical Runge-Kutta step of size h from y (4,) under the push F."""
    p1, p2, d1, d2 = y[0], y[1], y[2], y[3]
    a1, a2, _ = _accel4(kind, par, p1, p2, d1, d2, F)
    b1, b2, _ = _accel4(kind, par, p1 + 0.5 * h * d1, p2 + 0.5 * h * d2, d1 + 0.5 * h * a1, d2 + 0.5 * h * a2, F)
    e1, e2 = d1 + 0.5 * h * a1, d2 + 0.5 * h * a2
    c1, c2, _ = _accel4(kind, par, p1 + 0.5 * h * e1, p2 + 0.5 * h * e2, d1 + 0.5 * h * b1, d2 + 0.5 * h * b2, F)
    f1, f2 = d1 + 0.5 * h * b1, d2 + 0.5 * h * b2
    g1, g2, _ = _accel4(kind, par, p1 + h * f1, p2 + h * f2, d1 + h * c1, d2 + h * c2, F)
    k1, k2 = d1 + h * c1, d2 + h * c2
    out = np.empty(4)
    out[0] = p1 + h / 6.0 * (d1 + 2 * e1 + 2 * f1 + k1)
    out[1] = p2 + h / 6.0 * (d2 + 2 * e2 + 2 * f2 + k2)
    out[2] = d1 + h / 6.0 * (a1 + 2 * b1 + 2 * c1 + g1)
    out[3] = d2 + h / 6.0 * (a2 + 2 * b2 + 2 * c2 + g2)
    return out


@_compiled
def _gap(par_L, y, e):
    """Swing foot height above the heel-strike level (-e below the slope plane) [m]."""
    return par_L * (math.cos(y[0]) - math.cos(y[1])) + e


@_compiled
def _hip_x(par_L, y):
    return -par_L * math.sin(y[0])


@_compiled
def _locate(kind, par, y, h, F, which, e, L):
    """The partial step tau in (0, h] at which the event function ``which`` (0 gap, 1 hip
    offset) crosses 0 along an RK4 step of size tau from y (Illinois regula falsi)."""
    a, b = 0.0, h
    fa = _gap(L, y, e) if which == 0 else _hip_x(L, y)
    z = _rk4(kind, par, y, b, F)
    fb = _gap(L, z, e) if which == 0 else _hip_x(L, z)
    side = 0
    t = b
    for _ in range(100):
        if fb == fa:
            break
        t = b - fb * (b - a) / (fb - fa)
        z = _rk4(kind, par, y, t, F)
        ft = _gap(L, z, e) if which == 0 else _hip_x(L, z)
        if (ft > 0) == (fb > 0):
            b, fb = t, ft
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = t, ft
            if side == 1:
                fb *= 0.5
            side = 1
        if abs(ft) < 1e-15 or abs(b - a) < 1e-15:
            break
    return t


@_compiled
def _impact(kind, par, y):
    """Post-impact (phi1', phi2') of the old legs (no relabelling) and whether the trailing
    foot separates."""
    p1, p2, d1, d2 = y[0], y[1], y[2], y[3]
    if kind == 1:
        c = math.cos(p1 - p2)
        v1 = c * d1                       # the new stance leg's (old swing leg's) rate
        v0 = c * c * d1                   # the new swing leg's (old stance leg's) rate
        L = par[1]
        # released foot's velocity: along the old stance leg, its normal component
        vn = -L * v1 * math.sin(p1 - p2) * (-math.cos(p1))
        return v0, v1, vn >= -1e-9
    mh, m, c, I, L = par[0], par[1], par[2], par[3], par[4]
    w1 = np.array((math.cos(p1), math.sin(p1)))
    w2 = np.array((math.cos(p2), math.sin(p2)))
    Mf = np.zeros((4, 4))
    for mass, a1, a2 in ((mh, -L, 0.0), (m, -(L - c), 0.0), (m, -L, c)):
        J = np.zeros((2, 4))
        J[0, 0] = 1.0
        J[1, 1] = 1.0
        J[:, 2] = a1 * w1
        J[:, 3] = a2 * w2
        Mf += mass * J.T @ J
    Mf[2, 2] += I
    Mf[3, 3] += I
    Jc = np.zeros((2, 4))
    Jc[0, 0] = 1.0
    Jc[1, 1] = 1.0
    Jc[:, 2] = -L * w1
    Jc[:, 3] = L * w2
    K = np.zeros((6, 6))
    K[:4, :4] = Mf
    K[:4, 4:] = -Jc.T
    K[4:, :4] = Jc
    rhs = np.zeros(6)
    vm = np.array((0.0, 0.0, d1, d2))
    rhs[:4] = Mf @ vm
    sol = np.linalg.solve(K, rhs)
    return sol[2], sol[3], sol[1] >= -1e-9


@_compiled
def _step(kind, par, y0, e, F, dur, h, t_max, hs_min, fall_frac):
    """One step from y0: (status, t, y (4,) at the event, post-impact rates (2,), push start
    time or -1)."""
    L = par[4] if kind == 0 else par[1]
    y = y0.copy()
    t = 0.0
    armed = _gap(L, y, e) > LIFT_TOL
    on, started = False, False
    t_on, t_off = -1.0, 0.0
    if F != 0.0 and _hip_x(L, y) >= 0:        # the hip already over (or past) the contact
        on, started, t_on, t_off = True, True, 0.0, dur
    post = np.zeros(2)
    while t < t_max:
        hh = h
        if on and t_off - t < hh:
            hh = t_off - t
        Fc = F if on else 0.0
        z = _rk4(kind, par, y, hh, Fc)
        # the earliest event inside the step: heel strike (gap down through 0), push start
        tau_g, tau_p = 2 * hh, 2 * hh
        if armed and _gap(L, y, e) > 0 and _gap(L, z, e) <= 0:
            tau_g = _locate(kind, par, y, hh, Fc, 0, e, L)
        if F != 0.0 and not started and _hip_x(L, y) < 0 and _hip_x(L, z) >= 0:
            tau_p = _locate(kind, par, y, hh, Fc, 1, e, L)
        if tau_p < tau_g:
            y = _rk4(kind, par, y, tau_p, Fc)
            t += tau_p
            on, started, t_on, t_off = True, True, t, t + dur
            continue
        if tau_g <= hh:
            ye = _rk4(kind, par, y, tau_g, Fc)
            ahead = L * (math.sin(ye[1]) - math.sin(ye[0]))
            if ahead > hs_min:
                v0, v1, separates = _impact(kind, par, ye)
                post[0], post[1] = v0, v1
                return (_OK if separates else _TRAILING), t + tau_g, ye, post, t_on
            vx = L * (math.cos(ye[1]) * ye[3] - math.cos(ye[0]) * ye[2])
            if ahead < 0 and vx < 0:
                return _FALL_BEHIND, t + tau_g, ye, post, t_on
        if on and t + hh >= t_off:
            on = False
        t += hh
        y = z
        if _gap(L, y, e) > LIFT_TOL:
            armed = True
        if math.cos(y[0]) < fall_frac:
            return _FALL_LOW, t, y, post, t_on
        if -math.cos(y[0]) * y[2] < 0:
            return _FALL_BACK, t, y, post, t_on
        _, _, fn = _accel4(kind, par, y[0], y[1], y[2], y[3], F if on else 0.0)
        if fn < 0:
            return _LIFTOFF, t, y, post, t_on
    return _NO_HS, t, y, post, t_on


@_compiled
def _step_levels(kind, par, y0, es, h, t_max, hs_min, fall_frac):
    """The unpushed step from y0 ended at each heel-strike level -es[j]: one integration,
    the same events and rules as :func:`_step` for every level (status (n,), t (n,), y (n, 4)
    at the event, post-impact rates (n, 2))."""
    L = par[4] if kind == 0 else par[1]
    n = len(es)
    status = np.full(n, -1)
    tt = np.zeros(n)
    Y = np.zeros((n, 4))
    post = np.zeros((n, 2))
    y = y0.copy()
    t = 0.0
    armed = np.zeros(n, np.bool_)
    for j in range(n):
        armed[j] = _gap(L, y, es[j]) > LIFT_TOL
    left = n
    while t < t_max and left > 0:
        z = _rk4(kind, par, y, h, 0.0)
        for j in range(n):
            if status[j] >= 0 or not armed[j]:
                continue
            e = es[j]
            if _gap(L, y, e) > 0 and _gap(L, z, e) <= 0:
                tau = _locate(kind, par, y, h, 0.0, 0, e, L)
                ye = _rk4(kind, par, y, tau, 0.0)
                ahead = L * (math.sin(ye[1]) - math.sin(ye[0]))
                if ahead > hs_min:
                    v0, v1, separates = _impact(kind, par, ye)
                    status[j] = _OK if separates else _TRAILING
                    post[j, 0], post[j, 1] = v0, v1
                elif ahead < 0 and L * (math.cos(ye[1]) * ye[3] - math.cos(ye[0]) * ye[2]) < 0:
                    status[j] = _FALL_BEHIND
                else:
                    continue
                tt[j] = t + tau
                Y[j] = ye
                left -= 1
        t += h
        y = z
        code = -1
        if math.cos(y[0]) < fall_frac:
            code = _FALL_LOW
        elif -math.cos(y[0]) * y[2] < 0:
            code = _FALL_BACK
        else:
            _, _, fn = _accel4(kind, par, y[0], y[1], y[2], y[3], 0.0)
            if fn < 0:
                code = _LIFTOFF
        for j in range(n):
            if status[j] < 0:
                if code >= 0:
                    status[j], tt[j], Y[j] = code, t, y
                    left -= 1
                elif _gap(L, y, es[j]) > LIFT_TOL:
                    armed[j] = True
    for j in range(n):
        if status[j] < 0:
            status[j], tt[j], Y[j] = _NO_HS, t, y
    return status, tt, Y, post


# ------------------------------------------------------------------------------ walkers
class _Walker:
    """Common step-map protocol (see the module docstring)."""
    kind = -1

    def __init__(self, par, slope, leg_length, gravity, hs_min_distance, fall_height,
                 max_step_time, step_size):
        if not slope < 0:
            raise ValueError(f"slope must be < 0 (descending along +x), got {slope}")
        self.par = np.asarray(par, float)
        self.slope = float(slope)
        self.L = float(leg_length)
        self.g = float(gravity)
        self.hs_min_distance = float(hs_min_distance)
        self.fall_height = float(fall_height)
        self.max_step_time = float(max_step_time)
        self.step_size = float(step_size) if step_size else 3.2e-3 * math.sqrt(self.L / self.g)

    def to_phi(self, x):
        x = np.asarray(x, float)
        return np.array([x[0] - self.slope, x[2] - self.slope, x[4], x[6]])

    def to_section(self, y):
        return np.array([y[0] + self.slope, 0.0, y[1] + self.slope, 0.0, y[2], 0.0, y[3], 0.0])

    def __call__(self, x, record: bool = False, disturbance: Optional[Disturbance] = None) -> StepResult:
        """One step from the section state x (8,) under ``disturbance`` (None: none).
        ``record`` is accepted for the protocol; no trajectory is recorded."""
        x = np.asarray(x, float).copy()
        d = disturbance or Disturbance()
        F = d.push_impulse / d.push_duration if d.push_impulse else 0.0
        y0 = self.to_phi(x)
        status, t, ye, post, t_on = _step(self.kind, self.par, y0, float(d.step_down), float(F),
                                          float(d.push_duration), self.step_size, self.max_step_time,
                                          self.hs_min_distance, self.fall_height)
        return self._result(x, y0, status, t, ye, post, t_on)

    def step_levels(self, x, levels, record: bool = False) -> list:
        """The undisturbed-but-for-the-floor steps from x ending at each heel-strike level:
        ``[P(x, disturbance=Disturbance(step_down=e)) for e in levels]`` from one integration
        (the step-map capability ``step_levels``; the rough-terrain Markov chain uses it)."""
        x = np.asarray(x, float).copy()
        y0 = self.to_phi(x)
        es = np.asarray(levels, float)
        status, tt, Y, post = _step_levels(self.kind, self.par, y0, es, self.step_size, self.max_step_time,
                                           self.hs_min_distance, self.fall_height)
        return [self._result(x, y0, int(status[j]), float(tt[j]), Y[j], post[j], -1.0) for j in range(len(es))]

    def _result(self, x, y0, status, t, ye, post, t_on) -> StepResult:
        info = {"push_start": float(t_on) if t_on >= 0 else None}
        if status != _OK:
            return StepResult(x_start=x, ok=False, failure=_FAILURES[status], reason=self._reason(status, t, ye),
                              period=float(t), info=info)
        y_new = np.array([ye[1], ye[0], post[1], post[0]])
        L = self.L
        step_length = L * (math.sin(ye[1]) - math.sin(ye[0]))
        hip_travel = -L * math.sin(ye[0]) + L * math.sin(y0[0])
        return StepResult(x_start=x, ok=True, x_end=self.to_section(y_new), period=float(t),
                          step_length=float(step_length), speed=float(hip_travel / t), info=info)

    def _reason(self, status, t, y):
        return {_FALL_LOW: f"hip height below {self.fall_height:g} L at t = {t:.4f} s",
                _FALL_BACK: f"hip moving backwards at t = {t:.4f} s",
                _LIFTOFF: f"stance foot normal force below 0 at t = {t:.4f} s",
                _NO_HS: f"no heel strike within {self.max_step_time:g} s",
                _FALL_BEHIND: f"swing foot came down behind the stance foot moving backwards at t = {t:.4f} s",
                _TRAILING: f"heel strike at t = {t:.4f} s: the trailing foot would sink into the ground "
                           "(double stance; the walker stops)"}[status]

    def fixed_point(self, x0, tol: float = 1e-12, max_iter: int = 30) -> np.ndarray:
        """Period-1 fixed point near x0 by Newton's method on (theta1, theta2, theta1_dot,
        theta2_dot), central-difference Jacobian."""
        z = np.asarray(x0, float)[[0, 2, 4, 6]].copy()

        def G(z):
            r = self(np.array([z[0], 0, z[1], 0, z[2], 0, z[3], 0]))
            if not r.ok:
                raise RuntimeError(f"fixed point search: the step failed ({r.failure}: {r.reason})")
            return r.x_end[[0, 2, 4, 6]] - z

        for _ in range(max_iter):
            r = G(z)
            if np.max(np.abs(r)) < tol:
                break
            J = np.empty((4, 4))
            for j in range(4):
                dz = np.zeros(4)
                dz[j] = 1e-7
                J[:, j] = (G(z + dz) - G(z - dz)) / 2e-7
            z = z - np.linalg.solve(J, r)
        else:
            raise RuntimeError(f"fixed point search did not converge: residual {np.max(np.abs(r)):.1e}")
        return np.array([z[0], 0, z[1], 0, z[2], 0, z[3], 0])


class CompassGaitWalker(_Walker):
    """The point-mass compass gait (Goswami et al. 1998): hip mass ``hip_mass`` [kg], two
    legs of length ``leg_length`` [m], mass ``leg_mass`` [kg] at ``leg_com`` [m] from the hip,
    inertia ``leg_inertia`` [kg m^2] about it; ``slope`` [rad] < 0 descends along +x. Drake's
    CompassGait: 10, 5, 0.5, 0, 1, 9.81, -0.0525."""
    kind = 0

    def __init__(self, hip_mass=10.0, leg_mass=5.0, leg_com=0.5, leg_inertia=0.0, leg_length=1.0,
                 gravity=9.81, slope=-0.0525, hs_min_distance=1e-3, fall_height=0.5,
                 max_step_time=4.0, step_size=None):
        super().__init__([hip_mass, leg_mass, leg_com, leg_inertia, leg_length, gravity, slope],
                         slope, leg_length, gravity, hs_min_distance, fall_height, max_step_time, step_size)

    @classmethod
    def from_model(cls, params, **kw) -> "CompassGaitWalker":
        """The compass gait of a model with locked knees and point feet (e.g.
        models/compass_gait.yaml): each leg's thigh and shank lumped into one rigid leg (mass,
        COM, inertia about it by the parallel-axis theorem); ``params`` a WalkerParams or a
        model file path."""
        if not hasattr(params, "m_a"):
            from ..walker.params import load_model
            params = load_model(params)
        p = params
        if not p.knee_locked or p.foot.type != "point" or abs(p.l_bx) > 0:
            raise ValueError(f"{p.name}: the compass gait needs locked knees, point feet and no COM offset")
        m = p.m_a + p.m_b
        ca, cb = p.l_a, p.L_a + p.l_b
        c = (p.m_a * ca + p.m_b * cb) / m
        inertia = p.I_a + p.m_a * (ca - c) ** 2 + p.I_b + p.m_b * (cb - c) ** 2
        if p.I:
            raise ValueError(f"{p.name}: a hip inertia ({p.I}) is not part of the compass gait")
        s = p.solver
        kw = {"hs_min_distance": s.hs_min_distance, "fall_height": s.fall_height,
              "max_step_time": s.max_step_time, **kw}
        return cls(p.M, m, c, inertia, p.L_a + p.L_b, p.g, p.slope, **kw)


class SimplestWalker(_Walker):
    """Garcia et al.'s simplest walking model in its beta -> 0 limit: hip mass ``mass`` [kg]
    on massless legs of length ``leg_length`` [m] with point feet of vanishing mass; ``slope``
    [rad] < 0 (Garcia's gamma = -slope). Garcia's walker: gamma = 0.009 with L = g = 1."""
    kind = 1

    def __init__(self, mass=1.0, leg_length=1.0, gravity=1.0, slope=-0.009, hs_min_distance=1e-3,
                 fall_height=0.5, max_step_time=None, step_size=None):
        super().__init__([mass, leg_length, gravity, slope], slope, leg_length, gravity, hs_min_distance,
                         fall_height, max_step_time or 12.0 * math.sqrt(leg_length / gravity), step_size)
