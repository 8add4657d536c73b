"""Cross-field rules of a model file (exuwalker.walker.checks), as properties over random
geometries (seeded numpy): a model loads iff it satisfies the valid region of docs/model.md,
computed here in closed form for point and arc feet (independently of the foot module); a
refused model gets one line naming a violated field and its value."""
import copy
import math

import numpy as np
import pytest

from exuwalker.walker.params import ModelError, model_from_dict

BASE = {
    "name": "random", "gravity": 9.81, "slope_deg": 0.0,
    "hip": {"mass": 2.0, "inertia": 0.0},
    "thigh": {"mass": 1.0, "inertia": 0.0, "length": 0.3, "com": 0.1},
    "shank": {"mass": 0.5, "inertia": 0.0, "length": 0.3, "com": 0.1, "com_offset": 0.0},
    "knee": {"stiffness": 500.0, "damping": 2.0},
    "foot": {"type": "point"},
    "contact": {"scuffing": "ignore"},
}


def _random_geometry(rng):
    """A well-typed model (every value within its own bounds) with a random foot and COM."""
    d = copy.deepcopy(BASE)
    La, Lb = rng.uniform(0.05, 1.0, 2)
    d["thigh"].update(length=float(La), com=float(rng.uniform(0, 1.3) * La))
    d["shank"].update(length=float(Lb), com=float(rng.uniform(0, 1.3) * Lb),
                      com_offset=float(rng.uniform(-1.5, 1.5) * Lb))
    if rng.random() < 0.5:
        d["foot"] = {"type": "point", "position": [float(rng.uniform(-1, 1) * Lb),
                                                   float(-Lb + rng.uniform(-1.5, 1.5) * Lb)]}
    else:
        r = float(rng.uniform(0.01, 1.0) * Lb)
        d["foot"] = {"type": "arc", "radius": r,
                     "center": [float(rng.uniform(-0.8, 0.8) * Lb), float(-Lb + r + rng.uniform(-1.5, 1.5) * Lb)],
                     "heel_deg": -60.0, "toe_deg": 60.0}
    return d


def _violations(d):
    """The fields that break the valid region (docs/model.md), in closed form."""
    bad = set()
    Lb = d["shank"]["length"]
    for seg in ("thigh", "shank"):
        if d[seg]["com"] > d[seg]["length"]:
            bad.add(f"{seg}.com")
    f = d["foot"]
    if f["type"] == "point":
        px, py = f["position"]
        xs = [px]
        field = "foot.position"
    else:                                     # below an upright shank: straight below the centre
        (cx, cy), r = f["center"], f["radius"]
        px, py = cx, cy - r
        xs = [cx + r * math.sin(math.radians(a)) for a in np.linspace(-60, 60, 241)]
        field = "foot.center"
    if not py < 0 or math.hypot(px, py + Lb) > Lb:
        bad.add(field)
    lo, hi = min(-Lb / 2, min(xs)), max(Lb / 2, max(xs))
    if not lo - 1e-9 <= d["shank"]["com_offset"] <= hi + 1e-9:
        bad.add("shank.com_offset")
    return bad


def _near_edge(d):
    """Within 1e-6 of a bound of the sole rules (the arc outline is sampled): skipped."""
    Lb = d["shank"]["length"]
    f = d["foot"]
    if f["type"] == "point":
        px, py = f["position"]
    else:
        px, py = f["center"][0], f["center"][1] - f["radius"]
    return abs(math.hypot(px, py + Lb) - Lb) < 1e-6 or abs(py) < 1e-6


def test_random_geometries_load_iff_inside_the_valid_region():
    rng = np.random.default_rng(20261224)
    n_ok = n_bad = 0
    for _ in range(400):
        d = _random_geometry(rng)
        if _near_edge(d):
            continue
        bad = _violations(d)
        try:
            model_from_dict(d)
        except ModelError as err:
            msg = str(err)
            assert bad, f"refused a model inside the valid region: {msg}\n{d}"
            assert "\n" not in msg
            assert any(msg.startswith(b) for b in bad), (msg, bad)
            n_bad += 1
        else:
            assert not bad, f"accepted a model outside the valid region ({bad}): {d}"
            n_ok += 1
    assert n_ok > 40 and n_bad > 40           # both sides of every rule were sampled


def _point_foot_pose(La, Lb, th1, ps1, th2, ps2):
    """Heights [m] of the hip, knee 1, knee 2 and foot 2 of a walker with point feet at the
    shank ends on level ground, stance foot 1 on the ground (closed form)."""
    knee1 = Lb * math.cos(th1 + ps1)
    hip = knee1 + La * math.cos(th1)
    knee2 = hip - La * math.cos(th2)
    foot2 = knee2 - Lb * math.cos(th2 + ps2)
    return hip, knee1, knee2, foot2


def test_random_initial_states_refused_iff_the_walker_cannot_start():
    """The hip and both knees above the ground, the hip above fall_height x L, the swing foot
    not in the ground (0.1 mm tolerance), the knees not through their caps: else one line
    starting with initial_state."""
    rng = np.random.default_rng(37)
    d0 = copy.deepcopy(BASE)
    La = Lb = 0.3
    n_ok = n_bad = 0
    for _ in range(300):
        a = rng.uniform(-180, 180, 4) * rng.choice([0.1, 0.5, 1.0])
        st = dict(zip(("theta1_deg", "psi1_deg", "theta2_deg", "psi2_deg"), map(float, a)))
        st.update(theta1_dot=0.0, psi1_dot=0.0, theta2_dot=0.0, psi2_dot=0.0)
        d = dict(d0, initial_state=st)
        hip, k1, k2, f2 = _point_foot_pose(La, Lb, *np.radians(a))
        # a free knee at most max(5 deg, W / k) beyond its cap (psi0 = 0): W = 5 kg g L, k = 500
        cap = max(math.radians(5.0), 5.0 * 9.81 * (La + Lb) / 500.0)
        psi = np.radians(a[[1, 3]])
        margins = (hip, k1, k2, hip - 0.5 * (La + Lb), f2 + 1e-4, cap - psi[0], cap - psi[1])
        if min(abs(m) for m in margins) < 1e-9:
            continue
        ok = min(margins) > 0
        try:
            model_from_dict(d)
        except ModelError as err:
            assert not ok, f"refused a startable state: {err}"
            assert str(err).startswith("initial_state") and "\n" not in str(err)
            n_bad += 1
        else:
            assert ok, f"accepted a state that cannot start: hip {hip}, knees {k1}, {k2}, foot {f2}"
            n_ok += 1
    assert n_ok > 20 and n_bad > 20


@pytest.mark.parametrize("change, field", [
    ({"shank": {"com_offset": 0.6}}, "shank.com_offset"),              # the issue's example
    ({"foot": {"type": "point", "position": [0.0, -0.8]}}, "foot.position"),
    ({"foot": {"type": "arc", "radius": 0.1, "center": [0.0, -0.7]}}, "foot.center"),
    ({"foot": {"type": "point", "position": [0.0, 0.05]}}, "foot.position"),   # above the knee
])
def test_the_issue_examples_are_refused_naming_the_field(nominal_dict, change, field):
    for k, v in change.items():
        if k == "foot":
            nominal_dict[k] = v
        else:
            nominal_dict[k].update(v)
    with pytest.raises(ModelError) as e:
        model_from_dict(nominal_dict)
    assert str(e.value).startswith(field) and "\n" not in str(e.value)


def test_hip_under_the_ground_is_refused(nominal_dict):
    nominal_dict["initial_state"].update(theta1_deg=120.0, theta2_deg=120.0, psi2_deg=0.0)
    with pytest.raises(ModelError, match=r"^initial_state.theta1_deg 120 .* hip .* below the ground"):
        model_from_dict(nominal_dict)


@pytest.mark.parametrize("key, value", [("step_size", 1e-8), ("restart_step_size", 1e-12),
                                        ("tree_tolerance", 1e-16), ("tolerance", 1e-16)])
def test_too_fine_solver_settings_are_refused_with_their_range(nominal_dict, key, value):
    """Settings where a more accurate value stops working (measured, docs/model.md) are refused
    with the valid range instead of changing the verdict."""
    nominal_dict.setdefault("solver", {})[key] = value
    with pytest.raises(ModelError) as e:
        model_from_dict(nominal_dict)
    assert str(e.value).startswith(f"solver.{key} must be >=") and "valid" in str(e.value)


def test_an_arc_sole_must_hold_the_point_below_the_shank(nominal_dict):
    nominal_dict["foot"] = {"type": "arc", "radius": 0.1, "center": [0.0, -0.2], "heel_deg": 10, "toe_deg": 60}
    with pytest.raises(ModelError, match=r"^foot.heel_deg must be <= 0 <= foot.toe_deg"):
        model_from_dict(nominal_dict)


@pytest.mark.parametrize("stiffness, psi0, ok", [(750.0, -90.0, False), (750.0, -4.0, True), (750.0, -6.0, False),
                                                 (5.0, -40.0, True)])
def test_a_knee_through_its_cap_is_refused(nominal_dict, stiffness, psi0, ok):
    """psi0 = -90 deg under a straight knee (the issue's kind): the cap would hold 90 deg of
    compression; a soft cap (5 N m/rad: the weight's torque W / k = 64 deg) may be pressed in."""
    nominal_dict["knee"].update(stiffness=stiffness, psi0_deg=psi0)
    nominal_dict["initial_state"].update(psi1_deg=0.0, psi2_deg=0.0)
    if ok:
        model_from_dict(nominal_dict)
    else:
        with pytest.raises(ModelError, match=r"^initial_state.psi1_deg 0 is .* deg beyond the kneecap"):
            model_from_dict(nominal_dict)
