"""Reference formulation: continuous dynamics (see :mod:`exuwalker.reference.walker` for the
formulation and the hybrid step).
"""
from __future__ import annotations

import math

import numpy as np

from ..walker.feet import ArcFoot, PointFoot, PointsFoot, make_foot

__all__ = ["ReferenceDynamics", "GROUND_GAP", "GROUND_VN", "PENETRATION", "CAP_ENGAGED_TOL"]

_EX = np.array([1.0, 0.0])

#: the trailing foot counts as on the ground below this gap [m] (shared rule)
GROUND_GAP = 1e-6
#: ... if its contact point's normal velocity is not above this [m/s]
GROUND_VN = 1e-6
#: a start state may have the trailing foot this far in the ground [m] (as the step map)
PENETRATION = 1e-4
#: a kneecap is engaged in the impact if psi >= psi0 - this [rad]
CAP_ENGAGED_TOL = 1e-9


def _rot(phi):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


def _perp(v):
    """J v with J = [[0, -1], [1, 0]] (rotation by +90 deg)."""
    return np.array([-v[1], v[0]])


def _down(phi):
    return np.array([math.sin(phi), -math.cos(phi)])


def _down1(phi):
    return np.array([math.cos(phi), math.sin(phi)])


def _solve_spd(A, b):
    """Solve a small symmetric positive definite system (lists) by Cholesky, pure Python."""
    n = len(b)
    L = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = A[i][j] - sum(L[i][k] * L[j][k] for k in range(j))
            if i == j:
                if s <= 0.0:
                    raise np.linalg.LinAlgError("mass matrix not positive definite")
                L[i][i] = math.sqrt(s)
            else:
                L[i][j] = s / L[j][j]
    y = [0.0] * n
    for i in range(n):
        y[i] = (b[i] - sum(L[i][k] * y[k] for k in range(i))) / L[i][i]
    x = [0.0] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(L[k][i] * x[k] for k in range(i + 1, n))) / L[i][i]
    return x


class _FootCurve:
    """p(a), S(a) and their first and second derivatives w.r.t. the normal angle a, exactly as
    the project's foot curve implements them (clamped at heel and toe: pivot, derivatives 0)."""

    def __init__(self, foot):
        self.foot = foot
        if isinstance(foot, PointFoot):
            self.kind = "point"
        elif isinstance(foot, ArcFoot):
            self.kind = "arc"
        elif isinstance(foot, PointsFoot):
            self.kind = "spline"
        else:
            self.kind = "fd"

    def __call__(self, phi):
        """Returns p, dp, ddp (2-vectors, shank frame) and S, dS, ddS for shank ground angle
        phi; derivatives w.r.t. a = -pi/2 - phi."""
        f = self.foot
        a = -math.pi / 2 - phi
        z2 = np.zeros(2)
        if self.kind == "point":
            return np.array(f.p), z2, z2, 0.0, 0.0, 0.0
        if self.kind == "arc":
            if a <= f.a_heel or a >= f.a_toe:
                aa = min(max(a, f.a_heel), f.a_toe)
                return (np.array([f.c[0] + f.r * math.cos(aa), f.c[1] + f.r * math.sin(aa)]), z2, z2,
                        f.r * (aa + math.pi / 2), 0.0, 0.0)
            ca, sa = math.cos(a), math.sin(a)
            return (np.array([f.c[0] + f.r * ca, f.c[1] + f.r * sa]), f.r * np.array([-sa, ca]),
                    -f.r * np.array([ca, sa]), f.r * (a + math.pi / 2), f.r, 0.0)
        if self.kind == "spline":
            i, dx, clamped = f.segment(a)
            c = f._c[:, i, :]
            v = ((c[0] * dx + c[1]) * dx + c[2]) * dx + c[3]
            if clamped:
                return v[:2].copy(), z2, z2, float(v[2]), 0.0, 0.0
            d1 = (3 * c[0] * dx + 2 * c[1]) * dx + c[2]
            d2 = 6 * c[0] * dx + 2 * c[1]
            return v[:2].copy(), d1[:2].copy(), d2[:2].copy(), float(v[2]), float(d1[2]), float(d2[2])
        # generic foot: central differences of foot.contact (in a)
        h = 1e-5
        def val(aa):
            px, py, S = f.contact(-math.pi / 2 - aa)
            return np.array([px, py, S])
        v0, vp, vm = val(a), val(a + h), val(a - h)
        d1 = (vp - vm) / (2 * h)
        d2 = (vp - 2 * v0 + vm) / (h * h)
        return v0[:2], d1[:2], d2[:2], float(v0[2]), float(d1[2]), float(d2[2])



class ReferenceDynamics:
    """The continuous pieces of the reference walker: geometry of eq. (1), the mass matrix,
    velocity terms and generalized forces (gravity, kneecaps of eq. 2), energy, momentum, the
    rolling constraint of a foot (its witness), and the dynamics in minimal coordinates
    (single and double stance). The hybrid step is :class:`~.walker.ReferenceWalker`."""

    def __init__(self, params, rtol: float = 1e-10, atol: float = 1e-11, baumgarte: float = 50.0):
        p = params
        self.p = p
        self.foot = make_foot(p)
        self.curve = _FootCurve(self.foot)
        self.g_vec = np.array([-p.g * math.sin(p.slope), -p.g * math.cos(p.slope)])
        self.m_total = p.M + 2 * p.m_a + 2 * p.m_b
        self.s_b = np.array([p.l_bx, -p.l_b])          # shank COM in the shank frame
        self.rtol, self.atol, self.beta = rtol, atol, baumgarte
        #: first trial step after every restart [s]: scipy's automatic initial step can be
        #: accepted with a large error when a stiff cap has just engaged
        self.first_step = 1e-5
        self.locked = bool(p.knee_locked)
        self.free = [0, 2] if self.locked else [0, 1, 2, 3]

    # ------------------------------------------------------------------ geometry
    def _angles(self, q):
        sl = self.p.slope
        return (q[2] - sl, q[2] + q[3] - sl, q[4] - sl, q[4] + q[5] - sl)

    def _u(self, phi):
        """u = S e_x - R p, u' and u'' w.r.t. phi, and r = R p (knee -> contact point)."""
        p, dp, ddp, S, dS, ddS = self.curve(phi)
        R = _rot(phi)
        Rp, Rdp, Rddp = R @ p, R @ dp, R @ ddp
        u = S * _EX - Rp
        u1 = -dS * _EX - _perp(Rp) + Rdp
        u2 = ddS * _EX + Rp + 2 * _perp(Rdp) - Rddp
        return u, u1, u2, Rp, S

    def contact_point(self, q, leg):
        """Ground-frame position of foot ``leg``'s lowest point (contact point when rolling) and
        its arc length S."""
        pt1, ps1, pt2, ps2 = self._angles(q)
        pt, ps = (pt1, ps1) if leg == 1 else (pt2, ps2)
        knee = q[:2] + self.p.L_a * _down(pt)
        px, py, S = self.foot.contact(ps)
        return knee + _rot(ps) @ np.array([px, py]), S

    def full_q(self, z, X0=0.0):
        """Full coordinates q (6,) from z = [theta1, psi1, theta2, psi2] with leg 1 rolling,
        its contact point at ground x = X0 + S."""
        sl = self.p.slope
        pt1, ps1 = z[0] - sl, z[0] + z[1] - sl
        u = self._u(ps1)[0]
        hip = X0 * _EX + u - self.p.L_a * _down(pt1)
        return np.array([hip[0], hip[1], z[0], z[1], z[2], z[3]])

    def _reduce(self, z, zd, X0):
        """q, qd, T (6x4) and gamma (6,) of the leg-1 stance parametrisation."""
        sl, La = self.p.slope, self.p.L_a
        pt1, ps1 = z[0] - sl, z[0] + z[1] - sl
        u, u1, u2, _, _ = self._u(ps1)
        hip = X0 * _EX + u - La * _down(pt1)
        q = np.array([hip[0], hip[1], z[0], z[1], z[2], z[3]])
        T = np.zeros((6, 4))
        T[0:2, 0] = u1 - La * _down1(pt1)
        T[0:2, 1] = u1
        T[2:, :] = np.eye(4)
        wt, ws = zd[0], zd[0] + zd[1]
        gam = np.zeros(6)
        gam[0:2] = u2 * ws * ws + La * _down(pt1) * wt * wt
        return q, T @ zd, T, gam

    # ------------------------------------------------------------------ dynamics pieces
    def _legs(self, q):
        p = self.p
        out = []
        for i in (0, 1):
            pt, ps = q[2 + 2 * i] - p.slope, q[2 + 2 * i] + q[3 + 2 * i] - p.slope
            Rs = _rot(ps) @ self.s_b
            out.append((pt, ps, _down(pt), _down1(pt), Rs, _perp(Rs)))
        return out

    def mass_matrix(self, q):
        """6x6 mass matrix M(q) of q = [h_x, h_y, theta1, psi1, theta2, psi2]."""
        p = self.p
        M = np.zeros((6, 6))
        M[0, 0] = M[1, 1] = self.m_total
        for i, (pt, ps, d, d1, Rs, e) in enumerate(self._legs(q)):
            it, ip = 2 + 2 * i, 3 + 2 * i
            js = p.L_a * d1 + e                    # shank COM Jacobian, theta column
            c_th = p.m_a * p.l_a * d1 + p.m_b * js
            c_ps = p.m_b * e
            M[0:2, it] = M[it, 0:2] = c_th
            M[0:2, ip] = M[ip, 0:2] = c_ps
            M[it, it] = p.m_a * p.l_a ** 2 + p.I_a + p.m_b * js @ js + p.I_b
            M[it, ip] = M[ip, it] = p.m_b * js @ e + p.I_b
            M[ip, ip] = p.m_b * e @ e + p.I_b
        return M

    def _bias_and_forces(self, q, qd, engaged):
        """h(q, qd) (velocity-quadratic terms) and Q (gravity + kneecaps) in full coordinates."""
        p, g = self.p, self.g_vec
        h = np.zeros(6)
        Q = np.zeros(6)
        Q[0:2] = self.m_total * g
        for i, (pt, ps, d, d1, Rs, e) in enumerate(self._legs(q)):
            it, ip = 2 + 2 * i, 3 + 2 * i
            wt, ws = qd[it], qd[it] + qd[ip]
            js = p.L_a * d1 + e
            a_t = -p.l_a * wt * wt * d                      # thigh COM quadratic acceleration
            a_s = -p.L_a * wt * wt * d - ws * ws * Rs        # shank COM
            h[0:2] += p.m_a * a_t + p.m_b * a_s
            h[it] += p.m_a * p.l_a * (d1 @ a_t) + p.m_b * (js @ a_s)
            h[ip] += p.m_b * (e @ a_s)
            Q[it] += p.m_a * p.l_a * (d1 @ g) + p.m_b * (js @ g)
            Q[ip] += p.m_b * (e @ g)
            if not self.locked and engaged[i]:
                Q[ip] -= self.cap_torque(q[ip], qd[ip])
        return h, Q

    def cap_torque(self, psi, psi_dot):
        """Kneecap torque of eq. (2) (positive = acts to reduce psi), for an engaged cap."""
        return self.p.k * (psi - self.p.psi0) + self.p.c * psi_dot

    def energy(self, q, qd):
        """Total mechanical energy [J]: kinetic + gravitational + kneecap potential (engaged
        caps, psi >= psi0). The hip inertia I is not included (it decouples)."""
        p, g = self.p, self.g_vec
        E = 0.5 * qd @ self.mass_matrix(q) @ qd
        hip = q[0:2]
        E -= p.M * (g @ hip)
        for i, (pt, ps, d, d1, Rs, e) in enumerate(self._legs(q)):
            knee = hip + p.L_a * d
            E -= p.m_a * (g @ (hip + p.l_a * d)) + p.m_b * (g @ (knee + Rs))
            psi = q[3 + 2 * i]
            if not self.locked and psi >= p.psi0:
                E += 0.5 * p.k * (psi - p.psi0) ** 2
        return float(E)

    def angular_momentum(self, q, qd, about, legs=(1, 2), hip=True):
        """Angular momentum [kg m^2/s] about the ground-frame point ``about`` of the hip point
        mass (if ``hip``) and of the thighs and shanks of ``legs``."""
        p = self.p
        about = np.asarray(about, float)
        vh = qd[0:2]
        H = 0.0
        if hip:
            r = q[0:2] - about
            H += p.M * (r[0] * vh[1] - r[1] * vh[0])
        for i, (pt, ps, d, d1, Rs, e) in enumerate(self._legs(q)):
            if i + 1 not in legs:
                continue
            it, ip = 2 + 2 * i, 3 + 2 * i
            wt, ws = qd[it], qd[it] + qd[ip]
            for m, I, r, v, w in (
                    (p.m_a, p.I_a, q[0:2] + p.l_a * d, vh + p.l_a * wt * d1, wt),
                    (p.m_b, p.I_b, q[0:2] + p.L_a * d + Rs, vh + p.L_a * wt * d1 + ws * e, ws)):
                rr = r - about
                H += m * (rr[0] * v[1] - rr[1] * v[0]) + I * w
        return float(H)

    def foot_constraint(self, q, leg, X0=0.0, qd=None):
        """Rolling constraint of foot ``leg`` (1 or 2): residual g (2,) = [slip, sink] [m] and
        its Jacobian J (2x6); with ``qd`` also kappa (2,) such that g_ddot = J qdd + kappa.
        The multipliers of these rows are the ground force (F_t, F_n) on the foot, ground
        frame, F_n > 0 pushing up."""
        p = self.p
        i = leg - 1
        it, ip = 2 + 2 * i, 3 + 2 * i
        pt, ps = q[it] - p.slope, q[it] + q[ip] - p.slope
        u, u1, u2, _, _ = self._u(ps)
        knee = q[0:2] + p.L_a * _down(pt)
        g = knee - u - X0 * _EX
        J = np.zeros((2, 6))
        J[0, 0] = J[1, 1] = 1.0
        J[:, it] = p.L_a * _down1(pt) - u1
        J[:, ip] = -u1
        if qd is None:
            return g, J
        wt, ws = qd[it], qd[it] + qd[ip]
        kappa = -p.L_a * wt * wt * _down(pt) - u2 * ws * ws
        return g, J, kappa

    def dynamics(self, z, zd, engaged=(True, True), double_stance=False, X0=(0.0, 0.0)):
        """Continuous dynamics in the leg-1 stance coordinates z: returns zdd (4,), the ground
        forces lam1, lam2 (F_t, F_n) on feet 1 and 2 [N], and q, qd (full)."""
        q, qd, T, gam = self._reduce(z, zd, X0[0])
        M = self.mass_matrix(q)
        h, Q = self._bias_and_forces(q, qd, engaged)
        f = self.free
        Tf = T[:, f]
        Mz = Tf.T @ M @ Tf
        fz = Tf.T @ (Q - h - M @ gam)
        zdd = np.zeros(4)
        lam2 = np.zeros(2)
        if double_stance:
            g2, J2, kap2 = self.foot_constraint(q, 2, X0[1], qd)
            J2z = J2 @ Tf
            b = -(J2 @ gam + kap2) - 2 * self.beta * (J2 @ qd) - self.beta ** 2 * g2
            A = np.zeros((len(f) + 2, len(f) + 2))
            A[:len(f), :len(f)] = Mz
            A[:len(f), len(f):] = -J2z.T
            A[len(f):, :len(f)] = J2z
            sol = np.linalg.solve(A, np.concatenate([fz, b]))
            zdd[f] = sol[:len(f)]
            lam2 = sol[len(f):]
        else:
            zdd[f] = np.linalg.solve(Mz, fz)
        qdd = T @ zdd + gam
        lam1 = (M @ qdd + h - Q)[0:2] - lam2
        return zdd, lam1, lam2, q, qd

    def _u_s(self, phi):
        """Scalar version of :meth:`_u`: (ux, uy, u1x, u1y, u2x, u2y, rx, ry, S)."""
        (px, py), (dpx, dpy), (ddpx, ddpy), S, dS, ddS = self._curve_s(phi)
        c, s = math.cos(phi), math.sin(phi)
        rx, ry = c * px - s * py, s * px + c * py
        rdx, rdy = c * dpx - s * dpy, s * dpx + c * dpy
        rddx, rddy = c * ddpx - s * ddpy, s * ddpx + c * ddpy
        return (S - rx, -ry, -dS + ry + rdx, -rx + rdy,
                ddS + rx - 2 * rdy - rddx, ry + 2 * rdx - rddy, rx, ry, S)

    def _curve_s(self, phi):
        cv = self.curve
        if cv.kind != "spline":
            pp, dp, ddp, S, dS, ddS = cv(phi)
            return (pp[0], pp[1]), (dp[0], dp[1]), (ddp[0], ddp[1]), S, dS, ddS
        f = cv.foot
        if not hasattr(self, "_coef"):
            self._coef = [tuple(float(v) for v in f._c[:, i, :].reshape(-1)) for i in range(f._n)]
        a = -math.pi / 2 - phi
        i, dx, clamped = f.segment(a)
        c0x, c0y, c0s, c1x, c1y, c1s, c2x, c2y, c2s, c3x, c3y, c3s = self._coef[i]
        px = ((c0x * dx + c1x) * dx + c2x) * dx + c3x
        py = ((c0y * dx + c1y) * dx + c2y) * dx + c3y
        S = ((c0s * dx + c1s) * dx + c2s) * dx + c3s
        if clamped:
            return (px, py), (0.0, 0.0), (0.0, 0.0), S, 0.0, 0.0
        return ((px, py), ((3 * c0x * dx + 2 * c1x) * dx + c2x, (3 * c0y * dx + 2 * c1y) * dx + c2y),
                (6 * c0x * dx + 2 * c1x, 6 * c0y * dx + 2 * c1y), S,
                (3 * c0s * dx + 2 * c1s) * dx + c2s, 6 * c0s * dx + 2 * c1s)

    def _fast(self, y, eng, ds, X):
        """Scalar implementation of :meth:`dynamics` (same equations, written out for speed;
        checked against the matrix form in the tests). Returns the witness dictionary. One long
        function on purpose: it is the hot path of the reference integrator, and written out
        in scalars it avoids the matrix form's allocations; splitting it would cost calls."""
        p = self.p
        sl, La, la, ma, mb, mt = p.slope, p.L_a, p.l_a, p.m_a, p.m_b, self.m_total
        gx, gy = self.g_vec
        z0, z1, z2, z3, w0, w1, w2, w3 = (float(v) for v in y)
        pt1, ps1, pt2, ps2 = z0 - sl, z0 + z1 - sl, z2 - sl, z2 + z3 - sl
        ux, uy, u1x, u1y, u2x, u2y, r1x, r1y, S1 = self._u_s(ps1)
        st1, ct1 = math.sin(pt1), math.cos(pt1)
        hx, hy = X[0] + ux - La * st1, uy + La * ct1
        T0x, T0y, T1x, T1y = u1x - La * ct1, u1y - La * st1, u1x, u1y
        vhx, vhy = T0x * w0 + T1x * w1, T0y * w0 + T1y * w1
        wt1, ws1, wt2, ws2 = w0, w0 + w1, w2, w2 + w3
        ghx = u2x * ws1 * ws1 + La * st1 * wt1 * wt1
        ghy = u2y * ws1 * ws1 - La * ct1 * wt1 * wt1
        hhx = hhy = 0.0
        B, D, rang = [], [], []
        lbx, lb = p.l_bx, p.l_b
        for pt, ps, wt, ws, psi, psid, e_ in ((pt1, ps1, wt1, ws1, z1, w1, eng[0]),
                                             (pt2, ps2, wt2, ws2, z3, w3, eng[1])):
            st, ct = math.sin(pt), math.cos(pt)
            cs, ss = math.cos(ps), math.sin(ps)
            Rsx, Rsy = cs * lbx + ss * lb, ss * lbx - cs * lb
            ex, ey = -Rsy, Rsx
            jsx, jsy = La * ct + ex, La * st + ey
            btx, bty = ma * la * ct + mb * jsx, ma * la * st + mb * jsy
            bpx, bpy = mb * ex, mb * ey
            Dtt = ma * la * la + p.I_a + mb * (jsx * jsx + jsy * jsy) + p.I_b
            Dtp = mb * (jsx * ex + jsy * ey) + p.I_b
            Dpp = mb * (ex * ex + ey * ey) + p.I_b
            wt2_ = wt * wt
            atx, aty = -la * wt2_ * st, la * wt2_ * ct
            asx, asy = -La * wt2_ * st - ws * ws * Rsx, La * wt2_ * ct - ws * ws * Rsy
            hhx += ma * atx + mb * asx
            hhy += ma * aty + mb * asy
            ht = ma * la * (ct * atx + st * aty) + mb * (jsx * asx + jsy * asy)
            hp = mb * (ex * asx + ey * asy)
            Qt = ma * la * (ct * gx + st * gy) + mb * (jsx * gx + jsy * gy)
            Qp = mb * (ex * gx + ey * gy)
            if not self.locked and e_:
                Qp -= p.k * (psi - p.psi0) + p.c * psid
            B += [(btx, bty), (bpx, bpy)]
            D.append((Dtt, Dtp, Dpp))
            rang += [Qt - ht - (btx * ghx + bty * ghy), Qp - hp - (bpx * ghx + bpy * ghy)]
        rhx, rhy = mt * gx - hhx - mt * ghx, mt * gy - hhy - mt * ghy
        A = [(T0x, T0y), (T1x, T1y), (0.0, 0.0), (0.0, 0.0)]
        Dm = [[D[0][0], D[0][1], 0.0, 0.0], [D[0][1], D[0][2], 0.0, 0.0],
              [0.0, 0.0, D[1][0], D[1][1]], [0.0, 0.0, D[1][1], D[1][2]]]
        f = self.free
        n = len(f)
        Mz = [[mt * (A[j][0] * A[k][0] + A[j][1] * A[k][1]) + A[j][0] * B[k][0] + A[j][1] * B[k][1]
               + B[j][0] * A[k][0] + B[j][1] * A[k][1] + Dm[j][k] for k in f] for j in f]
        fz = [A[j][0] * rhx + A[j][1] * rhy + rang[j] for j in f]
        vx2, vy2, v1x2, v1y2, v2x2, v2y2, r2x, r2y, S2 = self._u_s(ps2)
        st2, ct2 = math.sin(pt2), math.cos(pt2)
        k2x, k2y = hx + La * st2, hy - La * ct2
        zdd = [0.0, 0.0, 0.0, 0.0]
        lam2 = (0.0, 0.0)
        if ds:
            C = [(T0x, T0y), (T1x, T1y), (La * ct2 - v1x2, La * st2 - v1y2), (-v1x2, -v1y2)]
            W = (w0, w1, w2, w3)
            gdx = sum(C[j][0] * W[j] for j in range(4))
            gdy = sum(C[j][1] * W[j] for j in range(4))
            g2x, g2y = k2x - vx2 - X[1], k2y - vy2
            kx = -La * wt2 * wt2 * st2 - v2x2 * ws2 * ws2
            ky = La * wt2 * wt2 * ct2 - v2y2 * ws2 * ws2
            bet = self.beta
            bx = -(ghx + kx) - 2 * bet * gdx - bet * bet * g2x
            by = -(ghy + ky) - 2 * bet * gdy - bet * bet * g2y
            K = np.zeros((n + 2, n + 2))
            K[:n, :n] = Mz
            for jj, j in enumerate(f):
                K[jj, n], K[jj, n + 1] = -C[j][0], -C[j][1]
                K[n, jj], K[n + 1, jj] = C[j][0], C[j][1]
            sol = np.linalg.solve(K, np.array(fz + [bx, by]))
            for jj, j in enumerate(f):
                zdd[j] = float(sol[jj])
            lam2 = (float(sol[n]), float(sol[n + 1]))
        else:
            sol = _solve_spd(Mz, fz)
            for jj, j in enumerate(f):
                zdd[j] = sol[jj]
        ahx = T0x * zdd[0] + T1x * zdd[1] + ghx
        ahy = T0y * zdd[0] + T1y * zdd[1] + ghy
        l1x = mt * ahx + sum(B[j][0] * zdd[j] for j in range(4)) + hhx - mt * gx - lam2[0]
        l1y = mt * ahy + sum(B[j][1] * zdd[j] for j in range(4)) + hhy - mt * gy - lam2[1]
        return {"zdd": np.array(zdd), "lam1": np.array([l1x, l1y]), "lam2": np.array(lam2),
                "q": np.array([hx, hy, z0, z1, z2, z3]), "qd": np.array([vhx, vhy, w0, w1, w2, w3]),
                "c2": np.array([k2x + r2x, k2y + r2y]), "S1": S1}
