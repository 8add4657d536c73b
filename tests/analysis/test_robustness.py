"""Robustness measures (issue 33) on the compass gait (the tree map: ~5 ms a step).

Checks that can fail: d -> 0 and I -> 0 give the undisturbed gait (the first step of a zero
disturbance bit-identical to P(x*)); the bisection's bracket re-checked independently on the
tighter map and by a tighter bisection (its edge inside the bracket); the GSN's central
differences agree at two steps and with the linearization, and its first term is
1 / (the swing foot's descent rate at heel strike), read off the undisturbed trajectory;
bad input.
"""
import json
import math

import numpy as np
import pytest

from exuwalker.analysis.robustness import (CardOptions, EdgeOptions, GSNOptions, MapFactory, disturbed_walk,
                                           gait_sensitivity_norm, locate_edge, robustness_card)
from exuwalker.analysis.robustness.edges import tighter_map
from exuwalker.analysis.shooting import find_fixed_point
from exuwalker.exudyn import make_step_map
from exuwalker.walker.disturbance import Disturbance
from exuwalker.walker.params import load_model, shipped_model


@pytest.fixture(scope="module")
def compass():
    p = load_model(shipped_model("compass_gait"))
    P = make_step_map(p)
    g = find_fixed_point(P, p.x0)
    assert g.stability == "stable"
    return p, P, g.fixed_point


def test_vanishing_disturbances_give_the_undisturbed_gait(compass):
    p, P, xs = compass
    ref = make_step_map(p)(xs, record=False)      # a fresh map: call 1 of each
    w = disturbed_walk(make_step_map(p), xs, Disturbance())
    assert w.survived and w.steps == 1
    assert np.array_equal(w.x_end, ref.x_end) and w.step_times[0] == ref.period
    for d in (Disturbance(step_down=1e-12), Disturbance(step_down=-1e-12), Disturbance(push_impulse=1e-12)):
        w = disturbed_walk(P, xs, d)
        assert w.survived and w.steps == 1
        assert abs(w.step_times[0] - ref.period) < 1e-10
        assert abs(w.step_lengths[0] - ref.step_length) < 1e-10


def test_a_failing_walk_reports_its_failure(compass):
    _, P, xs = compass
    w = disturbed_walk(P, xs, Disturbance(step_down=0.2))
    assert w.survived is False and w.failure not in (None, "not_converged") and w.reason
    assert w.steps == len(w.step_times) == len(w.step_lengths)
    seq = disturbed_walk(P, xs, [Disturbance(step_down=0.003), None, Disturbance(step_down=-0.003)])
    assert seq.survived and seq.steps >= 3


def test_step_down_edge_bracket_rechecked(compass):
    p, P, xs = compass
    o = EdgeOptions(scan_points=2)
    e = locate_edge(P, xs, "step_down", +1, o)
    lo, hi = e.bracket
    assert 0 < lo < hi and (hi - lo) <= 0.005 * lo
    assert e.recheck is True
    # independently of the edge's own re-check: the tighter map survives lo and fails at hi
    Pt = tighter_map(P)
    assert Pt is not None
    assert disturbed_walk(Pt, xs, Disturbance(step_down=lo)).survived is True
    assert disturbed_walk(Pt, xs, Disturbance(step_down=hi)).survived is False
    # a bisection to a 5x tighter tolerance finds its edge inside the bracket
    fine = locate_edge(P, xs, "step_down", +1, EdgeOptions(rel_tol=0.001, recheck=False, scan_points=0))
    assert lo <= fine.value <= hi
    assert e.islands_beyond in (True, False) and len(e.scan) == 2


def test_push_edges_have_both_signs(compass):
    _, P, xs = compass
    o = EdgeOptions(scan_points=0, recheck=False, rel_tol=0.02)
    up = locate_edge(P, xs, "push", +1, o)
    down = locate_edge(P, xs, "push", -1, o)
    assert up.value > 0 > down.value
    assert disturbed_walk(P, xs, Disturbance(push_impulse=up.bracket[1])).survived is False
    assert disturbed_walk(P, xs, Disturbance(push_impulse=0.5 * down.value)).survived is True


def test_gsn_differences_and_linearization_agree(compass):
    p, P, xs = compass
    G = gait_sensitivity_norm(P, xs, GSNOptions())
    assert G.linear is True and G.routes_agree is True
    assert G.gsn == pytest.approx(G.gsn_half, rel=1e-3)
    assert G.gsn == pytest.approx(G.gsn_linearized, rel=1e-3)
    assert G.gsn_step_length == pytest.approx(G.gsn_step_length_linearized, rel=1e-3)
    assert G.terms_time[-1] ** 2 < 1e-8 and G.terms_time[-2] ** 2 < 1e-8
    # the first term, dT_0/de: the heel strike at -e comes e / (descent rate) later
    r = P(xs, record=True)
    tr = r.trajectory
    rate = -(tr.gap[-1, 1] - tr.gap[-2, 1]) / (tr.t[-1] - tr.t[-2])
    assert G.terms_time[0] == pytest.approx(1.0 / rate, rel=0.02)
    # the sum is the norm of its terms
    assert G.gsn == pytest.approx(math.sqrt(sum(c * c for c in G.terms_time)), rel=1e-12)


def test_card_json_keys(compass):
    p, _, xs = compass
    o = CardOptions(measures=("d_max", "I_min"), edge=EdgeOptions(scan_points=0, recheck=False, rel_tol=0.05))
    card = robustness_card(MapFactory(make_step_map, (p,)), xs, o)
    d = json.loads(json.dumps(card.to_dict()))
    for k in ("d_max", "u_max", "I_max", "I_min", "gsn", "gsn_step_length", "mfpt"):
        assert k in d
    assert d["d_max"]["value"] > 0 and len(d["d_max"]["bracket"]) == 2 and "islands_beyond" in d["d_max"]
    assert d["I_min"]["value"] < 0
    assert d["u_max"] is None and d["gsn"] is None


def test_bad_input(compass):
    p, P, xs = compass
    off = np.array(xs) * 1.5                        # not the fixed point: does not survive undisturbed
    with pytest.raises(ValueError, match="not a stable gait"):
        locate_edge(P, off, "step_down", +1, EdgeOptions(scan_points=0))
    with pytest.raises(ValueError, match="sign"):
        locate_edge(P, xs, "step_down", 0)
    with pytest.raises(ValueError, match="unknown disturbance kind"):
        locate_edge(P, xs, "shove", +1)
    with pytest.raises(ValueError, match="unknown robustness measure"):
        CardOptions(measures=("d_max", "dmax"))
    with pytest.raises(ValueError, match="n_steps"):
        disturbed_walk(P, xs, None, n_steps=0)
    with pytest.raises(TypeError):
        disturbed_walk(P, xs, [0.01])


def test_gsn_falls_back_to_a_smaller_step(compass):
    """A difference step beyond d_max (20 mm against the compass gait's 14.4 mm): the walk
    with +e fails, the norm is taken at e / 10 and says so in its step."""
    _, P, xs = compass
    G = gait_sensitivity_norm(P, xs, GSNOptions(step=0.02))
    assert G.step == pytest.approx(0.002) and G.gsn is not None
    assert G.gsn == pytest.approx(G.gsn_linearized, rel=0.05)
