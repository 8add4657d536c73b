"""The compass gait's robustness card on the Exudyn step map against the independent classical
reference walker (exuwalker.reference.classical: its own equations of motion and impact, RK4,
its own implementation of the disturbances; nothing of the Exudyn model): the step-down,
step-up and push edges and the gait sensitivity norm."""
import dataclasses

import numpy as np
import pytest

from exuwalker.analysis.robustness import EdgeOptions, gait_sensitivity_norm, locate_edge
from exuwalker.analysis.robustness.edges import default_first
from exuwalker.analysis.shooting import find_fixed_point
from exuwalker.exudyn import make_step_map
from exuwalker.reference.classical import CompassGaitWalker
from exuwalker.walker.params import load_model, shipped_model


@pytest.fixture(scope="module")
def maps():
    p = load_model(shipped_model("compass_gait"))
    W = CompassGaitWalker.from_model(p)
    P = make_step_map(p)
    return p, P, find_fixed_point(P, p.x0).fixed_point, W, W.fixed_point(p.x0)


@pytest.mark.parametrize("kind, sign", [("step_down", 1), ("step_down", -1), ("push", 1), ("push", -1)])
def test_edges_agree_with_the_reference_walker(maps, kind, sign):
    p, P, xs, W, xw = maps
    assert np.max(np.abs(xs - xw)) < 1e-8
    f = default_first(p, kind)
    o = EdgeOptions(first=f, max_value=0.5 if kind == "step_down" else 20 * f, scan_points=0, recheck=False)
    a, b = locate_edge(P, xs, kind, sign, o), locate_edge(W, xw, kind, sign, o)
    (alo, ahi), (blo, bhi) = sorted(map(abs, a.bracket)), sorted(map(abs, b.bracket))
    # the brackets (0.5 % each) overlap: the two walkers fail at the same disturbance
    assert alo <= bhi and blo <= ahi, (kind, sign, a.bracket, b.bracket)
    assert a.failure == b.failure


def test_gsn_agrees_with_the_reference_walker(maps):
    p, P, xs, W, xw = maps
    G, R = gait_sensitivity_norm(P, xs), gait_sensitivity_norm(W, xw)
    assert G.gsn == pytest.approx(R.gsn, rel=1e-3)
    assert G.gsn_step_length == pytest.approx(R.gsn_step_length, rel=1e-3)
    assert np.allclose(G.terms_time[:6], R.terms_time[:6], rtol=1e-3, atol=1e-4)
