"""Boundary-study tasks on step maps without step schedules (the arc tree: no ``frozen_at``)."""
from types import SimpleNamespace

from exuwalker.analysis.shooting import find_fixed_point
from exuwalker.exudyn import make_step_map
from exuwalker.hybrid.stepmap import capability
from exuwalker.study.boundary_tasks import _estimator
from exuwalker.walker.params import load_model

from conftest import ROOT


def test_error_estimates_of_a_map_without_schedules():
    """A stable gait's error estimate in a boundary task (it froze the map's schedule, which
    the arc tree does not have: an AttributeError before) equals the gait solve's own."""
    p = load_model(ROOT / "models" / "nominal.yaml")
    P = make_step_map(p)
    assert capability(P, "frozen_at") is None
    g = find_fixed_point(P, p.x0)
    assert g.converged
    e = _estimator(lambda slope: P, {})(SimpleNamespace(slope=p.slope, gait=g))
    assert e is not None
    for key in ("step", "fixed_point", "multipliers"):
        assert e[key] == g.error_estimate[key]
