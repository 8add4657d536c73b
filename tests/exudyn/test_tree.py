"""The point-foot fast path (exuwalker.exudyn.tree, solver.formulation: tree) against the
five-body Exudyn model, exact conservation, and Drake's compass-gait limit cycle."""

import numpy as np
import pytest
from scipy.optimize import brentq

from exuwalker.walker.feet import rolling_foot
from exuwalker.walker.kinematics import swing_foot_gap
from exuwalker.walker.params import load_model, model_from_dict
from exuwalker.exudyn import make_step_map
from exuwalker.exudyn.bodies import StepMap
from exuwalker.exudyn.tree import TreeStepMap
from exuwalker.analysis.shooting import find_fixed_point

from conftest import NOMINAL, ROOT

# Drake's CompassGait limit cycle just after the reset (benchmarks/compass_gait.py: RK5 at
# accuracy 1e-12, iterated to a one-step residual of 6e-11): [stance, swing, stancedot,
# swingdot] in Drake's convention, period 0.7344606 s
DRAKE_CYCLE = [-0.2187746179870398, 0.32377461798738677, 1.092866810604378, 0.3761345935646756]
DRAKE_PERIOD = 0.7344606212917917


def compass(**solver):
    """Drake's default compass gait (m_h 10, m 5 at 0.5 m, l 1): models/compass_gait.yaml."""
    return load_model(ROOT / "models" / "compass_gait.yaml", **{f"solver.{k}": v for k, v in solver.items()})


def drake_to_ours(xd):
    st, sw, std, swd = xd
    return np.array([-st, 0.0, -sw, 0.0, -std, 0.0, -swd, 0.0])


def test_factory_point_feet_and_locked_knees_only():
    assert isinstance(make_step_map(compass()), TreeStepMap)
    with pytest.raises(ValueError, match="point feet"):
        TreeStepMap(load_model(NOMINAL))
    with pytest.raises(ValueError, match="locked knees"):
        TreeStepMap(load_model(NOMINAL).replace(foot={"type": "point"}, x0=None))


def test_compass_gait_reproduces_drakes_limit_cycle():
    """One step from Drake's converged cycle returns to it: post-impact state within 1e-8 and
    period within 1e-8 s (DOPRI5 at tolerance 1e-10; Drake's cycle is converged to 6e-11).
    The five-body model at h = 1 ms misses by 2.5e-6 (second-order generalized-alpha)."""
    P = make_step_map(compass())
    x = drake_to_ours(DRAKE_CYCLE)
    r = P(x, record=False)
    assert r.ok, r.reason
    assert np.abs(r.x_end - x).max() < 1e-8
    assert r.period == pytest.approx(DRAKE_PERIOD, abs=1e-8)
    assert [e.kind for e in r.events] == ["heel_strike"]


def test_compass_gait_swing_conserves_energy_exactly():
    """No damping, locked knees: the energy along the swing is constant to the integration
    tolerance (measured ptp 3e-10 J of ~100 J; bound 1e-7 J; generalized-alpha at h = 1 ms
    drifts by 1.2e-5 J on the same step)."""
    r = make_step_map(compass())(drake_to_ours(DRAKE_CYCLE))
    assert np.ptp(r.trajectory.energy) < 1e-7


def _general_compass(slope_deg=-3.0):
    """A locked-knee walker with everything the tree lumps: hip inertia, thigh and shank
    inertias, a shank COM off the leg axis, a knee angle psi0 and a point foot off the axis."""
    d = {"name": "compass", "gravity": 9.81, "slope_deg": slope_deg,
         "hip": {"mass": 10.0, "inertia": 0.1},
         "thigh": {"mass": 3.0, "inertia": 0.05, "length": 0.5, "com": 0.2},
         "shank": {"mass": 2.0, "inertia": 0.03, "length": 0.5, "com": 0.3, "com_offset": 0.02},
         "knee": {"stiffness": 0.0, "damping": 0.0, "locked": True, "psi0_deg": -3.0},
         "foot": {"type": "point", "position": [0.01, -0.5]}, "contact": {"scuffing": "ignore"},
         "solver": {"hs_min_distance": 1e-3}}
    return model_from_dict(d)


def test_tree_agrees_with_the_five_body_model():
    """One step of the general locked-knee walker: the tree (2 coordinates, DOPRI5 at 1e-10)
    against the five-body model (15 coordinates, generalized-alpha at h = 0.25 ms): end state
    within 2e-6, heel strike within 1e-6 s (the five-body model's discretization error at
    this h: 3e-7 on the compass gait), and the ground force at the start within 1e-6 relative
    (the tree's sum of m (a - g) against Exudyn's constraint multipliers)."""
    p = _general_compass()
    th1 = 0.3 + p.slope + p.psi0                       # stance leg ahead, trailing foot 2 mm up
    foot = rolling_foot(p)
    th2 = brentq(lambda th: swing_foot_gap(p, foot, np.array([th1, p.psi0, th, p.psi0])) - 2e-3, -0.6, 0.0)
    x = np.array([th1, p.psi0, th2, p.psi0, -0.8, 0.0, 0.4, 0.0])
    rt = TreeStepMap(p.replace(**{"solver.formulation": "tree"}))(x)
    rb = StepMap(p.replace(**{"solver.step_size": 2.5e-4, "solver.restart_window": 0.0}))(x)
    assert rt.ok and rb.ok, (rt.reason, rb.reason)
    assert rt.period == pytest.approx(rb.period, abs=1e-6)
    assert np.abs(rt.x_end - rb.x_end).max() < 2e-6
    Ft, Fb = rt.trajectory.force[0, :2], rb.trajectory.force[0, :2]
    assert abs(Fb[0]) > 1.0
    assert np.allclose(Ft, Fb, rtol=1e-6), (Ft, Fb)


def test_fixed_point_on_the_tree_path():
    """Newton shooting works unchanged on the tree step map: Drake's cycle is the fixed point
    (to 1e-8) and it is stable."""
    g = find_fixed_point(make_step_map(compass()), drake_to_ours(DRAKE_CYCLE) * 1.01)
    assert g.converged and g.stable
    assert np.abs(g.fixed_point - drake_to_ours(DRAKE_CYCLE)).max() < 1e-8


def test_simplest_walker_on_the_tree_path():
    """Garcia et al. 1998's simplest walker (beta = 1e-5, gamma = 0.009) on the tree path: the
    long-period gait theta* 0.2003109, period 3.8825, |lambda| 0.5891. Measured 0.2003094
    (O(beta): 0.2002959 at beta = 1e-4), 3.882454, 0.58902; bounds 1e-5, 1e-3, 2e-3. (The
    five-body model at h = 0.01 needs its multipliers from a reduced map for this accuracy,
    tests/test_classical.py.)"""
    from classical_models import garcia_params, section_state, LONG, GAMMA
    P = make_step_map(garcia_params(1e-5).replace(**{"solver.formulation": "tree"}))
    g = find_fixed_point(P, section_state(0.2003, -0.1998))
    assert g.converged and g.stable
    assert g.fixed_point[0] + GAMMA == pytest.approx(LONG["theta"], abs=1e-5)
    assert g.metrics["period"] == pytest.approx(LONG["period"], abs=1e-3)
    assert abs(g.multipliers[0]) == pytest.approx(LONG["mult"], abs=2e-3)
