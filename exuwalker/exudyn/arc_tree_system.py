"""Single stance of an arc-foot walker with free knees as an Exudyn kinematic tree in minimal
coordinates, integrated by Exudyn's explicit adaptive DOPRI5 (``solver.formulation: arc_tree``).

The tree is rooted at the centre of the stance foot's arc (radius R): a prismatic joint along
the ground (coordinate s, the centre's x from the no-slip reference X0), then the stance shank
(ground-frame angle phi_s1), the stance thigh (theta_a = phi_t1 - phi_s1, the hip mass M
lumped at its top), the swing thigh (theta_b = phi_t2 - phi_t1) and the swing shank (theta_c =
phi_s2 - phi_t2). The hip body's own rotation is decoupled (revolute joints only), so its
inertia I has no effect. Rolling without slip is the linear coupling c = s + R phi_s1 = 0.

Exudyn's explicit solvers accept no coupling constraint (only coordinates fixed to the ground),
so the coupling enters as an augmented mass (the penalty formulation of Bayo, Garcia de Jalon
and Serna, 1988, without its stabilization terms): a constant ``ObjectGenericODE2`` mass
alpha g g^T on the tree's coordinates, g = dc/dq = [1, R, 0, 0, 0]. The acceleration along the
constraint is then c'' = g^T M^-1 f / (1 + alpha g^T M^-1 g) = O(1/alpha), the constraint force
is short by the same factor, and Runge-Kutta keeps the linear invariant c without drift
beyond that. This is not a stiff penalty: the constraint is a large mass, not a large spring,
so the explicit steps stay long. alpha trades two errors (measured on a step of the nominal,
``PENALTY_MASS``): the bias of the map is ~28 / alpha [rad, rad/s] (2.8e-6 at 1e7), and the
rounding of the mass matrix's LU, whose rolling block cancels terms of size alpha R^2, makes
the map noisy by ~1.5e-17 alpha (1.5e-10 at 1e7, below the ~1e-9 of event location that
finite differences see anyway). The step map reports the largest |c| of a step
(``info["rolling_residual"]``: 5.7e-8 m at 1e7), and its error estimate covers the bias (its
finer map has 8 alpha).

Kneecaps (eq. 2) are the tree's joint PD terms on theta_a (-psi1) and theta_c (psi2): P = k,
D = c with offsets psi0 on an engaged cap, P = D = 0 on a free one; the branch is a hybrid mode
switched at located crossings (as in the five-body model), so the force law never switches
inside a time step.
"""
from __future__ import annotations

import math

import numpy as np
import exudyn as exu
from exudyn import itemInterface as ei

from .system import CallbackGuard, solve_steps
from .tree_system import TreeQueries

__all__ = ["ExudynArcTree", "PENALTY_MASS"]

#: [kg] alpha of the augmented rolling mass alpha g g^T (g = [1, R, 0, 0, 0]): the map's bias
#: is ~28 / alpha, its rounding noise ~1.5e-17 alpha (see the module docstring)
PENALTY_MASS = 1e7
#: [s] first step of an adaptive run, and the largest step
FIRST_STEP = 1e-5
MAX_STEP = 0.02


class ExudynArcTree(TreeQueries):
    """Exudyn system of single stance (leg 1 in stance) for circular-arc or point feet (radius
    0) and free knees; built once per step map. ``walker`` is the five-body
    :class:`~exuwalker.exudyn.system.ExudynWalker` of the same parameters (its arc geometry)."""

    def __init__(self, params, walker, tolerance: float, penalty_mass: float = PENALTY_MASS):
        p = self.p = params
        feet = walker.feet
        # the stance foot's rolling arc: its radius R [m] and centre c (shank frame, from the knee);
        # an arc chain (foot_constraint: arcs) switches them at the arc guards (set_arc)
        self.chain = feet.chain if feet.kind == "arcs" else None
        self.k = 0
        if self.chain is None:
            self.R = float(feet.radius)
            self.c = np.array(walker.node_shank_frame, float)
        else:
            self.R = float(self.chain.radii[0])
            self.c = np.array(self.chain.centers[0], float)
        self.node_shank_frame = np.array(walker.node_shank_frame, float)   # the five-body shank node
        self.g_vec = np.array(walker.g_vec, float)
        self.foot = walker.foot
        self.penalty_mass = float(penalty_mass)
        self.callbacks = CallbackGuard()
        self._error = ""
        self._sc = exu.SystemContainer()
        self.mbs = self._sc.AddSystem()
        self._build()
        self.mbs.Assemble()
        self.n = self.mbs.systemData.ODE2Size()
        self.tolerance = float(tolerance)
        self.solver, self.settings = self._solver()
        self.engaged = [None, None]

    def _links(self):
        """(joint type, parent-frame joint offset, mass, COM, inertia about the COM) per link."""
        p, nsf = self.p, self.c
        com_s = np.array([p.l_bx, -p.l_b])                   # shank COM from the knee
        mt = p.m_a + p.M                                     # stance thigh with the hip mass at its top
        cy = (p.m_a * (p.L_a - p.l_a) + p.M * p.L_a) / mt
        It = p.I_a + p.m_a * ((p.L_a - p.l_a) - cy) ** 2 + p.M * (p.L_a - cy) ** 2
        J = exu.JointType
        return [(J.PrismaticX, (0.0, 0.0), 0.0, (0.0, 0.0), 0.0),
                (J.RevoluteZ, (0.0, 0.0), p.m_b, tuple(com_s - nsf), p.I_b),
                (J.RevoluteZ, tuple(-nsf), mt, (0.0, cy), It),
                (J.RevoluteZ, (0.0, p.L_a), p.m_a, (0.0, -p.l_a), p.I_a),
                (J.RevoluteZ, (0.0, -p.L_a), p.m_b, tuple(com_s), p.I_b)]

    def _build(self):
        p, mbs = self.p, self.mbs
        links = self.links = self._links()
        n = len(links)
        I3 = np.eye(3)
        self.node = mbs.AddNode(ei.NodeGenericODE2(referenceCoordinates=[0.0] * n, initialCoordinates=[0.0] * n,
                                                   initialCoordinates_t=[0.0] * n, numberOfODE2Coordinates=n))
        self.tree = mbs.AddObject(ei.ObjectKinematicTree(
            nodeNumber=self.node, jointTypes=[l[0] for l in links], linkParents=list(range(-1, n - 1)),
            jointTransformations=exu.Matrix3DList([I3] * n),
            jointOffsets=exu.Vector3DList([[*l[1], 0.0] for l in links]),
            linkInertiasCOM=exu.Matrix3DList([np.diag([0.0, 0.0, l[4]]) for l in links]),
            linkCOMs=exu.Vector3DList([[*l[3], 0.0] for l in links]), linkMasses=[l[2] for l in links],
            gravity=[*self.g_vec, 0.0], baseOffset=[0.0, self.R, 0.0],
            jointPControlVector=[0.0] * n, jointDControlVector=[0.0] * n,
            jointPositionOffsetVector=[0.0, 0.0, -p.psi0, 0.0, p.psi0], jointVelocityOffsetVector=[0.0] * n))
        self.penalty = mbs.AddObject(ei.ObjectGenericODE2(nodeNumbers=[self.node], massMatrix=self._penalty_matrix()))
        self.push_load = None                # added with the first push (set_push)
        self.push_force = 0.0

    def set_push(self, fx: float):
        """The push force [N] on the hip along ground-frame x (0: none), switched between phases.
        The load is added to the system with the first push: a force on a kinematic tree's
        marker costs its forward kinematics at every evaluation, 37 % of an undisturbed run
        even at zero (measured), and an undisturbed map needs none; once added it stays, at
        zero between pushes (steps bit-identical to those without it)."""
        fx = float(fx)
        if fx == self.push_force:
            return
        if self.push_load is None:
            mbs = self.mbs
            mk = mbs.AddMarker(ei.MarkerKinematicTreeRigid(objectNumber=self.tree, linkNumber=2,
                                                           localPosition=[0.0, self.p.L_a, 0.0]))
            self.push_load = mbs.AddLoad(ei.LoadForceVector(markerNumber=mk, loadVector=[0.0, 0.0, 0.0]))
            mbs.Assemble()
            self.solver.InitializeSolver(mbs, self.settings)
        self.mbs.SetLoadParameter(self.push_load, "loadVector", [fx, 0.0, 0.0])
        self.push_force = fx

    def _penalty_matrix(self):
        g = np.zeros(len(self.links))
        g[0], g[1] = 1.0, self.R
        return self.penalty_mass * np.outer(g, g)

    def set_arc(self, k: int):
        """Roll the stance foot on arc k of its chain: the tree's root moves to that arc's centre
        (the stance shank's COM and knee offsets, the root's height R_k, the coupling's g)."""
        if self.chain is None or k == self.k:
            return
        self.k = int(k)
        self.R = float(self.chain.radii[k])
        self.c = np.array(self.chain.centers[k], float)
        self.links = links = self._links()
        mbs = self.mbs
        mbs.SetObjectParameter(self.tree, "jointOffsets", exu.Vector3DList([[*map(float, l[1]), 0.0] for l in links]))
        mbs.SetObjectParameter(self.tree, "linkCOMs", exu.Vector3DList([[*map(float, l[3]), 0.0] for l in links]))
        mbs.SetObjectParameter(self.tree, "baseOffset", [0.0, self.R, 0.0])
        mbs.SetObjectParameter(self.penalty, "massMatrix", self._penalty_matrix())

    def _solver(self):
        ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.verboseMode = 0
        ti.automaticStepSize = True
        # an absolute tolerance only: Exudyn scales the error of a coordinate by atol + rtol *
        # max(start, end value), without abs(), which is 0 where a coordinate or rate passes
        # -atol / rtol (e.g. a rate of -1 rad/s with rtol = atol): the step then collapses to
        # minimumStepSize (measured: at t = 2 ms of the nominal's step). The coordinates are
        # O(1) [m, rad, rad/s], so an absolute tolerance is a relative one of the same size.
        ti.absoluteTolerance = self.tolerance
        ti.relativeTolerance = 0.0
        ti.minimumStepSize = 1e-9
        # the end-of-step accelerations without an eighth evaluation: DOPRI5's last stage is at
        # the step's end with its solution (first same as last)
        ti.explicit.computeEndOfStepAccelerations = False
        ti.solverType = exu.DynamicSolverType.DOPRI5
        ss.solution.file.write = False
        ss.show.computationTime = False
        ss.show.statistics = False
        ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
        ti.endTime = 0.0
        solver = exu.MainSolverExplicit()
        solver.InitializeSolver(self.mbs, ss)
        return solver, ss

    # ------------------------------------------------------------------ modes
    def set_caps(self, engaged1: bool, engaged2: bool):
        """The branches of eq. (2): engaged (P = k, D = c) or free, stance knee and swing knee."""
        e = (bool(engaged1), bool(engaged2))
        if e == tuple(self.engaged):
            return
        self.engaged = list(e)
        k, c = self.p.k, self.p.c
        self.mbs.SetObjectParameter(self.tree, "jointPControlVector", [0.0, 0.0, k * e[0], 0.0, k * e[1]])
        self.mbs.SetObjectParameter(self.tree, "jointDControlVector", [0.0, 0.0, c * e[0], 0.0, c * e[1]])

    # ------------------------------------------------------------------ integration
    def integrate(self, qt, vt, t0, t_end, post_step=None, max_step=MAX_STEP):
        """Integrate from (qt, vt) at t0 towards t_end with adaptive DOPRI5 (error control at
        ``tolerance``, steps at most ``max_step`` [s]); ``post_step(t)`` after every accepted
        step (and once for the start state), False stops. Returns False if Exudyn's solver
        failed (message: :meth:`last_error`)."""
        sd = self.mbs.systemData
        I = exu.ConfigurationType.Initial
        sd.SetODE2Coordinates(qt, I)
        sd.SetODE2Coordinates_t(vt, I)
        ti = self.settings.timeIntegration
        ti.startTime, ti.endTime = t0, t_end
        ti.numberOfSteps = max(1, int(math.ceil((t_end - t0) / max_step)))
        # Exudyn's adaptive explicit solver starts a run with the step its control proposed at
        # the end of the previous run (neither it.currentStepSize nor initialStepSize set it;
        # measured: a 12.7 ms step into a kneecap transient, rejected down to 6e-9 s), which
        # made a step depend on the calls before it: PreInitializeSolverSpecific (the Runge-Kutta
        # data, 0.5 us; the whole InitializeSolver does the same) starts every run at
        # initialStepSize, so that a run is a function of its start state
        ti.initialStepSize = min(FIRST_STEP, t_end - t0)
        self.solver.PreInitializeSolverSpecific(self.mbs, self.settings)
        ok, self._error = solve_steps(self.mbs, self.solver, self.settings, self.callbacks, post_step)
        return ok


    # ------------------------------------------------------------------ coordinates
    def from_bodies(self, q, v):
        """Tree (qt, vt) and the no-slip reference X0 [m] from the five-body node coordinates
        (leg 1 in stance), rolling on the arc in contact (chains: :meth:`set_arc`)."""
        if self.chain is not None:
            self.set_arc(self.chain.arc_of(q[8]))
        r = self.c - self.node_shank_frame                   # rolling centre from the shank node
        cs, sn = math.cos(q[8]), math.sin(q[8])
        rx, ry = cs * r[0] - sn * r[1], sn * r[0] + cs * r[1]
        x_c, v_c = q[6] + rx, v[6] - v[8] * ry
        X0 = x_c + self.R * q[8]
        qt = np.array([x_c - X0, q[8], q[5] - q[8], q[11] - q[5], q[14] - q[11]])
        vt = np.array([v_c, v[8], v[5] - v[8], v[11] - v[5], v[14] - v[11]])
        return qt, vt, X0

    def switch_arc(self, k, qt, vt, X0):
        """Roll on arc k from the state (qt, vt) with no-slip reference X0: (qt, vt, X0) of the
        same configuration about the new arc's centre (its contact point at rest: the chain is
        tangent-continuous)."""
        c_old = self.c
        self.set_arc(k)
        dc = self.c - c_old
        phi, w = float(qt[1]), float(vt[1])
        cs, sn = math.cos(phi), math.sin(phi)
        rx, ry = cs * dc[0] - sn * dc[1], sn * dc[0] + cs * dc[1]
        x_c = X0 + float(qt[0]) + rx
        X0_new = x_c + self.R * phi
        qt, vt = np.array(qt, float), np.array(vt, float)
        qt[0] = x_c - X0_new
        vt[0] = float(vt[0]) - w * ry
        return qt, vt, X0_new

    def section_state(self, qt, vt):
        """Minimal state x of eq. (6) (world angles) from tree coordinates and rates."""
        a = self.p.slope
        ps1, pt1 = qt[1], qt[1] + qt[2]
        pt2 = pt1 + qt[3]
        ws1, wt1 = vt[1], vt[1] + vt[2]
        wt2 = wt1 + vt[3]
        return np.array([pt1 + a, -qt[2], pt2 + a, qt[4], wt1, -vt[2], wt2, vt[4]])
