"""The walker in Exudyn: the five-body system of the rigid step map.

Five planar rigid bodies (NodeRigidBody2D with reference 0, so their ODE2 coordinates are the
absolute ground-frame [x, y, phi] of each body's node: the centre of mass, except for shanks with
arc feet, whose node is the arc centre), in the order hip, thigh1, shank1, thigh2, shank2;
revolute joints at the hip and the knees (paper Sec. II-A). The ground frame has x along the
slope and the ground line y = 0; gravity is tilted by the slope.

- Kneecaps, eq. (2): CoordinateSpringDamper on psi = phi_shank - phi_thigh with a one-sided
  spring-force user function, symbolic (C++) or Python. ``knee.locked``: CoordinateConstraint.
- Feet, eq. (3)-(5): :mod:`exuwalker.exudyn.feet_items` (arc, arc chain or general curve).
- Integration: generalized-alpha (index 3), low-level stepping so that the hybrid layer
  (:mod:`exuwalker.hybrid`) can stop at events, refine, apply impacts and restart.

Failing loudly: every Python function handed to Exudyn (post-step functions, foot user
functions, the Python kneecap) runs inside :class:`CallbackGuard`; an exception raised there
(a programming error, ``KeyboardInterrupt``) is re-raised after Exudyn returns, never turned
into a solver failure. Only Exudyn's own failures (Newton not converging, its solver errors)
become ``ok = False`` with Exudyn's message (:meth:`ExudynWalker.last_error`).
"""
from __future__ import annotations

import math
import signal
import threading
import weakref
from contextlib import contextmanager

import numpy as np
import exudyn as exu
from exudyn import itemInterface as ei
from exudyn.advancedUtilities import CreateSymbolicUserFunction

from .feet_items import make_foot_items
from ..walker.feet import make_foot, rolling_foot
from ..walker.kinematics import pose, velocities

__all__ = ["ExudynWalker", "CallbackGuard", "solve_steps", "HIP", "THIGH1", "SHANK1", "THIGH2", "SHANK2"]

_esym = exu.symbolic
HIP, THIGH1, SHANK1, THIGH2, SHANK2 = range(5)


class CallbackGuard:
    """Runs the Python callbacks handed to Exudyn and keeps the first exception they raise, so
    that it can be re-raised (with its traceback) after Exudyn returns: Exudyn itself turns it
    into its own error text and the original type (TypeError, KeyboardInterrupt, ...) is lost."""

    def __init__(self):
        self.pending = None

    def wrap(self, fn):
        def guarded(*args):
            try:
                return fn(*args)
            except BaseException as e:           # noqa: B036 - re-raised by reraise()
                if isinstance(e.__cause__ or e.__context__, KeyboardInterrupt):
                    e = e.__cause__ or e.__context__   # SIGINT inside a pybind call: SystemError
                if self.pending is None:
                    self.pending = e
                raise
        return guarded

    def reraise(self):
        e, self.pending = self.pending, None
        if e is not None:
            raise e


def solve_steps(mbs, solver, settings, callbacks: CallbackGuard, post_step=None):
    """Run Exudyn's low-level ``SolveSteps`` from the initial state set in ``mbs`` with
    ``post_step(t)`` (False stops) after every step: returns (ok, Exudyn's message if it failed).
    An exception of our own callbacks is re-raised; only Exudyn's failures give ok = False."""
    mbs.SetPostStepUserFunction(callbacks.wrap(lambda mbs_, tt: bool(post_step(tt))) if post_step else 0)
    mbs.SetRenderEngineStopFlag(False)
    with _sigint_recorded() as interrupted:
        try:
            solver.InitializeSolverInitialConditions(mbs, settings)
            ok = bool(solver.SolveSteps(mbs, settings))
        except exu.ExudynError as e:
            if interrupted[0]:                 # the interrupt, whatever it became on its way
                callbacks.pending = None
                raise KeyboardInterrupt from None
            callbacks.reraise()                # our callback raised: that error, not Exudyn's
            msg = str(e).strip()
            return False, (msg.splitlines()[0] if msg else type(e).__name__)
    if interrupted[0]:          # Exudyn swallowed the interrupt and reported a failed solve, or a
        callbacks.pending = None  # callback saw it as a SystemError of a pybind call it was in
        raise KeyboardInterrupt
    callbacks.reraise()
    return ok, ("" if ok else solver.GetErrorString().strip())


@contextmanager
def _sigint_recorded():
    """Record a SIGINT that arrives while Exudyn solves (in the main thread; elsewhere signals
    are not delivered to us), chaining to the handler in place: Exudyn can turn the
    KeyboardInterrupt raised inside its solver into a failed solve, the record survives."""
    flag = [False]
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    prev = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):
        flag[0] = True
        if callable(prev):
            prev(signum, frame)
        else:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, prev)


# Exudyn's symbolic variables are global and cannot be removed: the kneecap mode variables of
# collected walkers are reused by new ones (no growth on long-lived study workers)
_free_mode_names: list = []
_n_mode_names = [0]


def _take_mode_names():
    """A pair of kneecap mode variable names, reused from a collected walker or new; a new pair
    is created in Exudyn's symbolic variables at once (a walker that never sets its modes, e.g.
    with Python kneecaps, would otherwise leave the variables to be created by the next walker
    that reuses the names)."""
    if _free_mode_names:
        return _free_mode_names.pop()
    _n_mode_names[0] += 1
    names = tuple(f"exuwalker_cap{leg}_{_n_mode_names[0]}" for leg in (0, 1))
    for name in names:
        _esym.variables.Set(name, 0.0)
    return names


def _kneecap_symbolic(mode_name):
    """Eq. (2) as a symbolic (C++) expression: k (psi - psi0) + c psi_dot on the engaged branch
    (psi >= psi0), 0 otherwise. The branch is the hybrid mode held in the symbolic variable
    ``mode_name``, switched by the step layer at located crossings of psi = psi0, so that the
    force law never switches inside a time step or a Newton iteration."""
    def uf(mbs, t, itemNumber, u, v, k, d, offset):
        return _esym.IfThenElse(_esym.variables.Get(mode_name) > 0.5, k * (u - offset) + d * v, _esym.Real(0.0))
    return uf


def _kneecap_python(mode, leg):
    """Eq. (2) as a Python user function (same branch logic as the symbolic one)."""
    def uf(mbs, t, itemNumber, u, v, k, d, offset):
        return k * (u - offset) + d * v if mode[leg] else 0.0
    return uf


class ExudynWalker:
    """Exudyn multibody system of one walker, built once and reused for every step.

    Coordinates: ``q``/``v`` the ODE2 coordinates/velocities of the 5 body nodes (ground
    frame; arc chains append their hub nodes); :meth:`com_coordinates` gives the centres of
    mass. The minimal state x of eq. (6) maps to them through :mod:`exuwalker.walker.kinematics`.
    """

    def __init__(self, params, kneecap: str | None = None, foot_constraint: str | None = None):
        self.p = p = params
        self.foot_exact = make_foot(p)              # the sole as given
        self.foot_constraint = foot_constraint or p.solver.foot_constraint
        # the sole as rolled here: a circular point set as its circle (restarts then stay
        # position-consistent with the arc constraints), a non-circular one under "arcs" as
        # an arc chain, else as given
        self.foot = rolling_foot(p, self.foot_exact, self.foot_constraint)
        self.kneecap_function = kneecap or p.solver.kneecap_function
        self.g_vec = np.array([-p.g * math.sin(p.slope), -p.g * math.cos(p.slope)])
        self.masses = np.array([p.M, p.m_a, p.m_b, p.m_a, p.m_b])
        self.inertias = np.array([p.I, p.I_a, p.I_b, p.I_a, p.I_b])
        com = (p.l_bx, -p.l_b)                      # shank COM from the knee (shank frame)
        arc = self.foot_exact.as_arc()
        self.feet = make_foot_items(self.foot, arc, self.foot_constraint)
        self.foot_kind = self.feet.kind
        # shank node (shank frame, from the knee): the arc centre of a circular foot (also under
        # the general constraint, so both constraint paths discretize the same coordinates),
        # else the COM
        self.node_shank_frame = tuple(map(float, arc[0])) if arc is not None else com
        self.shank_node = (self.node_shank_frame[0] - com[0], self.node_shank_frame[1] - com[1])  # about the COM
        self.X0 = [0.0, 0.0]          # no-slip references of the two feet [m]
        self.n_foot_calls = 0
        self.callbacks = CallbackGuard()
        self.tangent = None           # a StepTangent (exudyn_tangent) while a step's tangent is taken
        self._tangent_terms = None    # the data of its closed-form residual terms, built on first use
        self._error = ""
        self._sc = exu.SystemContainer()
        self.mbs = self._sc.AddSystem()
        self.keep = []                # user-function objects Exudyn holds by reference
        self._mode_names = _take_mode_names()
        weakref.finalize(self, _free_mode_names.append, self._mode_names)
        self._build()
        self.mbs.Assemble()
        sd = self._sd = self.mbs.systemData     # read after every time step: fetched once (1 us a call)
        self.n_ode2 = sd.ODE2Size()
        self.n_ae = sd.AEsize()
        self.idx = [np.array(sd.GetNodeLTGODE2(n), dtype=int) for n in self.nodes]
        self.shank_idx = [tuple(int(k) for k in self.idx[s_]) for s_ in (SHANK1, SHANK2)]
        self._phi = [(int(self.idx[t_][2]), int(self.idx[s_][2])) for t_, s_ in ((THIGH1, SHANK1), (THIGH2, SHANK2))]
        self.ae_joints = np.concatenate([np.array(sd.GetObjectLTGAE(j), dtype=int) for j in self.joints])
        self.ae_feet = self.feet.ae_rows(self, sd)      # rows (tangential, normal) = (no-slip, no-sink)
        self.ae_feet_t = [(int(a[0]), int(a[1])) for a in self.ae_feet]
        self.settings = self._make_settings()
        self.solver = exu.MainSolverImplicitSecondOrder()
        self.settings.timeIntegration.endTime = 0.0
        self.solver.InitializeSolver(self.mbs, self.settings)

    # ------------------------------------------------------------------ assembly
    def _build(self):
        p, mbs = self.p, self.mbs
        mbs.AddObject(ei.ObjectGround())
        self.nodes, self.bodies = [], []
        for i in range(5):
            com = [-self.shank_node[0], -self.shank_node[1]] if i in (SHANK1, SHANK2) else [0.0, 0.0]
            # Exudyn's inertia is about the node: parallel-axis shift from the COM
            inertia = max(self.inertias[i], 0.0) + self.masses[i] * (com[0] ** 2 + com[1] ** 2)
            n = mbs.AddNode(ei.NodeRigidBody2D(referenceCoordinates=[0, 0, 0]))
            b = mbs.AddObject(ei.ObjectRigidBody2D(nodeNumber=n, mass=float(self.masses[i]),
                                                   inertia=float(inertia), centerOfMass=com))
            mm = mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=b))
            mbs.AddLoad(ei.LoadMassProportional(markerNumber=mm, loadVector=[*self.g_vec, 0.0]))
            self.nodes.append(n)
            self.bodies.append(b)
        self.shank_nodes = [self.nodes[SHANK1], self.nodes[SHANK2]]
        self.shank_bodies = [self.bodies[SHANK1], self.bodies[SHANK2]]
        self.joints = []
        if p.I <= 0.0:   # the hip rotation decouples; pin it so a zero inertia is not singular
            self.joints.append(mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[
                mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=mbs.AddNode(ei.NodePointGround()), coordinate=0)),
                mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[HIP], coordinate=2))])))

        def marker(b, x, y):
            return mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=self.bodies[b], localPosition=[x, y, 0.0]))

        # local positions relative to each node: thigh hip end at (0, l_a), knee at (0, l_a - L_a);
        # shank knee end at (-l_bx, l_b) from the COM
        kx, ky = -p.l_bx - self.shank_node[0], p.l_b - self.shank_node[1]
        self.joints += [
            mbs.AddObject(ei.RevoluteJoint2D(markerNumbers=[marker(HIP, 0, 0), marker(THIGH1, 0, p.l_a)])),
            mbs.AddObject(ei.RevoluteJoint2D(markerNumbers=[marker(HIP, 0, 0), marker(THIGH2, 0, p.l_a)])),
            mbs.AddObject(ei.RevoluteJoint2D(markerNumbers=[marker(THIGH1, 0, p.l_a - p.L_a), marker(SHANK1, kx, ky)])),
            mbs.AddObject(ei.RevoluteJoint2D(markerNumbers=[marker(THIGH2, 0, p.l_a - p.L_a), marker(SHANK2, kx, ky)])),
        ]
        self._build_knees()
        self.feet.build(self)
        # the push of a disturbed step (exuwalker.walker.disturbance) on the hip, in the ground
        # frame: zero except while a push acts (a zero load leaves every step bit-identical)
        self.push_load = mbs.AddLoad(ei.LoadForceVector(markerNumber=marker(HIP, 0, 0), loadVector=[0.0, 0.0, 0.0]))
        self.push_force = 0.0

    def _build_knees(self):
        """Kneecaps (eq. 2) or locked knees."""
        p, mbs = self.p, self.mbs
        self.knees = []
        self.cap_engaged = [True, True]
        for leg, (t_, s_) in enumerate(((THIGH1, SHANK1), (THIGH2, SHANK2))):
            m0 = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[t_], coordinate=2))
            m1 = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[s_], coordinate=2))
            if p.knee_locked:
                # CoordinateConstraint: q_m1 - q_m0 - offset = 0, i.e. psi = psi0
                self.joints.append(mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[m0, m1], offset=p.psi0)))
                self.knees.append(None)
                continue
            if self.kneecap_function == "python":
                uf = self.callbacks.wrap(_kneecap_python(self.cap_engaged, leg))
                self.keep.append(uf)
                co = mbs.AddObject(ei.CoordinateSpringDamper(markerNumbers=[m0, m1], stiffness=p.k, damping=p.c,
                                                             offset=p.psi0, springForceUserFunction=uf))
            else:
                co = mbs.AddObject(ei.CoordinateSpringDamper(markerNumbers=[m0, m1], stiffness=p.k, damping=p.c,
                                                             offset=p.psi0))
                _esym.variables.Set(self._mode_names[leg], 1.0)
                uf = CreateSymbolicUserFunction(mbs, _kneecap_symbolic(self._mode_names[leg]),
                                                "springForceUserFunction", co)
                mbs.SetObjectParameter(co, "springForceUserFunction", uf)
                self.keep.append(uf)
            self.knees.append(co)

    def _make_settings(self):
        s = self.p.solver
        ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.verboseMode = 0
        ti.generalizedAlpha.spectralRadius = s.rho_inf
        ti.generalizedAlpha.useIndex2Constraints = False
        ti.generalizedAlpha.useNewmark = False
        # one Jacobian per time step (modified Newton, refreshed each step): the same solution
        # to the Newton tolerance at half the Jacobian evaluations and factorizations
        ti.newton.useModifiedNewton = s.jacobian_update == "every_step"
        ti.newton.modifiedNewtonJacUpdatePerStep = True
        ti.newton.relativeTolerance = s.newton_tolerance
        ti.newton.absoluteTolerance = 1e-12
        ti.newton.maxIterations = 25
        ti.adaptiveStep = True
        # after a step reduction Exudyn grows the step again every adaptiveStepRecoverySteps
        # steps, but only if that step took at most adaptiveStepRecoveryIterations Newton
        # iterations (default 7): a state-dependent count. Runs under a step control
        # (hybrid.error_control) set every next step themselves and switch Exudyn's growth
        # off (integrate); fixed-step windows keep it, unconditional, after a failed Newton
        ti.adaptiveStepRecoveryIterations = 1_000_000
        ti.minimumStepSize = 1e-12
        ti.stepInformation = 0
        ss.solution.file.write = False
        ss.show.computationTime = False
        ss.show.statistics = False
        ss.linearSolver.solverType = exu.LinearSolverType.EigenDense   # 1.2x faster LU than EXUdense
        return ss

    # ------------------------------------------------------------------ state
    def coordinates_from_state(self, x, stance_contact_x=0.0):
        """(q, v) of the body nodes for the section state x (eq. 6), leg 1 in stance with its
        lowest foot point at ground x = ``stance_contact_x``."""
        P = pose(self.p, self.foot, x[:4], 0, stance_contact_x)
        q = np.array(P.bodies(), dtype=float).ravel()
        v = np.array(velocities(self.p, self.foot, x, 0, stance_contact_x), dtype=float).ravel()
        q, v = self._shift_shanks(q, v, +1.0)
        return self.feet.extra_coordinates(self, q, v)

    def com_coordinates(self, q, v):
        """(q15, v15) of the five centres of mass from node coordinates."""
        return self._shift_shanks(q, v, -1.0)

    def _shift_shanks(self, q, v, sign):
        """Move the shank coordinates by sign * (node - COM): COM -> node for sign = +1."""
        q, v = np.array(q, dtype=float), np.array(v, dtype=float)
        ox, oy = self.shank_node
        if ox == 0.0 and oy == 0.0:
            return q, v
        for s_ in (SHANK1, SHANK2):
            i = 3 * s_
            c, sn = math.cos(q[i + 2]), math.sin(q[i + 2])
            rx, ry = sign * (c * ox - sn * oy), sign * (sn * ox + c * oy)
            w = v[i + 2]
            q[i] += rx
            q[i + 1] += ry
            v[i] -= w * ry
            v[i + 1] += w * rx
        return q, v

    def state_from_coordinates(self, q, v):
        """Minimal state x of eq. (6) (world angles) from body coordinates (legs as numbered)."""
        a = self.p.slope
        ph = q[2:15:3]
        w = v[2:15:3]
        return np.array([ph[1] + a, ph[2] - ph[1], ph[3] + a, ph[4] - ph[3],
                         w[1], w[2] - w[1], w[3], w[4] - w[3]])

    def paper_q(self, q, v):
        """q of eq. (1) = [h_x, h_y, theta1, psi1, theta2, psi2] and its rate from body coordinates."""
        x = self.state_from_coordinates(q, v)
        return np.r_[q[0:2], x[:4]], np.r_[v[0:2], x[4:]]

    def knee_angle(self, leg, q) -> float:
        """psi of knee ``leg`` (0/1) = phi_shank - phi_thigh [rad] at body coordinates q."""
        i_t, i_s = self._phi[leg]
        return q[i_s] - q[i_t]

    # ------------------------------------------------------------------ modes
    def set_cap_engaged(self, leg, engaged):
        """Select the branch of eq. (2) for knee ``leg`` (0/1): engaged (psi >= psi0) or free."""
        self.cap_engaged[leg] = bool(engaged)
        if self.knees[leg] is not None and self.kneecap_function != "python":
            _esym.variables.Set(self._mode_names[leg], 1.0 if engaged else 0.0)

    def set_foot_active(self, leg, active, q=None):
        """Switch the rolling constraint of foot ``leg`` (0/1) on or off (eq. 4); when switched
        on at body coordinates q, the no-slip reference X0 is set so that it holds there."""
        self.feet.set_active(self, leg, active, q)

    def set_push(self, fx: float):
        """The push force on the hip [N] along ground-frame x (0: none); a load value switched
        between phases, never inside a time step."""
        fx = float(fx)
        if fx != self.push_force:
            self.mbs.SetLoadParameter(self.push_load, "loadVector", [fx, 0.0, 0.0])
            self.push_force = fx

    # ------------------------------------------------------------------ feet
    def foot_point(self, leg, q):
        """Ground-frame (x, y) of the lowest point of foot ``leg`` for body coordinates q; y is
        the foot's gap above the ground [m]."""
        return self.feet.foot_point(self, leg, q)

    def foot_normal_velocity(self, leg, q, v) -> float:
        """Ground-normal velocity [m/s] of the material point of foot ``leg`` at its contact."""
        rx, _, _ = self.feet.contact_r(self, leg, q)
        i = self.shank_idx[leg]
        return v[i[1]] + rx * v[i[2]]

    def foot_force(self, leg, lam):
        """Ground force on foot ``leg`` (tangential, normal) [N] from the multipliers; normal > 0
        pushes the foot up, tangential > 0 pushes it along +x. Zero when the foot is not in
        contact."""
        i, j = self.ae_feet_t[leg]
        return self.ground_force(lam[i], lam[j])

    def ground_force(self, lam_t, lam_n):
        """(tangential, normal) ground force (or impulse) from a foot's two multipliers (the
        no-sink rows are d/dy = +1; the no-slip rows' sign is the foot representation's)."""
        return self.feet.t_sign * lam_t, -lam_n

    # ------------------------------------------------------------------ integration
    def integrate(self, q, v, t0, t_end, h, post_step=None, control=None):
        """Integrate from state (q, v) at time t0 to ``t_end`` with step size h (the last step
        may be shorter); ``post_step(t)`` is called after every step and stops the integration
        by returning False. With ``control`` (:class:`~exuwalker.hybrid.error_control.LocalErrorControl`)
        h is the largest step: every step is checked by the control after Exudyn's Newton
        solve and repeated with the step it asks for (Exudyn's post-Newton step rejection),
        while the control ``needs_check`` (a schedule's replay proposes its steps unchecked).
        Returns False if Exudyn's solver failed (message: :meth:`last_error`); exceptions of
        our own callbacks propagate."""
        tangent = self.tangent
        if tangent is not None:             # before the integrator's start-up (it resets it)
            from .tangent import TangentUnsupported
            if post_step is None:
                raise TangentUnsupported("trial steps (event location without an interpolant)")
            tangent.restart(q, v, t0)
            inner = post_step

            def post_step(t):
                tangent.time_step(t)
                return inner(t)
        sd = self.mbs.systemData
        sd.SetODE2Coordinates(q, exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Initial)
        n = max(1, int(math.ceil((t_end - t0) / h - 1e-9)))
        ti = self.settings.timeIntegration
        ti.startTime = t0
        ti.endTime = t_end
        ti.numberOfSteps = n
        ti.initialStepSize = (t_end - t0) / n
        ti.minimumStepSize = min(1e-12, h * 1e-6)
        if control is None:
            ok, self._error = solve_steps(self.mbs, self.solver, self.settings, self.callbacks, post_step)
            return ok
        check, accept = control.check, control.accept
        get_q, get_v, get_a = sd.GetODE2Coordinates, sd.GetODE2Coordinates_t, sd.GetODE2Coordinates_tt
        # the control proposes every next step (it.currentStepSize, read by Exudyn at the next
        # step; Exudyn's own growth is off for the run); a step it rejects is repeated with
        # min(0.75 h, the step it asks for)
        h_max = ti.initialStepSize
        control.h_max = h_max
        if control.initial_step is not None:
            ti.initialStepSize = min(h_max, control.initial_step)
        it = self.solver.it

        # a control that decides by time alone (needs_state False) is passed no states (3 us
        # of a time step); it may turn to needing them within a run (a frozen schedule's end)
        def post_newton(mbs, t):
            h_new = check(t, get_q(), get_a()) if control.needs_state else check(t, None, None)
            return [0.0, -1.0] if h_new is None else [2.0, h_new]

        # Exudyn calls post_newton only while the control checks tentative steps (a replay
        # of a frozen schedule does not: it proposes the steps Exudyn takes; from its tail on
        # it does, set at the accepted step where it starts)
        checking = [False]
        checked_post_newton = self.callbacks.wrap(post_newton)

        def check_from_now():
            self.mbs.SetPostNewtonUserFunction(checked_post_newton)
            checking[0] = True

        def accepted(t):
            if control.needs_state:
                accept(t, get_q(), get_v(), get_a())
            else:
                accept(t, None, None, None)
            h_next = control.next_h       # at most h_max (the control's proposals)
            if h_next is not None:
                it.currentStepSize = h_next
            if not checking[0] and control.needs_check:
                check_from_now()
            return True if post_step is None else post_step(t)

        if control.needs_check:
            check_from_now()
        recovery, ti.adaptiveStepRecoverySteps = ti.adaptiveStepRecoverySteps, 1_000_000_000
        try:
            ok, self._error = solve_steps(self.mbs, self.solver, self.settings, self.callbacks, accepted)
        finally:
            self.mbs.SetPostNewtonUserFunction(0)
            ti.adaptiveStepRecoverySteps = recovery
        return ok

    def last_error(self) -> str:
        """Exudyn's message of the last failed :meth:`integrate` ('' after a success)."""
        return self._error

    def consistent_multipliers(self, q, v, t=0.0):
        """Lagrange multipliers consistent with the state (q, v) and the current modes, from
        Exudyn's initial-acceleration solve (resets the integrator: not inside a step)."""
        return self._initial_solve(q, v, t)[0]

    def consistent_accelerations(self, q, v, t=0.0):
        """Accelerations of the body coordinates consistent with (q, v) and the current modes
        (the same solve as :meth:`consistent_multipliers`: the integrator's start-up values)."""
        return self._initial_solve(q, v, t)[1]

    def _initial_solve(self, q, v, t):
        sd = self.mbs.systemData
        sd.SetODE2Coordinates(q, exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Initial)
        ti = self.settings.timeIntegration
        ti.startTime, ti.endTime, ti.numberOfSteps = t, t + 1e-3, 1
        self.mbs.SetPostStepUserFunction(0)
        self.solver.InitializeSolverInitialConditions(self.mbs, self.settings)
        self.callbacks.reraise()
        return np.array(sd.GetAECoordinates()), np.array(sd.GetODE2Coordinates_tt())

    def time(self):
        return self.mbs.systemData.GetTime()

    def current(self):
        """(q, v, lam) at the current time (one copy of Exudyn's state: 2.1 us against 2.6 us
        for three calls; runs after every time step)."""
        q, v, _, lam, _ = self._sd.GetSystemState()
        return q, v, lam

    # ------------------------------------------------------------------ physics at a state
    def energy(self, q, v):
        """Total mechanical energy [J]: kinetic + gravity + kneecap spring (eq. 2 potential)."""
        q, v = self.com_coordinates(q, v)
        m, J = self.masses, self.inertias
        vx, vy, w = v[0:15:3], v[1:15:3], v[2:15:3]
        E = 0.5 * np.sum(m * (vx ** 2 + vy ** 2) + J * w ** 2)
        E -= np.sum(m * (q[0:15:3] * self.g_vec[0] + q[1:15:3] * self.g_vec[1]))
        if not self.p.knee_locked:
            for t_, s_ in ((THIGH1, SHANK1), (THIGH2, SHANK2)):
                d = q[3 * s_ + 2] - q[3 * t_ + 2] - self.p.psi0
                if d > 0:
                    E += 0.5 * self.p.k * d * d
        return float(E)

    def mass_matrix(self):
        """System mass matrix (of the node coordinates) at the current state, from Exudyn."""
        self.solver.ComputeMassMatrix(self.mbs)
        return np.array(self.solver.GetSystemMassMatrix())

    def constraint_jacobian(self):
        """Position-level Jacobian of all algebraic equations (rows of inactive connectors are 0),
        at the current state, from Exudyn: shape (n_AE, n_ODE2)."""
        self.solver.ComputeJacobianODE2RHS(self.mbs, scalarFactor_ODE2=0.0, scalarFactor_ODE2_t=0.0,
                                           scalarFactor_ODE1=0.0)
        self.solver.ComputeJacobianAE(self.mbs, scalarFactor_ODE2=1.0, scalarFactor_ODE2_t=0.0,
                                      scalarFactor_ODE1=1.0, velocityLevel=False)
        self.callbacks.reraise()
        Jsys = np.array(self.solver.GetSystemJacobian())
        n = self.n_ode2
        return Jsys[n:, :n]

    def generalized_forces(self):
        """Exudyn's ODE2 right-hand side f(q, v) (applied and velocity forces, without the
        constraint reactions) at the current state."""
        self.solver.ComputeODE2RHS(self.mbs)
        self.callbacks.reraise()
        return np.array(self.solver.GetSystemResidual())[:self.n_ode2]

    def constraint_residual(self):
        """Position-level residuals of all algebraic equations at the current state (0 for
        inactive connectors), from Exudyn: shape (n_AE,)."""
        self.solver.ComputeAlgebraicEquations(self.mbs, velocityLevel=False)
        return np.array(self.solver.GetSystemResidual())[-self.n_ae:]

    def onto_constraints(self, q, v):
        """(q, v) moved M-orthogonally onto the active constraints (joints, feet in contact):
        one Newton step on the positions (for states within ~1e-8 of them, e.g. interpolated
        ones: the step leaves ~1e-16), then the velocities onto the velocity level J v = 0 (KKT
        systems: massless nodes, e.g. of rolling feet, are fixed by their constraints).
        Overwrites the current configuration; raises numpy's LinAlgError if the active
        constraints are dependent."""
        from ..hybrid.impact import kkt_solve
        q, v = np.array(q, float), np.array(v, float)
        self.set_current(q, v)
        M = self.mass_matrix()
        J = self.constraint_jacobian()
        rows = np.any(J != 0.0, axis=1)
        dq = kkt_solve(M, J[rows], np.zeros(len(q)), -self.constraint_residual()[rows])
        if dq is None:
            raise np.linalg.LinAlgError("onto_constraints: dependent active constraints")
        q = q + dq[0]
        self.set_current(q, v)
        J = self.constraint_jacobian()[rows]          # at the new positions
        vp = kkt_solve(M, J, M @ v)
        if vp is None:
            raise np.linalg.LinAlgError("onto_constraints: dependent active constraints")
        v = vp[0]
        self.set_current(q, v)
        return q, v

    def set_current(self, q, v):
        """Overwrite the current configuration (for mass matrix / Jacobian evaluations)."""
        sd = self.mbs.systemData
        sd.SetODE2Coordinates(q, exu.ConfigurationType.Current)
        sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Current)

    def knee_row(self, leg):
        """Row d(psi_leg)/dq (for a kneecap acting as a rigid stop in an impact)."""
        r = np.zeros(self.n_ode2)
        i_t, i_s = self._phi[leg]
        r[i_t] = -1.0
        r[i_s] = 1.0
        return r
