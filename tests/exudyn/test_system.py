"""The Exudyn model (exuwalker.exudyn.system / exuwalker.exudyn.bodies) against exact mechanical facts.

Each test recomputes a quantity independently of the code under test (from the recorded
trajectory with the pure geometry of exuwalker.walker.feet, or from first principles) and compares.
Tolerances are argued in the comments from the integrator (index-3 generalized-alpha,
Newton to 1e-10) and the model; they were not tuned to the measured values, which are quoted
for reference (Exudyn 1.13.6, 2 cores).
"""
import math

import numpy as np
import pytest

from exuwalker.walker.feet import ArcChainFoot, rolling_foot
from exuwalker.walker.params import load_model, model_from_dict
from exuwalker.exudyn.bodies import StepMap

from conftest import NOMINAL, wavy_sole_points

ARC = {"type": "arc", "radius": 0.11, "center": [0.032, -0.165]}


@pytest.fixture(scope="module")
def nominal():
    return load_model(NOMINAL)


@pytest.fixture(scope="module")
def arc_walker(nominal):
    return nominal.replace(foot=ARC)


def _stance_foot_geometry(p, tr):
    """From the recorded q = [h_x, h_y, theta1, psi1, theta2, psi2] alone: ground-frame shank
    angle, knee position and lowest point of foot 1, and the rolled arc length S, with the
    sole as the model rolls it (feet.rolling_foot: the roll-over CSV's 22 points lie on a
    circle and are rolled as that circle, whose contact differs from the cubic spline through
    them by ~1e-7 m; a non-circular sole under foot_constraint: arcs as its arc chain)."""
    foot = rolling_foot(p)
    q = tr.q
    phi_t = q[:, 2] - p.slope
    phi_s = q[:, 2] + q[:, 3] - p.slope
    knee = q[:, :2] + p.L_a * np.column_stack([np.sin(phi_t), -np.cos(phi_t)])
    low = knee + np.array([foot.lowest(f) for f in phi_s])
    S = np.array([foot.contact(f)[2] for f in phi_s])
    return foot, phi_s, knee, low, S


# --------------------------------------------------------------------------- 1. rolling contact
@pytest.mark.parametrize("which", ["nominal", "arc"])
def test_stance_foot_rolls_without_slip_or_sink(which, nominal, arc_walker):
    """Along one step, the stance foot's lowest point (recomputed from the hip position, the
    thigh and shank angles and the foot curve) lies on the ground (no sink) and has moved by
    exactly the rolled arc length S (no slip): x_low - S = X0 = const.

    Index-3 generalized-alpha enforces the position-level constraints (hip and knee revolute
    joints and the foot's rolling constraint) at every step to the Newton tolerance (relative
    1e-10 on O(1) residual norms), so the chained residual must be ~1e-10 m or smaller; 1e-8 m
    leaves two decades for round-off in the chain. A wrong Jacobian, a wrong S or a foot curve
    taken about the wrong point (knee vs COM) would give mm-size errors. Measured: 2e-16 m."""
    p = nominal if which == "nominal" else arc_walker
    r = StepMap(p)(p.x0)
    assert r.ok, r.reason
    tr = r.trajectory
    foot, phi_s, knee, low, S = _stance_foot_geometry(p, tr)
    assert all(foot.on_sole(f) for f in phi_s)          # the contact stays on the sole (no pivot)
    assert np.ptp(S) > 0.03                             # it really rolls (~6 cm of sole)
    X0 = low[0, 0] - S[0]
    assert np.max(np.abs(low[:, 1])) < 1e-8             # no sink
    assert np.max(np.abs(low[:, 0] - S - X0)) < 1e-8    # no slip
    # the trajectory's own bookkeeping of the contact point agrees
    assert np.max(np.abs(tr.contact_x[:, 0] - low[:, 0])) < 1e-8
    assert np.max(np.abs(tr.gap[:, 0])) < 1e-8


def test_stance_foot_contact_point_velocity_vanishes(nominal):
    """Velocity level: the material point of the stance foot at the contact is at rest (rolling).
    The index-3 scheme does not enforce the velocity constraint; its violation is the
    generalized-alpha velocity error, O(h^2) ~ (1e-3 s)^2 x |d^2 v/dt^2| ~ 1e-6 x O(10 m/s^3)
    -> 1e-5 m/s, plus an O(h) component right after restarts; 1e-3 m/s is a loose bound
    (the hip moves at ~0.6 m/s: 0.2 %) that a sign error in the Jacobian (-r_y vs r_y) would
    still violate by ~0.1 m/s."""
    p = nominal
    r = StepMap(p)(p.x0)
    tr = r.trajectory
    foot, phi_s, knee, low, S = _stance_foot_geometry(p, tr)
    q, qd = tr.q, tr.qd
    phi_t = q[:, 2] - p.slope
    w_t = qd[:, 2]
    w_s = qd[:, 2] + qd[:, 3]
    v_knee = qd[:, :2] + p.L_a * w_t[:, None] * np.column_stack([np.cos(phi_t), np.sin(phi_t)])
    rc = low - knee
    v_c = v_knee + w_s[:, None] * np.column_stack([-rc[:, 1], rc[:, 0]])
    vmax = np.max(np.abs(v_c), axis=0)
    assert np.all(vmax < 1e-3), vmax


# --------------------------------------------------------------------------- 3. arc-foot rolling
def test_arc_foot_centre_rolls_analytically(arc_walker):
    """A circular foot of radius R rolling without slip: its centre stays at height R above the
    ground and moves by -R dphi along the ground (phi = shank angle, ccw +): exact rolling
    kinematics, independent of the foot-curve code (the centre is knee + R(phi) c).
    Tolerance as for the contact residual (position constraints to the Newton tolerance).
    Measured: ~1e-16 m."""
    p = arc_walker
    r = StepMap(p)(p.x0)
    assert r.ok, r.reason
    tr = r.trajectory
    q = tr.q
    phi_t = q[:, 2] - p.slope
    phi_s = q[:, 2] + q[:, 3] - p.slope
    knee = q[:, :2] + p.L_a * np.column_stack([np.sin(phi_t), -np.cos(phi_t)])
    cx, cy = ARC["center"]
    R = ARC["radius"]
    ctr = knee + np.column_stack([np.cos(phi_s) * cx - np.sin(phi_s) * cy, np.sin(phi_s) * cx + np.cos(phi_s) * cy])
    assert np.ptp(phi_s) > 0.3                       # rolls over ~0.5 rad
    assert np.max(np.abs(ctr[:, 1] - R)) < 1e-8
    assert np.max(np.abs(ctr[:, 0] - ctr[0, 0] + R * (phi_s - phi_s[0]))) < 1e-8


@pytest.fixture(scope="module")
def chain_walker(nominal):
    """The nominal walker on a non-circular sole, as a chain of 16 arcs (C++ items only)."""
    return nominal.replace(foot={"type": "points", "points": wavy_sole_points()},
                           **{"solver.foot_constraint": "arcs", "solver.foot_arcs": 16})


def test_arc_chain_foot_rolls_without_slip_or_sink(chain_walker):
    """Arc-chain foot: the stance foot's lowest point, recomputed from the recorded hip, thigh
    and shank angles with the chain's geometry, stays on the ground and x_low - S constant
    while the contact passes over several arcs (each switch re-anchors the hub and X0; a wrong
    centre, radius or X0 at a switch shows as a jump of ~1e-4 m or more). Bound 1e-8 m as for
    the single arc (Newton tolerance on index-3 constraints)."""
    p = chain_walker
    r = StepMap(p)(p.x0)
    assert r.ok, r.reason
    chain, phi_s, _, low, S = _stance_foot_geometry(p, r.trajectory)
    assert isinstance(chain, ArcChainFoot)
    assert len({chain.arc_of(f) for f in phi_s}) >= 5          # rolled over >= 4 arc switches
    assert np.max(np.abs(low[:, 1])) < 1e-8
    assert np.ptp(low[:, 0] - S) < 1e-8


def test_arc_chain_converges_to_the_general_foot(chain_walker):
    """One step from x*: the chain foot's end state approaches the spline foot's (Python
    rolling constraint on the exact sole) as the fit error falls (measured 3.3e-4, 6.1e-5,
    7.2e-6 for 8, 16, 32 arcs; fit error 7.9e-5, 2.4e-5, 6.6e-6 m): the arc-switch events and
    hub re-anchoring add no error of their own above the fit's. Fixed steps (one time grid for
    all: the integration error, ~1e-5 at the default tolerance, then cancels in the difference
    and the fit error is what is measured)."""
    p = chain_walker
    x_general = StepMap(p.replace(**{"solver.foot_constraint": "general"}), step_size=1e-3)(p.x0, record=False).x_end
    d = []
    for n in (8, 32):
        r = StepMap(p.replace(**{"solver.foot_arcs": n}), step_size=1e-3)(p.x0, record=False)
        assert r.ok, r.reason
        d.append(np.abs(r.x_end - x_general).max())
    assert d[1] < 2e-5 and d[0] / d[1] > 8, d


def test_ground_force_is_the_same_for_every_foot_constraint(nominal, chain_walker):
    """The recorded ground force on the stance foot (tangential, normal) does not depend on how
    the rolling constraint is written: C++ arc constraints (no-slip row d/dx = -1), the Python
    constraint (d/dx = +1) and, on a non-circular sole, the arc chain against the spline.
    The nominal circle: same state, same node, consistent multipliers: measured 3e-7 relative,
    bound 1e-5. The 16-arc chain against the spline: the force depends on the sole's curvature,
    which the chain makes piecewise constant: measured 1.4e-3, bound 5e-3. A sign slip flips
    the 23 N tangential force (this test was added after one)."""
    for p, rtol in ((nominal, 1e-5), (chain_walker, 5e-3)):
        F = [StepMap(p.replace(**{"solver.foot_constraint": fc}))(p.x0).trajectory.force[0, :2]
             for fc in (p.solver.foot_constraint, "general")]
        assert abs(F[0][0]) > 5.0
        assert np.allclose(F[0], F[1], rtol=rtol), F


# --------------------------------------------------------------------------- 2. energy
def _conservative_drift(p, x0, h, t_end=0.15):
    r = StepMap(p, step_size=h)(x0)
    tr = r.trajectory
    w = tr.t <= t_end
    assert tr.t[w][-1] > t_end - 2 * h
    assert not [e for e in r.events if e.time <= t_end]   # no KS, HS or toe-off in the window
    E = tr.energy[w]
    return E - E[0], r, tr


@pytest.fixture(scope="module")
def conservative(nominal):
    """c = 0, swing knee 1 deg off its cap (so that no stiff cap mode is excited at the start;
    the stance knee stays on its cap, psi1 in [0.0015, 0.018] deg, a resolved 2000 N m/rad
    spring carrying the walker)."""
    p = nominal.replace(**{"knee.damping": 0.0})
    x0 = p.x0.copy()
    x0[3] = math.radians(-1.0)
    return p, x0


def test_energy_conserved_without_damping(conservative):
    """Single stance, c = 0, no impact in 0.15 s: kinetic + gravity + cap spring energy is
    conserved by the equations; what changes is generalized-alpha's error. With rho_inf = 0.85
    the scheme is second-order and dissipates only modes with omega h = O(1); the slow walker
    modes (omega ~ 5-80 rad/s, omega h <= 0.08 at h = 1e-3) lose a relative O((omega h)^2-3)
    ~ 1e-4 of their energy at most. Bound: |dE| < 1e-5 of the kinetic energy (1.56 J) over
    0.15 s -- two orders above the measured 1.2e-6 J (7.9e-7 KE) only because the constant
    is not known a priori; a missing or double-counted spring energy (0.5 k psi1^2 ~ 1e-4 J),
    a wrong gravity direction (m g sin(slope) dx ~ 0.1 J) or a non-conservative constraint
    (work of the foot reaction ~ N x residual velocity) would exceed it."""
    p, x0 = conservative
    dE, r, tr = _conservative_drift(p, x0, 1e-3)
    m = StepMap(p).model
    q, v = m.coordinates_from_state(x0)
    KE = m.energy(q, v) - m.energy(q, np.zeros_like(v))
    assert KE == pytest.approx(1.56, rel=0.05)
    assert np.max(np.abs(dE)) < 1e-5 * KE
    # the stance knee really stores spring energy in the window (so the test covers eq. 2)
    assert np.max(tr.q[tr.t <= 0.15, 3]) > math.radians(0.01)


def test_energy_conserved_across_arc_switches(chain_walker):
    """As test_energy_conserved_without_damping, on the 16-arc chain foot: the arc switches
    (restarts with the hub moved to the next centre, no fine steps) must not change the
    energy beyond the same bound; a wrong X0 (no-slip reference) at a switch makes the
    constraint do work of order N x 1e-4 m ~ 1e-3 J (checked by mutation). The massless hub's
    own velocity carries no energy; the first step re-slaves it."""
    p = chain_walker.replace(**{"knee.damping": 0.0})
    x0 = p.x0.copy()
    x0[3] = math.radians(-1.0)
    dE, r, tr = _conservative_drift(p, x0, 1e-3)
    m = StepMap(p).model
    q, v = m.coordinates_from_state(x0)
    KE = m.energy(q, v) - m.energy(q, np.zeros_like(v))
    phi_s = tr.q[tr.t <= 0.15, 2] + tr.q[tr.t <= 0.15, 3] - p.slope
    assert len({m.foot.arc_of(f) for f in phi_s}) >= 3          # switches inside the window
    assert np.max(np.abs(dE)) < 1e-5 * KE


@pytest.mark.slow
def test_energy_drift_is_second_order(conservative):
    """Halving h divides the drift by ~4 (generalized-alpha is second order; measured drift at
    0.15 s: h = 1e-3: -1.08e-6 J, 5e-4: -1.6e-7 J, 2.5e-4: +7.6e-8 J with the present event
    code; earlier -1.23e-6, -3.0e-7, -7.8e-8). Ratio > 3 for the first halving separates
    second from first order (2) with margin; drift < 0 at the coarse steps (algorithmic
    dissipation of rho_inf < 1, no energy gain)."""
    p, x0 = conservative
    d = [_conservative_drift(p, x0, h)[0][-1] for h in (1e-3, 5e-4, 2.5e-4)]
    assert d[0] < 0 and d[1] < 0
    assert abs(d[0] / d[1]) > 3.0, d
    # at h = 2.5e-4 a floor of ~1e-7 J (event/restart errors, sign varies) appears: require
    # only that two halvings gain at least a factor 8 (measured 14)
    assert abs(d[0] / d[2]) > 8.0, d


def test_energy_first_step_with_engaged_swing_cap(nominal):
    """Documented weakness (not a bug): at a restart with the swing knee ON its cap (the nominal
    section state has psi2 = +0.045 deg, moving off at -2.8 rad/s) the first time step loses
    about c dt^2 with c ~ 86 J/s^2 (~1 % of the 6e-4 J cap energy for dt = 2.7e-4 s, the time
    to the cap release): the swing shank on its cap is a stiff mode, omega = sqrt(k/I_knee) ~
    1e3 rad/s, and index-3 generalized-alpha starts with an O(dt^2) energy error. Because the
    cap release (an event) always ends that first step at 2.7e-4 s, the loss does NOT shrink
    when h is halved from 1e-3 to 5e-4 (measured -6.2e-6 J and -6.2e-6 J). Bound it: < 2e-5 J
    (3 % of the cap energy, 1e-5 of the kinetic energy), well below the impact loss."""
    p = nominal.replace(**{"knee.damping": 0.0})
    for h in (1e-3, 5e-4):
        r = StepMap(p, step_size=h)(p.x0)
        tr = r.trajectory
        E = tr.energy[tr.t <= 0.15]
        assert abs(E[-1] - E[0]) < 2e-5


# --------------------------------------------------------------------------- 4. impact
def _compass(slope_deg=-3.0):
    d = {"name": "compass", "gravity": 9.81, "slope_deg": slope_deg,
         "hip": {"mass": 10.0, "inertia": 0.1},
         "thigh": {"mass": 3.0, "inertia": 0.05, "length": 0.5, "com": 0.2},
         "shank": {"mass": 2.0, "inertia": 0.03, "length": 0.5, "com": 0.3, "com_offset": 0.02},
         "knee": {"stiffness": 0.0, "damping": 0.0, "locked": True},
         "foot": {"type": "point"}, "contact": {"scuffing": "ignore"}}
    return model_from_dict(d)


def _angular_momentum(m, q, v, bodies, about):
    q, v = m.com_coordinates(q, v)          # node coordinates -> centres of mass
    H = 0.0
    for b in bodies:
        i = m.idx[b]
        rx, ry = q[i[0]] - about[0], q[i[1]] - about[1]
        H += m.masses[b] * (rx * v[i[1]] - ry * v[i[0]]) + m.inertias[b] * v[i[2]]
    return H


@pytest.mark.parametrize("theta2_dot", [-0.6, 0.4, 1.5])
def test_heel_strike_conserves_angular_momentum(theta2_dot):
    """Plastic point-foot heel strike of a locked-knee walker at a symmetric configuration (both
    feet on the ground): the impulses act at the new contact point (ground), at the hip
    (between the trailing leg and the rest) and inside the legs, so (a) the whole walker's
    angular momentum about the new contact point and (b) the trailing leg's angular momentum
    about the hip are conserved exactly (the trailing foot lifts off: no impulse there).
    StepMap.impact solves the KKT system with Exudyn's mass matrix and constraint Jacobian in
    double precision: conservation to rtol 1e-9 (round-off is ~1e-14; a Jacobian row with a
    wrong lever arm, or a mass matrix missing an inertia, breaks it at the 1e-2 level)."""
    p = _compass()
    P = StepMap(p)
    m = P.model
    a = 0.3
    x = np.array([-a + p.slope, 0.0, a + p.slope, 0.0, -1.2, 0.0, theta2_dot, 0.0])
    q, v = m.coordinates_from_state(x)
    c1, c2 = m.foot_point(0, q), m.foot_point(1, q)
    assert abs(c1[1]) < 1e-12 and abs(c2[1]) < 1e-12            # both feet on the ground
    m.set_foot_active(0, True, q)                                  # leg 1 in stance, as in a step
    m.set_foot_active(1, False)
    vp, info = P.impact(q, v)
    assert not info["trailing_foot_stays"]
    assert info["energy_loss"] > 0
    all_bodies = range(5)
    H0, H1 = (_angular_momentum(m, q, vv, all_bodies, c2) for vv in (v, vp))
    assert H1 == pytest.approx(H0, rel=1e-9)
    hip = q[0:2]
    L0, L1 = (_angular_momentum(m, q, vv, (1, 2), hip) for vv in (v, vp))
    assert L1 == pytest.approx(L0, rel=1e-9, abs=1e-12)
    # post-impact kinematics: new stance foot at rest, trailing foot leaves the ground
    i4 = m.idx[4]
    rx, ry, _ = m.feet.contact_r(m, 1, q)
    assert abs(vp[i4[0]] - ry * vp[i4[2]]) < 1e-12 and abs(vp[i4[1]] + rx * vp[i4[2]]) < 1e-12
    rx1, _, _ = m.feet.contact_r(m, 0, q)
    i2 = m.idx[2]
    assert vp[i2[1]] + rx1 * vp[i2[2]] > 0.0


def test_heel_strike_matches_compass_gait_formula():
    """Same impact against the classical closed form for a compass gait with point masses
    (Goswami et al. 1998): hip mass M, leg mass m at distance b from the hip (a = L - b from the
    foot), half inter-leg angle alpha; Q+ v+ = Q- v- with
      Q- = [[-m a b, -m a b + (M L^2 + 2 m a L) cos 2alpha], [0, -m a b]],
      Q+ = [[m b (b - L cos 2alpha), m L (L - b cos 2alpha) + m a^2 + M L^2], [m b^2, -m b L cos 2alpha]],
    where v = [omega_swing, omega_stance] (absolute rates). Our walker with a locked knee,
    zero inertias and the leg mass at one point (shank mass at b, thigh mass 1e-9) is that
    model; the 1e-9 thigh mass changes the result by O(1e-9), so rtol 1e-7."""
    L, b, M, mm = 1.0, 0.5, 10.0, 5.0
    d = {"gravity": 9.81, "slope_deg": 0.0, "hip": {"mass": M, "inertia": 0.0},
         "thigh": {"mass": 1e-9, "inertia": 0.0, "length": 0.25, "com": 0.1},
         "shank": {"mass": mm, "inertia": 0.0, "length": 0.75, "com": b - 0.25},
         "knee": {"stiffness": 0.0, "damping": 0.0, "locked": True}, "foot": {"type": "point"},
         "contact": {"scuffing": "ignore"}}
    p = model_from_dict(d)
    P = StepMap(p)
    m = P.model
    al = 0.25
    ws, wst = 0.3, -1.1          # swing (leg 2) and stance (leg 1) absolute rates before
    x = np.array([-al, 0.0, al, 0.0, wst, 0.0, ws, 0.0])
    q, v = m.coordinates_from_state(x)
    m.set_foot_active(0, True, q)
    m.set_foot_active(1, False)
    vp, info = P.impact(q, v)
    xp = m.state_from_coordinates(q, vp)
    a = L - b
    c = math.cos(2 * al)
    Qm = np.array([[-mm * a * b, -mm * a * b + (M * L ** 2 + 2 * mm * a * L) * c], [0.0, -mm * a * b]])
    Qp = np.array([[mm * b * (b - L * c), mm * L * (L - b * c) + mm * a ** 2 + M * L ** 2],
                   [mm * b ** 2, -mm * b * L * c]])
    # Goswami's angles are measured from the vertical in the opposite sense, and after the
    # impact the legs swap roles: v+ = [new swing (old stance, leg 1), new stance (leg 2)]
    vm = np.array([-ws, -wst])
    vplus = np.linalg.solve(Qp, Qm @ vm)
    assert -xp[4] == pytest.approx(vplus[0], rel=1e-7)
    assert -xp[6] == pytest.approx(vplus[1], rel=1e-7)


# --------------------------------------------------------------------------- 5. kneecap functions
def test_symbolic_and_python_kneecap_give_the_same_step(nominal):
    """The symbolic (C++) and Python kneecap user functions evaluate the same expression in
    double precision, so the whole step (same Newton iterations, same events) must agree to
    round-off amplified by the step: 1e-10 (EXUDYN_NOTES: bit-identical in isolation)."""
    rs = StepMap(nominal, kneecap="symbolic")(nominal.x0, record=False)
    rp = StepMap(nominal, kneecap="python")(nominal.x0, record=False)
    assert rs.ok and rp.ok
    assert np.max(np.abs(rs.x_end - rp.x_end)) < 1e-10
    assert rs.period == pytest.approx(rp.period, abs=1e-10)


# --------------------------------------------------------------------------- 6. step size
@pytest.mark.slow
def test_fixed_point_converges_with_step_size(nominal):
    """The nominal fixed point at h = 1e-3, 5e-4, 2.5e-4 (Newton to 1e-10, events to 1e-10 s).
    Measured (one-step x_end from x0 down to h = 6.25e-5): convergence is first order at best
    and not monotone -- theta2_dot 0.014690, 0.014670, 0.015040, 0.015217, 0.015253 -- because
    the kneecap at knee strike is a stiff overdamped mode (eigenvalue ~ -c/I_knee ~ -2e3 1/s,
    h lambda = 2 at h = 1e-3) for which generalized-alpha's order drops. Extrapolating, the
    h = 1e-3 fixed point is off by ~6e-4 rad/s in theta2_dot and ~1.2e-3 rad/s in psi2_dot
    (4e-4 of |psi2_dot| = 2.84 rad/s). Bounds: every component of x*(1e-3) - x*(2.5e-4) and of
    x*(5e-4) - x*(2.5e-4) below 2e-3 (rad, rad/s), period within 1e-4 s."""
    from exuwalker.analysis.shooting import find_fixed_point
    xs, T = [], []
    x = nominal.x0.copy()
    for h in (1e-3, 5e-4, 2.5e-4):
        g = find_fixed_point(StepMap(nominal, step_size=h), x, tol=1e-10, stability=False)
        assert g.converged, g.reason
        xs.append(g.fixed_point)
        T.append(g.metrics["period"])
        x = g.fixed_point
    d1 = np.max(np.abs(xs[0] - xs[2]))
    d2 = np.max(np.abs(xs[1] - xs[2]))
    print("fixed point changes", d1, d2, T)
    assert d1 < 2e-3 and d2 < 2e-3
    assert abs(T[0] - T[2]) < 1e-4 and abs(T[1] - T[2]) < 1e-4


def test_coarse_step_size_completes_the_step(nominal):
    """Regression: with h = 2e-3 the nominal step used to fail ('integrator failed while
    locating an event' at t = 0.3736 s): right after the knee-strike restart, generalized-
    alpha's stiff-mode overshoot sent psi2 back below psi0 within one step and regula falsi
    proposed trial steps of ~2.7e-13 s, where Exudyn's index-3 Newton fails (fixed in step.py
    by DT_MIN and bracketing from the sample before). Now the step completes and agrees with
    h = 1e-3 to the first-order error of the stiff knee strike (~1e-3 rad/s at h = 1e-3,
    so < 5e-3 at 2e-3)."""
    r2 = StepMap(nominal, step_size=2e-3)(nominal.x0, record=False)
    r1 = StepMap(nominal, step_size=1e-3)(nominal.x0, record=False)
    assert r2.ok, r2.reason
    assert np.max(np.abs(r2.x_end - r1.x_end)) < 5e-3
