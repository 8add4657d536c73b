"""Basin slices (exuwalker.analysis.basin) on the classical reference compass gait."""
from pathlib import Path

import numpy as np
import pytest

from exuwalker.analysis.basin import BasinOptions, basin_figure, basin_slice
from exuwalker.reference.classical import CompassGaitWalker
from exuwalker.walker.params import ModelError, load_model

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def compass():
    p = load_model(ROOT / "models" / "compass_gait.yaml")
    W = CompassGaitWalker.from_model(p)
    return W, W.fixed_point(p.x0)


def test_fixed_point_cell_converges_and_far_cells_fail(compass):
    W, xs = compass
    o = BasinOptions(coords=("theta1_dot", "theta2_dot"), ranges=((-2.0, 2.0), (-2.0, 2.0)), resolution=(5, 3))
    r = basin_slice(W, xs, o)
    assert r.outcome.shape == (5, 3)
    assert r.outcome[2, 1] == "converged" and r.steps[2, 1] == 1          # the cell at x* itself
    assert np.allclose([r.axes[0][2], r.axes[1][1]], xs[[4, 6]])
    # 2 rad/s slower stance leg: the hip cannot vault over the stance foot (falls back)
    assert r.outcome[4, 1] == "fail" and r.failure[4, 1] == "fall"
    assert 0 < r.converged_fraction < 1
    assert r.counts()["converged"] == int(np.sum(r.outcome == "converged"))
    fig = basin_figure(r)
    assert fig.axes and fig.axes[0].get_xlabel().startswith("theta1_dot")


def test_map_callable_is_used_and_order_kept(compass):
    W, xs = compass
    o = BasinOptions(ranges=((-0.05, 0.05), (-0.05, 0.05)), resolution=(3, 2))
    calls = []

    def my_map(fn, items):
        items = list(items)
        calls.append(len(items))
        return [fn(t) for t in items]
    a = basin_slice(W, xs, o)
    b = basin_slice(W, xs, o, map=my_map)
    assert calls == [3] and (a.outcome == b.outcome).all() and (a.steps == b.steps).all()


@pytest.mark.parametrize("kw, needle", [
    (dict(resolution=(0, 5)), "resolution of theta1_dot must be an integer >= 1"),
    (dict(coords=("theta1_dot", "theta9")), "unknown section coordinate 'theta9'"),
    (dict(coords=("theta1", "theta1")), "must differ"),
    (dict(ranges=((1.0, -1.0), (0, 1))), "lo <= hi"),
    (dict(max_steps=0), "max_steps"),
])
def test_bad_input_is_one_line(kw, needle):
    with pytest.raises(ModelError) as e:
        BasinOptions(**kw)
    assert needle in str(e.value) and "\n" not in str(e.value)
