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
reactions C_q^T lambda, all in the body angles, :func:`_add_geometric_terms`), dR1/dv (Exudyn's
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

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["ga_coefficients", "StepTangent", "TangentUnsupported"]

#: relative step of the directional differences of the cheap functions (restarts, events,
#: impact): their inputs are O(1) rad, m, rad/s; directions are scaled to unit norm first
FD_EPS = 1e-6


def _compiled(fn):
    """``fn`` compiled by numba, with the compiled code cached on disk (beside this module,
    else in the user's cache folder); where neither is writable (a read-only install and home)
    it is compiled again in every process that uses it (~11 s)."""
    try:
        return njit(cache=True)(fn)
    except RuntimeError:                 # numba: "cannot cache function ...: no locator available"
        return njit(fn)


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


class _Geometry(NamedTuple):
    """The closed-form terms' data (:func:`_geometry`), as arrays for the compiled kernels:
    rigid bodies with an off-node centre of mass (their x, y, phi indices, mass [kg], local
    centre of mass [m]), gravity [m/s^2], and the revolute joints' ends off a body's node
    (the joint's two multiplier rows, the body's phi index, the local position [m] and the
    sign of the end in the joint's constraint)."""
    body_idx: np.ndarray        # (nb, 3) int
    body_m: np.ndarray          # (nb,)
    body_c: np.ndarray          # (nb, 2)
    g: np.ndarray               # (2,)
    end_rows: np.ndarray        # (ne, 2) int
    end_phi: np.ndarray         # (ne,) int
    end_p: np.ndarray           # (ne, 2)
    end_sign: np.ndarray        # (ne,)


def _geometry(walker) -> _Geometry:
    """The data of the terms of the residual R1 that Exudyn's ODE2 Jacobian does not hold
    (:func:`_add_geometric_terms`), read from the walker's Exudyn items."""
    mbs = walker.mbs
    bodies = []                      # (x, y, phi indices, m, c)
    for k, b in enumerate(walker.bodies):
        o = mbs.GetObject(b)
        c = np.array(o["centerOfMass"], float)[:2]
        if np.any(c != 0.0):
            bodies.append((tuple(int(i) for i in walker.idx[k]), float(o["mass"]), c))
    body_index = {int(b): k for k, b in enumerate(walker.bodies)}
    ends = []                        # (multiplier rows, phi index, p, sign)
    sd = mbs.systemData
    for j in walker.joints:
        o = mbs.GetObject(j)
        if o["objectType"] != "JointRevolute2D":
            continue
        rows = [int(r) for r in sd.GetObjectLTGAE(j)]
        for sign, mk in zip((-1.0, 1.0), o["markerNumbers"]):
            mo = mbs.GetMarker(mk)
            if mo["markerType"] != "BodyPosition" or int(mo["bodyNumber"]) not in body_index:
                raise TangentUnsupported(f"revolute joint {j} on a marker the tangent does not know")
            p = np.array(mo["localPosition"][:2], float)
            if np.any(p != 0.0):
                ends.append(((rows[0], rows[1]), int(walker.idx[body_index[int(mo["bodyNumber"])]][2]), p, sign))
    return _Geometry(
        body_idx=np.array([b[0] for b in bodies], np.int64).reshape(-1, 3),
        body_m=np.array([b[1] for b in bodies], float),
        body_c=np.array([b[2] for b in bodies], float).reshape(-1, 2),
        g=np.array(walker.g_vec[:2], float),
        end_rows=np.array([e[0] for e in ends], np.int64).reshape(-1, 2),
        end_phi=np.array([e[1] for e in ends], np.int64),
        end_p=np.array([e[2] for e in ends], float).reshape(-1, 2),
        end_sign=np.array([e[3] for e in ends], float))


@_compiled
def _add_geometric_terms(G, q, a, lam, body_idx, body_m, body_c, g, end_rows, end_phi, end_p, end_sign):
    """Add to G (n x n) the derivative, in the body coordinates, of the terms of the
    residual R1 that Exudyn's ODE2 Jacobian does not hold: M(q) a of rigid bodies whose
    centre of mass is off the node (d/dphi of m A'(phi) c a_phi and of m (A'(phi) c) . a_r),
    the moment of their weight m (A'(phi) c) . g (Exudyn's ODE2 Jacobian leaves out loads)
    and the joint reactions C_q^T lambda of the revolute joints (d/dphi of (A'(phi) p) .
    lambda at each marker). Only the body-angle columns change."""
    for k in range(body_idx.shape[0]):
        ix, iy, ip = body_idx[k, 0], body_idx[k, 1], body_idx[k, 2]
        m, cx, cy = body_m[k], body_c[k, 0], body_c[k, 1]
        cs, sn = math.cos(q[ip]), math.sin(q[ip])
        acx, acy = cs * cx - sn * cy, sn * cx + cs * cy
        G[ix, ip] -= m * acx * a[ip]
        G[iy, ip] -= m * acy * a[ip]
        G[ip, ip] += m * (acx * (g[0] - a[ix]) + acy * (g[1] - a[iy]))   # and the weight's moment
    for k in range(end_phi.shape[0]):
        ip, px, py = end_phi[k], end_p[k, 0], end_p[k, 1]
        cs, sn = math.cos(q[ip]), math.sin(q[ip])
        G[ip, ip] -= end_sign[k] * ((cs * px - sn * py) * lam[end_rows[k, 0]] + (sn * px + cs * py) * lam[end_rows[k, 1]])


@_compiled
def _solve_in_place(A, B):
    """Solve A X = B by Gaussian elimination with partial pivoting, overwriting A and B (X in
    B); False if A is singular. (For the 27 x 27 KKT matrix with 8 right-hand sides this is
    faster than LAPACK's dgesv through a Python or numba call: 5 against 6-11 us; the
    eliminations skip the matrix's zeros.)"""
    n, m = A.shape[0], B.shape[1]
    for k in range(n):
        p, best = k, abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > best:
                p, best = i, abs(A[i, k])
        if best == 0.0:
            return False
        if p != k:
            for j in range(k, n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            for j in range(m):
                B[k, j], B[p, j] = B[p, j], B[k, j]
        for i in range(k + 1, n):
            f = A[i, k] / A[k, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
                for j in range(m):
                    B[i, j] -= f * B[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(m):
            s = B[k, j]
            for i in range(k + 1, n):
                s -= A[k, i] * B[i, j]
            B[k, j] = s / A[k, k]
    return True


@_compiled
def _propagate(Tz, K, JA, M, q, a, lam, c, target, body_idx, body_m, body_c, g, end_rows, end_phi,
               end_p, end_sign):
    """One generalized-alpha step's tangent (:meth:`StepTangent.time_step`): from the tangent
    Tz (4n x n_dir) of z_n = (q, v, a, a_bar), the residual's derivatives at the converged
    state (K = Exudyn's ODE2 Jacobian in q; JA = its ODE2 Jacobian in v (D) in the ODE2 block
    and the constraint blocks; M), the state (q, a, lambda) for the closed-form terms and the
    step's coefficients c = (p_qa, p_qb, p_va, p_vb, h, cq, cv, pa, pb, fj) (the predictor
    q* = q + h v + p_qa a + p_qb a_bar, v* = v + p_va a + p_vb a_bar; q = q* + cq da,
    v = v* + cv da, a_bar' = pa a + pb a_bar + fj da), the tangent of z_{n+1}. ``target``:
    the tangent of the active constraints' offsets (zero rows for inactive ones). Solves the
    KKT system [M + Rq cq + Rv cv, C_q^T; C_q, 0] [da; dlambda] = [-(Rq Tq* + Rv Tv*);
    (target - C_q Tq*) / cq] with Rq = G - K, Rv = -D (the linearized C(q) = 0 of the step,
    C_q (Tq* + cq da) = target, divided by cq so that both block rows have the scale of M).
    Returns (the tangent, False if the KKT matrix is singular)."""
    n, nd = M.shape[0], Tz.shape[1]
    p_qa, p_qb, p_va, p_vb, h, cq, cv, pa, pb, fj = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9]
    Tq, Tv, Ta, Tb = Tz[:n], Tz[n:2 * n], Tz[2 * n:3 * n], Tz[3 * n:]
    Tqs = Tq + h * Tv + p_qa * Ta + p_qb * Tb
    Tvs = Tv + p_va * Ta + p_vb * Tb
    Rq = -K
    _add_geometric_terms(Rq, q, a, lam, body_idx, body_m, body_c, g, end_rows, end_phi, end_p, end_sign)
    A = JA.copy()
    A[:n, :n] = M + cq * Rq - cv * JA[:n, :n]
    rhs = np.zeros((JA.shape[0], nd))
    for i in range(n):                        # D Tv* - Rq Tq* (most entries of D, Rq are zeros)
        for j in range(n):
            d, r = JA[i, j], Rq[i, j]
            if d != 0.0 or r != 0.0:
                for k in range(nd):
                    rhs[i, k] += d * Tvs[j, k] - r * Tqs[j, k]
    rhs[n:] = target
    for i in range(n, JA.shape[0]):           # target - C_q Tq*
        for j in range(n):
            if JA[i, j] != 0.0:
                for k in range(nd):
                    rhs[i, k] -= JA[i, j] * Tqs[j, k]
    rhs[n:] /= cq                             # the constraint rows divided by cq (equilibrated)
    out = np.empty_like(Tz)
    if not _solve_in_place(A, rhs):
        return out, False
    da = rhs[:n]
    out[:n] = Tqs + cq * da
    out[n:2 * n] = Tvs + cv * da
    out[2 * n:3 * n] = da
    out[3 * n:] = pa * Ta + pb * Tb + fj * da
    return out, True


class StepTangent:
    """The tangent of one walking step of :class:`~exuwalker.exudyn.bodies.StepMap`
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
            walker._tangent_terms = _geometry(walker)
        self._geometry = walker._tangent_terms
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

    def _geometric(self, q, a, lam):
        """The closed-form terms of :func:`_add_geometric_terms` (n x n) at (q, a, lambda),
        for their check against differences of Exudyn's residual
        (:meth:`residual_q_by_differences`)."""
        G = np.zeros((self.n, self.n))
        _add_geometric_terms(G, np.asarray(q, float), np.asarray(a, float), np.asarray(lam, float),
                             *self._geometry)
        return G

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
        propagate the tangent through it (:func:`_propagate`, with the residual's derivatives
        at the converged state, :meth:`_residual_derivatives`) and record the tangent of
        (q, v) at t."""
        if self.Tz is None or self._t is None:
            raise TangentUnsupported("a time step before any restart")
        h = t - self._t
        if h <= 0.0:
            return
        n = self.n
        K, JA, M, q, a, lam = self._residual_derivatives()
        if self._target_active is None:
            # the constraint rows active in this integration (the contact set only changes
            # at a restart): inactive rows keep d lambda = 0, whatever the start's offsets
            active = np.any(JA[n:, :n] != 0.0, axis=1)
            self._target_active = np.where(active[:, None], self.target, 0.0)
        out, ok = _propagate(self.Tz, K, JA, M, q, a, lam, self._coefficients(h), self._target_active,
                             *self._geometry)
        if not ok:
            raise TangentUnsupported("singular step linearization")
        self.Tz = out
        self._t = t
        self.at[t] = (out[:n], out[n:2 * n])
        self.steps += 1

    def _coefficients(self, h):
        """For a step of length h, the coefficients of :func:`_propagate` (the Newmark
        predictor with a_bar's known part pa a_n + pb a_bar_n, the factors cq, cv of da in
        q, v, and pa, pb, fj of a_bar_{n+1} = pa a_n + pb a_bar_n + fj da; cached: a schedule
        has few distinct steps)."""
        c = self._map_cache.get(h)
        if c is not None:
            return c
        am, af, be, ga = self.alpha_m, self.alpha_f, self.beta, self.gamma
        fj = (1.0 - af) / (1.0 - am)
        pa, pb = af / (1.0 - am), -am / (1.0 - am)
        c = np.array([h * h * be * pa, h * h * (0.5 - be) + h * h * be * pb,
                      h * ga * pa, h * (1.0 - ga) + h * ga * pb,
                      h, h * h * be * fj, h * ga * fj, pa, pb, fj])
        if len(self._map_cache) < 64:
            self._map_cache[h] = c
        return c

    def _residual_derivatives(self):
        """(K, JA, M, q, a, lambda) at the current state for :func:`_propagate`: Exudyn's
        ODE2 Jacobian in q (K; dR1/dq = -K plus the closed-form terms), its ODE2 Jacobian in v
        (D = -dR1/dv) in the ODE2 block of JA with the constraint blocks [C_q^T-block; C_q |
        AE-AE], the mass matrix and the converged coordinates, accelerations and multipliers."""
        sol, mbs, n = self._sol, self.w.mbs, self.n
        sd = mbs.systemData
        sol.ComputeJacobianODE2RHS(mbs, 1.0, 0.0, 1.0)
        K = sol.GetSystemJacobian()[:n, :n]          # (a fresh array per call)
        sol.ComputeJacobianODE2RHS(mbs, 0.0, 1.0, 1.0)            # D in the ODE2 block, zero elsewhere
        sol.ComputeJacobianAE(mbs, 1.0, 0.0, 1.0, False)           # adds the constraint blocks
        JA = sol.GetSystemJacobian()
        sol.ComputeMassMatrix(mbs)
        return (np.ascontiguousarray(K), JA, sol.GetSystemMassMatrix(), sd.GetODE2Coordinates(),
                sd.GetODE2Coordinates_tt(), sd.GetAECoordinates())

    def residual_q_by_differences(self):
        """dR1/dq at the current state by central differences of Exudyn's residual in every
        coordinate (the check of :func:`_add_geometric_terms`; restores the state)."""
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
