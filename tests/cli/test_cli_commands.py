"""The CLI's commands on good input: shipped models (package data, names as MODEL), simulate
streaming its output step by step, validate --tolerance as the exit status."""
from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from exuwalker.cli import args as cli_args, commands as cli_commands
from exuwalker.cli import main
from exuwalker.exudyn import make_step_map
from exuwalker.hybrid.stepmap import walk
from exuwalker.walker.params import load_model

ROOT = Path(__file__).resolve().parents[2]
NOMINAL = ROOT / "models" / "nominal_stop.yaml"


def _shipped_files(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.suffix in (".yaml", ".csv")}


def test_checkout_and_package_models_are_the_same_files():
    top = _shipped_files(ROOT / "models")
    assert {"nominal.yaml", "nominal_stop.yaml", "compass_gait.yaml", "noncircular_sole.yaml", "feet/noncircular_example.csv"} <= set(top)
    assert _shipped_files(cli_args.SHIPPED_MODELS) == top


@pytest.mark.slow
def test_wheel_ships_the_models(tmp_path):
    """A non-editable build (the wheel pip installs) holds every shipped model file, byte for byte,
    and every shipped study."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
                   check=True, capture_output=True)
    (whl,) = tmp_path.glob("exuwalker-*.whl")
    with zipfile.ZipFile(whl) as z:
        shipped = {n[len("exuwalker/models/"):]: z.read(n) for n in z.namelist()
                   if n.startswith("exuwalker/models/")}
        assert "exuwalker/data/rollover.csv" in z.namelist()
        studies = {n[len("exuwalker/studies/"):] for n in z.namelist() if n.startswith("exuwalker/studies/")}
    assert shipped == _shipped_files(ROOT / "models")
    assert studies == {f.name for f in (ROOT / "studies").glob("*.yaml")}


def test_models_command_lists_name_description_path(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name in ("nominal", "compass_gait", "noncircular_sole"):
        assert f"{name} " in out and str(cli_args.SHIPPED_MODELS / f"{name}.yaml") in out
    assert "Nominal walker: robot scale" in out and "First nominal design" in out


def test_model_argument_takes_a_shipped_name(tmp_path, monkeypatch, capsys):
    assert cli_args.resolve_model("nominal") == cli_args.SHIPPED_MODELS / "nominal.yaml"
    assert cli_args.resolve_model("compass_gait.yaml") == cli_args.SHIPPED_MODELS / "compass_gait.yaml"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "nominal").write_text("x")            # an existing file wins over the shipped name
    assert cli_args.resolve_model("nominal") == Path("nominal")
    assert main(["gait", "compass_gait", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["stable"] is True


def test_simulate_prints_and_streams_each_step(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", str(NOMINAL), "--steps", "3", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("nominal_stop: formulation arc_tree")   # which step map ran
    assert [ln[:8] for ln in lines[1:4]] == ["step   1", "step   2", "step   3"]
    assert sorted(p.name for p in out.iterdir()) == ["simulation.json", "trajectory.csv", "trajectory.npz"]
    p = load_model(NOMINAL)
    ref = walk(make_step_map(p), p.x0, 3).trajectory
    z = np.load(out / "trajectory.npz")
    for k in ("t", "q", "qd", "force", "contact_x", "energy", "gap"):
        assert np.array_equal(z[k], getattr(ref, k)), k          # full precision, same samples as walk()
    csv = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert csv.shape == (len(ref.t), 20)
    assert np.allclose(csv[:, 1:7], ref.q, rtol=1e-9, atol=1e-12)
    assert json.loads((out / "simulation.json").read_text())["outcome"]["reason"] == "walked 3 steps"


def test_simulate_json_keeps_stdout_json(capsys):
    assert main(["simulate", "nominal", "--steps", "2", "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["outcome"]["ok"] is True
    assert cap.err.count("step ") == 2


def test_validate_tolerance_sets_the_exit_status(capsys):
    assert main(["validate", "nominal", "--steps", "1", "--tolerance", "1"]) == 0
    assert "within tolerance" in capsys.readouterr().out
    assert main(["validate", "nominal", "--steps", "1", "--tolerance", "1e-9", "--json"]) == 1
    cap = capsys.readouterr()
    assert json.loads(cap.out)["within_tolerance"] is False
    assert "FAILED: theta1" in cap.err


def test_tolerance_counts_a_different_number_of_steps():
    rep = {"max_abs_diff": {"theta1": 1e-4}, "max_abs_diff_units": {"theta1": "deg"},
           "exudyn": {"steps": 3}, "reference": {"steps": 10}}
    assert cli_commands.tolerance_excess(rep, 1e-3) == {"steps": "exudyn 3 vs reference 10"}
    assert cli_commands.tolerance_excess({"error": "no trajectory", "exudyn": {"steps": 0}, "reference": {"steps": 0}},
                                1.0) == {"comparison": "no trajectory"}


@pytest.mark.parametrize("text, ok", [("1", True), ("7", True), ("0", False), ("-1", False), ("1.5", False),
                                      ("x", False)])
def test_positive_int(text, ok):
    import argparse
    if ok:
        assert cli_args.positive_int(text) == int(text)
    else:
        with pytest.raises(argparse.ArgumentTypeError, match=f"must be an integer >= 1, got '{text}'"):
            cli_args.positive_int(text)


@pytest.mark.parametrize("flag, value", [("--friction", "0.5"), ("--contact-stiffness", "1e7")])
def test_compliant_contact_options_need_mujoco(capsys, flag, value):
    """--friction and --contact-stiffness set the compliant engine's contact; with the
    reference formulation they were silently ignored."""
    assert main(["validate", "nominal", "--steps", "1", flag, value]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"exuwalker: {flag} {float(value):g}: applies only with --against mujoco"), err


def test_demo_without_initial_state_fails_before_it_starts(tmp_path, capsys):
    d = yaml.safe_load((cli_args.SHIPPED_MODELS / "nominal.yaml").read_text())
    d.pop("initial_state")
    f = tmp_path / "m.yaml"
    f.write_text(yaml.safe_dump(d))
    assert main(["demo", "--model", str(f), "--out", str(tmp_path / "o")]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "initial_state is required" in cap.err and not (tmp_path / "o").exists()
