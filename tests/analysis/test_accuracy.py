"""The error-controlled step map: its error estimate is honest (checked against a much finer
solution, not against itself), tightening the tolerance converges, and the verdict logic
turns a multiplier within its error of 1 into 'uncertain'."""
import numpy as np
import pytest

from exuwalker.exudyn.bodies import StepMap
from exuwalker.analysis.shooting import GaitResult
from exuwalker.walker.params import load_model

from conftest import NOMINAL, ROOT


# the free-cap gait of the nominal parameters (reference formulation, Newton to 1e-8): with free
# caps the new stance knee hyperextends at heel strike (psi1_dot = 3.75 rad/s)
X_FREE = [0.1525548984, 2.67063e-05, -0.3886916739, 0.0007737924, -3.5301133328, 3.7474215034,
          -0.5650115035, -1.9774152527]


def _state_on_the_way(p, x=None, n=3):
    """A state the walker reaches after n steps from x (default: the shipped initial state):
    the case's own dynamics, not a hand-picked point."""
    P = StepMap(p)
    x = p.x0 if x is None else np.array(x, float)
    for _ in range(n):
        r = P(x, record=False)
        assert r.ok, r.reason
        x = r.x_end
    return x


@pytest.mark.parametrize("case", ["free_caps", "noncircular_sole"])
def test_step_error_estimate_is_honest(case):
    """error(P(x)) estimated as 8/7 |P_tol/8(x) - P_tol(x)| (what gaits report) against the
    actual error |P_tol(x) - P_tol/512(x)| (a solution ~20x more accurate): the ratio
    actual / estimate must lie within [1/3, 3]. Measured 2026-12-15: 0.96 (free caps: 1.2e-4 vs
    1.3e-4), 0.80 (sole: 3.0e-5 vs 3.8e-5)."""
    if case == "free_caps":
        p = load_model(NOMINAL, **{"knee.cap_in_impact": "free"})
        x = _state_on_the_way(p, X_FREE)
    else:
        p = load_model(ROOT / "models" / "noncircular_sole.yaml")
        x = _state_on_the_way(p)
    P = StepMap(p)
    Pf, factor = P.finer()
    r, rf = P(x, record=False), Pf(x, record=False)
    truth = StepMap(p, tolerance=p.solver.tolerance / 512)(x, record=False)
    assert r.ok and rf.ok and truth.ok
    estimate = factor * np.max(np.abs(rf.x_end - r.x_end))
    actual = np.max(np.abs(r.x_end - truth.x_end))
    assert 1 / 3 < actual / estimate < 3, (actual, estimate)


def test_tightening_the_tolerance_converges():
    """Errors against a tolerance/512 solution fall with the tolerance (free caps, the case a
    fixed 1 ms step got 3.45 deg wrong): at least 5x from tol*4 to tol/8 (measured 7.4e-4, 1.2e-4
    at tol, 1.1e-5: about proportional to the tolerance, which the 8/7 factor assumes)."""
    p = load_model(NOMINAL, **{"knee.cap_in_impact": "free"})
    x = _state_on_the_way(p, X_FREE)
    tol = p.solver.tolerance
    truth = StepMap(p, tolerance=tol / 512)(x, record=False).x_end
    err = [np.max(np.abs(StepMap(p, tolerance=t)(x, record=False).x_end - truth)) for t in (4 * tol, tol / 8)]
    assert err[1] < err[0] / 5, err


@pytest.mark.parametrize("lam, err, verdict", [
    (0.95, 0.01, "stable"), (0.995, 0.01, "uncertain"), (1.004, 0.01, "uncertain"),
    (1.02, 0.01, "unstable"), (0.95, None, "stable"), (0.99, float("nan"), "unknown")])
def test_verdict_within_error_of_one_is_uncertain(lam, err, verdict):
    g = GaitResult(True, fixed_point=np.zeros(8), multipliers=np.array([-lam, 0.3]),
                   error_estimate=None if err is None else {"multipliers": err})
    g.judge()
    assert g.stability == verdict
    assert g.stable is {"stable": True, "unstable": False}.get(verdict)
