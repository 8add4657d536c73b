"""Tangent (sensitivity) propagation through the Exudyn walker's step: the derivative of the
frozen step map, DP = dx_end/dx, along a set of directions, carried through every accepted
generalized-alpha time step, every restart of the integrator and every located event.

The integrator's state after a time step is z = (q, v, a, a_bar): positions, velocities,
accelerations and the algorithmic accelerations of Exudyn's generalized-alpha (Arnold and
Bruls 2007, Algorithm 1, as implemented in Exudyn's CSolverImplicitSecondOrderTimeInt, index-3
position constraints). One step of length h from z_n solves, for a = a_{n+1} and lambda,

    R1 = M(q) a - f(q, v) + C_q(q)^T lambda = 0,    R2 = C(q) = 0 (active constraints;
    lambda = 0 rows for inactive ones),
    q = q_n + h v_n + h^2 (1/2 - beta) a_bar_n + h^2 beta a_bar,
    v = v_n + h (1 - gamma) a_bar_n + h gamma a_bar,
    a_bar = (alpha_f a_n - alpha_m a_bar_n) / (1 - alpha_m) + (1 - alpha_f) / (1 - alpha_m) a,

so its tangent is one linear (KKT) solve with the residual's derivatives at the converged
state: dR1/dq (Exudyn's ODE2 Jacobian: the stiffness of the forces, the kneecaps of eq. (2)
among them; plus, in closed form, the derivatives Exudyn's Jacobians leave out: of M(q) a
for bodies whose centre of mass is off the node, of their weight's moment and of the joint
reactions C_q^T lambda, all in the body angles, :func:`_geometric_terms`), dR1/dv (Exudyn's
ODE2 Jacobian), M, and the constraint Jacobian; the feet's no-slip references, set from the
start state, move the constraints' offsets with it. A restart (every call of the integrator: a phase's start, a window's start)
recomputes consistent accelerations from (q, v): its tangent is the directional difference of
that solve. A located event (a guard crossing on the Hermite interpolant of a time step) has
the saltation of its event time: dt_e = -(dg/dz . dz) / (dg/dt), both by differences of the
(cheap, smooth) interpolant and guard at fixed time. The heel-strike impact, the relabelling
and the start state's coordinates are differenced as functions.

Only the directional differences of cheap functions (no walking steps) are finite
differences; the time stepping is linearized exactly, so DP agrees with the finite-difference
Jacobian of the same frozen map to the differencing error of those pieces (measured:
docs/performance.md, "The tangent Jacobian").
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dgesv as _dgesv

__all__ = ["ga_coefficients", "StepTangent", "TangentUnsupported"]

#: relative step of the directional differences of the cheap functions (restarts, events,
#: impact): their inputs are O(1) rad, m, rad/s; directions are scaled to unit norm first
FD_EPS = 1e-6


class TangentUnsupported(Exception):
    """The step took a path whose tangent is not implemented (e.g. a trial-step event
    location or an arc-chain switch); the caller falls back to finite differences."""


def ga_coefficients(rho: float):
    """(alpha_m, alpha_f, beta, gamma) of Exudyn's generalized-alpha for spectral radius rho."""
    alpha_m = (2.0 * rho - 1.0) / (rho + 1.0)
    alpha_f = rho / (rho + 1.0)
    gamma = 0.5 + alpha_f - alpha_m
    beta = 0.25 * (gamma + 0.5) ** 2
    return alpha_m, alpha_f, beta, gamma


def _directional(f, z0, dirs, eps=FD_EPS):
    """Columns (f(z0 + e d) - f(z0 - e d)) / (2 e) for the columns d of ``dirs`` (central
    differences; e = eps max(1, |z0|_inf) / |d|, so every difference moves z0 alike); zero
    columns for zero directions."""
    out = None
    scale = eps * max(1.0, float(np.max(np.abs(z0))))
    for j in range(dirs.shape[1]):
        d = dirs[:, j]
        nd = float(np.linalg.norm(d))
        if nd == 0.0:
            continue
        e = scale / nd
        col = (f(z0 + e * d) - f(z0 - e * d)) / (2 * e)
        if out is None:
            out = np.zeros((len(col), dirs.shape[1]))
        out[:, j] = col
    return out


def _geometric_terms(walker):
    """A function (q, a, lambda) -> the derivative, in the body coordinates, of the terms of
    the residual R1 that Exudyn's ODE2 Jacobian does not hold: M(q) a of rigid bodies whose
    centre of mass is off the node (d/dphi of m A'(phi) c a_phi and of m (A'(phi) c) . a_r),
    the moment of their weight m (A'(phi) c) . g (Exudyn's ODE2 Jacobian leaves out loads)
    and the joint reactions C_q^T lambda of the revolute joints (d/dphi of (A'(phi) p) .
    lambda at each marker). Only the body-angle columns are non-zero. Checked against
    differences of Exudyn's residual (:meth:`StepTangent.residual_q_by_differences`)."""
    mbs, n = walker.mbs, walker.n_ode2
    g = [float(walker.g_vec[0]), float(walker.g_vec[1])]
    bodies = []                      # (x, y, phi indices, m, c)
    for k, b in enumerate(walker.bodies):
        o = mbs.GetObject(b)
        c = np.array(o["centerOfMass"], float)[:2]
        if np.any(c != 0.0):
            bodies.append((tuple(int(i) for i in walker.idx[k]), float(o["mass"]), [float(c[0]), float(c[1])]))
    body_index = {int(b): k for k, b in enumerate(walker.bodies)}
    joints = []                      # (AE rows, [(phi index, p, sign)])
    sd = mbs.systemData
    for j in walker.joints:
        o = mbs.GetObject(j)
        if o["objectType"] != "JointRevolute2D":
            continue
        ends = []
        for sign, mk in zip((-1.0, 1.0), o["markerNumbers"]):
            mo = mbs.GetMarker(mk)
            if mo["markerType"] != "BodyPosition" or int(mo["bodyNumber"]) not in body_index:
                raise TangentUnsupported(f"revolute joint {j} on a marker the tangent does not know")
            p = [float(c_) for c_ in mo["localPosition"][:2]]
            if p[0] != 0.0 or p[1] != 0.0:
                ends.append((int(walker.idx[body_index[int(mo["bodyNumber"])]][2]), p, sign))
        rows = [int(r) for r in sd.GetObjectLTGAE(j)]
        joints.append(((rows[0], rows[1]), ends))

    def terms(q, a, lam):
        G = np.zeros((n, n))
        for (ix, iy, ip), m, c in bodies:
            cs, sn = math.cos(q[ip]), math.sin(q[ip])
            acx, acy = cs * c[0] - sn * c[1], sn * c[0] + cs * c[1]
            G[ix, ip] -= m * acx * a[ip]
            G[iy, ip] -= m * acy * a[ip]
            G[ip, ip] += m * (acx * (g[0] - a[ix]) + acy * (g[1] - a[iy]))   # and the weight's moment
        for (r0, r1), ends in joints:
            l0, l1 = lam[r0], lam[r1]
            for ip, (px, py), sign in ends:
                cs, sn = math.cos(q[ip]), math.sin(q[ip])
                G[ip, ip] -= sign * ((cs * px - sn * py) * l0 + (sn * px + cs * py) * l1)
        return G
    return terms


class StepTangent:
    """The tangent of one walking step of :class:`~exuwalker.formulations.bodies.StepMap`
    along ``n_dir`` directions of x. The step map calls :meth:`start`, the walker's
    integration calls :meth:`restart` and :meth:`time_step`, the step map :meth:`event` at
    each located event and sets ``result`` (DP) at the heel strike. Tangents of (q, v) are
    kept per sample time for the event saltations."""

    def __init__(self, walker, n_dir: int):
        self.w = walker
        self.n = walker.n_ode2
        self.n_dir = n_dir
        self.alpha_m, self.alpha_f, self.beta, self.gamma = ga_coefficients(walker.p.solver.rho_inf)
        self.Tz = None                       # (4n, n_dir): tangent of (q, v, a, a_bar)
        self.target = None                   # (n_ae, n_dir): tangent of the constraints' offsets
        self.at = {}                         # sample time [s] -> (Tq, Tv)
        self._t = None                       # time of the integrator's current state
        sol = walker.solver
        self._sol = sol
        if getattr(walker, "_tangent_terms", None) is None:      # built once per walker
            walker._tangent_terms = _geometric_terms(walker)
        self._geometric = walker._tangent_terms
        self._map_cache = {}
        self._target_active = None
        self.steps = 0
        self.last_event_time = None
        self.result = None                   # DP (n_dir columns) once the heel strike is reached

    # ---------------------------------------------------------------- pieces
    def start(self, t, q, v, Tq, Tv):
        """The tangent of the step's start state (q, v) at time t. The feet's no-slip
        references are set from the start state, so the constraints' offsets move with it:
        their tangent is C_q Tq there (zero for the joints)."""
        self.at = {t: (Tq, Tv)}
        self.w.set_current(np.asarray(q, float), np.asarray(v, float))
        self.target = np.asarray(self.w.constraint_jacobian(), float) @ Tq

    def tangent_at(self, t):
        """(Tq, Tv) of the sample at time t [s] (phase-local step numbering: the samples of
        a phase follow its start by the frozen schedule's steps)."""
        try:
            return self.at[t]
        except KeyError:
            raise TangentUnsupported(f"no tangent recorded for the sample at t = {t!r}") from None

    def restart(self, q, v, t):
        """The integrator restarts from (q, v) at t (consistent accelerations, a_bar = a): the
        tangent of the new integrator state. Must run before the integrator's own
        initialization (it resets the integrator)."""
        Tq, Tv = self.tangent_at(t)
        w, n = self.w, self.n
        q, v = np.asarray(q, float), np.asarray(v, float)

        def acc(z):
            return np.asarray(w.consistent_accelerations(z[:n], z[n:], t), float)
        Ta = _directional(acc, np.r_[q, v], np.vstack([Tq, Tv]))
        self.Tz = np.vstack([Tq, Tv, Ta, Ta])
        self._t = t
        self._target_active = None           # set at the first time step of this integration

    def time_step(self, t):
        """The integrator accepted the step ending at t (its state is the converged one):
        propagate the tangent through it and record the tangent of (q, v) at t."""
        if self.Tz is None or self._t is None:
            raise TangentUnsupported("a time step before any restart")
        h = t - self._t
        if h <= 0.0:
            return
        n = self.n
        pre, cq, cv, pa, pb, fj = self._maps(h)
        Tz = self.Tz
        Ts = pre @ Tz                            # (q*, v*): the step's predictor part, 2n x n_dir
        Rqv, M, JA = self._residual_derivatives()
        # the KKT matrix, in place: [M + Rq cq + Rv cv, C_q^T-block; C_q cq, AE-AE block]
        A = JA
        Cq = JA[n:, :n].copy()
        A[:n, :n] = M
        A[:n, :n] += Rqv[:, :n] * cq
        A[:n, :n] += Rqv[:, n:] * cv
        A[n:, :n] *= cq
        if self._target_active is None:
            # the constraint rows active in this integration (the contact set only changes
            # at a restart): inactive rows keep d lambda = 0, whatever the start's offsets
            self._target_active = np.where(np.any(Cq != 0.0, axis=1)[:, None], self.target, 0.0)
        rhs = np.empty((A.shape[0], Tz.shape[1]))
        np.matmul(Rqv, Ts, out=rhs[:n])
        np.negative(rhs[:n], out=rhs[:n])
        np.matmul(Cq, Ts[:n], out=rhs[n:])
        np.subtract(self._target_active, rhs[n:], out=rhs[n:])
        _, _, sol_, info = _dgesv(A, rhs, overwrite_a=1, overwrite_b=1)
        if info != 0:
            raise TangentUnsupported(f"singular step linearization (LAPACK info {info})")
        da = sol_[:n]
        out = np.empty_like(Tz)                  # z_{n+1} = (q* + cq da, v* + cv da, da, a_bar)
        np.multiply(da, cq, out=out[:n])
        out[:n] += Ts[:n]
        np.multiply(da, cv, out=out[n:2 * n])
        out[n:2 * n] += Ts[n:]
        out[2 * n:3 * n] = da
        np.multiply(Tz[2 * n:3 * n], pa, out=out[3 * n:])
        out[3 * n:] += Tz[3 * n:] * pb
        out[3 * n:] += da * fj
        self.Tz = out
        self._t = t
        self.at[t] = (out[:n], out[n:2 * n])
        self.steps += 1

    def _maps(self, h):
        """For a step of length h: the linear map z_n -> (q*, v*) (the Newmark predictor with
        a_bar's known part pa a_n + pb a_bar_n), the factors cq, cv of da in q, v and pa, pb,
        fj of a_bar_{n+1} = pa a_n + pb a_bar_n + fj da (cached: a schedule has few distinct
        steps)."""
        m = self._map_cache.get(h)
        if m is not None:
            return m
        n = self.n
        am, af, be, ga = self.alpha_m, self.alpha_f, self.beta, self.gamma
        fj = (1.0 - af) / (1.0 - am)
        I = np.eye(n)
        pa, pb = af / (1.0 - am), -am / (1.0 - am)
        pre = np.zeros((2 * n, 4 * n))
        pre[:n, :n] = I
        pre[:n, n:2 * n] = h * I
        pre[:n, 2 * n:3 * n] = h * h * be * pa * I
        pre[:n, 3 * n:] = (h * h * (0.5 - be) + h * h * be * pb) * I
        pre[n:, n:2 * n] = I
        pre[n:, 2 * n:3 * n] = h * ga * pa * I
        pre[n:, 3 * n:] = (h * (1.0 - ga) + h * ga * pb) * I
        m = (pre, h * h * be * fj, h * ga * fj, pa, pb, fj)
        if len(self._map_cache) < 64:
            self._map_cache[h] = m
        return m

    def _residual_derivatives(self):
        """([dR1/dq | dR1/dv], M, the constraint blocks [C_q^T-block; C_q | AE-AE]) of the
        step residual (unscaled) at the current state: dR1/dq = -K (Exudyn's ODE2 Jacobian)
        plus the derivatives of M(q) a, of the weight's moment and of C_q^T lambda in the body
        angles (:func:`_geometric_terms`), dR1/dv = -D."""
        w, sol, mbs, n = self.w, self._sol, self.w.mbs, self.n
        sd = mbs.systemData
        sol.ComputeJacobianODE2RHS(mbs, 1.0, 0.0, 1.0)
        K = sol.GetSystemJacobian()[:n, :n]          # (a fresh array per call)
        sol.ComputeJacobianODE2RHS(mbs, 0.0, 1.0, 1.0)            # D in the ODE2 block, zero elsewhere
        sol.ComputeJacobianAE(mbs, 1.0, 0.0, 1.0, False)           # adds the constraint blocks
        JA = sol.GetSystemJacobian()
        Rqv = np.empty((n, 2 * n))
        Rqv[:, :n] = self._geometric(sd.GetODE2Coordinates().tolist(), sd.GetODE2Coordinates_tt().tolist(),
                                      sd.GetAECoordinates().tolist()) - K
        Rqv[:, n:] = -JA[:n, :n]
        JA[:n, :n] = 0.0
        sol.ComputeMassMatrix(mbs)
        M = sol.GetSystemMassMatrix()
        return Rqv, M, JA

    def residual_q_by_differences(self):
        """dR1/dq at the current state by central differences of Exudyn's residual in every
        coordinate (the check of :func:`_geometric_terms`; restores the state)."""
        w, sol, mbs, n = self.w, self._sol, self.w.mbs, self.n
        sd = mbs.systemData
        q = np.array(sd.GetODE2Coordinates())
        h = self._sol.it.currentStepSize
        s = self.beta * h * h
        out = np.empty((n, n))
        for j in range(n):
            e = 1e-7 * max(1.0, abs(q[j]))
            cols = []
            for sign in (1.0, -1.0):
                qp = q.copy()
                qp[j] += sign * e
                sd.SetODE2Coordinates(qp.tolist())
                sol.ComputeNewtonResidual(mbs, w.settings)
                cols.append(np.array(sol.GetSystemResidual())[:n])
            out[:, j] = (cols[0] - cols[1]) / (2 * e) / s
        sd.SetODE2Coordinates(q.tolist())
        sol.ComputeNewtonResidual(mbs, w.settings)
        return out

    def event(self, a, b, te, interpolate, guard_value):
        """Saltation at an event located at te [s] inside the step from sample a to sample b:
        ``interpolate(a, b, t) -> sample``, ``guard_value(sample) -> g`` (the located guard's
        value). The located state moves with the ends of the step at fixed time, and with the
        event time, dt_e = -dg / (dg/dt); records the tangent of its (q, v) at te."""
        n = self.n
        Tza, Tzb = np.vstack(self.tangent_at(a[0])), np.vstack(self.tangent_at(b[0]))
        rest_a, rest_b = tuple(a[3:]), tuple(b[3:])

        def located(z, t=te):             # (q, v, g) at time t on the interpolant between the ends z
            s_ = interpolate((a[0], z[:n], z[n:2 * n]) + rest_a, (b[0], z[2 * n:3 * n], z[3 * n:]) + rest_b, t)
            return np.r_[s_[1], s_[2], guard_value(s_)]
        z0 = np.r_[a[1], a[2], b[1], b[2]]
        dt = max(1e-9, 1e-4 * (b[0] - a[0]))
        rate = (located(z0, te + dt) - located(z0, te - dt)) / (2 * dt)
        gdot = rate[-1]
        if not math.isfinite(gdot) or gdot == 0.0:
            raise TangentUnsupported("event with a stationary guard (grazing)")
        D = _directional(located, z0, np.vstack([Tza, Tzb]))
        Tz = D[:-1] - np.outer(rate[:-1], D[-1] / gdot)
        self.at[te] = (Tz[:n], Tz[n:])
        self.last_event_time = te
