"""The command line's help: every option has help text with its default, --version, the
command list instead of a bare 'arguments are required' error, the README naming every
command and flag, and the shipped studies run by name from any folder."""
import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from exuwalker import __version__
from exuwalker.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[2]


def _commands():
    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    return ap, sub.choices


def _options(parser):
    return [a for a in parser._actions if a.option_strings and not isinstance(a, argparse._HelpAction)]


def test_every_option_has_help_with_its_default():
    ap, commands = _commands()
    missing = []
    for name, parser in commands.items():
        for a in _options(parser):
            if not a.help or "default" not in a.help:
                missing.append(f"{name} {a.option_strings[0]}")
        for a in parser._actions:
            if not a.option_strings and not a.help:
                missing.append(f"{name} {a.dest}")
    assert not missing, missing


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"exuwalker {__version__}"


def test_no_command_prints_the_command_list(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert "the following arguments are required" not in err
    _, commands = _commands()
    for name in commands:
        assert re.search(rf"^\s+{re.escape(name)}\b", err, re.M), name


def test_readme_lists_every_command_and_flag():
    readme = (ROOT / "README.md").read_text()
    _, commands = _commands()
    missing = []
    for name, parser in commands.items():
        if f"exuwalker {name}" not in readme:
            missing.append(name)
        for a in _options(parser):
            if not any(o in readme for o in a.option_strings if o.startswith("--")):
                missing.append(f"{name} {a.option_strings[-1]}")
    assert "--version" in readme
    assert not missing, missing


def test_studies_lists_the_shipped_studies(capsys):
    assert main(["studies"]) == 0
    out = capsys.readouterr().out
    for name in ("ci_small", "fig7_design_maps", "fig7_boundaries", "fig7_nominal_boundaries"):
        assert re.search(rf"^{name}\s+\S", out, re.M), name


def test_a_shipped_study_runs_by_name_from_an_empty_folder(tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, "-m", "exuwalker.cli", "study", "ci_small", "--workers", "1",
                        "--no-progress"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "results" / "ci_small" / "points.csv").is_file()
    assert "results in" in r.stdout
