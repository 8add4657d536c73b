"""The independent MuJoCo model (exuwalker.engines.mujoco_walker, optional extra 'validation').

Expected values come from independent sources: the reference formulation's mass matrix and
forces (its own Lagrangian), eq. (2) evaluated by hand, rolling kinematics from MuJoCo's own
body velocities, and the convergence table of docs/validation.md for the walking case.
"""
import subprocess
import sys

import numpy as np
import pytest

from exuwalker.engines.mujoco_walker import MujocoWalker, compare_with_engine
from exuwalker.walker.params import model_from_dict
from exuwalker.reference import ReferenceWalker

#: the nominal walker of 2026-12 with eq. (2) caps passing no impulse (cap_in_impact: free), and
#: its free-cap fixed point x* from the reference formulation (max|lambda| 0.813); kept here so
#: that the test does not depend on the shipped nominal, which is being redesigned
FREE_CAP_MODEL = {
    "name": "nominal-free-caps", "gravity": 9.8, "slope_deg": -2.6,
    "hip": {"mass": 1.875, "inertia": 0.001},
    "thigh": {"mass": 1.875, "inertia": 0.011816, "length": 0.275, "com": 0.17875},
    "shank": {"mass": 0.1875, "inertia": 0.001182, "length": 0.275, "com": 0.06875, "com_offset": 0.0},
    "knee": {"stiffness": 2000.0, "damping": 4.5, "psi0_deg": 0.0, "locked": False, "cap_in_impact": "free"},
    "foot": {"type": "rollover"}, "contact": {"scuffing": "fail"},
}
X_STAR = np.array([0.15255489844238787, 2.6706293661769226e-05, -0.3886916739024953, 0.0007737923777723893,
                   -3.5301133327614322, 3.747421503380283, -0.5650115034629158, -1.9774152527464672])


@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def p(mujoco):
    return model_from_dict(dict(FREE_CAP_MODEL))


def test_exuwalker_imports_without_mujoco():
    """The engine is an optional extra: the package and the CLI import without it, and the
    CLI says how to install it."""
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "import exuwalker.cli, exuwalker.validation\n"
            "from exuwalker.engines.mujoco_walker import mujoco_available\n"
            "assert not mujoco_available()\n"
            "sys.exit(exuwalker.cli.main(['validate', 'models/nominal_stop.yaml', '--against', 'mujoco']))\n")
    from pathlib import Path
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[2])
    assert r.returncode == 2, r.stderr
    assert "pip install -e '.[validation]'" in r.stderr


def test_mass_matrix_and_forces_match_the_reference_lagrangian(p, mujoco):
    """MuJoCo's M(q) and bias forces (gravity, Coriolis) equal the reference formulation's own
    Lagrangian in the same coordinates (hip in the ground frame, theta - alpha, psi)."""
    W = MujocoWalker(p, stiffness=1e6)
    R = ReferenceWalker(p)
    q = np.array([0.1, 0.9, 0.2, -0.3, -0.25, -0.6])          # feet off the ground (h_y = 0.9 m)
    qd = np.array([0.3, -0.2, 1.0, 2.0, -1.5, 0.7])
    W.data.qpos[:] = q - np.array([0, 0, p.slope, 0, p.slope, 0])
    W.data.qvel[:] = qd
    W.data.ctrl[:] = 0.0
    mujoco.mj_forward(W.model, W.data)
    assert W.data.ncon == 0
    M = np.zeros((6, 6))
    mujoco.mj_fullM(W.model, W.data, M)
    np.testing.assert_allclose(M, R.mass_matrix(q), atol=1e-12)
    h, Q = R._bias_and_forces(q, qd, (False, False))
    np.testing.assert_allclose(W.data.qfrc_bias, h - Q, atol=1e-10)


def test_kneecap_actuator_is_eq2(p, mujoco):
    """The cap actuator applies -(k (psi - psi0) + c psi_dot) on the engaged branch, 0 free."""
    W = MujocoWalker(p, stiffness=1e6)
    qpos = np.array([0.0, 0.9, 0.1, 0.01, -0.1, -0.02])
    W.set_state(qpos, np.array([0, 0, 0, 0.5, 0, 0.3]))
    assert W.engaged == [True, False]
    tau = W.data.qfrc_actuator
    assert tau[3] == pytest.approx(-(p.k * 0.01 + p.c * 0.5), rel=1e-12)
    assert tau[5] == 0.0


def test_start_state_rolls_without_slip(p, mujoco):
    """section_to_state puts foot 1 on the ground (sunk by the static sink) with its contact
    point at rest, checked with MuJoCo's own body velocities."""
    W = MujocoWalker(p, stiffness=1e6)
    qpos, qvel = W.section_to_state(X_STAR)
    W.set_state(qpos, qvel)
    g = W.foot_geom[0]
    centre = W.data.geom_xpos[g]
    assert centre[2] == pytest.approx(W.r - W.static_sink(), abs=1e-12)
    v6 = np.zeros(6)
    mujoco.mj_objectVelocity(W.model, W.data, mujoco.mjtObj.mjOBJ_GEOM, g, v6, 0)   # world frame
    w, v = v6[:3], v6[3:]
    v_contact = v + np.cross(w, np.array([0.0, 0.0, -W.r]))
    np.testing.assert_allclose(v_contact, 0.0, atol=1e-12)


def test_two_steps_agree_with_the_rigid_model(p):
    """Two steps at K = 1e7 N/m, zeta = 10, mu = 3 from x* with theta1_dot +0.1 %. Bounds from
    the convergence table (docs/validation.md, 2 steps at 1e7: theta1 0.025 deg, psi1 0.26 deg,
    heel strikes 9e-5 s apart) with a margin of about 1.5: the compliant impact is not the rigid
    one (it takes 0.3 ms at 1e7 N/m), so the bound cannot be tight at this stiffness."""
    x0 = X_STAR.copy()
    x0[4] *= 1.001
    rep = compare_with_engine(p, x0, 2, stiffness=1e7, friction=3.0)
    rep.pop("_runs")
    assert rep["engine"]["outcome"]["ok"] and rep["engine"]["steps"] == 2
    assert rep["reference"]["outcome"]["ok"]
    m = rep["max_abs_diff"]
    assert m["theta1"] < 0.04 and m["theta2"] < 0.1
    assert m["psi1"] < 0.4 and m["psi2"] < 0.2
    assert rep["max_event_time_diff_s"] < 1.5e-4
    assert rep["engine"]["contact"]["outside_sole_samples"] == 0
    assert max(rep["engine"]["contact"]["slip_distance"]) < 2e-4          # m
