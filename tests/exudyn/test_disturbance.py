"""The disturbed step maps (issue 33): step down/up at the heel strike, a push on the hip.

Checks that can fail: a zero Disturbance is the undisturbed map bit for bit (and the
undisturbed map is the one before disturbances existed: a regression snapshot, labelled as
one); the heel strike of a step down of d comes later by d / (the swing foot's descent rate),
read off the undisturbed trajectory (first order, independent of the disturbed code path); the
push starts where the recorded hip passes over the stance contact and lasts its duration; a
vanishing push gives the undisturbed step; a step up too high for the swing foot's clearance is
a stub (scuffing); the step after a step up stands its trailing foot on the floor it left.
"""
import math

import numpy as np
import pytest

from exuwalker.exudyn import make_step_map
from exuwalker.walker.disturbance import Disturbance, DisturbanceUnsupported, active, terrain_gap
from exuwalker.walker.params import load_model, shipped_model

#: REGRESSION SNAPSHOT (not a physics check): the first step from the shipped initial state of
#: a fresh map, computed on the code before disturbances were added (float.hex). The
#: undisturbed path must stay bit-identical to it.
SNAPSHOT = {
    "nominal": (['0x1.69923507d8d5cp-3', '0x1.df7002c2b2000p-16', '-0x1.a6e0ef70ce3fcp-2', '0x1.011307dfb8200p-9',
                 '-0x1.749cb578c075ep+1', '0x1.3e96d1592b20ap+1', '-0x1.180552db535c2p-3',
                 '-0x1.e8dd1d75180f5p+1'], '0x1.fbf0e99c1fef4p-2', '0x1.4854d462c862ep-2'),
    "compass_gait": (['0x1.c00ce82a624cap-3', '0x0.0p+0', '-0x1.4b8b92cd8315fp-2', '0x0.0p+0',
                      '-0x1.17c61e8a62cf9p+0', '0x0.0p+0', '-0x1.81296d4bb0743p-2', '0x0.0p+0'],
                     '0x1.780b38f96c435p-1', '0x1.126404568e6eep-1'),
}


@pytest.fixture(scope="module", params=["nominal", "compass_gait"])
def model(request):
    return request.param, load_model(shipped_model(request.param))


def _hex(r):
    return [float(v).hex() for v in r.x_end], float(r.period).hex(), float(r.step_length).hex()


def test_undisturbed_map_matches_snapshot(model):
    name, p = model
    if name == "nominal":        # the snapshot is the five-body map's (auto is now arc_tree there)
        p = p.replace(**{"solver.formulation": "bodies"})
    r = make_step_map(p)(p.x0, record=False)
    assert _hex(r) == (SNAPSHOT[name][0], SNAPSHOT[name][1], SNAPSHOT[name][2])


def test_zero_disturbance_is_bit_identical(model):
    """Two fresh maps, the same call sequence (the tree map's DOPRI5 carries its last step size
    from call to call, so call n is compared with call n): None against zero Disturbances."""
    _, p = model
    A, B = make_step_map(p), make_step_map(p)
    xa = xb = p.x0
    zeros = [Disturbance(), Disturbance(push_duration=0.37), Disturbance(step_down=0.0, push_impulse=-0.0)]
    for d in zeros:
        ra = A(xa, record=False)
        rb = B(xb, record=False, disturbance=d)
        assert _hex(ra) == _hex(rb)
        xa, xb = ra.x_end, rb.x_end
    # with a recorded trajectory too
    ra, rb = A(xa, record=True), B(xb, record=True, disturbance=Disturbance())
    assert np.array_equal(ra.trajectory.q, rb.trajectory.q) and _hex(ra) == _hex(rb)


def _descent_rate(r):
    """The swing foot's downward speed [m/s] at the heel strike, from the recorded gaps (the
    last two samples of the undisturbed step)."""
    tr = r.trajectory
    return -(tr.gap[-1, 1] - tr.gap[-2, 1]) / (tr.t[-1] - tr.t[-2])


def test_step_down_delays_the_heel_strike_by_d_over_descent_rate(model):
    name, p = model
    P = make_step_map(p)
    r0 = P(p.x0, record=True)
    rate = _descent_rate(r0)
    assert rate > 0.05
    for d in (1e-5, -1e-5):
        r = P(p.x0, record=False, disturbance=Disturbance(step_down=d))
        assert r.ok
        dT = r.period - r0.period
        assert dT == pytest.approx(d / rate, rel=0.03), (name, d, dT, d / rate)
    # d -> 0: the undisturbed step (to the map's own repeatability)
    r = P(p.x0, record=False, disturbance=Disturbance(step_down=1e-12))
    assert np.max(np.abs(r.x_end - r0.x_end)) < 1e-6 and abs(r.period - r0.period) < 1e-8


def test_push_starts_with_the_hip_over_the_stance_contact(model):
    name, p = model
    P = make_step_map(p)
    r0 = P(p.x0, record=False)
    r = P(p.x0, record=True, disturbance=Disturbance(push_impulse=1e-3 * (p.M + 2 * (p.m_a + p.m_b))))
    assert r.ok
    t_on, t_off = r.info["push"]
    assert t_off == pytest.approx(t_on + 0.1, abs=1e-12)
    tr = r.trajectory
    off = tr.q[:, 0] - tr.contact_x[:, 0]          # hip ahead of the stance contact [m]
    k = int(np.argmax(off >= 0.0))
    assert 0 < k
    t_cross = np.interp(0.0, off[k - 1:k + 1], tr.t[k - 1:k + 1])
    assert t_on == pytest.approx(t_cross, abs=2e-4)
    # a small forward push speeds the step up, a backward one slows it down
    rb = P(p.x0, record=False, disturbance=Disturbance(push_impulse=-1e-3 * (p.M + 2 * (p.m_a + p.m_b))))
    assert r.period < r0.period < rb.period
    # I -> 0: the undisturbed step, to the integration error of the two extra restarts
    # (solver.tolerance 3e-5 for the nominal; the tree's DOPRI5 has none)
    rz = P(p.x0, record=False, disturbance=Disturbance(push_impulse=1e-12))
    assert np.max(np.abs(rz.x_end - r0.x_end)) < (3e-5 if name == "nominal" else 1e-9)


def test_push_stops_at_heel_strike():
    p = load_model(shipped_model("compass_gait"))
    r = make_step_map(p)(p.x0, record=False, disturbance=Disturbance(push_impulse=0.5, push_duration=5.0))
    assert r.ok and r.info["push"][1] == r.period


def test_step_up_above_the_clearance_is_a_stub():
    p = load_model(shipped_model("nominal"))
    P = make_step_map(p)
    r = P(p.x0, record=False, disturbance=Disturbance(step_down=-0.06))
    assert not r.ok and r.failure == "scuffing"


def test_the_step_after_a_step_up_stands_on_the_lower_floor():
    p = load_model(shipped_model("nominal"))
    P = make_step_map(p)
    u = 2e-3
    r1 = P(p.x0, record=False, disturbance=Disturbance(step_down=-u))
    assert r1.ok
    # on the ordinary slope the trailing foot would be ~u inside the ground
    assert P(r1.x_end, record=False).failure == "invalid_state"
    r2 = P(r1.x_end, record=False, disturbance=Disturbance(step_down=-u).after())
    assert r2.ok


def test_disturbance_bad_input():
    with pytest.raises(ValueError, match="push_duration"):
        Disturbance(push_duration=0.0)
    with pytest.raises(ValueError, match="step_down"):
        Disturbance(step_down=math.nan)
    with pytest.raises(TypeError):
        active("0.01")
    assert active(Disturbance()) is None
    assert terrain_gap(0.01, 0.1, Disturbance(step_down=0.002)) == pytest.approx(0.012)
    assert terrain_gap(0.01, -0.1, Disturbance(trailing_floor=0.002)) == pytest.approx(0.008)
    assert issubclass(DisturbanceUnsupported, ValueError)


def test_touchdown_behind_the_stance_foot_moving_backward_is_a_fall():
    """Scuffing ignored (the compass gait): a swing foot coming down behind the stance foot
    while it moves backward is a fall, not a graze (issue 33). On a 1 deg uphill slope the
    compass gait's shipped state rocks back onto its swing foot."""
    p = load_model(shipped_model("compass_gait")).replace(slope_deg=1.0)
    r = make_step_map(p)(p.x0, record=False)
    assert not r.ok and r.failure == "fall" and "behind the stance foot" in r.reason


def test_double_stance_on_an_offset_floor_is_unknown_not_a_failure():
    """A trailing foot resting on a floor of another height (after a step down, kept by the
    impact) would need an offset foot constraint: the map says it cannot model it
    (DisturbanceUnsupported) and a disturbed walk reports unknown (survived None)."""
    from exuwalker.analysis.robustness import disturbed_walk
    p = load_model(shipped_model("nominal"))
    P = make_step_map(p)
    r1 = P(p.x0, record=False, disturbance=Disturbance(step_down=0.002))
    x = np.r_[r1.x_end[:4], np.zeros(4)]            # at rest: both feet stay on their floors
    q, _ = P.model.coordinates_from_state(x)
    floor = P.model.foot_point(1, q)[1]            # the trailing foot ~2 mm above the new plane
    assert 1e-3 < floor < 3e-3
    with pytest.raises(DisturbanceUnsupported):
        P(x, record=False, disturbance=Disturbance(trailing_floor=floor))
    w = disturbed_walk(P, x, [Disturbance(trailing_floor=floor)])
    assert w.survived is None and w.failure == "unsupported" and "double-stance" in w.reason
