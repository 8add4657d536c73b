"""Step map of point-foot, locked-knee walkers in minimal coordinates (``solver.formulation:
tree``): the compass gait and Garcia's simplest walker.

Single stance runs on :class:`~exuwalker.exudyn.tree_system.ExudynTreeWalker` (an Exudyn kinematic
tree pinned at the stance foot, explicit adaptive DOPRI5), through the same phase integrator,
guards and failure rules as the five-body step map (:mod:`exuwalker.hybrid`). The five-body
:class:`~exuwalker.exudyn.bodies.StepMap` of the same parameters supplies the
admissibility of the start state, the heel-strike impact (Exudyn's mass matrix and constraint
Jacobian) and, when a step starts in double stance, the whole step. The ground reaction on the
stance foot, needed for the lift-off and slip rules, is m a - m g summed over the links.

This is the compass gait's and the simplest walker's fast path: no constraints, no fine
restart steps (explicit Runge-Kutta has no start-up transient) and steps of ~10 ms. Free
knees and arc or point-set feet cannot use it (see :class:`~exuwalker.exudyn.tree_system.ExudynTreeWalker`).
"""
from __future__ import annotations

import math

import numpy as np

from .tree_system import ExudynTreeWalker
from ..walker.guards import FailureRules, touchdown_action, touchdown_guard
from ..hybrid.phase import PhaseBackend, Window, run_phase
from ..hybrid.stepmap import StepFailure, finish_step
from ..walker.state import relabel
from ..hybrid.results import Event, StepResult, Trajectory
from .bodies import PEN_TOL, StepMap
from ..walker.disturbance import active, push_direction, push_guard, terrain_gap

__all__ = ["TreeStepMap"]

MAX_STEPS = 20000  # explicit steps per phase before giving up (a step takes ~10 ms of time)
DT_MIN = 1e-9      # [s] shortest trial step: Exudyn's step loop ends steps within 1e-10 s
                   # of the end time, so shorter steps never finish (measured: 8e-11 hangs)


class DisturbedTreeCall:
    """The call of a tree step map with a disturbance (:class:`TreeStepMap`,
    :class:`~.arc_tree.ArcTreeStepMap`): the map's ``_step`` runs with ``_dist`` and
    ``_push_pending`` set, and the tree's push is switched off after it."""

    def __call__(self, x, record: bool = True, disturbance=None) -> StepResult:
        """The step from x (eq. 6); ``disturbance``: a
        :class:`~exuwalker.walker.disturbance.Disturbance` of this step (None or a zero one:
        the undisturbed step, bit for bit). A tree map's step that starts in double stance
        runs on the five-body map."""
        d = active(disturbance)
        if d is None:
            return self._step(x, record)
        self._dist, self._push_pending = d, d.push_impulse != 0.0
        try:
            return self._step(x, record)
        finally:
            self._dist, self._push_pending = None, False
            self.tree.set_push(0.0)


class TreeStepMap(DisturbedTreeCall):
    """Step map P (section state x of eq. 6 -> StepResult) of a point-foot, locked-knee
    walker, single stance in minimal coordinates. ``base`` is the five-body StepMap it
    delegates to."""

    def __init__(self, params):
        self.p = params
        self.base = StepMap(params)
        self.tree = ExudynTreeWalker(params, self.base.model.foot)
        self.rules = FailureRules(params, PEN_TOL)
        self.L = params.leg_length
        self.model = self.base.model
        links = self.tree.links
        self._off = [np.array(o, float) for o, _, _, _ in links]
        self._m = np.array([m for _, m, _, _ in links])
        self._c = [np.array(c, float) for _, _, c, _ in links]
        self._I = np.array([I for *_, I in links])
        self._chain = [(tuple(map(float, o)), float(m), tuple(map(float, c))) for o, m, c, _ in links]
        self._g = (float(self.tree.g[0]), float(self.tree.g[1]))
        self._hip_joint = 1                     # the hip is the swing leg's joint
        # swing foot in leg 2's link frame (its thigh's frame, origin at the hip)
        p, pf = params, self.tree.pf
        c, s = math.cos(p.psi0), math.sin(p.psi0)
        self._foot2 = (float(c * pf[0] - s * pf[1]), float(-p.L_a + s * pf[0] + c * pf[1]))
        self._dist = None                       # the Disturbance of the running call
        self._push_pending = False

    def tighter(self):
        """A map of the same model with the DOPRI5 tolerance 100 x tighter (at least 1e-13),
        built once: for re-checking a result at a tighter integration tolerance (the
        robustness edges). Not ``finer``: the tree map's error is not estimated from it."""
        if getattr(self, "_tighter", None) is None:
            tol = max(self.p.solver.tree_tolerance / 100.0, 1e-13)
            self._tighter = TreeStepMap(self.p.replace(**{"solver.tree_tolerance": tol}))
        return self._tighter

    # ------------------------------------------------------------ kinematics of the chain
    def kinematics(self, qt, vt, at=None):
        """Ground-frame (relative to the stance contact) hip position and velocity, swing-foot
        point, link COM positions/velocities, and, with accelerations ``at``, the ground
        reaction (tangential, normal) on the stance foot [N]: sum of m (a - g) over the links.
        Plain floats: this runs after every integration step."""
        cos, sin = math.cos, math.sin
        qt = qt.tolist() if hasattr(qt, "tolist") else list(qt)
        vt = vt.tolist() if hasattr(vt, "tolist") else list(vt)
        acc = at is not None
        if acc:
            at = at.tolist() if hasattr(at, "tolist") else list(at)
        phi = w = al = 0.0
        ox = oy = vox = voy = aox = aoy = 0.0
        gx, gy = self._g
        Fx = Fy = 0.0
        hip = hip_v = None
        com, com_v, ws = [], [], []
        c_prev = s_prev = 0.0
        w_prev = al_prev = 0.0
        for j, (off, m, c) in enumerate(self._chain):
            if j > 0:                                   # joint j: offset in link j-1's frame
                rx, ry = c_prev * off[0] - s_prev * off[1], s_prev * off[0] + c_prev * off[1]
                ox += rx
                oy += ry
                vox -= w_prev * ry
                voy += w_prev * rx
                if acc:
                    aox += -al_prev * ry - w_prev * w_prev * rx
                    aoy += al_prev * rx - w_prev * w_prev * ry
            if j == self._hip_joint:
                hip, hip_v = (ox, oy), (vox, voy)
            phi += qt[j]
            w += vt[j]
            cj, sj = cos(phi), sin(phi)
            rx, ry = cj * c[0] - sj * c[1], sj * c[0] + cj * c[1]
            com.append((ox + rx, oy + ry))
            com_v.append((vox - w * ry, voy + w * rx))
            ws.append(w)
            if acc:
                al += at[j]
                Fx += m * (aox - al * ry - w * w * rx - gx)
                Fy += m * (aoy + al * rx - w * w * ry - gy)
            c_prev, s_prev, w_prev, al_prev = cj, sj, w, al
        fx, fy = self._foot2
        foot2 = (ox + c_prev * fx - s_prev * fy, oy + s_prev * fx + c_prev * fy)
        return dict(hip=hip, hip_v=hip_v, foot2=foot2, w=ws, com=com, com_v=com_v,
                    force=(Fx, Fy) if acc else None)

    def energy(self, qt, vt, k=None):
        """Total mechanical energy [J]: kinetic + gravity (``k``: kinematics(qt, vt), if known)."""
        k = k or self.kinematics(qt, vt)
        E = 0.0
        gx, gy = self._g
        for j in range(len(qt)):
            (vx, vy), (px, py) = k["com_v"][j], k["com"][j]
            E += 0.5 * self._m[j] * (vx * vx + vy * vy) + 0.5 * self._I[j] * k["w"][j] ** 2
            E -= self._m[j] * (gx * px + gy * py)
        return E

    def witness(self, qt, vt, at):
        """Guard witness (see :mod:`exuwalker.walker.guards`) from the chain's kinematics."""
        k = self.kinematics(qt, vt, at)
        (hx, hy), (fx, fy) = k["hip"], k["foot2"]
        w = dict(psi1=0.0, psi2=0.0, gap=float(fy),
                 ahead=float(fx), hip_y=float(hy), hip_vx=float(k["hip_v"][0]),
                 F1=k["force"], F2=(0.0, 0.0), double=False,
                 swing_vx=float(k["hip_v"][0] - k["w"][1] * (fy - hy)))   # the swing foot's x rate
        d = self._dist
        if d is not None:                       # a disturbed step: the floor under the swing foot,
            w["gap"] = terrain_gap(w["gap"], w["ahead"], d)
            w["hip_ahead"] = float(hx)          # the hip over the stance contact (the origin)
            F = self.tree.push_force            # the push is not a ground force
            if F != 0.0 and w["F1"] is not None:
                w["F1"] = (w["F1"][0] - F, w["F1"][1])
        return w

    # ------------------------------------------------------------ the step map
    def _step(self, x, record: bool) -> StepResult:
        x = np.asarray(x, float).copy()
        base, tree = self.base, self.tree
        dist = self._dist
        try:
            q, v, double = base.initial_coordinates(x, dist.trailing_floor if dist is not None else 0.0)
        except StepFailure as f:
            return f.result(x)
        if double:
            return base(x, record=record, disturbance=dist)   # double stance: the five-body model
        push_on = push_off = None
        events: list[Event] = []
        qt, vt = tree.tree_state(x)
        samples = []
        self.rules.start_step()
        try:
            t = 0.0
            samples.append((t, qt.copy(), vt.copy(), tree.accelerations(qt, vt)))
            pushing = False
            if self._push_pending and self.kinematics(qt, vt)["hip"][0] >= 0.0:
                push_on, push_off = self._start_push(samples, 0.0)   # the hip already over the contact
                pushing = True
            while True:                                 # to the heel strike
                end = self._phase(samples, push_off if pushing else None)
                t = end.t
                if end.guard is None:                   # the push's time is up
                    self._switch_push(samples, 0.0)
                    pushing = False
                elif end.action == "push_on":
                    push_on, push_off = self._start_push(samples, t)
                    pushing = True
                elif end.action == "heel_strike":
                    break
            qt, vt = samples[-1][1], samples[-1][2]
            x_minus = tree.section_state(qt, vt)
            m = base.model
            q, v = m.coordinates_from_state(x_minus)
            m.set_foot_active(0, True, q)
            m.set_foot_active(1, False)
            try:
                vp, info = base.impact(q, v)
            except StepFailure as f:
                raise StepFailure(f.code, f.reason, t) from None
            events.append(Event("heel_strike", t, 2, info))
            x_end = relabel(m.state_from_coordinates(q, vp))
            k_end = self.kinematics(qt, vt)
            k0 = self.kinematics(samples[0][1], samples[0][2])
            res = StepResult(x_start=x, ok=True, x_end=x_end, period=t,
                             step_length=float(k_end["foot2"][0]),
                             speed=float(k_end["hip"][0] - k0["hip"][0]) / t,
                             info=dict(double_stance_start=False))
        except StepFailure as f:
            res = f.result(x)
        if push_on is not None:                  # [s] the push acted from, to (heel strike at the latest)
            res.info["push"] = (push_on, min(push_off, res.period) if res.ok else push_off)
        return finish_step(res, events, record, lambda: self._trajectory(samples), self.rules.monitors)

    def _switch_push(self, samples, fx):
        """Set the push force [N] and the last sample's accelerations to match it."""
        self.tree.set_push(fx)
        t, qt, vt, _ = samples[-1]
        samples[-1] = (t, qt, vt, self.tree.accelerations(qt, vt))

    def _start_push(self, samples, t):
        """Switch the push of the running disturbance on at time t [s]: (start, end) [s]."""
        d = self._dist
        self._push_pending = False
        self._switch_push(samples, push_direction(self.p.slope) * d.push_force)
        return t, t + d.push_duration

    def _phase(self, samples, t_stop=None):
        """Integrate from the last sample to the next located touch-down of the swing foot (or
        a pending push's start, or ``t_stop`` [s], a push's end: guard None)."""
        tree, s = self.tree, self.p.solver

        def integrate(s_, t_end, h, post_step, controlled=True):     # DOPRI5 has its own control
            return tree.integrate(s_[1], s_[2], s_[0], t_end, post_step)

        def current(tt):
            return (tt, *tree.current())

        def trial(s_, dt):
            if not tree.integrate(s_[1], s_[2], s_[0], s_[0] + dt, fixed_step=dt):
                raise StepFailure("solver_failure", "integrator failed while locating an event: "
                                  + (tree.last_error() or "no message"), s_[0] + dt)
            return (s_[0] + dt, *(np.array(z) for z in tree.current()))

        backend = PhaseBackend(integrate=integrate, current=current, trial=trial,
                               witness=lambda s_: self.witness(s_[1], s_[2], s_[3]), error=tree.last_error)
        guards = [touchdown_guard(), push_guard()] if self._push_pending else [touchdown_guard()]
        t_end = s.max_step_time if t_stop is None else min(s.max_step_time, t_stop)
        return run_phase(samples, backend, guards, self.rules, [Window(t_end, None)],
                         s.event_tolerance, DT_MIN, classify=self._classify, bracket_from_previous=False,
                         max_steps=MAX_STEPS, skip_start_report=True, end_ok=t_stop is not None)

    def _classify(self, guard, w, t, located=False):
        if guard.name != "touchdown":
            return guard.action
        return touchdown_action(w, self.p.solver.hs_min_distance, self.rules.scuff_fails, t)

    def _trajectory(self, samples) -> Trajectory:
        n = len(samples)
        t = np.array([s_[0] for s_ in samples])
        Q, QD = np.empty((n, 6)), np.empty((n, 6))
        F, CX, G, E = np.zeros((n, 4)), np.zeros((n, 2)), np.zeros((n, 2)), np.empty(n)
        for i, (tt, qt, vt, at) in enumerate(samples):
            k = self.kinematics(qt, vt, at)
            x = self.tree.section_state(qt, vt)
            Q[i] = [k["hip"][0], k["hip"][1], *x[:4]]
            QD[i] = [k["hip_v"][0], k["hip_v"][1], *x[4:]]
            F[i, :2] = k["force"]
            CX[i] = (0.0, k["foot2"][0])
            G[i] = (0.0, k["foot2"][1])
            E[i] = self.energy(qt, vt, k)
        return Trajectory(t, Q, QD, F, CX, E, G)

