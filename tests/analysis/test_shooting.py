"""The nominal gait (regression values measured with `exuwalker gait models/nominal_stop.yaml`)."""
import json
import math

import numpy as np
import pytest

from exuwalker.walker.params import load_model
from exuwalker.exudyn.bodies import StepMap
from exuwalker.hybrid.stepmap import walk
from exuwalker.analysis.shooting import find_fixed_point
from exuwalker.cli import main
from conftest import NOMINAL

# the independent reference formulation's fixed point and multipliers (exuwalker.reference,
# scipy DOP853 at rtol 1e-12, Newton to 1e-11, central differences with eps 1e-5; computed
# 2026-12-15 with benchmarks/accuracy.py): expected values from another formulation, which
# rolls the roll-over sole as its spline where Exudyn rolls the circle through its points
# (~1e-7 m apart)
X_STAR = np.array([0.1610596423833092, 2.7304263382329884e-05, -0.3972014892714774, 0.0007775973454585602,
                   -1.4688801194431444, 0.0, 0.01516242009466688, -2.8444562701297866])
MULT = [-0.79060, 0.34681, -0.14198]


@pytest.fixture(scope="module")
def nominal_gait():
    p = load_model(NOMINAL)
    P = StepMap(p)
    guess = X_STAR.copy()
    guess[4] *= 1.02                   # start off the orbit: Newton has to work
    return p, P, find_fixed_point(P, guess)


def test_nominal_gait_is_stable_and_periodic(nominal_gait):
    """The Exudyn gait against the reference formulation's, within the error it estimates for
    itself (x 3: the estimate must be honest; measured: actual/estimate 1.1 for the fixed
    point, 0.7 for the leading multiplier at the default tolerance)."""
    p, P, g = nominal_gait
    assert g.converged and g.residual < 1e-9
    err = g.error_estimate
    assert 0 < err["fixed_point"] < 1e-4 and 0 < err["multipliers"] < 1e-2
    assert np.max(np.abs(g.fixed_point - X_STAR)) < 3 * err["fixed_point"]
    lam = np.abs(g.multipliers)
    assert g.stable and g.stability == "stable" and lam[0] < 1
    assert abs(np.real(g.multipliers[0]) - MULT[0]) < 3 * err["multipliers"]
    assert np.allclose(np.sort(np.real(g.multipliers[:3])), np.sort(MULT), atol=5e-3)
    assert np.all(lam[3:] < 1e-4)                 # trivial multipliers of the impact constraints


def test_nominal_gait_metrics(nominal_gait):
    p, P, g = nominal_gait
    m = g.metrics
    assert m["period"] == pytest.approx(0.54146, abs=1e-4)
    assert m["step_length"] == pytest.approx(0.30428, abs=1e-4)
    # eq. (7): energy lost per step / (weight x distance) = sin|alpha| for a periodic gait
    assert m["cot_energy"] == pytest.approx(math.sin(abs(p.slope)), rel=1e-5)
    assert m["knee_strike_time"] < m["period"]                  # KS before HS
    assert m["min_clearance"] > 0                                # no scuffing
    kinds = [e.kind for e in g.step.events]
    assert kinds == ["knee_strike", "heel_strike"]
    hs = g.step.events[-1].info
    assert "cap2" in hs["caps_in_impulse"] and not hs["trailing_foot_stays"]


def test_off_orbit_initial_conditions_converge(nominal_gait):
    """Fig. 4: from 5 % off the orbit the walker converges (|lambda| = 0.79 per step)."""
    p, P, g = nominal_gait
    x = g.fixed_point.copy()
    x[4] *= 1.05
    w = walk(P, x, 10, record=False)
    assert w.outcome["ok"]
    d0 = np.linalg.norm(x - g.fixed_point)
    d10 = np.linalg.norm(w.steps[-1].x_end - g.fixed_point)
    assert d10 < 0.2 * d0


def test_gait_cli_json(capsys):
    assert main(["gait", str(NOMINAL), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("converged", "stable", "fixed_point", "multipliers", "period", "step_length", "speed", "cot",
              "slope_deg", "reason"):
        assert k in d
    assert d["converged"] and d["stable"] and d["slope_deg"] == pytest.approx(-2.6)
    assert len(d["fixed_point"]) == 8 and len(d["multipliers"][0]) == 2


def test_simulate_cli_json_and_out(tmp_path, capsys):
    assert main(["simulate", str(NOMINAL), "--steps", "3", "--json", "--out", str(tmp_path)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["steps"]) == 3 and d["outcome"]["ok"]
    assert [e["kind"] for e in d["steps"][0]["events"]] == ["knee_strike", "heel_strike"]
    z = np.load(tmp_path / "trajectory.npz")
    assert z["q"].shape[1] == 6 and z["t"][-1] == pytest.approx(3 * 0.5415, abs=2e-3)
    csv = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    assert csv.shape == (len(z["t"]), 20) and np.allclose(csv[:, 1:7], z["q"], atol=1e-8)
    assert not list(tmp_path.glob(".*tmp"))          # atomic writes leave no temporaries


def test_fast_path_gives_the_slow_paths_fixed_point():
    """The C++-only path (symbolic kneecaps, arc feet from Exudyn's own items) and the slow
    path (Python kneecaps, Python rolling-constraint user functions on the spline through the
    22 roll-over points) find the same gait. Measured: python vs symbolic kneecap identical
    (0.0); general vs arc foot 2.6e-6 — the cubic spline through 22 points of the circle puts
    the contact ~1e-7 m off the circle, amplified by the map's sensitivity; multipliers agree
    to 6e-5."""
    p = load_model(NOMINAL)
    fast = find_fixed_point(StepMap(p, kneecap="symbolic"), X_STAR, stability="forward", record=False)
    slow_p = p.replace(**{"solver.foot_constraint": "general"})
    slow = find_fixed_point(StepMap(slow_p, kneecap="python"), X_STAR, stability="forward", record=False)
    assert fast.converged and slow.converged
    assert np.abs(fast.fixed_point - slow.fixed_point).max() < 1e-5
    assert np.allclose(np.abs(fast.multipliers[:3]), np.abs(slow.multipliers[:3]), atol=5e-4)


def test_newton_that_stalls_on_the_maps_noise_floor():
    """A linear contraction towards x* = 0.3 with a deterministic 'noise' of up to 1.5e-7 per
    component, a pseudo-random function of x (the frozen error-controlled map's floor on some
    designs): Newton cannot get |P(x) - x| (8 components, ~3e-7) below tol = 1e-7. Without
    stall_tol it reports no gait; with stall_tol = 1e-6 it accepts the point, says so, and
    the point lies within the noise of x*."""
    from exuwalker.hybrid.results import StepResult

    def P(x, record=False):
        x = np.asarray(x, float)
        rng = np.random.default_rng(int.from_bytes(x.tobytes()[:8], "little") % 2 ** 32)
        noise = 1.5e-7 * rng.uniform(-1.0, 1.0, len(x))
        return StepResult(x_start=x, ok=True, x_end=0.3 + 0.5 * (x - 0.3) + noise, period=1.0, step_length=0.1,
                          speed=0.1)
    x0 = np.full(8, 0.31)
    J = 0.5 * np.eye(8)                 # the smooth part's Jacobian (differences would see the noise)
    strict = find_fixed_point(P, x0, tol=1e-7, stability=False, record=False, max_iter=15, jacobian0=J,
                              stall_tol=None)
    assert not strict.converged
    g = find_fixed_point(P, x0, tol=1e-7, stability=False, record=False, max_iter=15, jacobian0=J, stall_tol=1e-6)
    assert g.converged and "Newton stalled" in g.reason
    assert 1e-7 <= g.residual < 1e-6
    assert np.max(np.abs(g.fixed_point - 0.3)) < 2e-6


def _jumping_map(A, jump_at, jump=1e-4):
    """P(x) = A x + a jump of ``jump`` in every component where x[0] passes ``jump_at`` (a
    frozen step schedule's jump, seen ~1e-4 within a 1e-5 perturbation)."""
    from exuwalker.hybrid.results import StepResult

    def P(x, record=False):
        x = np.asarray(x, float)
        return StepResult(x_start=x, ok=True, x_end=A @ x + (jump if x[0] > jump_at else 0.0), period=1.0,
                          step_length=0.1, speed=0.1)
    return P


def test_a_jacobian_spoilt_by_a_jump_of_the_map_is_caught_and_differenced_again():
    """The leading multiplier of A is 1.2 (real). A jump 5e-6 beyond x[0] = 0.3 spoils the
    forward difference of column 0 at 1e-5 (|lambda| comes out far from 1.2); the check of
    the leading eigenpair along its eigenvector catches it and the difference at 1e-6 (which
    does not reach the jump) gives 1.2; with the jump within 1e-7 stability is unknown."""
    from exuwalker.analysis.jacobians import checked_jacobian, eigenpair_residual, jacobian, multipliers
    rng = np.random.default_rng(3)
    Q = np.linalg.qr(rng.normal(size=(8, 8)))[0]
    A = Q @ np.diag([1.2, 0.5, 0.4, 0.3, 0.2, 0.1, 0.05, 0.0]) @ Q.T
    x = np.full(8, 0.3)
    P = _jumping_map(A, 0.3 + 5e-6)
    fx = P(x).x_end
    J5 = jacobian(P, x, eps=1e-5, fx=fx)
    assert abs(abs(multipliers(J5)[0]) - 1.2) > 0.1                 # spoilt
    assert eigenpair_residual(P, x, 1, J5, fx, 1e-5) > 0.1
    J, note, unknown = checked_jacobian(P, x, 1, fx, 1e-5)
    assert J is not None and abs(abs(multipliers(J)[0]) - 1.2) < 1e-6 and "difference step 1e-06" in note
    assert eigenpair_residual(P, x, 1, J, fx, 1e-6) < 1e-6
    J, note, unknown = checked_jacobian(_jumping_map(A, 0.3 + 5e-8), x, 1, fx, 1e-5)
    assert J is None and unknown.startswith("stability unknown: the leading eigenpair is inconsistent")
    # a smooth map passes at once
    J, note, unknown = checked_jacobian(_jumping_map(A, 10.0), x, 1, fx, 1e-5)
    assert J is not None and note == "" and abs(abs(multipliers(J)[0]) - 1.2) < 1e-6


def _shoot_counting_jacobians(P, x0, jacobian0=None):
    """gait.shoot of P from x0 (no multipliers) and the finite-difference Jacobians it took."""
    from exuwalker.analysis import shooting as gait
    calls = []
    orig = gait.jacobian

    def counted(*a, **k):
        calls.append(1)
        return orig(*a, **k)
    gait.jacobian = counted
    try:
        g = gait.shoot(P, x0, gait.ShootingOptions(tol=1e-9, stability=False, record=False, error_estimate=False),
                       jacobian0=jacobian0)
    finally:
        gait.jacobian = orig
    return g, calls


def test_a_newton_that_stalls_again_after_a_fresh_jacobian_gives_up():
    """|P(x) - x| = 1 + x0^2 + 0.5 sin(5 x0) has no zero (its minimum is ~0.6): Newton
    from x0 = 3 stalls in a local minimum, recomputes the Jacobian, moves on and stalls again.
    A Jacobian that stopped giving descent is recomputed at most MAX_JACOBIAN_REFRESHES
    times (the old rule recomputed it 4 times here, 8 walking steps each on the walker),
    and the reason says so."""
    from exuwalker.analysis import shooting as gait
    from exuwalker.hybrid.results import StepResult

    def P(x, record=False):
        x = np.asarray(x, float)
        return StepResult(x_start=x, ok=True, x_end=x + np.array([1 + x[0] ** 2 + 0.5 * np.sin(5 * x[0]), -0.5 * x[1]]),
                          period=1.0, step_length=0.1, speed=0.1)
    g, calls = _shoot_counting_jacobians(P, np.array([3.0, 0.2]))
    assert not g.converged and g.reason.startswith("Newton step failed")
    assert gait.MAX_JACOBIAN_REFRESHES == 1
    assert len(calls) == 1 + gait.MAX_JACOBIAN_REFRESHES            # the first one and one refresh
    assert "recomputed 1x already" in g.reason


def test_a_predictor_solve_stops_after_stage_one_and_leads_to_the_same_gait(nominal_gait):
    """A continuation substep's guess (predictor=True): Newton on the schedule chosen at its
    start only, to 100 tol, in fewer walking steps than a full solve without multipliers;
    the full solve from it finds the gait of the fixed point above (the reference
    formulation's to within the map's own error, test above)."""
    p, P, g = nominal_gait
    guess = X_STAR.copy()
    guess[4] *= 1.01
    count = {"n": 0}
    inner = P.__call__

    class Counted:
        def __init__(self):
            self.frozen_at = P.frozen_at

        def __call__(self, x, record=True):
            count["n"] += 1
            return inner(x, record=record)
    Pc = Counted()
    pred = find_fixed_point(Pc, guess, tol=1e-9, stability=False, predictor=True, record=False,
                            error_estimate=False)
    n_pred, count["n"] = count["n"], 0
    full = find_fixed_point(Pc, guess, tol=1e-9, stability=False, record=False, error_estimate=False)
    n_full = count["n"]
    assert pred.converged and pred.residual < 1e-7 and pred.multipliers is None
    assert n_pred < n_full, (n_pred, n_full)
    again = find_fixed_point(P, pred.fixed_point, tol=1e-9, jacobian0=pred.jacobian, stability=False,
                             record=False, error_estimate=False)
    assert again.converged and np.max(np.abs(again.fixed_point - g.fixed_point)) < 1e-7
    with pytest.raises(ValueError, match="predictor"):
        find_fixed_point(P, guess, stability="forward", predictor=True)


def test_a_newton_whose_trial_steps_fail_gives_up_without_a_fresh_jacobian():
    """A map that fails (a step-map failure rule: here "scuffing") beyond x0 = 0.5 and has its
    fixed point beyond it (P(x) = x + 1 - x0): every damped trial step of the first Newton
    direction fails. A fresh Jacobian would not move the fixed point back inside: the solve
    gives up at once, with the failure as its reason, and no Jacobian is recomputed (on the
    walker none of 131 such refreshes led to a gait: gait.MAX_JACOBIAN_REFRESHES); one whose
    trial steps succeed without descent still gets its refresh (the test above)."""
    from exuwalker.hybrid.results import StepResult

    def P(x, record=False):
        x = np.asarray(x, float)
        if x[0] > 0.5:
            return StepResult(x_start=x, ok=False, failure="scuffing", reason="swing foot touched the ground")
        return StepResult(x_start=x, ok=True, x_end=x + np.array([1.0 - x[0], -0.5 * x[1]]),
                          period=1.0, step_length=0.1, speed=0.1)
    g, calls = _shoot_counting_jacobians(P, np.array([0.0, 0.2]), jacobian0=np.array([[0.0, 0.0], [0.0, 0.5]]))
    assert not g.converged and g.reason.startswith("Newton step failed (scuffing")
    assert calls == [] and "recomputed" not in g.reason
