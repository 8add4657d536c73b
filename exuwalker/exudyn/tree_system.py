"""Single stance of a point-foot, locked-knee walker as an Exudyn kinematic tree in minimal
coordinates (``solver.formulation: tree``), integrated by Exudyn's explicit adaptive DOPRI5."""
from __future__ import annotations

import math

import numpy as np
import exudyn as exu
from exudyn import itemInterface as ei

from ..walker.kinematics import rot
from .system import CallbackGuard, solve_steps

__all__ = ["ExudynTreeWalker"]


class TreeQueries:
    """What both kinematic-tree systems (:class:`ExudynTreeWalker`, and
    :class:`~.arc_tree_system.ExudynArcTree`) answer about their state; they hold ``mbs``,
    ``solver`` and the last run's error ``_error``."""

    def last_error(self) -> str:
        """Exudyn's message of the last failed :meth:`integrate` ('' after a success)."""
        return self._error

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


class ExudynTreeWalker(TreeQueries):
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
        self.callbacks = CallbackGuard()
        self._error = ""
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

        rot_, rs = rot(-p.psi0), rot(p.psi0)           # thigh in the shank frame and back
        knee = -pf
        leg1 = combine([(p.m_b, com_s - pf, p.I_b),
                        (p.m_a, knee + rot_ @ np.array([0.0, p.L_a - p.l_a]), p.I_a),
                        (p.M, knee + rot_ @ np.array([0.0, p.L_a]), 0.0)])
        leg2 = combine([(p.m_a, np.array([0.0, -p.l_a]), p.I_a),
                        (p.m_b, np.array([0.0, -p.L_a]) + rs @ com_s, p.I_b)])
        hip = knee + rot_ @ np.array([0.0, p.L_a])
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
        self.push_load = None                # the push of a disturbed step: added with the first push
        self.push_force = 0.0

    def set_push(self, fx: float):
        """The push force on the hip [N] along ground-frame x (0: none), switched between phases.
        The load (on the stance link's joint to the swing leg, in the ground frame) is added to
        the system with the first push: a force on a kinematic tree's marker costs its forward
        kinematics at every evaluation (the compass gait's undisturbed step took 1.6x as long
        with a zero load, measured side by side), and an undisturbed map needs none; once added
        it stays, at zero between pushes."""
        fx = float(fx)
        if fx == self.push_force:
            return
        if self.push_load is None:
            hip = self.links[1][0]
            mk = self.mbs.AddMarker(ei.MarkerKinematicTreeRigid(objectNumber=self.tree, linkNumber=0,
                                                                localPosition=[hip[0], hip[1], 0.0]))
            self.push_load = self.mbs.AddLoad(ei.LoadForceVector(markerNumber=mk, loadVector=[0.0, 0.0, 0.0]))
            self.mbs.Assemble()
            self.solver.InitializeSolver(self.mbs, self.settings)
            self.solver_fixed.InitializeSolver(self.mbs, self.settings_fixed)
        self.mbs.SetLoadParameter(self.push_load, "loadVector", [fx, 0.0, 0.0])
        self.push_force = fx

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
        ok, self._error = solve_steps(self.mbs, solver, ss, self.callbacks, post_step)
        return ok



