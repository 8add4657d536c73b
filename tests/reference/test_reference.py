"""Tests of the independent reference formulation (exuwalker.reference, numpy/scipy only).

Known answers: energy conservation (swing and double stance, no damping), momentum balance
across the heel-strike impulse, Garcia et al.'s simplest walking model (1998) as the
point-foot / locked-knee / small-leg-mass limit, and one step of the nominal model.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from exuwalker.walker.params import load_model, model_from_dict
from exuwalker.reference import ReferenceWalker
from exuwalker.hybrid.results import FAILURES

from walker_states import _double_stance_start, _model

NOMINAL = Path(__file__).resolve().parents[2] / "models" / "nominal_stop.yaml"
ARC = {"type": "arc", "radius": 0.11, "center": [0.032, -0.165]}

# Garcia, Chatterjee, Ruina, Coleman (1998), "The simplest walking model", gamma = 0.009:
GARCIA_SLOPE = -0.009
GARCIA_THETA = 0.2003109
GARCIA_THETA_DOT = -0.1998325
GARCIA_PERIOD = 3.8825          # in sqrt(l/g)


@pytest.fixture(scope="module")
def nominal():
    return load_model(NOMINAL)




def garcia_model(m_shank, m_thigh, scuffing="ignore"):
    """Simplest walking model: hip mass 1, g = 1, leg length 1 (0.5 + 0.5), shank mass at the
    point foot (l_b = L_b), knees locked, no inertias."""
    return model_from_dict(dict(
        name="garcia", gravity=1.0, slope_deg=math.degrees(GARCIA_SLOPE),
        hip=dict(mass=1.0, inertia=0.0),
        thigh=dict(mass=m_thigh, inertia=0.0, length=0.5, com=0.25),
        shank=dict(mass=m_shank, inertia=0.0, length=0.5, com=0.5),
        knee=dict(stiffness=0.0, damping=0.0, locked=True),
        foot=dict(type="point"), contact=dict(scuffing=scuffing),
        solver=dict(max_step_time=8.0)))


def garcia_state(theta=GARCIA_THETA, theta_dot=GARCIA_THETA_DOT):
    """Garcia's (theta, theta_dot) just after heel strike -> our x (eq. 6).

    Garcia's theta is the stance-leg angle from the slope normal (= our ground-frame angle of
    leg 1), phi the angle between the legs (phi = 2 theta at heel strike), so the swing-leg
    ground angle is theta - phi = -theta and its rate theta_dot - phi_dot with
    phi_dot = theta_dot (1 - cos 2 theta). World angles = ground angles + slope."""
    phi_dot = theta_dot * (1 - math.cos(2 * theta))
    return np.array([theta + GARCIA_SLOPE, 0.0, -theta + GARCIA_SLOPE, 0.0,
                     theta_dot, 0.0, theta_dot - phi_dot, 0.0])




# ----------------------------------------------------------------------------- pieces
@pytest.mark.parametrize("foot", ["rollover", "arc", "point"])
def test_constraint_jacobian_and_curvature_terms(nominal, foot):
    """foot_constraint: J and kappa match central differences of g along a motion, for all
    foot kinds (checks the exact u', u'' of the foot curves)."""
    p = nominal if foot == "rollover" else _model(nominal, foot=ARC if foot == "arc" else {"type": "point"})
    w = ReferenceWalker(p)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = np.array([0.1, 0.5, 0.1, -0.2, -0.3, -0.4]) + 0.1 * rng.standard_normal(6)
        qd = rng.standard_normal(6)
        qdd = rng.standard_normal(6)
        for leg in (1, 2):
            g, J, kap = w.foot_constraint(q, leg, 0.0, qd)
            h = 1e-6
            Jfd = np.column_stack([(w.foot_constraint(q + h * e, leg)[0] - w.foot_constraint(q - h * e, leg)[0]) / (2 * h)
                                   for e in np.eye(6)])
            assert np.allclose(J, Jfd, atol=1e-8)
            # g along q(t) = q + qd t + qdd t^2 / 2: g_ddot(0) = J qdd + kappa
            dt = 1e-4
            gs = [w.foot_constraint(q + qd * t + 0.5 * qdd * t * t, leg)[0] for t in (-dt, 0.0, dt)]
            gdd = (gs[0] - 2 * gs[1] + gs[2]) / dt ** 2
            assert np.allclose(gdd, J @ qdd + kap, atol=2e-4 * (1 + np.abs(gdd).max()))


@pytest.mark.parametrize("locked, ds", [(False, False), (False, True), (True, False), (True, True)])
def test_scalar_dynamics_matches_matrix_form(nominal, locked, ds):
    """The fast scalar right-hand side equals the matrix form M, h, Q, T, gamma (eq. 3)."""
    p = _model(nominal, **{"knee.locked": locked})
    w = ReferenceWalker(p)
    rng = np.random.default_rng(2)
    for _ in range(5):
        z = np.array([0.15, 0.01, -0.3, -0.2]) + 0.05 * rng.standard_normal(4)
        zd = rng.standard_normal(4)
        if locked:
            z[[1, 3]] = p.psi0
            zd[[1, 3]] = 0.0
        eng = [bool(v) for v in rng.integers(0, 2, 2)]
        X = (-0.01, 0.2)
        zdd, l1, l2, q, qd = w.dynamics(z, zd, eng, ds, X)
        ev = w._fast(np.concatenate([z, zd]), eng, ds, X)
        for a, b in ((zdd, ev["zdd"]), (l1, ev["lam1"]), (l2, ev["lam2"]), (q, ev["q"]), (qd, ev["qd"])):
            assert np.allclose(a, b, rtol=1e-10, atol=1e-10)


# ----------------------------------------------------------------------------- (1) energy
@pytest.mark.parametrize("foot", ["rollover", "arc"])
def test_energy_conserved_in_swing_without_damping(nominal, foot):
    """c = 0, 0.2 s of single stance from the nominal state (stance knee on its elastic cap,
    swing knee leaving it): total energy (kinetic + gravity + cap potential) is constant.

    Tolerance 1e-7 J on ~26 J: DOP853 at rtol 1e-10 / atol 1e-11 drifts by ~1e-9 J here (the
    spline foot is only C2, the arc ~1e-12 J); a wrong inertia, Coriolis, gravity or cap term
    gives errors of order 1e-3..1 J."""
    p = _model(nominal, **{"knee.damping": 0.0, "solver.max_step_time": 0.2})
    if foot == "arc":
        p = _model(p, foot=ARC)
    w = ReferenceWalker(p)
    r = w.step(nominal.x0, record=True)
    assert r.failure == "no_heel_strike"            # reached 0.2 s without an event ending it
    tr = r.trajectory
    assert tr.t[-1] == pytest.approx(0.2)
    assert tr.q[:, 5].min() < -0.5                  # the swing knee really flexed
    assert np.abs(tr.energy - tr.energy[0]).max() < 1e-7
    assert r.info["constraint_residual"] < 1e-9
    assert np.abs(tr.gap[:, 0]).max() < 1e-9         # stance foot stays on the ground
    # recomputing the energy from the recorded samples with the public method agrees
    k = len(tr.t) // 2
    assert w.energy(tr.q[k], tr.qd[k]) == pytest.approx(tr.energy[k], abs=1e-12)


def test_energy_conserved_in_double_stance(nominal):
    """c = 0, start in double stance (trailing foot on the ground, moving down): the DAE
    (acceleration-level constraint + Baumgarte) keeps the trailing foot on the ground to
    < 1e-9 m, conserves energy, and toe-off is located where its normal force reaches 0."""
    p = _model(nominal, **{"knee.damping": 0.0})
    w = ReferenceWalker(p)
    x = _double_stance_start(w, 0.15, -0.5)
    r = w.step(x, record=True)
    assert r.info["double_stance_start"]
    t_to = r.event_time("toe_off", 2)
    assert 0.01 < t_to < 0.2
    tr = r.trajectory
    ds = tr.t <= t_to
    assert ds.sum() > 5
    assert tr.force[0, 3] > 1.0                      # trailing foot loaded at the start
    assert np.abs(tr.energy[ds] - tr.energy[0]).max() < 1e-8
    assert r.info["constraint_residual_double"] < 1e-9
    assert np.abs(tr.gap[ds]).max() < 1e-9
    k = np.where(ds)[0][-1]                          # last double-stance sample = toe-off
    assert tr.t[k] == pytest.approx(t_to)
    assert abs(tr.force[k, 3]) < 1e-6
    assert np.all(tr.force[~ds, 2:] == 0.0)


# ----------------------------------------------------------------------------- (2) impact
def _compass_impact_state(w, phi=0.25, th1_dot=-1.0, th2_dot=0.4):
    p = w.p
    z = np.array([-phi + p.slope, p.psi0, phi + p.slope, p.psi0])
    q, qd, _, _ = w._reduce(z, np.array([th1_dot, 0.0, th2_dot, 0.0]), 0.0)
    return q, qd


@pytest.mark.parametrize("th2_dot", [0.4, -0.5])
def test_impact_conserves_angular_momentum_point_feet_locked_knees(nominal, th2_dot):
    """Heel strike of a point-foot, locked-knee walker (nominal masses): angular momentum of
    the whole walker about the new contact point, and of the trailing leg about the hip, are
    conserved (the only impulses are at the new contact and, for the trailing leg, at the
    hip); the new stance foot is at rest after it; kinetic energy is lost."""
    p = _model(nominal, foot={"type": "point"}, **{"knee.locked": True})
    w = ReferenceWalker(p)
    q, qdm = _compass_impact_state(w, th2_dot=th2_dot)
    c2, _ = w.contact_point(q, 2)
    assert abs(c2[1]) < 1e-12
    qdp, info = w.impact(q, qdm, new_stance=2)
    assert not info["trailing_foot_stays"]
    assert info["caps_in_impulse"] == [1, 2]
    assert info["impulse_new"][1] > 0
    assert np.abs(w.foot_constraint(q, 2)[1] @ qdp).max() < 1e-12
    assert (w.foot_constraint(q, 1)[1] @ qdp)[1] > 0       # trailing foot leaves the ground
    assert qdp[3] == pytest.approx(0.0, abs=1e-13) and qdp[5] == pytest.approx(0.0, abs=1e-13)
    H0 = w.angular_momentum(q, qdm, c2)
    assert w.angular_momentum(q, qdp, c2) == pytest.approx(H0, rel=1e-12)
    Hl = w.angular_momentum(q, qdm, q[:2], legs=(1,), hip=False)
    assert w.angular_momentum(q, qdp, q[:2], legs=(1,), hip=False) == pytest.approx(Hl, rel=1e-10, abs=1e-14)
    # the same quantity is NOT conserved about another point (the test can fail)
    other = c2 + np.array([0.3, 0.0])
    assert abs(w.angular_momentum(q, qdp, other) - w.angular_momentum(q, qdm, other)) > 1e-3 * abs(H0)
    assert info["energy_loss"] > 0


def test_nominal_heel_strike_momentum(nominal):
    """The nominal step's heel strike (free knees, engaged caps as one-sided stops): angular
    momentum about the new contact point is conserved (cap impulses are internal), and the
    swing cap takes a compressive impulse."""
    w = ReferenceWalker(nominal)
    r = w.step(nominal.x0)
    assert r.ok
    q, qdm, qdp = r.info["q_minus"], r.info["qd_minus"], r.info["qd_plus"]
    c2, _ = w.contact_point(q, 2)
    # rel 1e-8, not round-off: the roll-over table's p(a) is tangent to its normal angle only to
    # ~3e-8 (|dp/da . n| / dS/da), so the constraint row's impulse carries a tiny couple
    assert w.angular_momentum(q, qdp, c2) == pytest.approx(w.angular_momentum(q, qdm, c2), rel=1e-8)
    hs = r.events[-1]
    assert hs.kind == "heel_strike"
    if not hs.info["trailing_foot_stays"]:
        Hl = w.angular_momentum(q, qdm, q[:2], legs=(1,), hip=False)
        assert w.angular_momentum(q, qdp, q[:2], legs=(1,), hip=False) == pytest.approx(Hl, rel=1e-8)
    for leg in hs.info["caps_in_impulse"]:
        assert qdp[1 + 2 * leg] == pytest.approx(0.0, abs=1e-12)
    assert r.info["energy_before"] - r.info["energy_after"] == pytest.approx(hs.info["energy_loss"], rel=1e-9)


def test_impact_releases_pulling_cap(nominal):
    """A cap whose rigid-stop impulse would pull is released: with the swing knee flexing
    (psi2_dot < 0) at an engaged cap, its row is dropped and psi2_dot+ <= 0."""
    w = ReferenceWalker(nominal)
    p = nominal
    z = np.array([-0.2 + p.slope, p.psi0, 0.2 + p.slope, p.psi0])
    X1 = -w.curve(z[0] + z[1] - p.slope)[3]
    # put foot 2 on the ground: adjust theta2
    def gap(th2):
        zz = z.copy(); zz[2] = th2
        return w.contact_point(w.full_q(zz, X1), 2)[0][1]
    z[2] = brentq(gap, 0.0, 0.6, xtol=1e-15)
    q, qdm, _, _ = w._reduce(z, np.array([-1.4, 0.0, 0.3, -3.0]), X1)
    qdp, info = w.impact(q, qdm)
    assert 2 not in info["caps_in_impulse"]
    assert qdp[5] <= 1e-12
    for leg, lam in info["cap_impulses"].items():
        assert lam <= 1e-12


# ----------------------------------------------------------------------------- (3) Garcia
def test_garcia_simplest_walker_small_mass():
    """Garcia's fixed point with the suggested small leg mass (shank 1e-4 at the foot): one step
    returns to it within 3 beta (the deviation is first order in beta = m/M, measured
    coefficient ~1.6; it shrinks tenfold per decade of beta), period within 50 beta."""
    beta = 1e-4
    w = ReferenceWalker(garcia_model(beta, beta * 1e-6))
    x = garcia_state()
    r = w.step(x, record=True)
    assert r.ok, r.reason
    assert np.abs(r.x_end - x).max() < 3 * beta
    assert abs(r.period - GARCIA_PERIOD) < 50 * beta
    # the swing foot passes through the ground near mid-stance (scuffing ignored) ...
    tr = r.trajectory
    assert tr.gap[:, 1].min() < -1e-5                 # (about -3e-5 of the leg length)
    assert not r.info["double_stance_start"]
    hs = r.events[-1]
    assert hs.kind == "heel_strike" and not hs.info["trailing_foot_stays"]
    assert r.step_length == pytest.approx(2 * math.sin(GARCIA_THETA), rel=3e-3)
    # ... which is a failure when scuffing is not ignored
    r2 = ReferenceWalker(garcia_model(beta, beta * 1e-6, scuffing="fail")).step(x)
    assert not r2.ok and r2.failure == "scuffing"


def test_garcia_simplest_walker_limit():
    """Closer to Garcia's limit (beta = 1e-7, thigh 1e-13): the fixed point is reproduced to
    1e-6 (Garcia's values have 7 digits: rounding ~5e-8; beta error ~2e-7) and the period to
    1e-4 (given to 5 digits). Garcia's reset rules hold: theta+ = -theta-,
    theta_dot+ = cos(2 theta) theta_dot-, phi_dot+ = theta_dot+ (1 - cos 2 theta)."""
    beta = 1e-7
    w = ReferenceWalker(garcia_model(beta, beta * 1e-6))
    x = garcia_state()
    r = w.step(x)
    assert r.ok, r.reason
    assert np.abs(r.x_end - x).max() < 1e-6
    assert abs(r.period - GARCIA_PERIOD) < 1e-4
    q, qdm, qdp = r.info["q_minus"], r.info["qd_minus"], r.info["qd_plus"]
    th = q[2] - GARCIA_SLOPE                      # stance-leg angle before the strike (< 0)
    assert q[4] - GARCIA_SLOPE == pytest.approx(-th, abs=1e-9)
    assert qdp[4] == pytest.approx(math.cos(2 * th) * qdm[2], rel=1e-5)
    phi_dot = qdp[4] - qdp[2]
    assert phi_dot == pytest.approx(qdp[4] * (1 - math.cos(2 * th)), rel=1e-4)


# ----------------------------------------------------------------------------- (4) nominal
def test_nominal_one_step(nominal):
    """models/nominal_stop.yaml from its initial state: one complete step, knee strike then heel
    strike, near-periodic (the state is the candidate gait of an independent reduced model, whose
    reduced model gave period 0.5415 s, advance 0.3043 m, impact loss 0.7429 J, damper
    0.0688 J, min normal force 45.6 N)."""
    w = ReferenceWalker(nominal)
    r = w.step(nominal.x0, record=True)
    assert r.ok, r.reason
    kinds = [e.kind for e in r.events]
    assert kinds == ["knee_strike", "heel_strike"]
    assert r.event_time("knee_strike") == pytest.approx(0.3697, abs=2e-3)
    assert r.period == pytest.approx(0.5415, abs=2e-3)
    assert r.step_length == pytest.approx(0.3043, abs=2e-3)
    # speed against the hip's own advance in the recorded trajectory (an independent record: on
    # a near-periodic step the hip advances by the step length to ~1e-5 m)
    tr = r.trajectory
    assert r.speed == pytest.approx((tr.q[-1, 0] - tr.q[0, 0]) / r.period, rel=1e-4)
    assert np.abs(r.x_end - nominal.x0).max() < 5e-3   # x0 is the Exudyn model's fixed point
    # (the reduced-model values above are the independent source; 2e-3 is their rounding)
    hs = r.events[-1].info
    assert hs["energy_loss"] == pytest.approx(0.743, abs=5e-3)
    assert not hs["trailing_foot_stays"] and hs["caps_in_impulse"] == [2]
    tr = r.trajectory
    assert tr.force[:, 1].min() == pytest.approx(45.6, abs=1.0)
    assert np.all(tr.force[:, 2:] == 0.0)
    damper = tr.energy[0] - tr.energy[-1]
    assert damper == pytest.approx(0.0688, abs=2e-3)
    # energy per step balances gravity work: impact + damper = m g advance sin(-alpha)
    work = w.m_total * nominal.g * r.step_length * math.sin(-nominal.slope)
    assert damper + hs["energy_loss"] == pytest.approx(work, rel=2e-3)
    assert r.info["constraint_residual"] < 1e-9
    assert np.all(np.diff(tr.contact_x[:, 0]) >= -1e-12)          # the stance foot rolls forward


def test_failures_are_reported_not_raised(nominal):
    """Point feet on the nominal walker: the stance knee collapses; bad input is invalid_state."""
    w = ReferenceWalker(_model(nominal, foot={"type": "point"}))
    r = w.step(nominal.x0)
    assert not r.ok and r.failure == "knee_collapse" and r.failure in FAILURES
    assert "t =" in r.reason
    r = ReferenceWalker(nominal).step([np.nan] * 8)
    assert not r.ok and r.failure == "invalid_state"
    r = ReferenceWalker(nominal.replace(**{"contact.friction": 0.2})).step(nominal.x0)
    assert r.failure == "slip"          # needs mu >= ~0.245 right after heel strike
    short = _model(nominal, **{"solver.max_step_time": 0.1})
    r = ReferenceWalker(short).step(nominal.x0)
    assert r.failure == "no_heel_strike"


def test_simulate_two_steps(nominal):
    rs = ReferenceWalker(nominal).simulate(nominal.x0, 2)
    assert len(rs) == 2 and all(r.ok for r in rs)
    assert np.abs(rs[1].x_end - rs[0].x_end).max() < 1e-3
