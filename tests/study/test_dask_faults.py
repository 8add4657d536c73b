"""A Dask worker killed in the middle of a study (issue 37, class 9), as a user would meet it:
``exuwalker study --scheduler local`` and a ``dask scheduler`` + ``dask worker`` pair started
from the command line. The kill (SIGKILL of a worker process while it computes a task) costs
that task only: the study completes with every task computed and none failed, and its
points.csv equals the one of a run without the fault, cell for cell."""
from __future__ import annotations

import csv
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("dask.distributed")
pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc")

ROOT = Path(__file__).resolve().parents[2]
STUDY = """name: killed
model: {model}
model_overrides: {{solver.step_size: 0.0015}}
sweeps:
  - {{parameter: thigh.inertia, values: [0.011816, 0.0125, 0.013]}}
slopes: {{start_deg: -2.3, stop_deg: -2.7, step_deg: 0.2}}
search: {{substeps: 1}}
output: res
"""


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _children(pid: int) -> list:
    kids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    kids.append(int(d))
            except (OSError, IndexError, ValueError):
                pass
    return kids


def _cpu(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")
    except OSError:
        return ""


def _kill_when_computing(candidates, t_max=120.0, cpu=1.5):
    """SIGKILL the first of ``candidates()`` (worker pids) that has used ``cpu`` s of CPU more
    than when first seen: it is computing a task."""
    seen, t_end = {}, time.time() + t_max
    while time.time() < t_end:
        for pid in candidates():
            try:
                c = _cpu(pid)
            except OSError:
                continue
            seen.setdefault(pid, c)
            if c - seen[pid] > cpu:
                os.kill(pid, signal.SIGKILL)
                return pid
        time.sleep(0.1)
    raise AssertionError("no worker started computing")


def _points(folder: Path) -> dict:
    with open(folder / "points.csv") as f:
        return {(r["task"], r["slope_deg"]): r for r in csv.DictReader(f)}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("killed")
    (d / "killed.yaml").write_text(STUDY.format(model=ROOT / "models" / "nominal_stop.yaml"))
    r = subprocess.run([sys.executable, "-m", "exuwalker.cli", "study", "killed.yaml", "--workers", "1", "--out",
                        "ref", "--no-progress"], cwd=d, capture_output=True, text=True, env=_env(), timeout=600)
    assert r.returncode == 0, r.stderr
    return d, _points(d / "ref")


def _check(folder: Path, ref: dict, proc, out, err):
    assert proc.returncode == 0, err
    assert "3 tasks computed, 0 already done, 0 failed" in out, out + err
    assert "Traceback" not in err
    assert _points(folder) == ref


def test_a_killed_local_cluster_worker_costs_its_task_only(study):
    d, ref = study
    proc = subprocess.Popen([sys.executable, "-m", "exuwalker.cli", "study", "killed.yaml", "--scheduler", "local",
                             "--workers", "2", "--out", "local", "--no-progress"], cwd=d, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env())
    try:
        _kill_when_computing(lambda: [c for c in _children(proc.pid) if "spawn_main" in _cmdline(c)])
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    _check(d / "local", ref, proc, out, err)


def test_a_killed_worker_of_a_user_started_cluster_costs_its_task_only(study):
    """``dask scheduler`` and two ``dask worker`` commands (one thread each, with their
    nannies, as the Dask docs start them); one worker's process is killed mid-task."""
    d, ref = study
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not installed beside this Python")
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    addr = f"tcp://127.0.0.1:{port}"
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env(), cwd=d, start_new_session=True)
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], **quiet)]
    try:
        procs += [subprocess.Popen([str(dask), "worker", addr, "--nthreads", "1", "--no-dashboard"], **quiet)
                  for _ in range(2)]
        nanny = procs[1].pid
        t_end = time.time() + 60
        while not _children(nanny) and time.time() < t_end:       # the worker process is up
            time.sleep(0.2)
        proc = subprocess.Popen([sys.executable, "-m", "exuwalker.cli", "study", "killed.yaml", "--scheduler", addr,
                                 "--out", "pair", "--no-progress"], cwd=d, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=_env())
        try:
            _kill_when_computing(lambda: [c for c in _children(nanny) if "spawn_main" in _cmdline(c)])
            out, err = proc.communicate(timeout=600)
        finally:
            if proc.poll() is None:
                proc.kill()
        _check(d / "pair", ref, proc, out, err)
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


@pytest.mark.parametrize("delay", [0.0, 3.0], ids=["cluster_starting", "running"])
def test_sigterm_ends_a_local_cluster_study_like_sigint(tmp_path, delay):
    """SIGTERM while the LocalCluster starts (its nannies' tracebacks were printed at exit) and
    while it runs: one line, exit 143."""
    proc = subprocess.Popen([sys.executable, "-m", "exuwalker.cli", "study", "design_2d", "--scheduler", "local",
                             "--workers", "2", "--out", "res", "--no-progress"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    try:
        if delay:
            for line in proc.stderr:
                if line.startswith("study design_2d:"):
                    break
        else:                                   # the first worker process is being started
            t_end = time.time() + 60
            while not any("spawn_main" in _cmdline(c) for c in _children(proc.pid)) and time.time() < t_end:
                time.sleep(0.05)
        time.sleep(delay)
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1] == "exuwalker: terminated" and "Traceback" not in err, err
