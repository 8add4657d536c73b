"""Reference formulation of the kneed walker (paper Sec. II, eqs. 1-6), numpy/scipy only.

Independent of the Exudyn model: it uses only the parameter record, the foot curves and the
result records of the project. Everything else -- kinematics, the Lagrangian dynamics, the
rolling constraints, the heel-strike impact and the event logic -- is written here.

Coordinates (eq. 1): ``q = [h_x, h_y, theta1, psi1, theta2, psi2]``, hip in the ground frame
(x along the slope in the walking direction, y along the ground normal, ground = line y = 0),
``theta_i`` world angle of thigh i from the downward vertical (ccw +), ``psi_i`` = shank angle -
theta_i. Ground-frame angles are world angles minus ``p.slope``; gravity in the ground frame is
``(-g sin slope, -g cos slope)``.

Formulation
-----------
* The 6x6 mass matrix ``M(q)``, the velocity-quadratic terms ``h(q, qd)`` and the generalised
  forces ``Q`` (gravity, kneecaps of eq. 2) are built from the body Jacobians of the five
  bodies (hip point mass, two thighs, two shanks; the hip inertia I decouples and is ignored).
* Rolling constraint of a foot (no slip, no sink), with ``u(phi) = S(a) e_x - R(phi) p(a)``,
  ``a = -pi/2 - phi`` (contact normal angle in the shank frame)::

      g = knee + R(phi) p(a) - (S(a) + X0) e_x = knee - u(phi) - X0 e_x = 0.

  Its Jacobian and its second derivative use the exact derivatives ``u'``, ``u''`` of the foot
  curve as it is implemented (analytic for point and arc feet, from the spline coefficients for
  point-list feet, central differences otherwise), so the numerical constraint is satisfied to
  round-off; for an exact curve ``u' = -J R p`` (curvature terms cancel).
* Within a step leg 1 is always in stance, so the hip is an explicit function of
  ``z = [theta1, psi1, theta2, psi2]`` (holonomic: ``hip = X0 e_x + u(phi_s1) - L_a d(phi_t1)``).
  Single stance is integrated in these minimal coordinates: ``qd = T(z) zd``,
  ``qdd = T zdd + gamma``, ``T^T M T zdd = T^T (Q - h - M gamma)``; the stance constraint holds
  by construction. Double stance adds leg 2's constraint at acceleration level with Lagrange
  multipliers (index reduction) and Baumgarte stabilisation; ground forces are the multipliers.
* Locked knees: ``psi_i`` is held at ``psi0`` (the psi rows are dropped from the reduced system).
* Integrator: scipy DOP853 (explicit 8th order, 7th-order dense output). The kneecap makes the
  swing-knee dynamics fast (eigenvalues ~ -c/I, -k/c: a few 1e3 1/s), but at rtol 1e-10 the
  step size is limited by accuracy, not by stability, so an explicit method is cheaper than
  Radau. The discontinuous kneecap force (eq. 2 jumps by c psi_dot at psi = psi0) is handled by
  stopping at every cap crossing and restarting with the other branch.
* Events are zero crossings located by scipy's event machinery (Brent root finding on the dense
  output, to machine precision in time; the state at the event is as accurate as the dense
  output, ~ the integration tolerance).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..hybrid.stepmap import StepFailure
from ..hybrid.results import FAILURES, Event, StepResult, Trajectory
from .dynamics import GROUND_GAP, GROUND_VN, PENETRATION, ReferenceDynamics
from .impact import reference_impact

__all__ = ["ReferenceWalker"]


class ReferenceWalker(ReferenceDynamics):
    """Independent step map of the kneed walker with rolling feet (numpy/scipy).

    Separate named pieces (like Drake's CompassGait): :meth:`mass_matrix`, :meth:`energy`,
    :meth:`foot_constraint` (the foot witness / constraint) and :meth:`dynamics` (continuous
    dynamics) from :class:`~.dynamics.ReferenceDynamics`, :meth:`impact` (heel-strike reset,
    :mod:`.impact`), and the hybrid :meth:`step` / :meth:`simulate`.
    """

    def impact(self, q, qd_minus, new_stance=2):
        """Plastic heel-strike impact (see :func:`.impact.reference_impact`)."""
        return reference_impact(self, q, qd_minus, new_stance)

    # ------------------------------------------------------------------ hybrid step
    def _fail(self, x, code, reason, events, traj, info, t=None):
        assert code in FAILURES
        if t is not None:
            reason = f"{reason} at t = {t:.6f} s"
        return StepResult(x_start=x, ok=False, failure=code, reason=reason, events=events,
                          trajectory=traj, info=info)

    def step(self, x, record: bool = False) -> StepResult:
        """One walking step from the section state x of eq. (6) just after heel strike of leg 1.
        Returns a StepResult (never raises for walking failures). One long function because the
        phases of the step (single stance, knee strike, double stance, toe off, heel strike)
        share the integrator's state and the event log; each phase's physics is in
        :mod:`.dynamics` and :mod:`.impact`."""
        p, sv = self.p, self.p.solver
        x = np.array(x, dtype=float).reshape(-1)
        info = {"model": "reference"}
        if x.shape != (8,) or not np.all(np.isfinite(x)):
            return StepResult(x_start=x, ok=False, failure="invalid_state",
                              reason="state must be 8 finite numbers", info=info)
        z = x[:4].copy()
        zd = x[4:].copy()
        if self.locked:
            z[[1, 3]] = p.psi0
            zd[[1, 3]] = 0.0
        X1 = -self.curve(z[0] + z[1] - p.slope)[3]          # stance contact at ground x = 0
        q, qd, T, _ = self._reduce(z, zd, X1)
        c2, S2 = self.contact_point(q, 2)
        _, J2 = self.foot_constraint(q, 2)
        vn2 = float((J2 @ qd)[1])
        if c2[1] < -PENETRATION:
            return StepResult(x_start=x, ok=False, failure="invalid_state",
                              reason=f"swing foot (leg 2) is {-c2[1] * 1e3:.4g} mm below the ground",
                              info=info)
        ds = bool(c2[1] < GROUND_GAP and vn2 <= GROUND_VN)
        X2 = 0.0
        if ds:
            try:
                z, zd, X2 = self._project_double_stance(z, zd, X1)
            except StepFailure as f:
                return StepResult(x_start=x, ok=False, failure=f.code, reason=f.reason, info=info)
        info["double_stance_start"] = ds
        mode = {"ds": ds, "eng": [bool(z[1] >= p.psi0), bool(z[3] >= p.psi0)],
                "dir": [-1 if z[1] >= p.psi0 else 1, -1 if z[3] >= p.psi0 else 1], "hs": "armed", "ks_armed": bool(z[3] < p.psi0), "ks_done": False}
        X = (X1, X2)
        events: list = []
        parts: list = []
        res_max = [0.0, 0.0]
        t = 0.0
        y = np.concatenate([z, zd])
        t_end = sv.max_step_time
        fall_h = sv.fall_height * p.leg_length
        collapse = p.psi0 - math.radians(sv.knee_collapse_deg)
        mu = p.contact.friction
        for _nseg in range(5000):
            # ---- checks at the segment start (the crossing events only see sign changes)
            ev = self._evaluate(y, mode, X)
            fail = self._check_state(ev, mode, fall_h, collapse, mu)
            if fail:
                traj = self._traj(parts, mode, X) if record else None
                return self._fail(x, fail[0], fail[1], events, traj, info, t)
            if mode["ds"] and ev["lam2"][1] < 0.0:
                events.append(Event("toe_off", t, 2))
                mode["ds"] = False
                continue
            if t >= t_end:
                traj = self._traj(parts, mode, X) if record else None
                return self._fail(x, "no_heel_strike", f"no heel strike within {t_end:g} s",
                                  events, traj, info)
            evs, names = self._events(mode, X, fall_h, collapse, mu)
            try:
                sol = solve_ivp(lambda tt, yy: self._rhs(yy, mode, X), (t, t_end), y, method="DOP853",
                                rtol=self.rtol, atol=self.atol, events=evs,
                                first_step=min(self.first_step, t_end - t))
            except (np.linalg.LinAlgError, ValueError, FloatingPointError) as err:
                traj = self._traj(parts, mode, X) if record else None
                return self._fail(x, "solver_failure", f"integrator failed ({err})", events, traj, info, t)
            if sol.status == -1:
                traj = self._traj(parts, mode, X) if record else None
                return self._fail(x, "solver_failure", f"integrator failed ({sol.message})", events,
                                  traj, info, t)
            seg_mode = {"ds": mode["ds"], "eng": list(mode["eng"])}
            parts.append((sol.t, sol.y, seg_mode))
            for k in range(sol.t.size):      # constraint residuals at every accepted step
                qk = self.full_q(sol.y[:4, k], X1)
                res_max[0] = max(res_max[0], float(np.max(np.abs(self.foot_constraint(qk, 1, X1)[0]))))
                if seg_mode["ds"]:
                    res_max[1] = max(res_max[1], float(np.max(np.abs(self.foot_constraint(qk, 2, X2)[0]))))
            info["constraint_residual"] = max(res_max)
            info["constraint_residual_stance"] = res_max[0]
            info["constraint_residual_double"] = res_max[1]
            if sol.status == 0:
                traj = self._traj(parts, mode, X) if record else None
                return self._fail(x, "no_heel_strike", f"no heel strike within {t_end:g} s",
                                  events, traj, info)
            # which terminal event fired
            hit = [(sol.t_events[k][0], k) for k in range(len(evs)) if sol.t_events[k].size]
            te, k = min(hit)
            ye = sol.y_events[k][0].copy()
            name = names[k]
            t, y = float(te), ye
            if name in ("cap1", "cap2"):
                i = 0 if name == "cap1" else 1
                rate = y[5 + 2 * i]
                if abs(rate) < 1e-12:        # grazing: the side is decided by the acceleration
                    rate = self._evaluate(y, mode, X)["zdd"][1 + 2 * i]
                up = bool(rate > 0.0)
                mode["eng"][i] = up
                mode["dir"][i] = -1 if up else 1
                if i == 1:
                    if up and mode["ks_armed"] and not mode["ks_done"]:
                        events.append(Event("knee_strike", t, 2))
                        mode["ks_done"] = True
                    if not up:
                        mode["ks_armed"] = True
                continue
            if name == "toe_off":
                events.append(Event("toe_off", t, 2))
                mode["ds"] = False
                continue
            if name == "rearm":
                mode["hs"] = "armed"
                continue
            if name == "hs":
                ev = self._evaluate(y, mode, X)
                xc1 = X1 + ev["S1"]
                if ev["c2"][0] > xc1 + sv.hs_min_distance:
                    return self._heel_strike(x, t, y, mode, X, events, parts, info, record)
                if p.contact.scuffing == "fail":
                    traj = self._traj(parts, mode, X) if record else None
                    return self._fail(x, "scuffing", f"swing foot touched the ground "
                                      f"{(ev['c2'][0] - xc1) * 1e3:.1f} mm from the stance contact "
                                      f"(needs > {sv.hs_min_distance * 1e3:.1f} mm ahead)",
                                      events, traj, info, t)
                mode["hs"] = "rearm"
                continue
            reasons = {"fall_h": ("fall", "hip below fall height"),
                       "fall_v": ("fall", "hip moving backwards"),
                       "collapse": ("knee_collapse", "stance knee collapsed"),
                       "liftoff": ("stance_liftoff", "stance foot normal force became tensile"),
                       "slip1": ("slip", "stance foot slips"), "slip2": ("slip", "trailing foot slips")}
            code, why = reasons[name]
            traj = self._traj(parts, mode, X) if record else None
            return self._fail(x, code, why, events, traj, info, t)
        traj = self._traj(parts, mode, X) if record else None
        return self._fail(x, "solver_failure", "too many events (chattering)", events, traj, info, t)

    def simulate(self, x, n_steps: int) -> list:
        """Up to n_steps steps from x; stops after the first failure."""
        out = []
        for _ in range(int(n_steps)):
            r = self.step(x)
            out.append(r)
            if not r.ok:
                break
            x = r.x_end
        return out

    # ------------------------------------------------------------------ helpers of step
    def _project_double_stance(self, z, zd, X1):
        """Start of a double stance: put the trailing foot on the ground (mass-weighted
        least-change projection of z, gap <= 1e-6 m) and project the rates onto both feet's
        constraints (mass-weighted, i.e. a plastic bilateral impulse at the trailing foot)."""
        f = self.free
        try:
            for _ in range(8):
                q, qd, T, _ = self._reduce(z, zd, X1)
                c2, _ = self.contact_point(q, 2)
                if abs(c2[1]) < 1e-14:
                    break
                _, J2 = self.foot_constraint(q, 2)
                Tf = T[:, f]
                Mz = Tf.T @ self.mass_matrix(q) @ Tf
                j = (J2 @ Tf)[1]
                w = np.linalg.solve(Mz, j)
                z[f] -= w * (c2[1] / (j @ w))
            else:
                c2 = self.contact_point(self._reduce(z, zd, X1)[0], 2)[0]
                if abs(c2[1]) > 1e-12:
                    raise StepFailure("invalid_state", f"double-stance projection: trailing foot still "
                                      f"{c2[1] * 1e3:.3g} mm off the ground after 8 iterations", 0.0)
            q, qd, T, _ = self._reduce(z, zd, X1)
            c2, S2 = self.contact_point(q, 2)
            X2 = float(c2[0] - S2)
            _, J2 = self.foot_constraint(q, 2)
            Tf = T[:, f]
            Mz = Tf.T @ self.mass_matrix(q) @ Tf
            J2z = J2 @ Tf
            W = np.linalg.solve(Mz, J2z.T)
            zd[f] -= W @ np.linalg.solve(J2z @ W, J2z @ zd[f])
        except np.linalg.LinAlgError:
            raise StepFailure("invalid_state", "singular double-stance projection", 0.0) from None
        return z, zd, X2

    def _rhs(self, y, mode, X):
        return np.concatenate([y[4:], self._evaluate(y, mode, X)["zdd"]])

    def _evaluate(self, y, mode, X):
        """Dynamics and witness quantities at y (cached for the last y and mode)."""
        key = (y.tobytes(), mode["ds"], mode["eng"][0], mode["eng"][1])
        c = getattr(self, "_cache", None)
        if c is not None and c[0] == key:
            return c[1]
        ev = self._fast(y, mode["eng"], mode["ds"], X)
        self._cache = (key, ev)
        return ev

    def _check_state(self, ev, mode, fall_h, collapse, mu):
        q, qd = ev["q"], ev["qd"]
        if q[1] < fall_h:
            return "fall", f"hip height {q[1]:.4f} m below {fall_h:.4f} m"
        if qd[0] < 0.0:
            return "fall", f"hip moving backwards ({qd[0]:.4g} m/s)"
        if not self.locked and q[3] < collapse:
            return "knee_collapse", f"stance knee psi1 = {math.degrees(q[3]):.2f} deg"
        if ev["lam1"][1] < 0.0:
            return "stance_liftoff", f"stance normal force {ev['lam1'][1]:.4g} N"
        if mu is not None:
            for leg, lam in ((1, ev["lam1"]), (2, ev["lam2"])):
                if (leg == 1 or mode["ds"]) and abs(lam[0]) > mu * lam[1]:
                    return "slip", f"foot {leg}: |F_t| = {abs(lam[0]):.4g} N > mu F_n = {mu * lam[1]:.4g} N"
        return None

    def _events(self, mode, X, fall_h, collapse, mu):
        p = self.p
        evs, names = [], []

        def add(name, fun, direction):
            fun.terminal = True
            fun.direction = direction
            evs.append(fun)
            names.append(name)

        E = lambda y: self._evaluate(y, mode, X)
        if not self.locked:
            add("cap1", lambda t, y: y[1] - p.psi0, mode["dir"][0])
            add("cap2", lambda t, y: y[3] - p.psi0, mode["dir"][1])
            add("collapse", lambda t, y: y[1] - collapse, -1)
        if mode["ds"]:
            add("toe_off", lambda t, y: E(y)["lam2"][1], -1)
        elif mode["hs"] == "armed":
            add("hs", lambda t, y: E(y)["c2"][1], -1)
        else:
            add("rearm", lambda t, y: E(y)["c2"][1], 1)
        add("fall_h", lambda t, y: E(y)["q"][1] - fall_h, -1)
        add("fall_v", lambda t, y: E(y)["qd"][0], -1)
        add("liftoff", lambda t, y: E(y)["lam1"][1], -1)
        if mu is not None:
            add("slip1", lambda t, y: mu * E(y)["lam1"][1] - abs(E(y)["lam1"][0]), -1)
            if mode["ds"]:
                add("slip2", lambda t, y: mu * E(y)["lam2"][1] - abs(E(y)["lam2"][0]), -1)
        return evs, names

    def _heel_strike(self, x, t, y, mode, X, events, parts, info, record):
        ev = self._evaluate(y, mode, X)
        q, qd_minus = ev["q"], ev["qd"]
        try:
            qd_plus, imp = self.impact(q, qd_minus, new_stance=2)
        except StepFailure as f:
            traj = self._traj(parts, mode, X) if record else None
            return self._fail(x, f.code, f.reason, events, traj, info, t)
        c2 = ev["c2"]
        events.append(Event("heel_strike", t, 2, info={
            "energy_loss": float(imp["energy_loss"]),
            "trailing_foot_stays": bool(imp["trailing_foot_stays"]),
            "caps_in_impulse": list(imp["caps_in_impulse"]),
            "impulse": [float(v) for v in imp["impulse_new"]],
            "impulse_trailing": [float(v) for v in imp["impulse_trailing"]]}))
        sw = [4, 5, 2, 3]
        x_end = np.concatenate([q[sw], qd_plus[sw]])
        info["q_minus"] = q
        info["qd_minus"] = qd_minus
        info["qd_plus"] = qd_plus
        info["energy_before"] = self.energy(q, qd_minus)
        info["energy_after"] = self.energy(q, qd_plus)
        traj = self._traj(parts, mode, X) if record else None
        step_length = float(c2[0])
        return StepResult(x_start=x, ok=True, x_end=x_end, period=t, step_length=step_length,
                          speed=step_length / t, events=events, trajectory=traj, info=info)

    def _traj(self, parts, mode, X):
        ts, qs, qds, fs, cxs, es, gs = [], [], [], [], [], [], []
        for tt, yy, m in parts:
            mm = {"ds": m["ds"], "eng": m["eng"]}
            for k in range(tt.size):
                y = yy[:, k]
                ev = self._evaluate(y, mm, X)
                q, qd = ev["q"], ev["qd"]
                ts.append(tt[k])
                qs.append(q)
                qds.append(qd)
                lam2 = ev["lam2"] if m["ds"] else np.zeros(2)
                fs.append([ev["lam1"][0], ev["lam1"][1], lam2[0], lam2[1]])
                cxs.append([X[0] + ev["S1"], ev["c2"][0]])
                es.append(self.energy(q, qd))
                gs.append([self.contact_point(q, 1)[0][1], ev["c2"][1]])
        if not ts:
            z6 = np.zeros((0, 6))
            return Trajectory(np.zeros(0), z6, z6, np.zeros((0, 4)), np.zeros((0, 2)), np.zeros(0),
                              np.zeros((0, 2)))
        return Trajectory(np.array(ts), np.array(qs), np.array(qds), np.array(fs), np.array(cxs),
                          np.array(es), np.array(gs))
