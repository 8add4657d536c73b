"""The walker in Exudyn: every Exudyn call of the project lives in this module.

Five planar rigid bodies (NodeRigidBody2D with reference 0, so their ODE2 coordinates are the
absolute ground-frame [x, y, phi] of each body's node: the centre of mass, except for shanks with
arc feet, whose node is the arc centre), in the order hip, thigh1,
shank1, thigh2, shank2; revolute joints at the hip and the knees (paper Sec. II-A). The ground
frame has x along the slope and the ground line y = 0; gravity is tilted by the slope.

- Kneecaps, eq. (2): CoordinateSpringDamper on psi = phi_shank - phi_thigh with a one-sided
  spring-force user function, symbolic (C++) or Python. ``knee.locked``: CoordinateConstraint.
- Feet, eq. (3)-(5), switched on in stance and off in swing (the paper's switching matrix W,
  eq. 4). Circular-arc and point feet: the shank node sits at the arc centre, so rolling is
  linear in its coordinates (y = r, x + r phi = X0): two C++ CoordinateConstraints. Any other
  convex foot: an ObjectConnectorCoordinateVector on the shank node (at the COM) with Python
  constraint and Jacobian user functions (see :mod:`exuwalker.feet`).
- Integration: generalized-alpha (index 3), low-level stepping so that the hybrid layer
  (:mod:`exuwalker.step`) can stop at events, refine, apply impacts and restart.
"""
from __future__ import annotations

import math

import numpy as np
import exudyn as exu
from exudyn import itemInterface as ei
from exudyn.advancedUtilities import CreateSymbolicUserFunction

from .feet import ArcChainFoot, make_foot, rolling_foot
from .kinematics import pose, velocities

__all__ = ["ExudynWalker"]

_esym = exu.symbolic
HIP, THIGH1, SHANK1, THIGH2, SHANK2 = range(5)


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

    Coordinates: ``q15``/``v15`` the ODE2 coordinates/velocities of the 5 body nodes (ground
    frame); :meth:`com_coordinates` gives the centres of mass. The minimal state x of eq. (6)
    maps to them through :mod:`exuwalker.kinematics`.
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
        # foot curve about the shank COM: p_com(a) = p_knee(a) - (l_bx, -l_b)
        self._com = (p.l_bx, -p.l_b)
        arc = self.foot_exact.as_arc()
        self.foot_kind = "arc" if arc is not None and self.foot_constraint != "general" else "general"
        if isinstance(self.foot, ArcChainFoot):
            # each arc of the chain rolls with C++ items on a hub node (_build_arc_chain_feet)
            self.foot_kind = "arcs"
            self.arc_k = [0, 0]                  # rolling arc of each foot
        # shank node (shank frame, relative to the knee): the arc centre of a circular foot (also
        # under the general constraint, so both constraint paths discretize the same
        # coordinates), else the COM
        self._node = tuple(map(float, arc[0])) if arc is not None else self._com
        self.shank_node = (self._node[0] - self._com[0], self._node[1] - self._com[1])   # about the COM
        if self.foot_kind == "arc":
            self.arc_center = self.shank_node          # arc centre about the shank COM (shank frame)
            self.arc_radius = float(arc[1])
        self.X0 = [0.0, 0.0]          # no-slip references of the two feet [m]
        self.n_foot_calls = 0
        self._sc = exu.SystemContainer()
        self.mbs = self._sc.AddSystem()
        self._keep = []
        self._build()
        self.mbs.Assemble()
        sd = self.mbs.systemData
        self.n_ode2 = sd.ODE2Size()
        self.idx = [np.array(sd.GetNodeLTGODE2(n), dtype=int) for n in self.nodes]
        self._shank_idx = [tuple(int(k) for k in self.idx[s_]) for s_ in (SHANK1, SHANK2)]
        self.ae_joints = np.concatenate([np.array(sd.GetObjectLTGAE(j), dtype=int) for j in self.joints])
        if self.foot_kind in ("arc", "arcs"):     # rows (tangential, normal) = (no-slip, no-sink)
            self.ae_feet = [np.array([sd.GetObjectLTGAE(fx)[0], sd.GetObjectLTGAE(fy)[0]], dtype=int)
                            for fx, fy in zip(self.feet_x, self.feet)]
        else:
            self.ae_feet = [np.array(sd.GetObjectLTGAE(f), dtype=int) for f in self.feet]
        self.ae_feet_t = [(int(a[0]), int(a[1])) for a in self.ae_feet]
        self._t_sign = 1.0 if self.foot_kind in ("arc", "arcs") else -1.0
        if self.foot_kind == "arcs":
            self.hub_idx = [tuple(int(k) for k in sd.GetNodeLTGODE2(n)) for n in self.hubs]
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
        # knees: kneecap (eq. 2) or lock
        self.knees = []
        self.cap_engaged = [True, True]
        self._mode_names = [f"exuwalker_cap{leg}_{id(self)}" for leg in (0, 1)]
        for leg, (t_, s_) in enumerate(((THIGH1, SHANK1), (THIGH2, SHANK2))):
            m0 = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[t_], coordinate=2))
            m1 = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[s_], coordinate=2))
            if p.knee_locked:
                # CoordinateConstraint: q_m1 - q_m0 - offset = 0, i.e. psi = psi0
                self.joints.append(mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[m0, m1], offset=p.psi0)))
                self.knees.append(None)
                continue
            if self.kneecap_function == "python":
                co = mbs.AddObject(ei.CoordinateSpringDamper(markerNumbers=[m0, m1], stiffness=p.k, damping=p.c,
                                                             offset=p.psi0,
                                                             springForceUserFunction=_kneecap_python(self.cap_engaged, leg)))
            else:
                co = mbs.AddObject(ei.CoordinateSpringDamper(markerNumbers=[m0, m1], stiffness=p.k, damping=p.c,
                                                             offset=p.psi0))
                _esym.variables.Set(self._mode_names[leg], 1.0)
                uf = CreateSymbolicUserFunction(mbs, _kneecap_symbolic(self._mode_names[leg]),
                                                "springForceUserFunction", co)
                mbs.SetObjectParameter(co, "springForceUserFunction", uf)
                self._keep.append(uf)
            self.knees.append(co)
        if self.foot_kind == "arc":
            self._build_arc_feet()
            return
        if self.foot_kind == "arcs":
            self._build_arc_chain_feet()
            return
        # feet: rolling constraints on the shank nodes (ground node contributes no coordinates)
        mg = mbs.AddMarker(ei.MarkerNodeCoordinates(nodeNumber=mbs.AddNode(ei.NodePointGround())))
        self.feet = []
        for leg, s_ in enumerate((SHANK1, SHANK2)):
            ufs = self._foot_user_functions(leg)
            self._keep.append(ufs)
            co = mbs.AddObject(ei.ObjectConnectorCoordinateVector(
                markerNumbers=[mg, mbs.AddMarker(ei.MarkerNodeCoordinates(nodeNumber=self.nodes[s_]))],
                scalingMarker0=np.zeros((2, 3)), constraintUserFunction=ufs[0], jacobianUserFunction=ufs[1],
                activeConnector=False))
            self.feet.append(co)

    def _build_arc_feet(self):
        """Circular-arc (or point, radius 0) feet from Exudyn's own C++ items, no Python in the
        Newton loop: with the shank node at the arc centre, no sink is the CoordinateConstraint
        y = radius and no slip the linear CoordinateConstraint x + radius * phi = X0, both
        switched with the stance (eq. 4)."""
        mbs = self.mbs
        r = self.arc_radius
        ng = mbs.AddNode(ei.NodePointGround())
        mgy = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=ng, coordinate=1))
        self.feet, self.feet_x = [], []
        for leg, s_ in enumerate((SHANK1, SHANK2)):
            cy = mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[
                mgy, mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[s_], coordinate=1))], offset=r,
                activeConnector=False))
            # ObjectConnectorCoordinate: factor1 * q_m1 - q_m0 = offset, i.e. -r phi - x = -X0
            cx = mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[
                mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[s_], coordinate=0)),
                mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[s_], coordinate=2))],
                factor1=-r, offset=0.0, activeConnector=False))
            self.feet.append(cy)
            self.feet_x.append(cx)

    def _build_arc_chain_feet(self):
        """Arc-chain feet from C++ items: per foot a massless hub node on a revolute joint at
        the centre of the rolling arc k (a marker on the shank, moved when k changes), with
        hub_y = r_k (no sink) and x_hub + r_k phi = X0 (no slip), switched with the stance."""
        mbs, f = self.mbs, self.foot
        ng = mbs.AddNode(ei.NodePointGround())
        mgy = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=ng, coordinate=1))
        self.hubs, self.hub_markers, self.feet, self.feet_x = [], [], [], []
        for leg, s_ in enumerate((SHANK1, SHANK2)):
            c, r = self._arc_about_com(0), float(f.radii[0])
            nh = mbs.AddNode(ei.NodePoint2D(referenceCoordinates=[0.0, 0.0]))
            mbs.AddObject(ei.MassPoint2D(nodeNumber=nh, mass=0.0))
            mk = mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=self.bodies[s_], localPosition=[*c, 0.0]))
            self.joints.append(mbs.AddObject(ei.RevoluteJoint2D(
                markerNumbers=[mk, mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=nh))])))
            cy = mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[
                mgy, mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=nh, coordinate=1))], offset=r,
                activeConnector=False))
            # factor1 * phi - x_hub = offset, i.e. -r phi - x_hub = -X0
            cx = mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[
                mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=nh, coordinate=0)),
                mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[s_], coordinate=2))],
                factor1=-r, offset=0.0, activeConnector=False))
            self.hubs.append(nh)
            self.hub_markers.append(mk)
            self.feet.append(cy)
            self.feet_x.append(cx)

    def _arc_about_com(self, k):
        """Centre of arc k of an arc-chain foot about the shank COM (shank frame)."""
        c = self.foot.centers[k]
        return float(c[0] - self._com[0]), float(c[1] - self._com[1])

    def set_arc(self, leg, k, q, v):
        """Make arc k the rolling arc of foot ``leg`` (arc-chain feet): moves its hub to the
        arc's centre in the state (q, v) and returns the new (q, v); an active foot keeps its
        contact point (X0 reset so that no slip holds)."""
        q, v = np.array(q, dtype=float), np.array(v, dtype=float)
        self.arc_k[leg] = k
        c, r = self._arc_about_com(k), float(self.foot.radii[k])
        mbs = self.mbs
        mbs.SetMarkerParameter(self.hub_markers[leg], "localPosition", [*c, 0.0])
        mbs.SetObjectParameter(self.feet[leg], "offset", r)
        mbs.SetObjectParameter(self.feet_x[leg], "factor1", -r)
        ix, iy, ip = self._shank_idx[leg]
        hx, hy = self.hub_idx[leg]
        cs, sn = math.cos(q[ip]), math.sin(q[ip])
        rx, ry = cs * c[0] - sn * c[1], sn * c[0] + cs * c[1]
        q[hx], q[hy] = q[ix] + rx, q[iy] + ry
        v[hx], v[hy] = v[ix] - v[ip] * ry, v[iy] + v[ip] * rx
        if mbs.GetObjectParameter(self.feet[leg], "activeConnector"):
            self._set_no_slip_reference(leg, q)
        return q, v

    def arc_margin(self, leg, q):
        """Arc-chain feet: how far (rad of normal angle) the contact of foot ``leg`` is inside
        its rolling arc; negative once it has passed to a neighbour (the heel and toe ends do
        not count: there the foot pivots on the end arc)."""
        f, k = self.foot, self.arc_k[leg]
        a = -math.pi / 2 - q[self._shank_idx[leg][2]]
        lo = a - f.bounds[k] if k > 0 else math.inf
        hi = f.bounds[k + 1] - a if k < len(f.radii) - 1 else math.inf
        return min(lo, hi)

    def _foot_user_functions(self, leg):
        """Constraint g(q) (or J q_t at velocity level) and Jacobian J(q) of foot ``leg`` for
        shank node coordinates q = [x, y, phi] (ground frame): see :mod:`exuwalker.feet`."""
        contact, (cx, cy) = self.foot.contact, self._node
        X0 = self.X0
        cos, sin = math.cos, math.sin

        def r_and_S(q):
            px, py, S = contact(q[2])
            px -= cx
            py -= cy
            c, s = cos(q[2]), sin(q[2])
            return c * px - s * py, s * px + c * py, S

        def g(mbs, t, itemNumber, q, q_t, velocityLevel):
            self.n_foot_calls += 1
            rx, ry, S = r_and_S(q)
            if velocityLevel:
                return [q_t[0] - ry * q_t[2], q_t[1] + rx * q_t[2]]
            return [q[0] + rx - S - X0[leg], q[1] + ry]

        def jac(mbs, t, itemNumber, q, q_t, velocityLevel):
            rx, ry, _ = r_and_S(q)
            return np.array([[1.0, 0.0, -ry], [0.0, 1.0, rx]])

        return g, jac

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
        ti.minimumStepSize = 1e-12
        ti.stepInformation = 0
        ss.solution.file.write = False
        ss.show.computationTime = False
        ss.show.statistics = False
        ss.linearSolver.solverType = exu.LinearSolverType.EigenDense   # 1.2x faster LU than EXUdense
        return ss

    # ------------------------------------------------------------------ state
    def coordinates_from_state(self, x, stance_contact_x=0.0):
        """(q15, v15) of the five body nodes for the section state x (eq. 6), leg 1 in stance with
        its lowest foot point at ground x = ``stance_contact_x``."""
        P = pose(self.p, self.foot, x[:4], 0, stance_contact_x)
        q = np.array(P.bodies(), dtype=float).ravel()
        v = np.array(velocities(self.p, self.foot, x, 0, stance_contact_x), dtype=float).ravel()
        q, v = self._shift_shanks(q, v, +1.0)
        if self.foot_kind == "arcs":
            # hubs at the centres of the arcs in contact (this selects each foot's rolling arc)
            q, v = np.r_[q, np.zeros(4)], np.r_[v, np.zeros(4)]
            for leg in (0, 1):
                q, v = self.set_arc(leg, self.foot.arc_of(q[self._shank_idx[leg][2]]), q, v)
        return q, v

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

    def set_cap_engaged(self, leg, engaged):
        """Select the branch of eq. (2) for knee ``leg`` (0/1): engaged (psi >= psi0) or free."""
        self.cap_engaged[leg] = bool(engaged)
        if self.knees[leg] is not None and self.kneecap_function != "python":
            _esym.variables.Set(self._mode_names[leg], 1.0 if engaged else 0.0)

    def set_foot_active(self, leg, active, q=None):
        """Switch the rolling constraint of foot ``leg`` (0/1) on or off (eq. 4); when switched
        on at body coordinates q, the no-slip reference X0 is set so that it holds there."""
        if self.foot_kind in ("arc", "arcs"):
            if active and q is not None:
                self._set_no_slip_reference(leg, q)
            self.mbs.SetObjectParameter(self.feet[leg], "activeConnector", bool(active))
            self.mbs.SetObjectParameter(self.feet_x[leg], "activeConnector", bool(active))
            return
        if active and q is not None:
            self.X0[leg] = 0.0
            rx, ry, S = self._foot_r(leg, q)
            i = self.idx[2 + 2 * leg]
            self.X0[leg] = q[i[0]] + rx - S
        self.mbs.SetObjectParameter(self.feet[leg], "activeConnector", bool(active))

    def _set_no_slip_reference(self, leg, q):
        """Arc feet: X0 = x + r phi of the rolling arc's centre (the shank node, or the hub of
        an arc chain) at body coordinates q, so that no slip holds there."""
        if self.foot_kind == "arcs":
            x, r = q[self.hub_idx[leg][0]], float(self.foot.radii[self.arc_k[leg]])
        else:
            x, r = q[self._shank_idx[leg][0]], self.arc_radius
        self.X0[leg] = x + r * q[self._shank_idx[leg][2]]
        self.mbs.SetObjectParameter(self.feet_x[leg], "offset", -self.X0[leg])

    def _foot_r(self, leg, q):
        i = self.idx[2 + 2 * leg]
        phi = q[i[2]]
        px, py, S = self.foot.contact(phi)
        px -= self._node[0]
        py -= self._node[1]
        c, s = math.cos(phi), math.sin(phi)
        return c * px - s * py, s * px + c * py, S

    def foot_point(self, leg, q):
        """Ground-frame (x, y) of the lowest point of foot ``leg`` for body coordinates q; y is
        the foot's gap above the ground [m]."""
        ix, iy, ip = self._shank_idx[leg]
        if self.foot_kind == "arc":
            # arc foot on its sole: the lowest point is straight below the node (arc centre);
            # a point foot is its node
            if self.arc_radius == 0.0:
                return q[ix], q[iy]
            if self.foot.on_sole(q[ip]):
                return q[ix], q[iy] - self.arc_radius
        rx, ry, _ = self._foot_r(leg, q)
        return q[ix] + rx, q[iy] + ry

    def integrate(self, q, v, t0, t_end, h, post_step=None):
        """Integrate from state (q, v) at time t0 to ``t_end`` with step size h (the last step
        may be shorter); ``post_step(t)`` is called after every step and stops the integration
        by returning False. Returns False if the solver failed, else True."""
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
        self.mbs.SetPostStepUserFunction((lambda mbs, tt: bool(post_step(tt))) if post_step else 0)
        self.mbs.SetRenderEngineStopFlag(False)
        try:
            self.solver.InitializeSolverInitialConditions(self.mbs, self.settings)
            ok = self.solver.SolveSteps(self.mbs, self.settings)
        except Exception:                      # NaN in a user function, singular system, ...
            ok = False
        return bool(ok)

    def consistent_multipliers(self, q, v, t=0.0):
        """Lagrange multipliers consistent with the state (q, v) and the current modes, from
        Exudyn's initial-acceleration solve (resets the integrator: not inside a step)."""
        sd = self.mbs.systemData
        sd.SetODE2Coordinates(q, exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Initial)
        ti = self.settings.timeIntegration
        ti.startTime, ti.endTime, ti.numberOfSteps = t, t + 1e-3, 1
        self.mbs.SetPostStepUserFunction(0)
        self.solver.InitializeSolverInitialConditions(self.mbs, self.settings)
        return np.array(sd.GetAECoordinates())

    def time(self):
        return self.mbs.systemData.GetTime()

    def current(self):
        """(q, v, lam) at the current time."""
        sd = self.mbs.systemData
        return sd.GetODE2Coordinates(), sd.GetODE2Coordinates_t(), sd.GetAECoordinates()

    def foot_force(self, leg, lam):
        """Ground force on foot ``leg`` (tangential, normal) [N] from the multipliers; normal > 0
        pushes the foot up, tangential > 0 pushes it along +x. Zero when the foot is not in
        contact."""
        i, j = self.ae_feet_t[leg]
        return self.ground_force(lam[i], lam[j])

    def ground_force(self, lam_t, lam_n):
        """(tangential, normal) ground force (or impulse) from a foot's two multipliers: the
        no-slip rows are d/dx = +1 for the general constraint and -1 for the C++ arc
        CoordinateConstraint (-r phi - x = -X0); the no-sink rows are d/dy = +1."""
        return self._t_sign * lam_t, -lam_n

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
        """System mass matrix (15 x 15, of the node coordinates) at the current state, from Exudyn."""
        self.solver.ComputeMassMatrix(self.mbs)
        return np.array(self.solver.GetSystemMassMatrix())

    def constraint_jacobian(self):
        """Position-level Jacobian of all algebraic equations (rows of inactive connectors are 0),
        at the current state, from Exudyn: shape (n_AE, 15)."""
        self.solver.ComputeJacobianODE2RHS(self.mbs, scalarFactor_ODE2=0.0, scalarFactor_ODE2_t=0.0,
                                           scalarFactor_ODE1=0.0)
        self.solver.ComputeJacobianAE(self.mbs, scalarFactor_ODE2=1.0, scalarFactor_ODE2_t=0.0,
                                      scalarFactor_ODE1=1.0, velocityLevel=False)
        Jsys = np.array(self.solver.GetSystemJacobian())
        n = self.n_ode2
        return Jsys[n:, :n]

    def set_current(self, q, v):
        """Overwrite the current configuration (for mass matrix / Jacobian evaluations)."""
        sd = self.mbs.systemData
        sd.SetODE2Coordinates(q, exu.ConfigurationType.Current)
        sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Current)

    def knee_row(self, leg):
        """Row d(psi_leg)/dq15 (for a kneecap acting as a rigid stop in an impact)."""
        r = np.zeros(self.n_ode2)
        r[self.idx[1 + 2 * leg][2]] = -1.0
        r[self.idx[2 + 2 * leg][2]] = 1.0
        return r


class ExudynTreeWalker:
    """Single stance of a point-foot, locked-knee walker (the compass-gait and simplest-walker
    limits) as an Exudyn ObjectKinematicTree in minimal coordinates, integrated by Exudyn's
    explicit adaptive Runge-Kutta (DOPRI5): ``solver.formulation: tree``.

    Two links: the stance leg pinned at its foot point (the stance contact, ground x = X0),
    with the hip mass M lumped at its top (the hip's own rotation is decoupled, so its inertia
    I has no effect), and the swing leg on the hip joint; each leg is rigid (thigh at
    phi_shank - psi0). Tree coordinates qt = [phi_shank1, phi_thigh2 - phi_shank1]
    (ground-frame angles).
    Not for free knees: a kneecap (k = 2000 N m/rad, c = 4.5 N m s/rad on a 0.002 kg m^2
    shank) is stiff for an explicit scheme, and Exudyn's DOPRI5 step-size control then fell to
    its minimum step at the first step (measured 2026-12-14); nor for arc feet (rolling couples
    the root's translation to its rotation: no tree, and Exudyn's explicit solvers accept no
    coupling constraint). Those use :class:`ExudynWalker`."""

    def __init__(self, params, foot):
        p = self.p = params
        arc = foot.as_arc()
        if arc is None or arc[1] != 0.0:
            raise ValueError("solver.formulation tree needs point feet (foot.type: point)")
        if not p.knee_locked:
            raise ValueError("solver.formulation tree needs locked knees (knee.locked: true)")
        self.pf = np.array(arc[0], float)                 # foot point, shank frame (from the knee)
        self.g = np.array([-p.g * math.sin(p.slope), -p.g * math.cos(p.slope)])
        self._sc = exu.SystemContainer()
        self.mbs = self._sc.AddSystem()
        self._build()
        self.mbs.Assemble()
        self.n = self.mbs.systemData.ODE2Size()
        ss = self.settings = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.verboseMode = 0
        ti.automaticStepSize = True
        ti.absoluteTolerance = ti.relativeTolerance = p.solver.tree_tolerance
        ti.minimumStepSize = 1e-9
        ti.explicit.computeEndOfStepAccelerations = True
        ss.solution.file.write = False
        ss.show.computationTime = False
        ss.show.statistics = False
        ti.solverType = exu.DynamicSolverType.DOPRI5
        ti.endTime = 0.0
        self.solver = exu.MainSolverExplicit()
        self.solver.InitializeSolver(self.mbs, ss)
        # a second solver, without step-size control, for single steps of a given length (event
        # location): Exudyn fixes the step-size mode at InitializeSolver
        fs = self.settings_fixed = exu.SimulationSettings()
        fs.timeIntegration.verboseMode = 0
        fs.timeIntegration.automaticStepSize = False
        fs.timeIntegration.explicit.computeEndOfStepAccelerations = True
        fs.timeIntegration.solverType = exu.DynamicSolverType.DOPRI5
        fs.timeIntegration.endTime = 0.0
        fs.solution.file.write = False
        fs.show.computationTime = False
        fs.show.statistics = False
        self.solver_fixed = exu.MainSolverExplicit()
        self.solver_fixed.InitializeSolver(self.mbs, fs)

    # ------------------------------------------------------------------ links
    def _links(self):
        """(parent-frame joint offset, mass, COM, inertia about the COM) per link: leg 1 in its
        shank's frame with the origin at the foot point, leg 2 in its thigh's frame with the
        origin at the hip."""
        p, pf = self.p, self.pf
        com_s = np.array([p.l_bx, -p.l_b])               # shank COM from the knee

        def combine(parts):
            m = sum(mi for mi, _, _ in parts)
            c = sum(mi * ci for mi, ci, _ in parts) / m
            return m, c, sum(Ii + mi * float((ci - c) @ (ci - c)) for mi, ci, Ii in parts)

        rot, rs = _rot2(-p.psi0), _rot2(p.psi0)           # thigh in the shank frame and back
        knee = -pf
        leg1 = combine([(p.m_b, com_s - pf, p.I_b),
                        (p.m_a, knee + rot @ np.array([0.0, p.L_a - p.l_a]), p.I_a),
                        (p.M, knee + rot @ np.array([0.0, p.L_a]), 0.0)])
        leg2 = combine([(p.m_a, np.array([0.0, -p.l_a]), p.I_a),
                        (p.m_b, np.array([0.0, -p.L_a]) + rs @ com_s, p.I_b)])
        hip = knee + rot @ np.array([0.0, p.L_a])
        return [((0.0, 0.0), *leg1), (tuple(hip), *leg2)]

    def _build(self):
        links = self._links()
        n = len(links)
        I3 = np.eye(3)
        self.node = self.mbs.AddNode(ei.NodeGenericODE2(referenceCoordinates=[0.0] * n,
                                                        initialCoordinates=[0.0] * n,
                                                        initialCoordinates_t=[0.0] * n,
                                                        numberOfODE2Coordinates=n))
        self.tree = self.mbs.AddObject(ei.ObjectKinematicTree(
            nodeNumber=self.node, jointTypes=[exu.JointType.RevoluteZ] * n,
            linkParents=list(range(-1, n - 1)),
            jointTransformations=exu.Matrix3DList([I3] * n),
            jointOffsets=exu.Vector3DList([[o[0], o[1], 0.0] for o, *_ in links]),
            linkInertiasCOM=exu.Matrix3DList([np.diag([0.0, 0.0, I]) for *_, I in links]),
            linkCOMs=exu.Vector3DList([[c[0], c[1], 0.0] for _, _, c, _ in links]),
            linkMasses=[m for _, m, _, _ in links],
            gravity=[self.g[0], self.g[1], 0.0]))
        self.links = links

    # ------------------------------------------------------------------ state
    def tree_state(self, x):
        """Tree coordinates and rates from the section state x of eq. (6)."""
        a, psi0 = self.p.slope, self.p.psi0
        ft1, ft2 = x[0] - a, x[2] - a
        return np.array([ft1 + psi0, ft2 - ft1 - psi0]), np.array([x[4], x[6] - x[4]])

    def section_state(self, qt, vt):
        """Minimal state x of eq. (6) (world angles) from tree coordinates and rates."""
        a, psi0 = self.p.slope, self.p.psi0
        return np.array([qt[0] - psi0 + a, psi0, qt[0] + qt[1] + a, psi0,
                         vt[0], 0.0, vt[0] + vt[1], 0.0])

    def integrate(self, qt, vt, t0, t_end, post_step=None, fixed_step=None):
        """Integrate from (qt, vt) at t0 towards t_end with adaptive DOPRI5 (or one fixed
        DOPRI5 step over [t0, t_end] if ``fixed_step``); ``post_step(t)`` after every accepted
        step, False stops.
        Returns False if the solver failed."""
        sd = self.mbs.systemData
        I = exu.ConfigurationType.Initial
        sd.SetODE2Coordinates(qt, I)
        sd.SetODE2Coordinates_t(vt, I)
        solver, ss = (self.solver, self.settings) if fixed_step is None else (self.solver_fixed, self.settings_fixed)
        ti = ss.timeIntegration
        ti.startTime, ti.endTime = t0, t_end
        if fixed_step is None:
            ti.numberOfSteps = max(1, int(math.ceil((t_end - t0) / 0.02)))   # max step 20 ms
            ti.initialStepSize = min(1e-5, t_end - t0)   # a large first step broke the error control
        else:
            ti.numberOfSteps = 1
        self.mbs.SetPostStepUserFunction((lambda mbs, tt: bool(post_step(tt))) if post_step else 0)
        self.mbs.SetRenderEngineStopFlag(False)
        try:
            solver.InitializeSolverInitialConditions(self.mbs, ss)
            ok = solver.SolveSteps(self.mbs, ss)
        except Exception:
            ok = False
        return bool(ok)

    def current(self):
        """(qt, vt, at) at the current time."""
        sd = self.mbs.systemData
        return sd.GetODE2Coordinates(), sd.GetODE2Coordinates_t(), sd.GetODE2Coordinates_tt()

    def accelerations(self, qt, vt):
        """Tree accelerations M(q)^-1 f(q, q_t) at a state, from Exudyn's mass matrix and
        right-hand side (current kneecap modes)."""
        sd = self.mbs.systemData
        C = exu.ConfigurationType.Current
        sd.SetODE2Coordinates(qt, C)
        sd.SetODE2Coordinates_t(vt, C)
        self.solver.ComputeMassMatrix(self.mbs)
        self.solver.ComputeODE2RHS(self.mbs)
        return np.linalg.solve(np.array(self.solver.GetSystemMassMatrix()),
                               np.array(self.solver.GetSystemResidual()))


def _rot2(phi):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])
