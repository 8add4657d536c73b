"""Failures that must come back as explicit outcomes with their reason, never as plausible
physics: shooting that did not reach its tolerance, a converged point whose own step fails,
stability that could not be computed, impacts with no consistent impulse (both formulations)."""
import numpy as np
import pytest

from exuwalker.analysis.shooting import find_fixed_point
from exuwalker.walker.params import load_model
from exuwalker.reference import ReferenceWalker
from exuwalker.hybrid.results import StepResult

from conftest import NOMINAL

X_STAR = np.array([0.1, 0.0, -0.2, 0.0, -1.0, 0.0, 0.1, -2.0])


class _Contraction:
    """P(x) = x* + 0.5 (x - x*); with ``fail_on_repeat`` a second call at the same x fails (a
    step map that is not deterministic)."""
    p = None

    def __init__(self, fail_on_repeat=False):
        self.fail_on_repeat, self.seen = fail_on_repeat, set()

    def __call__(self, x, record=False):
        key = np.asarray(x, float).tobytes()
        if self.fail_on_repeat and key in self.seen:
            return StepResult(x_start=x, ok=False, failure="fall", reason="hip too low at t = 0.1 s")
        self.seen.add(key)
        xe = X_STAR + 0.5 * (x - X_STAR)
        return StepResult(x_start=x, ok=True, x_end=xe, period=0.5, step_length=0.3, speed=0.6)


def test_fixed_point_is_converged_only_below_the_asked_tolerance():
    """One damped Newton step with a wrong Jacobian (0.9 I for 0.5 I) leaves |P(x) - x| =
    0.5 * 0.25 |e0| = 1e-8: above the asked 1e-9, so not converged (it used to be accepted up
    to 1e-7)."""
    e0 = 8e-8 / np.sqrt(8) * np.ones(8)
    g = find_fixed_point(_Contraction(), X_STAR + e0, tol=1e-9, max_iter=1, jacobian0=0.9 * np.eye(8),
                         stall_tol=None)
    assert not g.converged and g.residual == pytest.approx(1e-8, rel=1e-6)
    assert "no convergence to 1e-09 after 1 iterations" in g.reason
    assert g.stable is None
    # the default rule (ACCEPT_TOL, the studies' and the CLI's) accepts it and says so
    g = find_fixed_point(_Contraction(), X_STAR + e0, tol=1e-9, max_iter=1, jacobian0=0.9 * np.eye(8))
    assert g.converged and "accepted below 1e-06" in g.reason
    g = find_fixed_point(_Contraction(), X_STAR + e0, tol=1e-9)
    assert g.converged and g.residual < 1e-9
    assert g.stable is True and np.allclose(np.abs(g.multipliers), 0.5, atol=1e-6)


def test_a_failing_step_at_the_converged_point_is_no_gait():
    g = find_fixed_point(_Contraction(fail_on_repeat=True), X_STAR + 1e-3, tol=1e-9)
    assert not g.converged and "step from the converged x failed: fall" in g.reason


def test_stability_unknown_is_not_unstable():
    """A perturbed step of the central-difference Jacobian fails: stability is unknown (None)."""
    base = _Contraction()

    def flaky(x, record=False):
        if np.linalg.norm(x - X_STAR) > 1e-7 and np.linalg.norm(x - X_STAR) < 1e-3:
            return StepResult(x_start=x, ok=False, failure="fall", reason="perturbed")
        return base(x, record)

    g = find_fixed_point(flaky, X_STAR, tol=1e-9, jacobian0=0.5 * np.eye(8))
    assert g.converged and g.multipliers is None
    assert g.stable is None and "stability unknown" in g.reason
    assert g.to_dict()["stable"] is None


def test_reference_impact_without_a_consistent_impulse_is_a_failure(monkeypatch):
    """Every impact subset singular: the reference step fails with the reason (it used to fall
    back to least squares and report the step as ok)."""
    p = load_model(NOMINAL)
    R = ReferenceWalker(p)
    from exuwalker.reference import impact as reference_impact
    monkeypatch.setattr(reference_impact, "_kkt", lambda M, J, qd: None)
    r = R.step(p.x0)
    assert not r.ok and r.failure == "solver_failure"
    assert "no consistent heel-strike impulse" in r.reason and "singular" in r.reason
    assert "t = 0.5" in r.reason                         # at the heel strike, not t = 0


def test_exudyn_impact_without_a_consistent_impulse_is_a_failure(monkeypatch):
    from exuwalker.exudyn import bodies
    p = load_model(NOMINAL)
    P = bodies.StepMap(p)
    monkeypatch.setattr(bodies, "plastic_impact", _raise_impact)
    r = P(p.x0, record=False)
    assert not r.ok and r.failure == "solver_failure" and "heel strike: no consistent" in r.reason
    assert "t = 0.54" in r.reason                        # the heel-strike time (0.5415 s)


def _raise_impact(*a, **k):
    from exuwalker.hybrid.impact import ImpactError
    raise ImpactError("no consistent heel-strike impulse (test)")
