"""The classical reference walkers (exuwalker.reference.classical) against published and
independently computed figures: Drake's compass-gait limit cycle (models/compass_gait.yaml,
Drake's RK5 at accuracy 1e-12) and Garcia et al. (1998)'s simplest-walker gait."""
import math
from pathlib import Path

import numpy as np
import pytest

from exuwalker.reference.classical import CompassGaitWalker, Disturbance, SimplestWalker
from exuwalker.walker.params import load_model

ROOT = Path(__file__).resolve().parents[2]
COMPASS = ROOT / "models" / "compass_gait.yaml"


@pytest.fixture(scope="module")
def compass():
    p = load_model(COMPASS)
    W = CompassGaitWalker.from_model(p)
    return W, W.fixed_point(p.x0), p


def test_compass_fixed_point_is_drakes_limit_cycle(compass):
    # Drake's cycle to 1e-10 (its RK5 at 1e-12); our RK4 at h = 1e-3 s agrees to ~3e-11
    W, xs, p = compass
    assert np.max(np.abs(xs - p.x0)) < 1e-9
    r = W(xs)
    assert r.ok and np.max(np.abs(r.x_end - xs)) < 1e-10
    assert 0.7 < r.period < 0.77 and 0.5 < r.step_length < 0.6


def test_simplest_walker_is_garcias_long_period_gait():
    # Garcia et al. 1998, gamma = 0.009: theta* = 0.20031090049483, theta_dot* = -0.19983247291764,
    # eigenvalues of the reduced map -0.1901 +- 0.5576 i (our angles: theta = Garcia's theta + slope)
    W = SimplestWalker()
    a = W.slope
    th, thd = 0.2003, -0.1998
    xs = W.fixed_point([th + a, 0, -th + a, 0, thd, 0, thd * math.cos(2 * th), 0])
    assert abs(xs[0] - a - 0.20031090049483) < 1e-7
    assert abs(xs[4] + 0.19983247291764) < 1e-7
    idx = [0, 2, 4, 6]
    J = np.empty((4, 4))
    for j in range(4):
        dx = np.zeros(8)
        dx[idx[j]] = 1e-6
        J[:, j] = (W(xs + dx).x_end[idx] - W(xs - dx).x_end[idx]) / 2e-6
    lam = sorted(np.linalg.eigvals(J), key=abs)[-1]
    assert abs(abs(lam.real) - 0.1901) < 2e-4 and abs(abs(lam.imag) - 0.5576) < 2e-4


def test_step_down_heel_strike_geometry(compass):
    # the heel strike ends at swing-foot height -d: after relabelling, L (cos phi2 - cos phi1) = -d
    W, xs, p = compass
    for d in (0.004, -0.003):
        r = W(xs, disturbance=Disturbance(step_down=d))
        assert r.ok, r.reason
        phi1, phi2 = r.x_end[0] - W.slope, r.x_end[2] - W.slope
        assert abs(W.L * (math.cos(phi2) - math.cos(phi1)) + d) < 1e-12
        assert (r.period > W(xs).period) == (d > 0)          # a step down lands later


def test_vanishing_disturbances_give_the_undisturbed_step(compass):
    W, xs, p = compass
    r0 = W(xs)
    for dist in (Disturbance(step_down=1e-10), Disturbance(push_impulse=1e-9)):
        r = W(xs, disturbance=dist)
        assert r.ok and np.max(np.abs(r.x_end - r0.x_end)) < 1e-8
        assert abs(r.period - r0.period) < 1e-9


def test_push_starts_with_the_hip_over_the_stance_foot(compass):
    W, xs, p = compass
    r = W(xs, disturbance=Disturbance(push_impulse=1.0))
    t = r.info["push_start"]
    assert r.ok and 0 < t < r.period
    # the hip passes over the stance foot where the stance leg is normal to the slope, i.e.
    # between the fixed point's stance angles at the start and end of the step
    assert r.info["push_start"] == W(xs, disturbance=Disturbance(push_impulse=-1.0)).info["push_start"]
    # a forward push speeds the step up, a backward one slows it down
    assert W(xs, disturbance=Disturbance(push_impulse=1.0)).period < r0_period(W, xs)
    assert W(xs, disturbance=Disturbance(push_impulse=-0.5)).period > r0_period(W, xs)


def r0_period(W, xs):
    return W(xs).period


def test_step_levels_equal_one_call_per_level(compass):
    W, xs, p = compass
    x = xs.copy()
    x[4] += 0.05
    levels = [-0.15, -0.1, -0.004, 0.0, 0.003, 0.01, 0.03]
    fan = W.step_levels(x, levels)
    for e, r in zip(levels, fan):
        one = W(x, disturbance=Disturbance(step_down=e))
        assert r.ok == one.ok and r.failure == one.failure
        if r.ok:
            assert np.array_equal(r.x_end, one.x_end) and r.period == one.period
    assert any(r.ok for r in fan) and not all(r.ok for r in fan)


def test_push_from_the_start_when_the_hip_is_already_over_the_contact(compass):
    W, xs, p = compass
    x = xs.copy()
    x[0], x[2] = W.slope - 0.01, W.slope + 0.01          # stance leg 0.01 rad past the normal
    assert W(x, disturbance=Disturbance(push_impulse=1.0)).info["push_start"] == 0.0
    assert W(x).info["push_start"] is None
