"""Where Exudyn bounds the step map's speed: wall time per generalized-alpha time step (h = 1 ms,
0.3 s of single stance, no Python callbacks) of
  (a) our five-body ExudynWalker (15 coordinates, joints, rolling stance foot, symbolic kneecaps), and
  (b) the smallest Exudyn formulation of the same swing phase: an ObjectKinematicTree with 4
      minimal coordinates rooted at a pinned stance point foot (hip mass lumped into the stance
      thigh), symbolic kneecaps on its coordinates.
Both with the step map's solver settings (generalized-alpha rho_inf 0.85, one Jacobian per time
step, dense Eigen LU). A walking step needs ~690 time steps (541 at h = 1 ms, 100 fine steps
after the two restarts, ~50 in event location; see benchmarks/step_map.py), so (b) times 690 is
the floor for any implicit Exudyn formulation at this accuracy.

    python benchmarks/exudyn_floor.py
"""
import time
from pathlib import Path

import numpy as np
import exudyn as exu
from exudyn.itemInterface import (NodeGenericODE2, ObjectKinematicTree, MarkerNodeCoordinate,
                                  NodePointGround, CoordinateSpringDamper)
from exudyn.advancedUtilities import CreateSymbolicUserFunction

ROOT = Path(__file__).resolve().parent.parent
from exuwalker.walker.params import load_model          # noqa: E402
from exuwalker.exudyn.bodies import StepMap  # noqa: E402

esym = exu.symbolic


def kinematic_tree_us_per_step(reps=3):
    La = Lb = 0.275; la = 0.17875; lb = 0.06875; M = 1.875; ma = 1.875; mb = 0.1875
    Ia = 0.011816; Ib = 0.001182; g = 9.81
    SC = exu.SystemContainer(); mbs = SC.AddSystem()
    n=4
    node=mbs.AddNode(NodeGenericODE2(referenceCoordinates=[0]*n, initialCoordinates=[0.1,0.0,-0.5,-0.2], initialCoordinates_t=[-1.4,0,0.5,-2.0], numberOfODE2Coordinates=n))
    I3=np.eye(3)
    def inertia(m, I): return np.diag([0,0,I])
    jt=[exu.JointType.RevoluteZ]*4
    parents=[-1,0,1,2]
    # link frames: joint at link origin; shank from foot up: knee at (0,Lb); COM at (0,Lb-lb)
    offsets=[[0,0,0],[0,Lb,0],[0,La,0],[0,0,0]]
    # link 2 = swing thigh (hanging down from hip): COM at (0,-la); link3 swing shank joint at (0,-La)
    offsets=[[0,0,0],[0,Lb,0],[0,La,0],[0,-La,0]]
    coms=[[0,Lb-lb,0],[0,La-la,0],[0,-la,0],[0,-lb,0]]
    masses=[mb, ma, ma, mb]
    inert=[inertia(mb,Ib), inertia(ma,Ia), inertia(ma,Ia), inertia(mb,Ib)]
    # hip mass: add to the stance thigh link as point mass at its top: combine COM & inertia
    m1=ma+M; c1y=(ma*(La-la)+M*La)/m1; I1=Ia+ma*((La-la)-c1y)**2+M*(La-c1y)**2
    masses[1]=m1; coms[1]=[0,c1y,0]; inert[1]=inertia(m1,I1)
    mbs.AddObject(ObjectKinematicTree(nodeNumber=node, jointTypes=jt, linkParents=parents,
         jointTransformations=exu.Matrix3DList([I3]*4), jointOffsets=exu.Vector3DList(offsets), linkInertiasCOM=exu.Matrix3DList(inert), linkCOMs=exu.Vector3DList(coms), linkMasses=masses,
         gravity=[g*np.sin(0.045), -g*np.cos(0.045), 0]))
    # kneecaps on coordinates 1 (stance knee: -psi1) and 3 (swing knee psi2)
    mg=mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=mbs.AddNode(NodePointGround()), coordinate=0))
    keep=[]
    for c in [1,3]:
        mk=mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=c))
        co=mbs.AddObject(CoordinateSpringDamper(markerNumbers=[mg, mk], stiffness=2000, damping=4.5, offset=0.))
        esym.variables.Set('ktmode%d'%c, 1.0)
        def mk_uf(name):
            def uf(mbs,t,itemNumber,u,v,k,d,offset):
                return esym.IfThenElse(esym.variables.Get(name) > 0.5, k*(u-offset)+d*v, esym.Real(0.))
            return uf
        uf=mk_uf('ktmode%d'%c)
        f=CreateSymbolicUserFunction(mbs, uf, 'springForceUserFunction', co); mbs.SetObjectParameter(co,'springForceUserFunction',f); keep.append(f)
    mbs.Assemble()
    ss = exu.SimulationSettings(); ti = ss.timeIntegration
    ti.numberOfSteps = 300; ti.endTime = 0.3; ti.verboseMode = 0; ti.generalizedAlpha.spectralRadius = 0.85
    ti.newton.useModifiedNewton = True; ti.newton.modifiedNewtonJacUpdatePerStep = True
    ss.solution.file.write = False
    ss.show.computationTime = False; ss.show.statistics = False
    ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter(); mbs.SolveDynamic(ss); ts.append(time.perf_counter() - t0)
    return 1e6 * min(ts) / 300


def walker_us_per_step(reps=3):
    p = load_model(ROOT / "models" / "nominal_stop.yaml")
    P = StepMap(p); m = P.model
    q, v, _ = P.initial_coordinates(p.x0)
    m.set_foot_active(0, True, q); m.set_foot_active(1, False)
    m.set_cap_engaged(0, True); m.set_cap_engaged(1, False)
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter(); m.integrate(q, v, 0.001, 0.301, 1e-3, None); ts.append(time.perf_counter() - t0)
    return 1e6 * min(ts) / 300


if __name__ == "__main__":
    a = walker_us_per_step()
    b = kinematic_tree_us_per_step()
    print(f"five-body ExudynWalker : {a:6.1f} us per time step")
    print(f"4-coordinate tree      : {b:6.1f} us per time step  (ratio {a / b:.2f})")
    print(f"floor for ~690 time steps per walking step: {0.69 * a:.1f} ms (walker), {0.69 * b:.1f} ms (tree)")
