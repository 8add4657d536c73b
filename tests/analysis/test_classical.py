"""Classical limit: Garcia et al. (1998) simplest walking model inside the kneed walker.

M = 1 at the hip, legs L = L_a + L_b = 1, g = 1 (time unit sqrt(L/g) = 1 s), knees locked,
point feet, all leg mass beta at the foot (shank.com = L_b = 0.5) and a thigh mass 1e-5 beta
(it perturbs the swing dynamics by O(m_thigh / beta), so it must be << beta), inertias 0,
slope gamma = 0.009 rad. Garcia's variables: theta = stance-leg angle from the slope normal,
phi = angle between the legs, swing leg at theta - phi; after heel strike phi = 2 theta and the
swing rate is theta_dot - phi_dot = theta_dot cos(2 theta). In our section state (eq. 6, world
angles): theta1 = theta - gamma, theta2 = -theta - gamma, psi = 0, theta1_dot = theta_dot,
theta2_dot = theta_dot cos(2 theta).

Reference values (gamma = 0.009): Garcia's long-period gait theta* = 0.2003109, theta_dot* =
-0.1998325, period 3.8825, multipliers -0.1901 +- 0.5576 i (|lambda| = 0.5891); the
short-period gait theta* = 0.1939374, theta_dot* = -0.2038669, period 3.0961, multipliers
4.0039, 0.4596 (computed with scipy from Garcia's beta -> 0 equations at rtol 1e-12, which
reproduces his long-period numbers; script: benchmarks/garcia_reference.py).
"""
import math

import numpy as np
import pytest

from exuwalker.analysis.shooting import find_fixed_point
from exuwalker.walker.params import model_from_dict
from exuwalker.exudyn.bodies import StepMap

from classical_models import GAMMA, LONG, SHORT, garcia_params, section_state







def _one_step_deviation(beta):
    P = StepMap(garcia_params(beta))
    x = section_state(LONG["theta"], LONG["theta_dot"])
    r = P(x, record=False)
    assert r.ok, r.reason
    assert not r.events[-1].info["trailing_foot_stays"]     # the trailing foot lifts off
    return np.max(np.abs(r.x_end - x)), r


def test_garcia_fixed_point_is_returned_to_order_beta():
    """One step from Garcia's fixed point returns to it up to O(beta) (the map of the walker
    with leg mass beta differs from Garcia's beta -> 0 map by O(beta)) plus the integration
    error (h = 0.01 s in units sqrt(L/g): O(h^2) ~ 1e-5 measured by halving h). Measured
    deviations: beta = 1e-3: 1.6e-3, 1e-4: 1.5e-4, 1e-5: 1.1e-5, i.e. ~1.5 beta.
    Asserted: < 5 beta + 2e-5 at each beta, and the ratio over two decades of beta > 30
    (O(beta) convergence to Garcia's model; a wrong impact or gravity would leave an O(1)
    floor). Period at beta = 1e-5 within 1e-3 of 3.8825 (measured 3.88261)."""
    dev = {}
    for beta in (1e-3, 1e-5):
        dev[beta], r = _one_step_deviation(beta)
        assert dev[beta] < 5 * beta + 2e-5, (beta, dev[beta])
    assert dev[1e-3] / dev[1e-5] > 30
    assert r.period == pytest.approx(LONG["period"], abs=1e-3)
    # the swing foot stays ahead by the step length 2 sin(theta*)
    assert r.step_length == pytest.approx(2 * math.sin(LONG["theta"]), abs=1e-3)


def reduced_multipliers(P, x, eps=1e-4):
    """Multipliers of the map restricted to the section manifold z = (theta, theta1_dot,
    theta2_dot) (theta2 = -theta - gamma and psi = 0 are slaved), central differences with
    eps = 1e-4. Why not eps = 1e-6 (gait.find_fixed_point): with a fixed step h = 0.01 the
    map jumps by O(local error) ~ 1e-7 whenever an event time crosses a time-grid point
    (the number of full steps before the event changes), so eps = 1e-6 can carry derivative
    errors ~0.1 (measured |lambda| 0.5725 or 0.5856 depending on the event code, against
    0.5880 / 0.5889 with eps = 1e-4); the central-difference truncation error at 1e-4 is
    ~eps^2 x third derivative ~ 1e-3 (the slope of the map varies by 5 % over +-1e-4)."""
    def F(z):
        r = P(np.array([z[0] - GAMMA, 0, -z[0] - GAMMA, 0, z[1], 0, z[2], 0]), record=False)
        assert r.ok, r.reason
        y = r.x_end
        return np.array([y[0] + GAMMA, y[4], y[6]])
    z0 = np.array([x[0] + GAMMA, x[4], x[6]])
    J = np.column_stack([(F(z0 + eps * e) - F(z0 - eps * e)) / (2 * eps) for e in np.eye(3)])
    lam = np.linalg.eigvals(J)
    return lam[np.argsort(-np.abs(lam))]


@pytest.fixture(scope="module")
def garcia_map():
    return StepMap(garcia_params(1e-5))


@pytest.mark.slow
def test_garcia_long_period_gait(garcia_map):
    """find_fixed_point from a nearby guess converges to Garcia's stable long-period gait.
    State within 1e-5 (O(beta) + O(h^2): measured theta* 0.2003084, theta_dot* -0.1998314),
    period within 1e-3 (measured 3.88249), a complex pair of multipliers inside the unit
    circle with |lambda| within 0.01 of 0.5891 (measured 0.5856 = |-0.1922 +- 0.5532 i|; see
    the report: the 0.0035 gap does not shrink with beta or h, but the FD derivative of the
    map is sensitive to the difference step: eps = 1e-4 gives 0.5889), all other multipliers
    trivial (< 1e-6: the locked knees and the impact slave psi, theta2 and theta2_dot)."""
    g = find_fixed_point(garcia_map, section_state(0.2003, -0.1998))
    assert g.converged, g.reason
    x = g.fixed_point
    assert x[0] + GAMMA == pytest.approx(LONG["theta"], abs=1e-5)
    assert x[4] == pytest.approx(LONG["theta_dot"], abs=1e-5)
    assert x[2] == pytest.approx(-x[0] - 2 * GAMMA, abs=1e-12)     # legs symmetric at HS
    assert g.metrics["period"] == pytest.approx(LONG["period"], abs=1e-3)
    lam = g.multipliers
    assert g.stable
    assert abs(lam[0].imag) > 0.4 and lam[0].real < 0
    # find_fixed_point's multipliers use eps = 1e-6: too small here (see reduced_multipliers);
    # measured 0.5856 and 0.5725 with two versions of the event code. Loose check only:
    assert abs(lam[0]) == pytest.approx(LONG["mult"], abs=0.03)
    assert np.all(np.abs(lam[2:]) < 1e-6)
    mu = reduced_multipliers(garcia_map, x)
    assert abs(mu[0]) == pytest.approx(LONG["mult"], abs=0.005)
    assert mu[0].real == pytest.approx(-0.1901, abs=0.01)


@pytest.mark.slow
def test_garcia_short_period_gait_is_unstable(garcia_map):
    """The short-period gait (period 3.0961, theta* = 0.19394) exists in our model and is
    unstable with a real multiplier ~4.004 (measured 3.9958; |lambda| tolerance 0.05 = O(beta)
    and FD error as for the long-period gait, scaled by |lambda| ~ 4)."""
    g = find_fixed_point(garcia_map, section_state(0.1939, -0.2039))
    assert g.converged, g.reason
    x = g.fixed_point
    assert x[0] + GAMMA == pytest.approx(SHORT["theta"], abs=1e-5)
    assert x[4] == pytest.approx(SHORT["theta_dot"], abs=1e-5)
    assert g.metrics["period"] == pytest.approx(SHORT["period"], abs=1e-3)
    assert not g.stable
    mu = reduced_multipliers(garcia_map, x)
    assert abs(mu[0].imag) < 1e-9
    assert mu[0].real == pytest.approx(SHORT["mult"], abs=0.05)
    assert abs(mu[1]) == pytest.approx(0.4596, abs=0.02)
