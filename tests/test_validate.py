"""Exudyn model vs the independent reference formulation (paper Sec. III, Fig. 6)."""
import json

import numpy as np
import pytest

from exuwalker.walker.params import load_model, model_from_dict
from exuwalker.hybrid.results import hermite_resample
from exuwalker.validation import validate_model
from exuwalker.cli import main
from conftest import NOMINAL


def test_hermite_resample_is_exact_for_cubics():
    t = np.linspace(0, 1, 6)
    q = np.column_stack([t ** 3 - t, 2 * t])
    qd = np.column_stack([3 * t ** 2 - 1, 2 + 0 * t])
    tt = np.linspace(0, 1, 37)
    assert np.allclose(hermite_resample(t, q, qd, tt), np.column_stack([tt ** 3 - tt, 2 * tt]), atol=1e-14)


def test_nominal_one_step_agrees():
    """One step from 5 % off the orbit: h = 1 ms generalized-alpha vs DOP853 (rtol 1e-10).
    Measured 2026-12-13: max angle difference 0.0047 deg (in the fast knee swing), section
    state 8.6e-6, event times 2.4e-6 s; the error is the second-order generalized-alpha error
    at h = 1 ms. Bounds: about twice that, far below a modelling error (a wrong cap or impact
    term gives > 0.1 deg)."""
    p = load_model(NOMINAL)
    rep = validate_model(p, n_steps=1)
    assert rep["exudyn"]["steps"] == rep["reference"]["steps"] == 1
    assert rep["max_angle_diff_deg"] < 0.01
    assert rep["section_state_diff_max"][0] < 5e-5
    assert rep["max_event_time_diff_s"] < 1e-5


def compass_gait():
    """Locked knees, point feet, Goswami's compass gait (hip 10 kg, legs 5 kg at mid-leg)."""
    return model_from_dict({
        "name": "compass", "gravity": 9.81, "slope_deg": -3.0,
        "hip": {"mass": 10.0, "inertia": 0.0},
        "thigh": {"mass": 4.0, "inertia": 0.01, "length": 0.5, "com": 0.45},
        "shank": {"mass": 1.0, "inertia": 0.005, "length": 0.5, "com": 0.1},
        "knee": {"stiffness": 0.0, "damping": 0.0, "locked": True},
        "foot": {"type": "point"}, "contact": {"scuffing": "ignore"},
        "initial_state": {"theta1_deg": 13.0, "psi1_deg": 0.0, "theta2_deg": -19.0, "psi2_deg": 0.0,
                          "theta1_dot": -1.1, "psi1_dot": 0.0, "theta2_dot": -0.2, "psi2_dot": 0.0},
        "solver": {"hs_min_distance": 0.05}})


def test_compass_gait_one_step_agrees():
    """Measured: 0.0016 deg over 5 steps, section states 4e-6, event times 3.4e-6 s."""
    rep = validate_model(compass_gait(), n_steps=1, perturb=0.0)
    assert rep["exudyn"]["steps"] == rep["reference"]["steps"] == 1, rep
    assert rep["max_angle_diff_deg"] < 0.005
    assert rep["section_state_diff_max"][0] < 1e-4
    assert rep["max_event_time_diff_s"] < 1e-5


def test_validate_cli_writes_overlay(tmp_path, capsys):
    assert main(["validate", str(NOMINAL), "--steps", "2", "--json", "--out", str(tmp_path)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["max_angle_diff_deg"] < 0.01 and len(d["event_time_diff_s"]) == 2
    assert (tmp_path / "fig6_validation.png").stat().st_size > 10000
    assert (tmp_path / "validation.json").exists()


def test_double_stance_and_toe_off_agree_with_reference():
    """c = 0, a state with the trailing foot on the ground and moving down (from the reference
    tests): both start in double stance, locate toe off where the trailing foot's normal force
    reaches zero, and keep that foot on the ground until then. Measured: toe off at 0.0589627 s
    (Exudyn) vs 0.0589688 s (reference); Exudyn's trailing-foot gap in double stance < 1e-12 m.
    Energy (c = 0): index-3 generalized-alpha leaves the velocities slightly inconsistent
    with the constraints right after the restart: +2.2e-3 J (1e-4 relative) in the first fine
    steps, damped out to 1e-5 J by toe off (measured)."""
    from walker_states import _double_stance_start, _model
    from exuwalker.reference import ReferenceWalker
    from exuwalker.exudyn.bodies import StepMap
    p = _model(load_model(NOMINAL), **{"knee.damping": 0.0})
    w = ReferenceWalker(p)
    x = _double_stance_start(w, 0.15, -0.5)
    b = w.step(x, record=True)
    a = StepMap(p)(x, record=True)
    assert b.info["double_stance_start"]
    t_a, t_b = a.event_time("toe_off", 2), b.event_time("toe_off", 2)
    assert t_a == pytest.approx(t_b, abs=2e-5)
    tr = a.trajectory
    ds = tr.t <= t_a
    assert ds.sum() > 20 and tr.force[1, 3] > 1.0            # trailing foot loaded at the start
    # the start state was built on the reference's spline through the CSV points, 2e-9 m off
    # the circle the Exudyn model uses for them; from the first step on the constraint holds
    assert np.abs(tr.gap[ds & (tr.t > 0), 1]).max() < 1e-9
    assert np.abs(tr.gap[0, 1]) < 1e-8
    assert abs(tr.force[ds][-1, 3]) < 0.05 * tr.force[1, 3]  # unloaded at toe off
    assert np.abs(tr.energy[ds] - tr.energy[0]).max() < 5e-3
    assert abs(tr.energy[ds][-1] - tr.energy[0]) < 1e-4
