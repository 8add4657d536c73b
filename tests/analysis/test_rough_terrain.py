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


class _ToyMap:
    """A section map with one live coordinate (theta1_dot): z' = 0.6 z + 40 e (e the step
    down [m]); the step fails if |z'| > 0.2 rad/s. Fast enough for a fine chain and many
    walks, so that Monte Carlo and the Markov chain can be compared tightly."""

    def __init__(self, x_star):
        self.x_star = np.asarray(x_star, float)

    def __call__(self, x, record=False, disturbance=None):
        from exuwalker.hybrid.results import StepResult
        e = disturbance.step_down if disturbance is not None else 0.0
        z = 0.6 * (x[4] - self.x_star[4]) + 40.0 * e
        if abs(z) > 0.2:
            return StepResult(x_start=x, ok=False, failure="fall", reason="toy")
        y = self.x_star.copy()
        y[4] += z
        return StepResult(x_start=x, ok=True, x_end=y, period=1.0, step_length=0.5)


def test_markov_chain_agrees_with_monte_carlo():
    # sigma such that a walk fails after ~25 heel strikes: Monte Carlo reaches it (1000 walks,
    # stderr ~3 %) and the chain (1-D grid over +-0.2 rad/s) resolves it; the tolerance is three
    # standard errors plus the chain's own discretization change from 61 to 121 nodes
    xs = np.array([0.2, 0, -0.3, 0, -1.0, 0, -0.4, 0])
    P = _ToyMap(xs)
    sigma = 0.0022
    mc = mfpt_monte_carlo(P, xs, RoughTerrainOptions(sigma=sigma, n_walks=1000, max_steps=5000, seed=1))
    assert mc.censored == 0 and 10 < mc.mean < 60
    fine = mfpt_markov_chain(P, xs, sigma, ("theta1_dot",), [(-0.2, 0.2)], (121,), n_terrain=41)
    coarse = mfpt_markov_chain(P, xs, sigma, ("theta1_dot",), [(-0.2, 0.2)], (61,), n_terrain=41)
    disc = abs(fine.mean - coarse.mean)
    assert disc < 0.05 * fine.mean
    assert abs(fine.mean - mc.mean) < 3 * mc.stderr + disc, (fine.mean, coarse.mean, mc.mean, mc.stderr)
    # the metastable eigenvalue form agrees with the solve from x* within the start's effect
    assert abs(fine.detail["metastable_mean"] - fine.mean) < 0.1 * fine.mean
    assert fine.method == "markov_chain" and fine.stderr is None and fine.detail["ends_by_leaving_grid"] < 1e-9
