"""The hybrid step of the walker (paper Sec. II-B): its state machine on the Exudyn model.

Phases: double stance (both rolling constraints on) and single stance (stance foot only).
Guards, as witness functions of the state with a direction like ``solve_ivp`` events:

=============  ==========================================  =========  ===================
event          witness                                     direction  action
=============  ==========================================  =========  ===================
kneecap i      psi_i - psi0 (eq. 2 switches branch)        both       locate, continue
knee strike    psi_2 - psi0, first upward crossing         up         report (KS)
heel strike    swing-foot gap, foot ahead of stance foot   down       locate, impact, end
toe off        trailing-foot normal force                  down       locate, release foot
failures       fall, knee collapse, stance lift-off,       -          end with a reason
               slip, scuffing, no heel strike
=============  ==========================================  =========  ===================

Events are located by re-integrating the crossing step from its start with a shorter step
(Illinois regula falsi on the step length) until the bracket is shorter than
``solver.event_tolerance``; the integration then restarts there, so that the force law of
eq. (2) and the contact set never switch inside a time step.

The heel-strike impact (plastic, rigid) is computed from Exudyn's mass matrix and constraint
Jacobian: M (v+ - v-) = J^T Lambda, J v+ = 0, where J holds the joints, the new stance foot,
and the one-sided rows that are consistent: the trailing foot (kept only if its normal impulse
pushes), and, with ``knee.cap_in_impact: stop``, every engaged kneecap as a rigid stop (kept
only if its impulse opposes hyperextension).
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from .kinematics import PENETRATION_TOL
from .model import ExudynWalker
from .results import Event, StepResult, Trajectory

__all__ = ["StepMap", "make_step_map", "relabel"]


def make_step_map(params):
    """The step map that ``solver.formulation`` asks for: :class:`StepMap` (five bodies) or
    :class:`~exuwalker.tree_step.TreeStepMap` (point feet, minimal coordinates)."""
    if params.solver.formulation == "tree":
        from .tree_step import TreeStepMap
        return TreeStepMap(params)
    return StepMap(params)

GAP_TOL = 1e-6       # [m] a trailing foot this close to the ground starts in double stance
VEL_TOL = 1e-6       # [m/s] ... if it is not moving away from it
LIFT_TOL = 1e-7      # [m] a foot counts as touching down only after it was this far up
                     # (a foot released at toe off grazes the ground at ~1e-12 m)
PEN_TOL = PENETRATION_TOL   # [m] a section state may have the trailing foot this far in the ground
                     # (finite-difference perturbations leave the heel-strike surface)


def relabel(x):
    """Exchange legs 1 and 2 in a state of eq. (6)."""
    x = np.asarray(x, float)
    return x[[2, 3, 0, 1, 6, 7, 4, 5]]


class _Failure(Exception):
    def __init__(self, code, reason, t):
        super().__init__(reason)
        self.code, self.reason, self.t = code, reason, t

    def result(self, x) -> StepResult:
        """The failed StepResult of a step from x."""
        return StepResult(x_start=x, ok=False, failure=self.code, reason=f"{self.reason} at t = {self.t:.4f} s")


def touchdown_guard(a, b, solver, scuff):
    """Swing-foot guard of single stance between witnesses a and b: "heel_strike" (the foot
    came down ahead of the stance foot), "scuffing" (it came down, or was dragged into the
    ground, beside or behind it, and ``scuff`` makes that a failure) or None."""
    if a["gap"] > LIFT_TOL and b["gap"] <= 0:
        if b["ahead"] > solver.hs_min_distance:
            return "heel_strike"
        if scuff:
            return "scuffing"
    elif scuff and b["gap"] < -PEN_TOL and b["ahead"] <= solver.hs_min_distance:
        return "scuffing"
    return None


def is_graze(w, t, solver, scuff):
    """Whether a located touch-down (witness w at time t) is a graze: the crossing step ended
    ahead of the stance foot, the located touch-down is not (legs of equal length pass the
    ground there). A graze is a scuffing failure when ``scuff``, else the swing goes on."""
    if w["ahead"] > solver.hs_min_distance:
        return False
    if scuff:
        raise _Failure("scuffing", f"swing foot touched the ground {1e3 * w['ahead']:.1f} mm "
                                   "from the stance foot", t)
    return True


def finish_step(res, events, record, trajectory):
    """Attach the events and, with ``record``, the trajectory (a callable) to a StepResult."""
    res.events = events
    if record:
        res.trajectory = trajectory()
    return res


class StepMap:
    """Step map P of the Exudyn walker: section state x (eq. 6) just after a heel strike of
    leg 1 -> :class:`~exuwalker.results.StepResult` just after the next heel strike (legs
    relabelled). The Exudyn system is built once and reused for every call."""

    def __init__(self, params, kneecap: str | None = None, step_size: float | None = None):
        self.p = params
        self.model = ExudynWalker(params, kneecap=kneecap)
        self.h = step_size or params.solver.step_size
        s = params.solver
        self.L = params.leg_length
        self.psi_collapse = params.psi0 - math.radians(s.knee_collapse_deg)
        self._prev_w = None         # witness of the previous step (two-sample force checks)

    # ------------------------------------------------------------ pieces of the hybrid system
    def initial_coordinates(self, x):
        """Body coordinates for x and whether the step starts in double stance (trailing foot on
        the ground and not moving away: then velocities are projected onto both contacts)."""
        m = self.model
        q, v = m.coordinates_from_state(np.asarray(x, float))
        gx, gy = m.foot_point(1, q)
        if gy < -PEN_TOL:
            raise _Failure("invalid_state", f"swing foot {-gy * 1e3:.3f} mm below the ground", 0.0)
        rx, _, _ = m._foot_r(1, q)
        vn = v[m.idx[4][1]] + rx * v[m.idx[4][2]]
        double = gy < GAP_TOL and vn <= VEL_TOL
        return q, v, double

    def witness(self, q, v, lam, double):
        """Values of the guard functions at a state (see module table)."""
        m, psi0 = self.model, self.p.psi0
        q = q.tolist()                       # plain floats: this runs after every time step
        lam = lam.tolist()
        fx1, _ = m.foot_point(0, q)
        fx2, gap2 = m.foot_point(1, q)
        w = dict(psi1=q[8] - q[5] - psi0, psi2=q[14] - q[11] - psi0, gap=gap2,
                 ahead=fx2 - fx1, hip_y=q[1], hip_vx=float(v[0]),
                 F1=m.foot_force(0, lam), F2=m.foot_force(1, lam), double=double)
        if m.foot_kind == "arcs":                # contact passing to the next arc of the chain
            w["arc1"] = m.arc_margin(0, q)
            w["arc2"] = m.arc_margin(1, q) if double else math.inf
        return w

    def impact(self, q, v):
        """Heel strike of leg 2 at body coordinates q with pre-impact velocities v: returns
        (v_plus, info) with info: trailing_foot_stays, caps_in_impulse, impulses, energy_loss."""
        m, p = self.model, self.p
        m.set_foot_active(1, True, q)
        m.set_current(q, v)
        M = m.mass_matrix()
        Jall = m.constraint_jacobian()
        base = [Jall[m.ae_joints], Jall[m.ae_feet[1]]]
        opt = {"trailing_foot": Jall[m.ae_feet[0]]}
        if p.cap_in_impact == "stop" and not p.knee_locked:
            for leg in (0, 1):
                i_t, i_s = 3 + 6 * leg + 2, 6 + 6 * leg + 2
                if q[i_s] - q[i_t] - p.psi0 >= -1e-9:
                    opt[f"cap{leg + 1}"] = m.knee_row(leg)[None, :]
        names = list(opt)
        best = None
        for r in range(len(names), -1, -1):
            for subset in itertools.combinations(names, r):
                J = np.vstack(base + [opt[n] for n in subset])
                sol = _kkt(M, J, M @ v)
                if sol is None:
                    continue
                vp, Lam = sol
                ok = True
                k = sum(b.shape[0] for b in base)
                imp = {}
                for n in subset:
                    rows = opt[n].shape[0]
                    lam_n = Lam[k:k + rows]
                    k += rows
                    if n == "trailing_foot":
                        imp[n] = m.ground_force(lam_n[0], lam_n[1])
                        ok &= -lam_n[1] >= 0.0            # normal impulse pushes up
                    else:
                        imp[n] = float(lam_n[0])
                        ok &= lam_n[0] >= 0.0             # cap impulse opposes hyperextension
                for n in names:
                    if n in subset:
                        continue
                    if n == "trailing_foot":
                        ok &= float(opt[n][1] @ vp) >= -1e-9   # released foot does not sink
                    else:
                        ok &= float(opt[n][0] @ vp) <= 1e-9    # released cap not hyperextending
                if ok:
                    best = (subset, vp, Lam, imp)
                    break
            if best:
                break
        if best is None:
            raise _Failure("solver_failure", "no consistent heel-strike impulse", 0.0)
        subset, vp, Lam, imp = best
        nb = len(m.ae_joints)
        new_imp = Lam[nb:nb + 2]
        info = dict(trailing_foot_stays="trailing_foot" in subset,
                    caps_in_impulse=[n for n in subset if n.startswith("cap")],
                    impulse_new_foot=tuple(float(f) for f in m.ground_force(new_imp[0], new_imp[1])),
                    energy_loss=m.energy(q, v) - m.energy(q, vp))
        if "trailing_foot" not in subset:
            m.set_foot_active(0, False)
        return vp, info

    # ------------------------------------------------------------ the step map
    def __call__(self, x, record: bool = True) -> StepResult:
        x = np.asarray(x, float).copy()
        m, p = self.model, self.p
        events: list[Event] = []
        samples = []                                     # (t, q, v, lam, double, cap modes)
        try:
            q, v, double = self.initial_coordinates(x)
            m.set_foot_active(0, True, q)
            m.set_foot_active(1, double, q)
            if double:
                v = self._project(q, v)
            t = 0.0
            for leg in (0, 1):
                m.set_cap_engaged(leg, q[8 + 6 * leg] - q[5 + 6 * leg] >= p.psi0)
            lam = np.zeros(m.mbs.systemData.AEsize())
            samples.append((t, q, v, lam, double, tuple(m.cap_engaged)))
            flexed = q[14] - q[11] < p.psi0           # swing knee off its cap
            knee_struck = False
            fine = True
            while True:
                ev, q, v, lam, t = self._integrate_phase(q, v, t, double, samples, events, fine)
                # no fine restart steps after an arc switch of a chain foot: the velocities are
                # continuous there (only the curvature jumps); the fine steps changed the step
                # by < 1e-6 at 1.9x the cost (16 arcs, measured 2026-12-14)
                fine = ev != "arc"
                if ev == "cap":
                    leg = 0 if self._cap_key == "psi1" else 1
                    m.set_cap_engaged(leg, not m.cap_engaged[leg])   # the located branch switch
                    swing_on_cap = m.cap_engaged[1]
                    if swing_on_cap and flexed and not knee_struck:
                        events.append(Event("knee_strike", t, 2))   # KS: swing knee reaches its cap
                        knee_struck = True
                    flexed = flexed or not swing_on_cap
                    continue
                if ev == "arc":
                    # the contact passed to the neighbouring arc of the chain: roll on that one
                    # (the restart state is the switched one, so that a re-located step is too)
                    leg = 0 if self._arc_key == "arc1" else 1
                    k = m.foot.arc_of(q[m._shank_idx[leg][2]])
                    q, v = m.set_arc(leg, k, q, v)
                    samples[-1] = (t, q, v) + samples[-1][3:]
                    continue
                if ev == "graze":                    # scuffing ignored: swing on
                    continue
                if ev == "toe_off":
                    m.set_foot_active(1, False)
                    double = False
                    events.append(Event("toe_off", t, 2))
                    continue
                if ev == "heel_strike":
                    if m.foot_kind == "arcs":       # the new stance foot rolls on its contact arc
                        q, v = m.set_arc(1, m.foot.arc_of(q[m._shank_idx[1][2]]), q, v)
                    vp, info = self.impact(q, v)
                    events.append(Event("heel_strike", t, 2, info))
                    break
            x_end = relabel(m.state_from_coordinates(q, vp))
            step_length = m.foot_point(1, q)[0] - 0.0
            hip_adv = q[0] - samples[0][1][0]
            res = StepResult(x_start=x, ok=True, x_end=x_end, period=t, step_length=step_length,
                             speed=hip_adv / t, info=dict(double_stance_start=bool(samples[0][4])))
        except _Failure as f:
            res = f.result(x)
        return finish_step(res, events, record, lambda: self._trajectory(samples))

    def _project(self, q, v):
        """Project velocities onto the active constraints (M-orthogonally)."""
        m = self.model
        m.set_current(q, v)
        M = m.mass_matrix()
        J = m.constraint_jacobian()
        rows = np.concatenate([m.ae_joints, m.ae_feet[0], m.ae_feet[1]])
        sol = _kkt(M, J[rows], M @ v)
        return v if sol is None else sol[0]

    def _check_failures(self, w, t, forces=True):
        p, s = self.p, self.p.solver
        if w["hip_y"] < s.fall_height * self.L:
            raise _Failure("fall", f"hip height {w['hip_y']:.3f} m below {s.fall_height:g} L", t)
        if w["hip_vx"] < 0:
            raise _Failure("fall", "hip moving backwards", t)
        if not p.knee_locked and w["psi1"] + p.psi0 < self.psi_collapse:
            raise _Failure("knee_collapse", f"stance knee flexed to {math.degrees(w['psi1'] + p.psi0):.1f} deg", t)
        # contact-force criteria need two successive steps: index-3 multipliers spike for one
        # step after a restart at a switching of eq. (2) (measured: -250 N for one step at KS)
        prev, self._prev_w = self._prev_w, w
        if prev is None or not forces:
            return
        if w["F1"][1] < 0 and prev["F1"][1] < 0:
            raise _Failure("stance_liftoff", f"stance foot normal force {w['F1'][1]:.2f} N", t)
        mu = p.contact.friction
        if mu is not None:
            for i in (0, 1):
                if i == 1 and not w["double"]:
                    continue
                F, Fp = (w["F1"], prev["F1"]) if i == 0 else (w["F2"], prev["F2"])
                if abs(F[0]) > mu * F[1] and abs(Fp[0]) > mu * Fp[1]:
                    raise _Failure("slip", f"foot {i + 1} needs friction {abs(F[0]) / max(F[1], 1e-12):.3f} > {mu:g}", t)

    def _integrate_phase(self, q, v, t, double, samples, events, fine=True):
        """Integrate until the next located event; returns (kind, q, v, lam, t) at the event."""
        m, p, s = self.model, self.p, self.p.solver
        state = {"prev": self.witness(q, v, samples[-1][3], double), "hit": None}
        self._prev_w = None
        first = len(samples) - 1          # index of this phase's start sample
        t_fine = min(t + s.restart_window, s.max_step_time)
        scuff = p.contact.scuffing == "fail"

        def crossing(a, b, settled=True):
            """Which guard changed sign between witness values a and b (or None)."""
            if not p.knee_locked:
                for key in ("psi1", "psi2"):
                    if self._cap_crossed(key, b):
                        self._cap_key = key
                        return "cap"
            if "arc1" in b:
                for key in ("arc1", "arc2"):
                    if b[key] < 0:
                        self._arc_key = key
                        return "arc"
            if double:
                if settled and a["F2"][1] > 0 >= b["F2"][1]:
                    return "toe_off"
                return None
            return touchdown_guard(a, b, s, scuff)

        def post_step(tt):
            qq, vv, ll = m.current()
            w = self.witness(qq, vv, ll, double)
            samples.append((tt, qq, vv, ll, double, tuple(m.cap_engaged)))
            # index-3 multipliers oscillate (period 2, +-1800 N) for ~1 ms after a restart:
            # no force-based checks inside the fine restart window
            settled = tt > t_fine + 1e-12
            try:
                self._check_failures(w, tt, forces=settled)
            except _Failure as f:
                state["hit"] = f
                return False
            c = crossing(state["prev"], w, settled)
            if c is not None:
                state["hit"] = c
                state["w"] = w
                return False
            state["prev"] = w
            return True

        # after a restart (impact, cap switch, toe off) the stiff cap transient is resolved with
        # fine steps for a short window, then the integration continues with the normal step
        ok = True
        if fine and s.restart_window > 0 and s.restart_step_size < self.h:
            ok = m.integrate(q, v, t, t_fine, s.restart_step_size, post_step)
            if ok and state["hit"] is None:
                q, v = samples[-1][1], samples[-1][2]
                t = samples[-1][0]
        if ok and state["hit"] is None:
            ok = m.integrate(q, v, t, s.max_step_time, self.h, post_step)
        hit = state["hit"]
        if isinstance(hit, _Failure):
            raise hit
        if hit is None:
            if not ok:
                raise _Failure("solver_failure", m.solver.GetErrorString().strip() or "integrator failed", m.time())
            raise _Failure("no_heel_strike", f"no heel strike within {s.max_step_time:g} s", m.time())
        if hit == "scuffing":
            raise _Failure("scuffing", f"swing foot touched the ground {1e3 * state['w']['ahead']:.1f} mm "
                                       "from the stance foot", samples[-1][0])
        # locate: re-integrate the crossing step from its start with shorter steps
        t_a, q_a, v_a = samples[-2][:3]
        end = samples.pop()
        t_b = end[0]
        wa = state["prev"]
        if hit == "cap":
            key = self._cap_key
            value = lambda w: w[key]                                   # noqa: E731
            crossed = lambda w: self._cap_crossed(key, w)              # noqa: E731
        elif hit == "arc":
            key = self._arc_key
            value = lambda w: w[key]                                   # noqa: E731
            crossed = lambda w: w[key] < 0                             # noqa: E731
        elif hit == "toe_off":
            value = lambda w: w["F2c"]                                 # noqa: E731
            crossed = lambda w: w["F2c"] <= 0                          # noqa: E731
        else:
            value = lambda w: w["gap"]                                 # noqa: E731
            crossed = lambda w: w["gap"] <= 0                          # noqa: E731
        if hit == "toe_off":
            for w_, (q_, v_) in ((wa, (q_a, v_a)), (state["w"], end[1:3])):
                w_["F2c"] = m.foot_force(1, m.consistent_multipliers(q_, v_))[1]
        ga, gb = value(wa), value(state["w"])
        if len(samples) - 2 >= first and t_a > samples[first][0]:
            # bracket from the sample before, so that no trial step is shorter than ~h
            # (Exudyn's index-3 Newton fails for steps below ~1e-7 s)
            t_a0, q_a0, v_a0 = samples[-2][0], samples[-2][1], samples[-2][2]
            lo_off = t_a - t_a0
            t_a, q_a, v_a = t_a0, q_a0, v_a0
        else:
            lo_off = 0.0
        def trial(dt):
            self._trial(q_a, v_a, t_a, dt)
            qq, vv, ll = m.current()
            w = self.witness(qq, vv, ll, double)
            if hit == "toe_off":      # the integrator's multipliers are too noisy to locate it
                w["F2c"] = m.foot_force(1, m.consistent_multipliers(qq, vv))[1]
            return value(w), crossed(w), (qq, vv, ll, w)

        hi, res = locate_crossing(trial, lo_off, t_b - t_a, ga, gb, s.event_tolerance, self.DT_MIN)
        if hi <= 0.0:
            # the crossing was reported at the start state itself (Exudyn reports it as a step)
            # and no step of DT_MIN crosses: a guard chattering on its switching surface (seen
            # once in the Fig. 7 study: a stance kneecap at psi = psi0 with psi_dot ~ 0)
            raise _Failure("solver_failure", f"{hit} guard chattering at its switching surface", t_a)
        if res is None:
            # the returned state is the one at the far end of the bracket
            self._trial(q_a, v_a, t_a, hi)
            qq, vv, ll = m.current()
            res = (qq, vv, ll, self.witness(qq, vv, ll, double))
        qq, vv, ll, w = res
        te = t_a + hi
        samples.append((te, qq, vv, ll, double, tuple(m.cap_engaged)))
        try:
            self._check_failures(w, te)
        except _Failure:
            if hit != "toe_off":
                raise
        if hit == "heel_strike" and is_graze(w, te, s, scuff):
            hit = "graze"
        return hit, qq, vv, ll, te

    DT_MIN = 2e-7       # [s] shortest trial step Exudyn's index-3 Newton solves reliably

    def _cap_crossed(self, key, w):
        """Has knee ``key`` ('psi1'/'psi2') left the current branch of eq. (2)? Engaged ends
        when psi < psi0, free ends when psi > psi0 (strict, so a restart exactly at psi0 on the
        new branch does not trigger again)."""
        leg = 0 if key == "psi1" else 1
        return w[key] < 0 if self.model.cap_engaged[leg] else w[key] > 0

    def _trial(self, q, v, t, dt):
        """One trial step of length dt from (q, v) at t; if Newton fails on the switching force
        law, the same interval is retried in 4 and then 16 substeps."""
        for n in (1, 4, 16):
            if self.model.integrate(q, v, t, t + dt, dt / n):
                return
        raise _Failure("solver_failure", "integrator failed while locating an event", t + dt)

    def _trajectory(self, samples) -> Trajectory:
        m = self.model
        n = len(samples)
        t = np.array([s_[0] for s_ in samples])
        Q = np.empty((n, 6))
        QD = np.empty((n, 6))
        F = np.zeros((n, 4))
        CX = np.empty((n, 2))
        G = np.empty((n, 2))
        E = np.empty(n)
        m.set_foot_active(0, True)              # the stance foot (the impact may have released it)
        for k, (tt, q, v, lam, double, caps) in enumerate(samples):
            Q[k], QD[k] = m.paper_q(q, v)
            # consistent multipliers of the state (Exudyn's initial-acceleration solve), free of
            # the index-3 start-up oscillation of the integrator's multipliers
            m.set_foot_active(1, double)
            for leg in (0, 1):
                m.set_cap_engaged(leg, caps[leg])
            lam = m.consistent_multipliers(q, v, tt)
            F[k, :2] = m.foot_force(0, lam)
            if double:
                F[k, 2:] = m.foot_force(1, lam)
            (CX[k, 0], G[k, 0]), (CX[k, 1], G[k, 1]) = m.foot_point(0, q), m.foot_point(1, q)
            E[k] = m.energy(q, v)
        return Trajectory(t, Q, QD, F, CX, E, G)


def locate_crossing(trial, lo, hi, f_lo, f_hi, tol, dt_min=0.0, max_iter=60):
    """Illinois regula falsi on a step length. ``trial(dt) -> (value, crossed, payload)``;
    the bracket has ``crossed`` False at ``lo`` and True at ``hi``. Stops when the bracket is
    shorter than ``tol`` [s]; trial steps are never shorter than ``dt_min``. Returns
    (hi, payload of the last trial if it was at hi, else None)."""
    side, res, res_dt = 0, None, None
    for _ in range(max_iter):
        dt = hi - (f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (hi - lo))
        if not (lo < dt < hi) or (hi - lo) < 4 * tol:
            dt = 0.5 * (lo + hi)
        dt = max(dt, dt_min)
        f, crossed, payload = trial(dt)
        if not crossed:
            lo, f_lo = dt, f
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi = dt, f
            res, res_dt = payload, dt
            if side == 1:
                f_lo *= 0.5
            side = 1
            if dt <= dt_min:
                break
        if hi - lo <= tol:
            break
    return hi, (res if res_dt == hi else None)


def _kkt(M, J, rhs):
    """Solve [M J^T; J 0] [v; Lambda] = [rhs; 0]; None if singular."""
    n, k = M.shape[0], J.shape[0]
    A = np.zeros((n + k, n + k))
    A[:n, :n] = M
    A[:n, n:] = J.T
    A[n:, :n] = J
    b = np.concatenate([rhs, np.zeros(k)])
    try:
        sol = np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(sol)):
        return None
    return sol[:n], sol[n:]


class Walk:
    """Several successive steps: ``steps`` (StepResults, the last one possibly failed),
    ``trajectory`` with physical leg identity (leg 1 = the stance leg of the first step) and
    time/position continued across steps, ``hs_times`` and ``ks_times`` per physical leg."""

    def __init__(self, steps, trajectory, events):
        self.steps, self.trajectory, self.events = steps, trajectory, events

    @property
    def completed(self):
        return [s for s in self.steps if s.ok]

    @property
    def outcome(self) -> dict:
        last = self.steps[-1] if self.steps else None
        if last is None or last.ok:
            return {"ok": True, "failure": None, "reason": f"walked {len(self.completed)} steps"}
        return {"ok": False, "failure": last.failure, "reason": last.reason, "step": len(self.steps)}


def walk(P, x0, n_steps: int, record: bool = True) -> Walk:
    """Apply the step map n_steps times from x0 (stopping at a failure). Events are returned as
    (time [s], label) with labels like 'HS1', 'KS2' for the physical legs."""
    x = np.asarray(x0, float)
    steps, parts, events = [], [], []
    t0, x_off = 0.0, 0.0
    for k in range(n_steps):
        r = P(x, record=record)
        steps.append(r)
        stance_leg = 1 + (k % 2)                 # physical leg in stance during step k
        swing_leg = 3 - stance_leg
        if record and r.trajectory is not None:
            tr = r.trajectory if stance_leg == 1 else r.trajectory.swapped()
            parts.append(tr.shifted(t0, x_off))
        for e in r.events:
            leg = stance_leg if e.leg == 1 else swing_leg
            events.append((t0 + e.time, {"heel_strike": "HS", "knee_strike": "KS", "toe_off": "TO"}[e.kind] + str(leg)))
        if not r.ok:
            break
        t0 += r.period
        x_off += r.step_length
        x = r.x_end
    traj = Trajectory.concatenate(parts) if parts else None
    return Walk(steps, traj, events)
