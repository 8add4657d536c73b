"""The tangent Jacobian of the Exudyn step map (exuwalker.exudyn.tangent) against finite
differences of the same frozen map: the residual derivatives Exudyn leaves out, one step's
DP, and that taking the tangent leaves the step map unchanged."""
import numpy as np
import pytest

from exuwalker.analysis import shooting as gait
from exuwalker.exudyn.tangent import StepTangent
from exuwalker.walker.params import load_model
from exuwalker.study.process import step_map

from conftest import NOMINAL


#: the tangent is the five-body map's (auto runs the arc tree for these models)
BODIES = {"solver.formulation": "bodies"}


@pytest.fixture(scope="module")
def first_design():
    m = load_model(NOMINAL, **BODIES)
    P = step_map(m)
    g = gait.find_fixed_point(P, np.array(m.x0), stability=False, record=False, error_estimate=False)
    assert g.converged
    return P, g.fixed_point


def test_geometric_terms_match_differences_of_exudyns_residual(first_design):
    """d(M(q) a + C_q^T lambda - weight)/dq in closed form against central differences of
    Exudyn's own step residual, at several converged time steps of a walking step (a missing
    or wrongly signed term is O(0.1-10) here: the weight's moment alone was 0.18)."""
    P, x = first_design
    W = P.model
    W.tangent = tan = StepTangent(W, 8)
    errs, scale = [], []
    inner = tan.time_step

    def checked(t):
        if tan.steps % 150 == 7:
            sd, n = W.mbs.systemData, W.n_ode2
            q, a, lam = (np.array(f()) for f in (sd.GetODE2Coordinates, sd.GetODE2Coordinates_tt,
                                                    sd.GetAECoordinates))
            W.solver.ComputeJacobianODE2RHS(W.mbs, 1.0, 0.0, 1.0)
            K = np.array(W.solver.GetSystemJacobian())[:n, :n]
            fd = tan.residual_q_by_differences()
            errs.append(np.abs(fd - (tan._geometric(q, a, lam) - K)).max())
            scale.append(np.abs(fd + K).max())
        inner(t)
    tan.time_step = checked
    try:
        assert P(x, record=False).ok
    finally:
        W.tangent = None
    assert len(errs) >= 4
    assert max(errs) < 1e-4 and min(scale) > 1.0, (errs, scale)


def test_tangent_jacobian_matches_central_differences(first_design):
    """DP from one walking step and its linearization against the central-difference Jacobian
    of the same frozen map: the leading multiplier within 2e-4 (the map's own multiplier
    error estimates are ~1e-4; central differences at 3e-5..3e-6 agree to 1e-6 here, the
    tangent was measured 4e-5 off them) and every entry closer than the forward-difference
    Jacobian is (|J| ~ 90)."""
    P, x = first_design
    with P.frozen_at(x) as r0:
        r, DP, why = P.tangent_jacobian(x)
        assert DP is not None, why
        assert np.abs(r.x_end - r0.x_end).max() < 1e-9
        Jc = gait.jacobian(P, x, 1, eps=1e-5, central=True)
        Jf = gait.jacobian(P, x, 1, eps=1e-5, fx=r0.x_end)
    lt, lc = gait.multipliers(DP), gait.multipliers(Jc)
    assert abs(lt[0] - lc[0]) < 2e-4
    assert np.allclose(np.abs(lt[:3]), np.abs(lc[:3]), atol=2e-4)
    assert np.abs(DP - Jc).max() < 0.2 * np.abs(Jf - Jc).max()


def test_taking_the_tangent_leaves_the_step_map_unchanged(first_design):
    P, x = first_design
    with P.frozen_at(x):
        before = P(x, record=False).x_end
        P.tangent_jacobian(x)
        after = P(x, record=False).x_end
    assert np.array_equal(before, after)
    assert P.model.tangent is None


def test_gait_with_tangent_multipliers_matches_forward_differences(first_design):
    """find_fixed_point(stability="tangent"): the same gait as with forward differences and
    its leading multiplier within 2e-4 of theirs (both ~5e-5 from central differences)."""
    P, x = first_design
    kw = dict(stability_eps=1e-5, record=False, error_estimate=False)
    gf = gait.find_fixed_point(P, x, stability="forward", **kw)
    gt = gait.find_fixed_point(P, x, stability="tangent", **kw)
    assert gf.converged and gt.converged
    assert np.abs(gt.fixed_point - gf.fixed_point).max() < 1e-8
    assert abs(gt.max_multiplier - gf.max_multiplier) < 2e-4
    assert gt.stability == gf.stability == "stable"


def test_tangent_falls_back_to_forward_differences_on_other_maps(first_design):
    """A step map without a tangent (here the Exudyn map behind a plain function) gets
    forward differences."""
    P, x = first_design
    with P.frozen_at(x) as r0:
        def plain(z, record=False):
            return P(z, record=record)
        J = gait.tangent_jacobian(plain, x, 1, eps=1e-5, fx=r0.x_end)
        assert np.array_equal(J, gait.jacobian(plain, x, 1, eps=1e-5, fx=r0.x_end))


def test_paths_without_a_tangent_say_so_and_fall_back():
    """An arc-chain sole (its contact passes from arc to arc) and a fixed-step map (events
    located by trial steps): tangent_jacobian returns None with the reason, and
    gait.tangent_jacobian gives the forward-difference Jacobian instead."""
    from conftest import ROOT
    for model, kw in ((ROOT / "models" / "noncircular_sole.yaml", {}), (NOMINAL, {"step_size": 1e-3})):
        m = load_model(model, **BODIES)
        P = step_map(m) if not kw else type(step_map(m))(m, **kw)
        x = np.array(m.x0)
        with (P.frozen_at(x) if P.tolerance is not None else _no_freeze(P, x)) as r0:
            r, DP, why = P.tangent_jacobian(x)
            assert DP is None and why, model
            J = gait.tangent_jacobian(P, x, 1, eps=1e-5, fx=r0.x_end)
            assert np.array_equal(J, gait.jacobian(P, x, 1, eps=1e-5, fx=r0.x_end))


class _no_freeze:
    def __init__(self, P, x):
        self.r = P(x, record=False)

    def __enter__(self):
        return self.r

    def __exit__(self, *a):
        return False


def test_kernels_compile_where_no_cache_folder_is_writable():
    """The compiled kernels fall back to numba without its disk cache where it has no folder to
    write to (here: a function whose file numba cannot place, as in a read-only install with a
    read-only home), instead of failing at import."""
    from exuwalker.exudyn.tangent import _compiled
    scope = {}
    exec("def twice(x):\n    return 2.0 * x\n", scope)      # defined in '<string>': no cache locator
    assert _compiled(scope["twice"])(1.5) == 3.0
