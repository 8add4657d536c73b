"""The consistent nominal walker (models/nominal.yaml, free kneecaps in the impact).

Expected values come from the reference formulation (exuwalker/reference: scipy DOP853 with
error control, an independent implementation of the same equations), not from the Exudyn model
that produced the shipped initial_state. Design numbers: docs/nominal.md.
"""
import math

import numpy as np
import pytest

from conftest import ROOT
from exuwalker.analysis.metrics import gait_metrics
from exuwalker.analysis.jacobians import jacobian, multipliers
from exuwalker.walker.params import load_model
from exuwalker.reference import ReferenceWalker

MODEL = ROOT / "models" / "nominal.yaml"


@pytest.fixture(scope="module")
def model():
    return load_model(MODEL)


@pytest.fixture(scope="module")
def ref_step(model):
    """One reference step from the shipped initial_state (with its trajectory)."""
    return ReferenceWalker(model).step(model.x0, record=True)


class _RefMap:
    def __init__(self, p):
        self.p, self.w = p, ReferenceWalker(p)

    def __call__(self, x, record=False):
        return self.w.step(x, record=record)


def test_model_is_the_consistent_robot_scale_walker(model):
    """Free caps (eq. 2 passes no impulse), fine step, robot scale: 0.55 m legs, 6 kg."""
    assert model.cap_in_impact == "free"
    assert model.leg_length == pytest.approx(0.55)
    assert model.M + 2 * (model.m_a + model.m_b) == pytest.approx(6.0)
    assert math.degrees(model.slope) == pytest.approx(-2.6)
    assert model.foot.type == "rollover"


def test_reference_formulation_returns_to_the_shipped_fixed_point(model, ref_step):
    """The independent formulation maps the shipped x* (Exudyn, h = 1e-4 s) back onto itself.

    Bound 5e-5 (rad, rad/s): the reference fixed point (rtol 1e-10 and 1e-12 alike) differs from
    the shipped one by 2.6e-6 (docs/nominal.md), one step maps that to |(DP - I) dx| <= ~5e-5
    (DP has entries up to ~19); measured 5.6e-6. The default 1 ms step's fixed point is 5.4e-4
    off in psi1_dot, and that offset maps to 4.7e-3: it would fail."""
    r = ref_step
    assert r.ok, r.reason
    assert [e.kind for e in r.events] == ["knee_strike", "heel_strike"]
    assert np.abs(r.x_end - model.x0).max() < 5e-5


def test_reference_gait_meets_the_design_numbers(model, ref_step):
    """Friction need <= 0.6 (also in the heel-strike impulse), swing-foot clearance >= 5 mm,
    stance knee within 2 deg of its cap all step, the trailing foot leaves at once."""
    r = ref_step
    m = gait_metrics(_RefMap(model), r)
    assert m["friction_needed"] <= 0.6
    P = r.events[-1].info["impulse"]
    assert abs(P[0]) / P[1] <= 0.6
    assert m["min_clearance"] >= 5e-3
    assert m["min_normal_force"] > 0
    psi = r.trajectory.q[:, 3] - model.psi0
    assert -psi.min() < math.radians(2.0)
    assert not r.events[-1].info["trailing_foot_stays"]
    assert m["cot_energy"] == pytest.approx(abs(math.sin(model.slope)), rel=1e-3)


def test_reference_multipliers_and_off_orbit_convergence(model):
    """max|lambda| <= 0.8 (central differences of the reference step map at x*, relative step
    1e-4: agrees with rtol 1e-12 to ~1e-5; measured 0.3396), and the Fig. 4 start (theta1_dot
    x 1.05) converges: its first step ends 2.6 rad/s off x* in the knee rates (knee strike only
    4 ms before heel strike), after three steps the deviation is below 10 % of that (measured
    4.9 %) and the angles are within 0.1 deg (measured 0.06 deg)."""
    P = _RefMap(model)
    x = np.array(model.x0, float)
    J = jacobian(P, x, eps=1e-4, central=True)
    assert J is not None
    lam = multipliers(J)
    assert np.abs(lam).max() <= 0.8
    y = x.copy()
    y[4] *= 1.05
    dev = []
    for _ in range(3):
        r = P(y)
        assert r.ok, r.reason
        y = r.x_end
        dev.append(np.abs(y - x))
    assert dev[2].max() < 0.1 * dev[0].max()
    assert dev[2][:4].max() < math.radians(0.1)


def test_default_exudyn_step_returns_to_the_shipped_state(model):
    """The default error-controlled Exudyn step map (nothing overridden) maps x* onto itself
    within its own error estimate x 3, and that estimate is below 1e-4: the shipped model
    needs no solver settings. Measured: 4.8e-5, estimate 4.8e-5 (2026-12-15; the fixed point of
    the default map is 1.3e-5 from the shipped one, its estimate 2.5e-5)."""
    from exuwalker.exudyn.bodies import StepMap
    P = StepMap(model)
    r = P(model.x0, record=False)
    assert r.ok, r.reason
    Pf, factor = P.finer()
    estimate = factor * np.abs(Pf(model.x0, record=False).x_end - r.x_end).max()
    assert estimate < 1e-4
    assert np.abs(r.x_end - model.x0).max() < 3 * estimate
