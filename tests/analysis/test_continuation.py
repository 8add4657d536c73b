"""Continuation in slope: Garcia's simplest walker loses its period-one gait by period
doubling near gamma = 0.0151 (Garcia et al. 1998), with a stable period-two gait past it; the
nominal gait continues over the slope with warm-started solves and the energy balance
COT = sin|alpha| at every point.

Reference (benchmarks/garcia_continuation.py, Garcia's beta -> 0 equations with scipy at rtol
1e-12): period doubling at gamma = 0.0150884; at gamma = 0.0155 the period-two gait has
theta = 0.242923 / 0.235236 at its two heel strikes and a two-step period of 7.81540.

Continuation runs in slope-normal coordinates (gait.SlopeFrameMap): on the bare map the fixed
point at one slope is not an admissible state at a steeper one (the trailing foot ends up
~0.8 mm below the ground from 0.009 to 0.011 rad) and continue_branch stops at once.
"""
import math

import numpy as np
import pytest

from exuwalker.analysis.continuation import SlopeFrameMap, continue_branch
from exuwalker.analysis.shooting import find_fixed_point, find_period_two
from exuwalker.walker.params import load_model
from exuwalker.exudyn.bodies import StepMap
from conftest import NOMINAL
from classical_models import garcia_params, section_state

GAMMA_PD = 0.0150884          # reference period-doubling slope (benchmarks/garcia_continuation.py)
P2_THETA = (0.242923, 0.235236)
P2_PERIOD = 7.81540


@pytest.fixture(scope="module")
def garcia_factory():
    base = garcia_params(1e-5, h=0.01)
    return lambda gamma: SlopeFrameMap(StepMap(base.replace(slope=-gamma)))


@pytest.fixture(scope="module")
def garcia_branch(garcia_factory):
    P0 = garcia_factory(0.009)
    g0 = find_fixed_point(P0, P0.to_slope(section_state(0.2003, -0.1998)))
    assert g0.converged and g0.stable, g0.reason
    slopes = [0.009, 0.011, 0.013, 0.014, 0.0145, 0.015, 0.0155]
    return continue_branch(garcia_factory, g0.fixed_point, slopes)


@pytest.mark.slow
def test_garcia_period_doubling(garcia_factory, garcia_branch):
    """Every point converges; the gait is stable up to 0.0145 and the first unstable point is
    flagged "period_doubling" (a real multiplier through -1). The crossing is refined by four
    bisections of max|lambda| - 1 on the slope (to 0.5e-3 / 16 = 3e-5 rad). Measured: flag at
    0.015, crossing 0.01478 (multiplier -1.049 at 0.015, -1.160 at 0.0155; reference -0.980,
    -1.087); at 0.0145 and 0.01475 the multipliers need the difference step 1e-6 (at 1e-5 the
    leading eigenpair fails its check: |lambda| 0.66 instead of 0.98, which once made the
    bisection land near 0.0149 by accident).

    Tolerance 5e-4 rad (one continuation step near the crossing): the multipliers come from
    a finite-difference Jacobian whose entries are ~7 while the multipliers are ~1, and the
    h = 0.01 map jumps by ~5e-6 in theta_dot where the heel-strike time crosses a grid point
    of the integrator (measured along a line through the fixed point at gamma = 0.0146), so
    the eps = 1e-5 differences carry errors up to ~0.2 in the entries: the dominant multiplier
    is off by up to ~0.1 (~5e-4 rad in slope at d lambda / d gamma ~ -210), and the pair even
    turns complex at 0.0145-0.0147. Same crossing (0.0149) at h = 0.005."""
    br = garcia_branch
    assert [bp.value for bp in br] == [0.009, 0.011, 0.013, 0.014, 0.0145, 0.015, 0.0155]
    assert all(bp.gait.converged for bp in br), [bp.gait.reason for bp in br]
    flags = [(bp.value, bp.bifurcation) for bp in br if bp.bifurcation]
    assert len(flags) == 1 and flags[0][1] == "period_doubling", flags
    i = next(k for k, bp in enumerate(br) if bp.bifurcation)
    # before the flag stable (or uncertain: |lambda| within its estimated error of 1, only
    # next to the crossing), after it never stable
    before, after = [bp.gait.stability for bp in br[:i]], [bp.gait.stability for bp in br[i:]]
    assert set(before) <= {"stable", "uncertain"} and before[0] == "stable", before
    assert set(after) <= {"unstable", "uncertain"} and after[-1] == "unstable", after
    for bp in br:
        if bp.gait.stability == "uncertain":
            assert abs(bp.gait.max_multiplier - 1) <= bp.gait.error_estimate["multipliers"]
    lam = br[i].gait.multipliers[0]
    assert abs(lam.imag) < 1e-9 and lam.real < -1
    # the theta* of the branch follows Garcia's (O(beta) + O(h^2) ~ 1e-5 as at 0.009)
    assert br[-1].gait.fixed_point[0] == pytest.approx(0.2392533, abs=3e-5)
    lo, hi = br[i - 1], br[i]
    for _ in range(4):
        mid = 0.5 * (lo.value + hi.value)
        bp = continue_branch(garcia_factory, lo.gait.fixed_point, [mid])[0]
        assert bp.gait.converged, bp.gait.reason
        # on the multiplier itself: "uncertain" (|lambda| within its error estimate of 1, up to
        # 0.54 on this crude h = 0.01 map) is a judgement, not a side of the crossing
        lo, hi = (bp, hi) if bp.gait.max_multiplier < 1.0 else (lo, bp)
    gamma_pd = 0.5 * (lo.value + hi.value)
    assert gamma_pd == pytest.approx(GAMMA_PD, abs=5e-4)
    assert gamma_pd == pytest.approx(0.0151, abs=5e-4)          # Garcia et al. (1998)


@pytest.mark.slow
def test_garcia_period_two_gait(garcia_factory, garcia_branch):
    """Past the doubling (0.0155) the period-two gait found with find_fixed_point(P, x, k=2)
    from the period-one point displaced along the eigenvector of the multiplier near -1
    (gait.find_period_two) is a genuine period-two orbit: |P(x) - x| ~ 1e-2 (measured 0.013),
    |P^2(x) - x| < 1e-8, stable, its multiplier within 0.01 of the beta -> 0 reference 0.6143
    (measured 0.6117 since events are located on the step's interpolant; 0.82 before, from a
    step map that jumped where an event crossed a grid point; the reference's multiplier falls
    by 0.013 per 1e-5 rad of slope here, so 0.01 is a 1e-5 rad shift of the cascade). Its two
    heel-strike angles agree with the beta -> 0
    reference within 2e-4 (measured 8e-5; the doubling sits 3e-4 rad early here, and the
    orbit's amplitude grows like sqrt(gamma - gamma_pd)), its two-step period within 0.01."""
    P = garcia_factory(0.0155)
    x1 = garcia_branch[-1].gait
    assert not x1.stable
    g2 = find_period_two(P, x1.fixed_point, jacobian_=x1.jacobian)
    assert g2.converged and g2.period_k == 2, g2.reason
    x = g2.fixed_point
    r1 = P(x, record=False)
    r2 = P(r1.x_end, record=False)
    assert r1.ok and r2.ok
    assert np.linalg.norm(r1.x_end - x) > 5e-3                  # not the period-one gait
    assert np.linalg.norm(r2.x_end - x) < 1e-8                  # P^2(x) = x
    # the reference's P^2 multipliers: |lambda| 0.6143, 0.1421 (benchmarks/garcia_continuation.py)
    assert g2.stability == "stable", (g2.max_multiplier, g2.error_estimate)
    assert abs(g2.max_multiplier - 0.6143) <= 0.01
    thetas = sorted([x[0], r1.x_end[0]], reverse=True)           # slope-frame theta = Garcia's theta
    assert thetas == pytest.approx(P2_THETA, abs=2e-4)
    assert g2.metrics["period"] == pytest.approx(P2_PERIOD, abs=0.01)


@pytest.fixture(scope="module")
def nominal_branches():
    p = load_model(NOMINAL).replace(x0=None)
    x0 = load_model(NOMINAL).x0
    make = lambda deg: SlopeFrameMap(StepMap(p.replace(slope_deg=deg)))   # noqa: E731
    P0 = make(-2.6)
    g0 = find_fixed_point(P0, P0.to_slope(x0))
    assert g0.converged, g0.reason
    steeper = continue_branch(make, g0.fixed_point, [-2.6, -2.8, -3.0])
    shallower = continue_branch(make, g0.fixed_point, [-2.6, -2.4, -2.2])
    return steeper, shallower


@pytest.mark.slow
def test_nominal_slope_continuation(nominal_branches):
    """Slope continuation of the nominal gait from -2.6 deg in steps of 0.2 deg both ways: the
    warm-started solves converge (in <= 10 iterations; measured 5-7), every point is stable
    (max |lambda| measured 0.70 .. 0.90, growing with the slope: the gait period-doubles near
    -3.33 deg, studies/slope_continuation.py), and the energy balance of eq. (7) holds:
    energy lost per step / (weight x distance) = sin|alpha| to 1e-5 (measured 5e-7)."""
    for branch in nominal_branches:
        assert [bp.gait.converged for bp in branch] == [True] * 3, [bp.gait.reason for bp in branch]
        assert branch[0].gait.stable and branch[0].value == -2.6
        for bp in branch:
            g = bp.gait
            assert g.residual < 1e-9 and g.iterations <= 10
            assert g.stable and not bp.bifurcation
            assert g.metrics["cot"] == pytest.approx(math.sin(math.radians(abs(bp.value))), rel=1e-12)
            assert g.metrics["cot_energy"] == pytest.approx(math.sin(math.radians(abs(bp.value))), rel=1e-5)
    steeper, shallower = nominal_branches
    lam = [bp.gait.max_multiplier for bp in shallower[::-1] + steeper[1:]]   # -2.2 .. -3.0
    assert np.all(np.diff(lam) > 0), lam
    steps = [bp.gait.metrics["step_length"] for bp in shallower[::-1] + steeper[1:]]
    assert np.all(np.diff(steps) > 0), steps                     # longer steps on steeper slopes
