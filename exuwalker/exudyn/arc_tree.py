"""Step map of arc-foot walkers with free knees, single stance in minimal coordinates
(``solver.formulation: arc_tree``; the default, ``auto``, for circular-arc and point feet with
free knees).

Single stance runs on :class:`~exuwalker.exudyn.arc_tree_system.ExudynArcTree` (an Exudyn
kinematic tree rooted at the stance foot's arc centre, rolling as an augmented mass, explicit
adaptive DOPRI5: fifth order, ~150 time steps per walking step of the nominal where the
five-body generalized-alpha map takes ~1200), through the same phase integrator, guards and
failure rules as the five-body step map (:mod:`exuwalker.hybrid`). Events (kneecap branches,
the touch-down) are located on the quintic Hermite interpolant of the crossing step (q, v and
a at both ends: no trial steps, and the located state is a smooth function of the start
state). The five-body :class:`~exuwalker.exudyn.bodies.StepMap` of the same parameters
supplies the start state and its admissibility, the heel-strike impact (Exudyn's mass matrix
and constraint Jacobian) and, for a step that starts in double stance or is disturbed
(:mod:`exuwalker.walker.disturbance`), the whole step.

Error control: DOPRI5's own step control at the absolute tolerance
``solver.arc_tree_tolerance``. The map has no frozen schedule (Exudyn's explicit solver takes
its steps from its own control; a step size set from Python is not used): its step sequence
changes with the start state, but at fifth order the jumps that makes are ~1e-9 at the
default tolerance (second differences of the map at 1e-9 .. 1e-6, measured), the size of the
event-location error, far below the 1e-7 .. 1e-5 steps of Newton's and the multipliers'
finite differences. :meth:`ArcTreeStepMap.finer` is the map at tolerance/8 with 8 times the
rolling penalty mass, so that the error estimate covers both the integration error and the
penalty's O(1/alpha) error.
"""
from __future__ import annotations

import math

import numpy as np

from ..hybrid.phase import PhaseBackend, Window, run_phase
from ..hybrid.results import Event, StepResult, Trajectory
from ..hybrid.stepmap import StepFailure, finish_step
from ..walker.disturbance import push_direction, push_guard, terrain_gap
from ..walker.guards import FailureRules, arc_guard, cap_guard, classify_touchdown, touchdown_guard
from ..walker.state import relabel
from .arc_tree_system import PENALTY_MASS, ExudynArcTree
from .bodies import PEN_TOL, StepMap
from .tree import DisturbedTreeCall

__all__ = ["ArcTreeStepMap", "hermite5"]

MAX_STEPS = 20000  # explicit steps per phase before the step size counts as collapsed
DT_MIN = 1e-9      # [s] shortest step located (Exudyn's step loop ends steps within 1e-10 s of the end)


def hermite5(t0, q0, v0, a0, t1, q1, v1, a1, t):
    """(q, dq/dt, d2q/dt2) at t [s] on the quintic Hermite interpolant of q with its first and
    second derivatives v, a at both ends (error O(h^6) in q)."""
    h = t1 - t0
    s = (t - t0) / h
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s2
    # basis and its derivatives in s
    H = ((1 - 10 * s3 + 15 * s4 - 6 * s5, s - 6 * s3 + 8 * s4 - 3 * s5, 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5,
          10 * s3 - 15 * s4 + 6 * s5, -4 * s3 + 7 * s4 - 3 * s5, 0.5 * s3 - s4 + 0.5 * s5),
         (-30 * s2 + 60 * s3 - 30 * s4, 1 - 18 * s2 + 32 * s3 - 15 * s4, s - 4.5 * s2 + 6 * s3 - 2.5 * s4,
          30 * s2 - 60 * s3 + 30 * s4, -12 * s2 + 28 * s3 - 15 * s4, 1.5 * s2 - 4 * s3 + 2.5 * s4),
         (-60 * s + 180 * s2 - 120 * s3, -36 * s + 96 * s2 - 60 * s3, 1 - 9 * s + 18 * s2 - 10 * s3,
          60 * s - 180 * s2 + 120 * s3, -24 * s + 84 * s2 - 60 * s3, 3 * s - 12 * s2 + 10 * s3))
    terms = (q0, h * v0, h * h * a0, q1, h * v1, h * h * a1)
    out = []
    for d, basis in enumerate(H):
        out.append(sum(c * z for c, z in zip(basis, terms)) / h ** d)
    return out


class ArcTreeStepMap(DisturbedTreeCall):
    """Step map P (section state x of eq. 6 -> StepResult) of an arc-foot walker with free
    knees, single stance in minimal coordinates; ``base`` is the five-body StepMap it
    delegates to (start state, impact, double stance). ``tolerance``: DOPRI5's absolute
    tolerance (default ``solver.arc_tree_tolerance``); ``penalty_mass`` [kg]: the
    rolling coupling's augmented mass (:data:`~exuwalker.exudyn.arc_tree_system.PENALTY_MASS`)."""

    def __init__(self, params, tolerance: float | None = None, base: StepMap | None = None,
                 penalty_mass: float = PENALTY_MASS):
        self.p = params
        if params.knee_locked:
            raise ValueError("ArcTreeStepMap needs free knees (knee.locked: false)")
        if params.contact.scuffing == "ignore":
            from ..walker.errors import ModelError
            raise ModelError("solver.formulation: arc_tree does not model contact.scuffing: ignore (its "
                             "witness has no swing-foot rate for a touch-down behind the stance foot); "
                             "use solver.formulation: bodies or auto")
        self.base = base if base is not None else StepMap(params)
        m = self.model = self.base.model
        if m.feet.kind not in ("arc", "arcs"):
            raise ValueError(f"ArcTreeStepMap needs a circular-arc, point or arc-chain foot rolled by Exudyn's "
                             f"C++ items, got the foot representation {m.feet.kind!r}")
        self.tolerance = float(tolerance if tolerance is not None else params.solver.arc_tree_tolerance)
        self.penalty_mass = float(penalty_mass)
        self.tree = ExudynArcTree(params, m, self.tolerance, self.penalty_mass)
        self.rules = FailureRules(params, PEN_TOL)
        self._chain = self.tree.chain                      # an arc chain (foot_constraint: arcs) or None
        self._sync()
        self._L_a = float(params.L_a)
        self._psi0 = float(params.psi0)
        self._g = (float(m.g_vec[0]), float(m.g_vec[1]))
        self._foot = m.foot
        self.X0 = 0.0
        self._finer = None
        self._dist = None                   # the Disturbance of the running call (None: none)
        self._push_pending = False          # a push waits for the hip to pass the stance contact
        self.last_schedule = {}             # the time steps [s] of the last call, per phase
        self.rolling_residual = 0.0

    def _sync(self):
        """Plain-float copies of the tree's stance arc (radius, centre) and links (mass, COM in
        the link frame, inertia about the COM), after it was built or switched its arc."""
        tree = self.tree
        self.R = tree.R
        self._nsf = (float(tree.c[0]), float(tree.c[1]))
        self._links = [(float(l[2]), (float(l[3][0]), float(l[3][1])), float(l[4])) for l in tree.links[1:]]

    def arc_margin(self, phi):
        """How far (rad of normal angle) the stance contact at shank angle phi is inside its
        rolling arc of the chain (negative once it has passed to a neighbour; the heel and toe
        ends do not count), as the five-body map's arc guard."""
        f, k = self._chain, self.tree.k
        a = -math.pi / 2 - phi
        lo = a - f.bounds[k] if k > 0 else math.inf
        hi = f.bounds[k + 1] - a if k < len(f.radii) - 1 else math.inf
        return min(lo, hi)

    # ------------------------------------------------------------ kinematics of the chain
    def kinematics(self, qt, vt, at=None):
        """Ground-frame positions and velocities along the chain from tree coordinates (plain
        floats: this runs after every time step): hip, knee points, arc centres, swing foot's
        lowest point, link COMs and, with accelerations ``at``, the ground reaction on the
        stance foot (tangential, normal) [N] = sum of m (a - g) over the links."""
        cos, sin = math.cos, math.sin
        s, ps1, ta, tb, tc = qt.tolist() if hasattr(qt, "tolist") else qt
        vs, ws1, va, vb, vc = vt.tolist() if hasattr(vt, "tolist") else vt
        nx, ny = self._nsf
        La = self._L_a
        # absolute angles and rates of the links: shank1, thigh1, thigh2, shank2
        phis = (ps1, ps1 + ta, ps1 + ta + tb, ps1 + ta + tb + tc)
        ws = (ws1, ws1 + va, ws1 + va + vb, ws1 + va + vb + vc)
        # link frame origins: arc centre 1, knee 1, hip, knee 2 (and their velocities)
        ox, oy, vox, voy = self.X0 + s, self.R, vs, 0.0
        offs = ((-nx, -ny), (0.0, La), (0.0, -La))
        origins = [(ox, oy, vox, voy)]
        for j in range(3):
            c, sn = cos(phis[j]), sin(phis[j])
            rx, ry = c * offs[j][0] - sn * offs[j][1], sn * offs[j][0] + c * offs[j][1]
            ox, oy = ox + rx, oy + ry
            vox, voy = vox - ws[j] * ry, voy + ws[j] * rx
            origins.append((ox, oy, vox, voy))
        # swing arc centre and foot's lowest point
        c, sn = cos(phis[3]), sin(phis[3])
        kx, ky = origins[3][0], origins[3][1]
        if self._chain is None and self.R > 0.0 and self._foot.on_sole(phis[3]):
            cx, cy = kx + c * nx - sn * ny, ky + sn * nx + c * ny
            foot2 = (cx, cy - self.R)
        else:
            px, py, _ = self._foot.contact(phis[3])
            foot2 = (kx + c * px - sn * py, ky + sn * px + c * py)
        out = dict(hip=origins[2][:2], hip_v=origins[2][2:], foot1_x=self.X0 + s, foot2=foot2,
                   phis=phis, ws=ws, origins=origins)
        if at is not None:
            als, ass, aa, ab, ac = at.tolist() if hasattr(at, "tolist") else at
            al = (ass, ass + aa, ass + aa + ab, ass + aa + ab + ac)
            gx, gy = self._g
            Fx = Fy = 0.0
            aox, aoy = als, 0.0
            for j, (m, cm, _) in enumerate(self._links):
                c, sn = cos(phis[j]), sin(phis[j])
                w, a_ = ws[j], al[j]
                rx, ry = c * cm[0] - sn * cm[1], sn * cm[0] + c * cm[1]
                Fx += m * (aox - a_ * ry - w * w * rx - gx)
                Fy += m * (aoy + a_ * rx - w * w * ry - gy)
                if j < 3:
                    rx, ry = c * offs[j][0] - sn * offs[j][1], sn * offs[j][0] + c * offs[j][1]
                    aox, aoy = aox - a_ * ry - w * w * rx, aoy + a_ * rx - w * w * ry
            out["force"] = (Fx, Fy)
        return out

    def witness(self, qt, vt, at):
        """Guard witness (see :mod:`exuwalker.walker.guards`) from the chain's kinematics: the
        quantities of :meth:`kinematics` it needs, in one pass of plain floats (this runs after
        every time step and every interpolated state)."""
        cos, sin = math.cos, math.sin
        s, ps1, ta, tb, tc = qt.tolist()
        vs, ws1, va, vb, vc = vt.tolist()
        als, a1, aa, ab, ac = at.tolist()
        p1 = ps1 + ta
        p2 = p1 + tb
        p3 = p2 + tc
        w1 = ws1 + va
        w2 = w1 + vb
        w3 = w2 + vc
        b1 = a1 + aa
        b2 = b1 + ab
        b3 = b2 + ac
        c0, s0, c1, s1, c2, s2, c3, s3 = cos(ps1), sin(ps1), cos(p1), sin(p1), cos(p2), sin(p2), cos(p3), sin(p3)
        nx, ny = self._nsf
        La = self._L_a
        (m0, (e0x, e0y), _), (m1, (e1x, e1y), _), (m2, (e2x, e2y), _), (m3, (e3x, e3y), _) = self._links
        gx, gy = self._g
        # arc centre 1 (position, velocity, acceleration along x; y fixed at R)
        x0 = self.X0 + s
        # link 0 (stance shank) COM and the knee 1 (offset -c)
        rx, ry = c0 * e0x - s0 * e0y, s0 * e0x + c0 * e0y
        Fx = m0 * (als - a1 * ry - ws1 * ws1 * rx - gx)
        Fy = m0 * (a1 * rx - ws1 * ws1 * ry - gy)
        rx, ry = -c0 * nx + s0 * ny, -s0 * nx - c0 * ny
        kx, ky = x0 + rx, self.R + ry
        kvx = vs - ws1 * ry
        kax, kay = als - a1 * ry - ws1 * ws1 * rx, a1 * rx - ws1 * ws1 * ry
        # link 1 (stance thigh with the hip mass) COM and the hip (offset (0, La))
        rx, ry = c1 * e1x - s1 * e1y, s1 * e1x + c1 * e1y
        Fx += m1 * (kax - b1 * ry - w1 * w1 * rx - gx)
        Fy += m1 * (kay + b1 * rx - w1 * w1 * ry - gy)
        rx, ry = -s1 * La, c1 * La
        hx, hy = kx + rx, ky + ry
        hvx = kvx - w1 * ry
        hax, hay = kax - b1 * ry - w1 * w1 * rx, kay + b1 * rx - w1 * w1 * ry
        # link 2 (swing thigh) COM and the knee 2 (offset (0, -La))
        rx, ry = c2 * e2x - s2 * e2y, s2 * e2x + c2 * e2y
        Fx += m2 * (hax - b2 * ry - w2 * w2 * rx - gx)
        Fy += m2 * (hay + b2 * rx - w2 * w2 * ry - gy)
        rx, ry = s2 * La, -c2 * La
        k2x, k2y = hx + rx, hy + ry
        k2ax, k2ay = hax - b2 * ry - w2 * w2 * rx, hay + b2 * rx - w2 * w2 * ry
        # link 3 (swing shank) COM
        rx, ry = c3 * e3x - s3 * e3y, s3 * e3x + c3 * e3y
        Fx += m3 * (k2ax - b3 * ry - w3 * w3 * rx - gx)
        Fy += m3 * (k2ay + b3 * rx - w3 * w3 * ry - gy)
        # the swing foot's lowest point
        if self._chain is None and self.R > 0.0 and self._foot.on_sole(p3):
            fx, fy = k2x + c3 * nx - s3 * ny, k2y + s3 * nx + c3 * ny - self.R
        else:
            px, py, _ = self._foot.contact(p3)
            fx, fy = k2x + c3 * px - s3 * py, k2y + s3 * px + c3 * py
        psi0 = self._psi0
        w = dict(psi1=-ta - psi0, psi2=tc - psi0, gap=fy, ahead=fx - x0, hip_y=hy, hip_vx=hvx, F1=(Fx, Fy),
                 F2=(0.0, 0.0), double=False)
        if self._chain is not None:
            w["arc1"] = self.arc_margin(float(qt[1]))
        d = self._dist
        if d is not None:                       # a disturbed step: the floor under the swing foot,
            w["gap"] = terrain_gap(w["gap"], w["ahead"], d)
            w["hip_ahead"] = hx - x0            # the hip over the stance contact
            F = self.tree.push_force            # the push is not a ground force
            if F != 0.0 and w["F1"] is not None:
                w["F1"] = (w["F1"][0] - F, w["F1"][1])
        return w

    # ------------------------------------------------------------ the step map
    def _step(self, x, record: bool) -> StepResult:
        """One walking step from x (eq. 6), as :meth:`StepMap._step`: one loop over the phases
        because they share the samples, the events, the kneecap branches and the formulation in
        use (the tree in single stance, the five bodies in double stance and at the impact)."""
        x = np.asarray(x, float).copy()
        base, tree, m, p = self.base, self.tree, self.model, self.p
        dist = self._dist
        try:
            q, v, double = base.initial_coordinates(x, dist.trailing_floor if dist is not None else 0.0)
        except StepFailure as f:
            return f.result(x)
        if double:
            return base(x, record=record, disturbance=dist)   # double stance: the five-body model
        push_on = push_off = None                # [s] the push's start and end
        events: list[Event] = []
        qt, vt, self.X0 = tree.from_bodies(q, v)
        self._sync()
        psi0 = p.psi0
        tree.set_caps(-qt[2] >= psi0, qt[4] >= psi0)
        samples = []
        self.rules.start_step()
        self.rolling_residual = 0.0
        t = 0.0
        try:
            samples.append((t, qt, vt, tree.accelerations(qt, vt), self.X0, tree.k))
            k0 = self.kinematics(qt, vt)
            flexed = qt[4] < psi0                      # swing knee off its cap
            knee_struck = False
            self.last_schedule = {}
            pushing = False
            if self._push_pending and self.kinematics(qt, vt)["hip"][0] >= self.X0 + qt[0]:
                push_on, push_off = self._start_push(samples, 0.0)   # the hip already over the contact
                pushing = True
            for k_phase in range(10_000):
                end = self._phase(samples, k_phase, push_off if pushing else None)
                t = end.t
                if end.guard is None:                   # the push's time is up
                    self._switch_push(samples, 0.0)
                    pushing = False
                elif end.action == "push_on":
                    push_on, push_off = self._start_push(samples, t)
                    pushing = True
                elif end.action == "switch_cap":
                    leg = int(end.guard.name[-1]) - 1
                    e = list(tree.engaged)
                    e[leg] = not e[leg]
                    tree.set_caps(*e)
                    # the located state with the accelerations of the new branch
                    s_ = samples[-1]
                    samples[-1] = (s_[0], s_[1], s_[2], tree.accelerations(s_[1], s_[2])) + s_[4:]
                    if e[1] and flexed and not knee_struck:
                        events.append(Event("knee_strike", t, 2))
                        knee_struck = True
                    flexed = flexed or not e[1]
                elif end.action == "switch_arc":
                    # the stance contact passed to the neighbouring arc of the chain: the tree's
                    # root moves to that arc's centre, the configuration stays
                    s_ = samples[-1]
                    qn, vn, self.X0 = tree.switch_arc(self._chain.arc_of(float(s_[1][1])), s_[1], s_[2], self.X0)
                    self._sync()
                    samples[-1] = (s_[0], qn, vn, tree.accelerations(qn, vn), self.X0, tree.k)
                elif end.action == "heel_strike":
                    break
            else:
                raise StepFailure("solver_failure", "more than 10000 events in one step (chattering)", t)
            qt, vt = samples[-1][1], samples[-1][2]
            self.rolling_residual = self._residual(samples)
            k_end = self.kinematics(qt, vt)
            x_minus = tree.section_state(qt, vt)
            q, v = m.coordinates_from_state(x_minus)
            m.set_foot_active(0, True, q)
            m.set_foot_active(1, False)
            try:
                vp, info = base.impact(q, v)
            except StepFailure as f:
                raise StepFailure(f.code, f.reason, t) from None
            events.append(Event("heel_strike", t, 2, info))
            x_end = relabel(m.state_from_coordinates(q, vp))
            res = StepResult(x_start=x, ok=True, x_end=x_end, period=t,
                             step_length=float(k_end["foot2"][0] - k0["foot1_x"]),
                             speed=float(k_end["hip"][0] - k0["hip"][0]) / t,
                             info=dict(double_stance_start=False, rolling_residual=self.rolling_residual))
        except StepFailure as f:
            res = f.result(x)
        if push_on is not None:                  # [s] the push acted from, to (heel strike at the latest)
            res.info["push"] = (push_on, min(push_off, res.period) if res.ok else push_off)
        return finish_step(res, events, record, lambda: self._trajectory(samples), self.rules.monitors)

    def _residual(self, samples):
        """[m] the largest slip |s + R phi_s1| of the rolling coupling over the samples."""
        radii = self._chain.radii if self._chain is not None else None
        return max(abs(float(s_[1][0]) + (self.R if radii is None else float(radii[s_[5]])) * float(s_[1][1]))
                   for s_ in samples)

    def _switch_push(self, samples, fx):
        """Set the push force [N] and the last sample's accelerations to match it."""
        self.tree.set_push(fx)
        s_ = samples[-1]
        samples[-1] = (s_[0], s_[1], s_[2], self.tree.accelerations(s_[1], s_[2])) + s_[4:]

    def _start_push(self, samples, t):
        """Switch the push of the running disturbance on at time t [s]: (start, end) [s]."""
        d = self._dist
        self._push_pending = False
        self._switch_push(samples, push_direction(self.p.slope) * d.push_force)
        return t, t + d.push_duration

    def _phase(self, samples, k_phase, t_stop=None):
        """Integrate phase number ``k_phase`` from the last sample to its located event (or
        a pending push's start, or ``t_stop`` [s], a push's end: guard None)."""
        tree, s = self.tree, self.p.solver
        n0 = len(samples)

        def integrate(s_, t_end, h, post_step, controlled=True):     # DOPRI5 has its own control
            return tree.integrate(s_[1], s_[2], s_[0], t_end, post_step)

        def current(tt):
            q, v, a = tree.current()            # copies of Exudyn's state
            return (tt, q, v, a, self.X0, tree.k)

        def trial(s_, dt):                 # not used: events are located on the interpolant
            raise AssertionError("ArcTreeStepMap locates events on its interpolant")

        guards = [cap_guard(leg, tree.engaged[leg]) for leg in (0, 1)]
        if self._chain is not None:
            guards.append(arc_guard(0))
        guards.append(touchdown_guard())
        if self._push_pending:
            guards.append(push_guard())
        t_end = s.max_step_time if t_stop is None else min(s.max_step_time, t_stop)
        backend = PhaseBackend(integrate=integrate, current=current, trial=trial,
                               witness=lambda s_: self.witness(s_[1], s_[2], s_[3]), error=tree.last_error,
                               interpolate=self._interpolate)
        end = run_phase(samples, backend, guards, self.rules, [Window(t_end, None)],
                        s.event_tolerance, DT_MIN, classify=self._classify, bracket_from_previous=False,
                        max_steps=MAX_STEPS, skip_start_report=True, end_ok=t_stop is not None)
        # the phase's time steps: its samples' intervals (the last one ends at the located event)
        t = [s_[0] for s_ in samples[n0 - 1:]]
        self.last_schedule[k_phase] = [b - a for a, b in zip(t, t[1:])]
        return end

    def _interpolate(self, a, b, t):
        """The sample at time t [s] inside the step from sample a to sample b (:func:`hermite5`)."""
        q, v, acc = hermite5(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3], t)
        return (t, q, v, acc) + a[4:]

    def _classify(self, guard, w, t, located=False):
        if guard.name != "touchdown":
            return guard.action
        kind = classify_touchdown(w, self.p.solver.hs_min_distance, self.rules.scuff_fails)
        if kind == "scuffing":
            raise StepFailure("scuffing", f"swing foot touched the ground {1e3 * w['ahead']:.1f} mm "
                                          "from the stance foot", t)
        return kind

    def finer(self):
        """(a map of the same model integrated 8x more tightly, factor) such that the error of
        this map at x is about factor * |finer(x) - self(x)|: DOPRI5 at tolerance/8 and the
        rolling penalty mass times 8 (both errors close to proportional to their parameter:
        factor 8/7). Built once."""
        if self._finer is None:
            self._finer = (ArcTreeStepMap(self.p, tolerance=self.tolerance / 8.0,
                                          penalty_mass=8.0 * self.penalty_mass), 8.0 / 7.0)
        return self._finer

    def _trajectory(self, samples) -> Trajectory:
        n = len(samples)
        t = np.array([s_[0] for s_ in samples])
        Q, QD = np.empty((n, 6)), np.empty((n, 6))
        F, CX, G, E = np.zeros((n, 4)), np.zeros((n, 2)), np.zeros((n, 2)), np.empty(n)
        m, tree = self.model, self.tree
        X0, k_arc = self.X0, tree.k
        try:
            for i, (tt, qt, vt, at, x0_i, k_i) in enumerate(samples):
                self.X0 = x0_i                   # each sample about its own rolling arc
                tree.set_arc(k_i)
                self._sync()
                k = self.kinematics(qt, vt, at)
                x = tree.section_state(qt, vt)
                Q[i] = [k["hip"][0], k["hip"][1], *x[:4]]
                QD[i] = [k["hip_v"][0], k["hip_v"][1], *x[4:]]
                F[i, :2] = k["force"]
                CX[i] = (k["foot1_x"], k["foot2"][0])
                G[i] = (0.0, k["foot2"][1])
                qb, vb = m.coordinates_from_state(x, k["foot1_x"])
                E[i] = m.energy(qb, vb)
        finally:
            self.X0 = X0
            tree.set_arc(k_arc)
            self._sync()
        return Trajectory(t, Q, QD, F, CX, E, G)
