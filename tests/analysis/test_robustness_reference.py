"""exuwalker's compass gait (models/compass_gait.yaml through make_step_map, Exudyn) against the
independent reference compass gait (exuwalker.reference.classical, closed-form equations;
figures from benchmarks/robustness_reference.py, stored in
benchmarks/results/robustness_reference.json and written out below).

Tolerance: the card locates an edge to a bracket [lo, hi] of 0.5 % (its value is lo, the last
surviving disturbance); the reference value is the midpoint of a 1e-4 relative bracket. The
two models agree per step to ~1e-7 (the fixed point vs Drake's cycle: 7e-12 for the
reference, ~1e-7 for the Exudyn tree map at its default tolerance), which moves an edge by
far less than 0.1 %; so the reference must lie in [lo, hi] widened by 0.1 % of the edge."""
from pathlib import Path

import pytest

from exuwalker.analysis.robustness import EdgeOptions, locate_edge
from exuwalker.analysis.shooting import find_fixed_point
from exuwalker.exudyn import make_step_map
from exuwalker.walker.params import load_model

ROOT = Path(__file__).resolve().parents[2]

#: benchmarks/results/robustness_reference.json (compass_gait), independent of the code tested
REFERENCE = {"step_down": 0.014400, "push": 3.79521}
WIDEN = 1e-3


@pytest.fixture(scope="module")
def compass():
    p = load_model(ROOT / "models" / "compass_gait.yaml")
    P = make_step_map(p)
    g = find_fixed_point(P, p.x0)
    assert g.converged
    return P, g.fixed_point


@pytest.mark.parametrize("kind", ["step_down", "push"])
def test_edge_matches_the_reference_compass_gait(compass, kind):
    P, xs = compass
    e = locate_edge(P, xs, kind, +1, EdgeOptions(recheck=False, scan_points=0))
    lo, hi = e.bracket
    ref = REFERENCE[kind]
    assert lo * (1 - WIDEN) <= ref <= hi * (1 + WIDEN), (kind, lo, hi, ref)
