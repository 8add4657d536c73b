"""Rough-terrain mean first-passage time (exuwalker.analysis.rough_terrain) on the classical
reference walkers: Monte Carlo (seeded, censoring) and the Markov chain against it."""
import math
from pathlib import Path

import numpy as np
import pytest

from exuwalker.analysis.rough_terrain import (RoughTerrainOptions, check_sigma, mfpt_markov_chain,
                                              mfpt_monte_carlo, terrain_bins)
from exuwalker.reference.classical import CompassGaitWalker
from exuwalker.walker.params import ModelError, load_model

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def compass():
    p = load_model(ROOT / "models" / "compass_gait.yaml")
    W = CompassGaitWalker.from_model(p)
    return W, W.fixed_point(p.x0)


def test_flat_ground_never_fails_within_the_cap(compass):
    W, xs = compass
    r = mfpt_monte_carlo(W, xs, RoughTerrainOptions(sigma=0.0, n_walks=2, max_steps=25))
    assert r.mean == 25 and r.censored == 2 and r.mean_is_lower_bound and r.failures == {}
    d = r.to_dict()
    assert d["censored"] == 2 and d["method"] == "monte_carlo" and d["mean_is_lower_bound"]


def test_seeded_and_independent_of_scheduling(compass):
    W, xs = compass
    o = RoughTerrainOptions(sigma=0.006, n_walks=6, max_steps=200, seed=3)
    a = mfpt_monte_carlo(W, xs, o)
    b = mfpt_monte_carlo(W, xs, o, map=lambda f, items: [f(t) for t in reversed(list(items))][::-1])
    assert a.detail["steps"] == b.detail["steps"] and a.censored == 0
    c = mfpt_monte_carlo(W, xs, RoughTerrainOptions(sigma=0.006, n_walks=6, max_steps=200, seed=4))
    assert c.detail["steps"] != a.detail["steps"]
    assert abs(a.stderr - np.std(a.detail["steps"], ddof=1) / math.sqrt(6)) < 1e-12


def test_terrain_bins_integrate_the_normal_distribution():
    e, p = terrain_bins(0.01, 45)
    assert abs(p.sum() - (1 - 6.8e-6)) < 1e-6
    assert abs(np.sum(p * e)) < 1e-15 and abs(np.sum(p * e ** 2) / p.sum() - 1e-4) < 1e-6


@pytest.mark.parametrize("bad", [-1e-3, float("nan"), "x"])
def test_bad_sigma_is_one_line(bad):
    with pytest.raises(ModelError) as e:
        check_sigma(bad)
    assert "sigma" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ModelError):
        RoughTerrainOptions(sigma=bad)


def test_bad_walk_counts_and_coordinates(compass):
    W, xs = compass
    with pytest.raises(ModelError, match="n_walks"):
        RoughTerrainOptions(sigma=0.01, n_walks=0)
    with pytest.raises(ModelError, match="unknown section coordinate 'theta3'"):
        mfpt_markov_chain(W, xs, 0.01, ("theta3",), [(-1, 1)], (3,))
