"""Model-file validation: one clear line naming the field, through the library and the CLI."""
import subprocess
import sys

import numpy as np
import pytest
import yaml

from exuwalker.walker.params import ModelError, load_model, model_from_dict
from exuwalker.cli import main
from conftest import NOMINAL


def test_nominal_loads_in_si_units():
    p = load_model(NOMINAL)
    assert p.M == 1.875 and p.L_a == 0.275
    assert p.slope == pytest.approx(np.radians(-2.6))
    assert p.x0.shape == (8,)
    assert p.replace(**{"thigh.inertia": 0.02}).I_a == 0.02
    assert p.replace(I_a=0.03).get("thigh.inertia") == 0.03


@pytest.mark.parametrize("path, value, message", [
    (("thigh", "mass"), -1, "thigh.mass must be > 0 kg, got -1"),
    (("shank", "length"), 0, "shank.length must be >= 0.0001 m, got 0"),
    (("thigh", "inertia"), -0.1, "thigh.inertia must be >= 0 kg m^2, got -0.1"),
    (("hip", "mass"), "heavy", "hip.mass must be a number, got 'heavy'"),
    (("knee", "locked"), "perhaps", "knee.locked must be true or false"),
    (("hip", "colour"), "red", "hip.colour unknown key"),
    (("contact", "scuffing"), "maybe", "contact.scuffing must be one of"),
])
def test_bad_values_name_the_field(nominal_dict, path, value, message):
    nominal_dict[path[0]][path[1]] = value
    with pytest.raises(ModelError) as e:
        model_from_dict(nominal_dict)
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_unknown_top_level_key(nominal_dict):
    nominal_dict["wheels"] = 4
    with pytest.raises(ModelError, match="wheels unknown key"):
        model_from_dict(nominal_dict)


def test_missing_section(nominal_dict):
    del nominal_dict["thigh"]
    with pytest.raises(ModelError, match="thigh is required"):
        model_from_dict(nominal_dict)


def test_nonconvex_and_too_few_foot_points(nominal_dict):
    nominal_dict["foot"] = {"type": "points", "points": [[-0.05, -0.27], [0, -0.275], [0.05, -0.27]]}
    with pytest.raises(ModelError, match="at least 5 points, got 3"):
        model_from_dict(nominal_dict)
    nominal_dict["foot"]["points"] = [[-0.06, -0.26], [-0.03, -0.274], [0.0, -0.26], [0.03, -0.274], [0.06, -0.26]]
    with pytest.raises(ModelError, match="not convex at point"):
        model_from_dict(nominal_dict)


def test_initial_state_below_ground(nominal_dict):
    nominal_dict["initial_state"]["psi2_deg"] = 10.0      # hyperextended trailing knee: foot in the ground
    with pytest.raises(ModelError, match="initial_state: swing foot .* below the ground"):
        model_from_dict(nominal_dict)


def test_cli_bad_input_one_line_no_traceback(tmp_path, nominal_dict):
    nominal_dict["thigh"]["mass"] = -1
    f = tmp_path / "x.yaml"
    f.write_text(yaml.safe_dump(nominal_dict))
    r = subprocess.run([sys.executable, "-m", "exuwalker.cli", "simulate", str(f), "--steps", "1"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip() == f"exuwalker: {f}: thigh.mass must be > 0 kg, got -1"
    assert "Traceback" not in r.stderr


def test_cli_invalid_yaml_and_missing_file(tmp_path, capsys):
    f = tmp_path / "broken.yaml"
    f.write_text("hip: {mass: 1\nthigh: [")
    assert main(["gait", str(f)]) == 2
    assert main(["gait", str(tmp_path / "none.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "invalid YAML" in err[0] and "no such file" in err[1]


# ----------------------------------------------------------------------------- the safe YAML loader
from exuwalker.walker.params import MAX_YAML_BYTES, load_yaml_text, read_yaml


def test_yaml_12_floats_are_numbers_and_quoted_numbers_stay_strings():
    d = load_yaml_text("a: 1e3\nb: 2.5e-4\nc: 1E+9\nd: '1e3'\ne: 7", "x.yaml")
    assert d == {"a": 1000.0, "b": 2.5e-4, "c": 1e9, "d": "1e3", "e": 7}


@pytest.mark.parametrize("text, message", [
    ("a: &x 1\nb: *x", "x.yaml: line 2: YAML aliases are not allowed, got *x"),
    ("hip: {mass: 1, inertia: 0}\nthigh:\n  mass: 1\n  mass: 2\n", "x.yaml: line 4: duplicate key thigh.mass (first on line 3)"),
    ("a: !!python/object/apply:os.system [ls]", "x.yaml: line 1 invalid YAML"),
    ("[" * 3000, "x.yaml: invalid YAML"),
])
def test_yaml_loader_refuses(text, message):
    with pytest.raises(ModelError) as e:
        load_yaml_text(text, "x.yaml")
    assert str(e.value).startswith(message) and "\n" not in str(e.value)


def test_alias_bomb_is_refused_at_once(tmp_path):
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, 9):
        lines.append(f"{chr(97 + i)}: &{chr(97 + i)} [" + ",".join([f"*{chr(96 + i)}"] * 9) + "]")
    f = tmp_path / "bomb.yaml"
    f.write_text("\n".join(lines))
    with pytest.raises(ModelError, match="line 2: YAML aliases are not allowed, got \\*a"):
        read_yaml(f)


def test_non_utf8_and_huge_files(tmp_path):
    f = tmp_path / "latin1.yaml"
    f.write_bytes("name: Gei\u00dfler\n".encode("latin-1"))
    with pytest.raises(ModelError, match=r"latin1.yaml: not UTF-8 text \(byte 0xdf at offset 9, line 1\)"):
        read_yaml(f)
    g = tmp_path / "big.yaml"
    g.write_text("#" * (MAX_YAML_BYTES + 1))
    with pytest.raises(ModelError, match="file too large"):
        read_yaml(g)
    h = tmp_path / "bom.yaml"
    h.write_bytes(b"\xef\xbb\xbfa: 1\n")
    assert read_yaml(h) == {"a": 1}


@pytest.mark.parametrize("path, value, message", [
    (("shank", "com_offset"), float("nan"), "shank.com_offset must be a finite number, got nan"),
    (("thigh", "inertia"), float("inf"), "thigh.inertia must be a finite number, got inf"),
    (("hip", "mass"), True, "hip.mass must be a number, got True"),
    (("hip", "mass"), "1.5", "hip.mass must be a number (unquoted), got '1.5'"),
    (("knee", "stiffness"), 1e10, "knee.stiffness must be <= 1e+09 N m/rad, got 10000000000.0"),
    (("thigh", "inertia"), 0.5, "thigh.inertia must be <= thigh.mass * thigh.length^2 (0.141797 kg m^2), got 0.5"),
    (("knee", "locked"), 1, "knee.locked must be true or false, got 1"),
])
def test_non_finite_absurd_and_non_numbers(nominal_dict, path, value, message):
    nominal_dict[path[0]][path[1]] = value
    with pytest.raises(ModelError) as e:
        model_from_dict(nominal_dict)
    assert str(e.value) == message


def test_ints_are_floats_and_numpy_floats_pass(nominal_dict):
    nominal_dict["knee"]["stiffness"] = 2000
    p = model_from_dict(nominal_dict)
    assert p.k == 2000.0 and isinstance(p.k, float)
    assert p.replace(**{"knee.stiffness": np.float64(1500.0)}).k == 1500.0


@pytest.mark.parametrize("changes, message", [
    ({}, "solver.formulation: tree needs point feet (foot.type: point), got foot.type rollover"),
    ({"foot": {"type": "point"}}, "solver.formulation: tree needs locked knees (knee.locked: true)"),
])
def test_tree_formulation_needs_point_feet_and_locked_knees(nominal_dict, changes, message):
    """An explicit ``formulation: tree`` that the model cannot have is an input error at load
    time (it was a ValueError traceback when the step map was built, and a failed task in a
    study)."""
    nominal_dict.setdefault("solver", {})["formulation"] = "tree"
    nominal_dict.update(changes)
    with pytest.raises(ModelError) as e:
        model_from_dict(nominal_dict)
    assert message in str(e.value) and "\n" not in str(e.value)
    nominal_dict["knee"]["locked"] = True
    if changes:
        model_from_dict(nominal_dict)          # point feet, locked knees: valid
