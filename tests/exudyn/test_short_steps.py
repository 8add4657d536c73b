"""Short steps of the first design (shank centre of mass offset l_bx = 0.02 m, slopes of
-1.12..-0.90 deg), where two defects of the hybrid step once ended a stable window early with a
spurious 'scuffing' boundary (at -1.118 and then -1.037 deg, both 0.1-0.2 deg short of where
the gaits really end, near -0.87 deg):

* the swing knee left its cap and the heel strike happened inside one time step; the kneecap's
  switch was located first, the phase restarted with the foot below the ground, and the heel
  strike was missed (the step failed 0.17 s later as the foot dragged through the ground);
* the clearance monitor counted the lift-off at toe off as clearance once the foot was within
  0.25 leg lengths of the stance foot, which short steps reach while the foot is still rising
  (0 mm 'clearance' for gaits whose foot clears the ground by 6-10 mm at mid-swing)."""
import math

import numpy as np
import pytest

from exuwalker.analysis import shooting as gait
from exuwalker.exudyn import make_step_map
from exuwalker.walker.guards import PASSING
from exuwalker.walker.params import load_model

from conftest import NOMINAL

#: a stable gait of l_bx = 0.02 m at -1.12188 deg (found by a design study; its start)
X_1122 = np.array([0.07826175375331401, 2.0954956244935653e-07, -0.26270499435254413, 0.000724100174292259,
                   -1.0058609275112942, 0.0, -0.424428932651165, -1.3814312386165386])
S_1122 = -1.1218794715


def _map(slope_deg):
    return make_step_map(load_model(NOMINAL, **{"shank.com_offset": 0.02, "slope_deg": slope_deg}))


def _turned(x, d_deg):
    x = np.array(x, float)
    x[[0, 2]] += math.radians(d_deg)
    return x


def test_every_step_near_the_gait_ends_in_its_heel_strike():
    """From the gait turned with the ground to slopes 0.002-0.09 deg away, every step is a knee
    strike and a heel strike 0.534-0.537 s after the start, its period smooth in the slope
    (second differences < 1e-4 s; before the fix -1.10 deg failed, -1.11 and -1.08 did not)."""
    slopes = np.round(np.arange(-1.12, -1.025, 0.01), 6)
    periods = []
    for s in slopes:
        r = _map(float(s))(_turned(X_1122, s - S_1122), record=False)
        assert r.ok, (s, r.failure, r.reason)
        assert [e.kind for e in r.events] == ["knee_strike", "heel_strike"], s
        periods.append(r.period)
    assert 0.534 < min(periods) and max(periods) < 0.537
    assert np.max(np.abs(np.diff(periods, 2))) < 1e-4


def test_the_lift_off_is_not_a_clearance_on_short_steps():
    """At -0.95 deg the step is short: the trailing foot lifts off within 0.25 L of the stance
    foot. The clearance monitor is the gap at an interior minimum of the swing (both neighbouring
    samples higher), 6 mm or more; the window from 0.25 L behind the stance foot gave 0 there
    (the gap at lift-off)."""
    s = -0.95
    P = _map(s)
    g = gait.find_fixed_point(P, _turned(X_1122, s - S_1122), tol=1e-9, stability=False, record=False,
                              error_estimate=False)
    assert g.converged, g.reason
    r = P(g.fixed_point, record=True)
    tr, clearance = r.trajectory, r.info["monitors"]["clearance"]
    assert clearance > 6e-3
    gap, single = tr.gap[:, 1], tr.force[:, 3] == 0.0
    k = int(np.flatnonzero(np.isclose(gap, clearance, rtol=0, atol=1e-12))[0])
    assert gap[k - 1] > gap[k] < gap[k + 1]
    p = P.p
    rel = tr.contact_x[:, 1] - tr.contact_x[:, 0]
    old_window = single & (rel > -PASSING * p.leg_length) & (tr.t < r.event_time("knee_strike"))
    assert rel[single][0] > -PASSING * p.leg_length           # a short step: lift-off inside it
    assert np.min(gap[old_window]) < 1e-9
