"""Bad input through the CLI, table-driven: every case must end with exit status 2 and exactly
one line on stderr that names the field and the bad value, with no traceback, before any work.

Model-file cases are mutations of the shipped nominal model written to tmp_path (as a dict
dumped by PyYAML, or as text for what a dict cannot express: duplicate keys, aliases, bytes);
argument cases run on the nominal model. Run in-process through ``exuwalker.cli.main``.

``python tests/test_cli_bad_input.py`` classifies every case for the code on ``sys.path``
(clear / unclear / traceback / wrongly accepted), e.g. against an older checkout with
``PYTHONPATH=/path/to/old/checkout python tests/test_cli_bad_input.py``.
"""
from __future__ import annotations

import contextlib
import copy
import io
import os
import subprocess
import sys
import traceback
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
NOMINAL = ROOT / "models" / "nominal_stop.yaml"
NOMINAL_TEXT = NOMINAL.read_text(encoding="utf-8")
NAN, INF = float("nan"), float("inf")


# ----------------------------------------------------------------------------- case builders
def setv(dotted, value):
    """Model mutation: set a dotted key of the nominal model to ``value`` (a Python object)."""
    def mutate(d):
        node = d
        *parents, last = dotted.split(".")
        for p in parents:
            node = node[p]
        node[last] = value
        return yaml.safe_dump(d, sort_keys=False)
    return mutate


def text(fn, files=None):
    """Model mutation on the file text (``fn(text) -> str or bytes``); ``files``: name -> bytes
    written next to the model (foot CSV files)."""
    def mutate(t):
        return fn(t)
    mutate.is_text = True
    mutate.files = files or {}
    return mutate


CSV_FOOT = lambda t: t.replace("foot:  {type: rollover}", "foot:  {type: points, file: foot.csv}")  # noqa: E731


ALIAS_BOMB = ("".join(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n" for i in range(1, 5)))

MODEL_CASES = [
    # (id, mutation, substrings the one line must contain: the field and the value)
    ("com_offset_nan", setv("shank.com_offset", NAN), ["shank.com_offset", "nan"]),
    ("thigh_inertia_inf", setv("thigh.inertia", INF), ["thigh.inertia", "inf"]),
    ("stiffness_inf", setv("knee.stiffness", INF), ["knee.stiffness", "inf"]),
    ("damping_minus_inf", setv("knee.damping", -INF), ["knee.damping", "-inf"]),
    ("theta1_nan", setv("initial_state.theta1_deg", NAN), ["initial_state.theta1_deg", "nan"]),
    ("psi2_dot_inf", setv("initial_state.psi2_dot", INF), ["initial_state.psi2_dot", "inf"]),
    ("gravity_nan", setv("gravity", NAN), ["gravity", "nan"]),
    ("slope_nan", setv("slope_deg", NAN), ["slope_deg", "nan"]),
    ("mass_true", setv("hip.mass", True), ["hip.mass", "True"]),
    ("mass_quoted", setv("hip.mass", "1.5"), ["hip.mass", "'1.5'"]),
    ("length_quoted", setv("thigh.length", "0.3"), ["thigh.length", "'0.3'"]),
    ("mass_word", setv("shank.mass", "heavy"), ["shank.mass", "'heavy'"]),
    ("locked_word", setv("knee.locked", "maybe"), ["knee.locked", "'maybe'"]),
    ("locked_int", setv("knee.locked", 1), ["knee.locked", "1"]),
    ("hip_mass_1e6", setv("hip.mass", 1e6), ["hip.mass", "1000000"]),
    ("mass_negative", setv("thigh.mass", -1), ["thigh.mass", "-1"]),
    ("thigh_length_1km", setv("thigh.length", 1000.0), ["thigh.length", "1000"]),
    ("shank_length_1um", setv("shank.length", 1e-6), ["shank.length", "1e-06"]),
    ("stiffness_1e12", setv("knee.stiffness", 1e12), ["knee.stiffness", "1000000000000"]),
    ("damping_1e9", setv("knee.damping", 1e9), ["knee.damping", "1000000000"]),
    ("gravity_1000", setv("gravity", 1000.0), ["gravity", "1000"]),
    ("gravity_zero", setv("gravity", 0), ["gravity", "0"]),
    ("slope_60", setv("slope_deg", 60.0), ["slope_deg", "60"]),
    ("slope_minus_45", setv("slope_deg", -45.0), ["slope_deg", "-45"]),
    ("psi0_120", setv("knee.psi0_deg", 120.0), ["knee.psi0_deg", "120"]),
    ("theta2_400", setv("initial_state.theta2_deg", 400.0), ["initial_state.theta2_deg", "400"]),
    ("theta1_dot_1e5", setv("initial_state.theta1_dot", 1e5), ["initial_state.theta1_dot", "100000"]),
    ("thigh_inertia_10", setv("thigh.inertia", 10.0), ["thigh.inertia", "10"]),
    ("friction_zero", setv("contact.friction", 0.0), ["contact.friction", "0"]),
    ("friction_1000", setv("contact.friction", 1000.0), ["contact.friction", "1000"]),
    ("step_size_10", setv("solver.step_size", 10.0), ["solver.step_size", "10"]),
    ("step_size_zero", setv("solver.step_size", 0.0), ["solver.step_size", "0"]),
    ("foot_arcs_float", setv("solver.foot_arcs", 16.5), ["solver.foot_arcs", "16.5"]),
    ("arc_radius_nan", setv("foot", {"type": "arc", "radius": NAN, "center": [0.03, -0.165]}),
     ["foot.radius", "nan"]),
    ("arc_center_one_item", setv("foot", {"type": "arc", "radius": 0.11, "center": [0.03]}),
     ["foot.center", "[0.03]"]),
    ("points_nan", setv("foot", {"type": "points", "points": [[0.01 * i, NAN] for i in range(6)]}), ["foot.points", "nan"]),
    ("rollover_scale_zero", setv("foot.scale", 0.0), ["foot.scale", "0"]),
    ("name_int", setv("name", 5), ["name", "5"]),
    ("com_beyond_length", setv("thigh.com", 0.5), ["thigh.com", "0.5"]),
    ("unknown_key", setv("thigh.colour", "red"), ["thigh.colour", "'red'"]),
    ("duplicate_key_flow", text(lambda t: t.replace("thigh: {mass: 1.875,", "thigh: {mass: 1.875, mass: 2.0,")),
     ["duplicate key thigh.mass", "line"]),
    ("duplicate_key_top", text(lambda t: t + "gravity: 9.81\n"), ["duplicate key gravity", "line"]),
    ("alias_bomb", text(lambda t: t + "l0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + ALIAS_BOMB),
     ["aliases", "*l0"]),
    ("merge_key_alias", text(lambda t: t.replace("hip:   {mass: 1.875, inertia: 0.001}",
                                                 "hip: &h {mass: 1.875, inertia: 0.001}\nfoo: {<<: *h}")),
     ["aliases", "*h"]),
    ("not_utf8", text(lambda t: t.replace("name: nominal", "name: n\u00f6minal").encode("latin-1")),
     ["not UTF-8", "0xf6"]),
    ("broken_yaml", text(lambda t: t.replace("thigh: {mass: 1.875,", "thigh: [mass: 1.875,")), ["invalid YAML", "line"]),
    ("not_a_mapping", text(lambda t: "- 1\n- 2\n"), ["model file must be a YAML mapping"]),
    ("foot_csv_nan", text(CSV_FOOT, {"foot.csv": b"x,y\n0,-0.27\nnan,-0.275\n0.02,-0.27\n"}),
     ["foot.file", "line 3", "nan"]),
    ("foot_csv_not_utf8", text(CSV_FOOT, {"foot.csv": b"x,y\n0,-0.27\n\xe9,1\n"}), ["foot.file", "not UTF-8", "0xe9"]),
]

ARG_CASES = [
    # (id, argv with {model} {file} {dir} placeholders, substrings)
    ("steps_0", ["simulate", "{model}", "--steps", "0"], ["--steps", "'0'"]),
    ("steps_minus_1", ["simulate", "{model}", "--steps", "-1"], ["--steps", "'-1'"]),
    ("steps_float", ["simulate", "{model}", "--steps", "1.5"], ["--steps", "'1.5'"]),
    ("steps_word", ["simulate", "{model}", "--steps", "many"], ["--steps", "'many'"]),
    ("render_steps_0", ["render", "{model}", "--phase", "{dir}/p.png", "--steps", "0"], ["--steps", "'0'"]),
    ("validate_steps_minus_1", ["validate", "{model}", "--steps", "-1"], ["--steps", "'-1'"]),
    ("perturb_nan", ["validate", "{model}", "--perturb", "nan"], ["--perturb", "'nan'"]),
    ("perturb_inf", ["validate", "{model}", "--perturb", "inf"], ["--perturb", "'inf'"]),
    ("tolerance_negative", ["validate", "{model}", "--tolerance", "-1"], ["--tolerance", "'-1'"]),
    ("tolerance_nan", ["validate", "{model}", "--tolerance", "nan"], ["--tolerance", "'nan'"]),
    ("slope_nan", ["gait", "{model}", "--slope", "nan"], ["--slope", "'nan'"]),
    ("slope_inf", ["simulate", "{model}", "--slope=-inf"], ["--slope", "'-inf'"]),
    ("slope_60", ["simulate", "{model}", "--slope", "60"], ["--slope", "'60'"]),
    ("simulate_out_is_file", ["simulate", "{model}", "--steps", "1", "--out", "{file}"], ["--out", "{file}"]),
    ("simulate_out_under_file", ["simulate", "{model}", "--steps", "1", "--out", "{file}/sub"], ["--out", "{file}/sub"]),
    ("simulate_out_unwritable", ["simulate", "{model}", "--steps", "1", "--out", "/proc/exuwalker-test/out"],
     ["--out", "/proc/exuwalker-test/out"]),
    ("validate_out_is_file", ["validate", "{model}", "--steps", "1", "--out", "{file}"], ["--out", "{file}"]),
    ("demo_out_is_file", ["demo", "--out", "{file}"], ["--out", "{file}"]),
    ("demo_out_unwritable", ["demo", "--out", "/proc/exuwalker-test"], ["--out", "/proc/exuwalker-test"]),
    ("frames_no_extension", ["render", "{model}", "--no-solve", "--frames", "{dir}/f3"], ["--frames", "{dir}/f3"]),
    ("frames_xyz", ["render", "{model}", "--no-solve", "--frames", "{dir}/x.xyz"], ["--frames", "x.xyz", ".xyz"]),
    ("phase_gif", ["render", "{model}", "--no-solve", "--phase", "{dir}/p.gif"], ["--phase", "p.gif", ".gif"]),
    ("gif_mp4", ["render", "{model}", "--no-solve", "--gif", "{dir}/walk.mp4"], ["--gif", "walk.mp4", ".mp4"]),
    ("frames_is_folder", ["render", "{model}", "--no-solve", "--frames", "{dir}/folder.png"], ["--frames", "folder.png"]),
    ("frames_unwritable", ["render", "{model}", "--no-solve", "--frames", "/proc/exuwalker-test.png"],
     ["--frames", "/proc/exuwalker-test.png"]),
    ("model_missing", ["gait", "no-such-walker"], ["MODEL", "no-such-walker"]),
    ("model_is_folder", ["gait", "{dir}"], ["{dir}"]),
]


# ----------------------------------------------------------------------------- running a case
def _prepare(tmp: Path):
    """Placeholders: {model} the nominal file, {file} an existing file, {dir} a folder (with a
    sub-folder folder.png)."""
    tmp.mkdir(parents=True, exist_ok=True)
    f = tmp / "existing.txt"
    f.write_text("not a folder\n")
    (tmp / "folder.png").mkdir(exist_ok=True)
    return {"model": str(NOMINAL), "file": str(f), "dir": str(tmp)}


def model_case_argv(mutation, tmp: Path):
    """Write the mutated model to tmp and return the argv that loads it."""
    tmp.mkdir(parents=True, exist_ok=True)
    out = mutation(NOMINAL_TEXT) if getattr(mutation, "is_text", False) else mutation(
        copy.deepcopy(yaml.safe_load(NOMINAL_TEXT)))
    for name, data in getattr(mutation, "files", {}).items():
        (tmp / name).write_bytes(data)
    f = tmp / "model.yaml"
    if isinstance(out, bytes):
        f.write_bytes(out)
    else:
        f.write_text(out, encoding="utf-8")
    return ["simulate", str(f), "--steps", "1"], {"model": str(f)}


def arg_case_argv(argv, tmp: Path):
    ph = _prepare(tmp)
    return [a.format(**ph) for a in argv], ph


def run_main(argv):
    """Run exuwalker.cli.main(argv) in-process: (exit status or 'exception', stderr text)."""
    from exuwalker.cli import main
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            rc = main(argv)
        except SystemExit as e:                  # argparse in older versions exits from main
            rc = e.code
        except Exception:                        # noqa: BLE001 - classified as a traceback
            traceback.print_exc()
            rc = "exception"
    return rc, err.getvalue()


def classify(rc, stderr, expect) -> str:
    """clear / unclear / traceback / wrongly accepted."""
    if rc == "exception" or "Traceback" in stderr:
        return "traceback"
    if rc != 2:
        return "wrongly accepted"
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if len(lines) == 1 and all(s in lines[0] for s in expect):
        return "clear"
    return "unclear"


# ----------------------------------------------------------------------------- the tests
def _check(rc, stderr, expect):
    assert "Traceback" not in stderr
    assert rc == 2, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    for s in expect:
        assert s in lines[0], f"{s!r} not in {lines[0]!r}"


@pytest.mark.parametrize("mutation, expect", [c[1:] for c in MODEL_CASES], ids=[c[0] for c in MODEL_CASES])
def test_bad_model_file(tmp_path, mutation, expect):
    argv, ph = model_case_argv(mutation, tmp_path)
    rc, err = run_main(argv)
    _check(rc, err, [s.format(**ph) for s in expect])


@pytest.mark.parametrize("argv, expect", [c[1:] for c in ARG_CASES], ids=[c[0] for c in ARG_CASES])
def test_bad_argument_or_output_path(tmp_path, argv, expect):
    argv, ph = arg_case_argv(argv, tmp_path)
    rc, err = run_main(argv)
    _check(rc, err, [s.format(**ph) for s in expect])
    assert not (tmp_path / "f3").exists() and not list(tmp_path.glob(".*")), "a file was written"


def test_at_least_40_cases():
    assert len(MODEL_CASES) + len(ARG_CASES) >= 40


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        rc, err = run_main(["simulate", str(NOMINAL), "--steps", "1", "--out", str(ro / "out")])
        _check(rc, err, ["--out", str(ro / "out"), "cannot write"])
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("argv, expect", [
    (["simulate", "{model}", "--steps", "0"], ["--steps", "'0'"]),
    (["render", "{model}", "--no-solve", "--frames", "{dir}/f3"], ["--frames", "f3"]),
    (["simulate", "{nan_model}", "--steps", "1"], ["shank.com_offset", "nan"]),
], ids=["steps_0", "frames_f3", "com_offset_nan"])
def test_real_process(tmp_path, argv, expect):
    ph = _prepare(tmp_path)
    ph["nan_model"] = str(tmp_path / "nan.yaml")
    (tmp_path / "nan.yaml").write_text(NOMINAL_TEXT.replace("com_offset: 0.0", "com_offset: .nan"))
    r = subprocess.run([sys.executable, "-m", "exuwalker.cli"] + [a.format(**ph) for a in argv],
                       capture_output=True, text=True, cwd=tmp_path)
    _check(r.returncode, r.stderr, [s.format(**ph) for s in expect])
    assert r.stdout == ""
    assert not (tmp_path / "f3").exists()


# ----------------------------------------------------------------------------- counting
def count_cases(tmp: Path) -> dict:
    """Classify every case for the exuwalker on sys.path; returns {class: [ids]}."""
    res = {"clear": [], "unclear": [], "traceback": [], "wrongly accepted": []}
    for cid, mutation, expect in MODEL_CASES:
        argv, ph = model_case_argv(mutation, tmp / cid)
        rc, err = run_main(argv)
        res[classify(rc, err, [s.format(**ph) for s in expect])].append(cid)
    for cid, argv, expect in ARG_CASES:
        argv, ph = arg_case_argv(argv, tmp / cid)
        rc, err = run_main(argv)
        res[classify(rc, err, [s.format(**ph) for s in expect])].append(cid)
    return res


if __name__ == "__main__":
    import tempfile
    import exuwalker
    with tempfile.TemporaryDirectory() as d:
        res = count_cases(Path(d))
    print(f"exuwalker from {Path(exuwalker.__file__).parent}: {len(MODEL_CASES) + len(ARG_CASES)} cases")
    for k, v in res.items():
        print(f"  {k}: {len(v)}" + (f"  ({', '.join(v)})" if v and k != "clear" else ""))
