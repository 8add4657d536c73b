"""Ctrl-C in real processes: every command ends with ``exuwalker: interrupted``, exit status
130, no traceback and no partial files, also when SIGINT arrives inside Exudyn's solver.

SIGINT is sent once the command is computing: after its first output line (simulate, demo) or
once the process has used more CPU time than importing exuwalker takes (gait, render,
validate), so that the signal lands in the computation and not in the imports.
"""
from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NOMINAL = ROOT / "models" / "nominal_stop.yaml"
CLI = [sys.executable, "-m", "exuwalker.cli"]
pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads CPU times from Linux /proc")


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a running process [s] (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.fixture(scope="module")
def import_cpu():
    """CPU time [s] a process takes to import everything a command needs."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", "import exuwalker.cli, exuwalker.analysis.shooting, exuwalker.validation, "
                    "exuwalker.render, exuwalker.exudyn, exuwalker.reference, exudyn"], check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _start(argv, cwd):
    return subprocess.Popen(CLI + argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _interrupt(proc, wait_line=None, cpu=None, timeout=60):
    """Send SIGINT after the first stdout line containing ``wait_line``, or once the process has
    used ``cpu`` seconds of CPU; return (exit status, stdout, stderr)."""
    t_end = time.time() + timeout
    out = []
    if wait_line is not None:
        for line in proc.stdout:
            out.append(line)
            if wait_line in line:
                break
    else:
        while proc.poll() is None and _cpu_seconds(proc.pid) < cpu and time.time() < t_end:
            time.sleep(0.05)
    assert proc.poll() is None, "the command ended before it was interrupted"
    proc.send_signal(signal.SIGINT)
    try:
        rest, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        rest, err = proc.communicate()
        pytest.fail(f"still running {timeout} s after SIGINT; stderr: {err[-500:]}")
    return proc.returncode, "".join(out) + rest, err


def _assert_interrupted(rc, err):
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1:] == ["exuwalker: interrupted"], err
    assert rc == 130, err


def _slow_model(tmp_path) -> Path:
    """The nominal model on the five-body map at a 10x finer step: the same commands run ~10x
    longer (the default arc tree's adaptive steps would not slow down)."""
    f = tmp_path / "slow.yaml"
    f.write_text(NOMINAL.read_text().replace("solver: {step_size: 0.001}",
                                             "solver: {step_size: 0.0001, formulation: bodies}"))
    return f



def test_simulate(tmp_path):
    out = tmp_path / "out"
    rc, stdout, err = _interrupt(_start(["simulate", str(NOMINAL), "--steps", "100000", "--out", str(out)], tmp_path),
                                 wait_line="step   3:")
    _assert_interrupted(rc, err)
    assert "outcome" not in stdout
    assert not out.exists() or list(out.iterdir()) == [], list(out.iterdir())


def test_gait(tmp_path, import_cpu):
    rc, stdout, err = _interrupt(_start(["gait", str(_slow_model(tmp_path))], tmp_path), cpu=import_cpu + 1.0)
    _assert_interrupted(rc, err)
    assert "converged" not in stdout


def test_validate(tmp_path, import_cpu):
    out = tmp_path / "out"
    rc, stdout, err = _interrupt(_start(["validate", str(NOMINAL), "--steps", "2000", "--out", str(out)], tmp_path),
                                 cpu=import_cpu + 1.0)
    _assert_interrupted(rc, err)
    assert not out.exists() or list(out.iterdir()) == []


def test_render(tmp_path, import_cpu):
    rc, stdout, err = _interrupt(_start(["render", str(_slow_model(tmp_path)), "--no-solve", "--phase",
                                         str(tmp_path / "p.png"), "--steps", "200"], tmp_path), cpu=import_cpu + 1.0)
    _assert_interrupted(rc, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["slow.yaml"]


def test_demo(tmp_path):
    out = tmp_path / "demo"
    rc, stdout, err = _interrupt(_start(["demo", "--model", str(_slow_model(tmp_path)), "--out", str(out)], tmp_path),
                                 wait_line="finding the periodic gait")
    _assert_interrupted(rc, err)
    assert not out.exists() or all(not p.name.startswith(".") for p in out.iterdir())
