"""The CLI in a user's hands (issue 37, classes 5 to 7), as real subprocesses in a temporary
folder: SIGTERM ends a command as SIGINT does (one line, exit 143, no temporary files, no
resource-tracker warnings); a file-size limit (``ulimit -f``; Python ignores SIGXFSZ, so a
write past it fails with EFBIG) gives one line naming the file, exit 74, and nothing partial;
with ``--json`` stdout is one JSON object also on failure; empty option values and a missing
optional extra are one line, exit 2."""
from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NOMINAL = ROOT / "models" / "nominal.yaml"
CLI = [sys.executable, "-m", "exuwalker.cli"]
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals and rlimits")


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _run(argv, cwd, fsize=None, timeout=300):
    def limit():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    return subprocess.run(CLI + argv, cwd=cwd, capture_output=True, text=True, env=_env(), preexec_fn=limit,
                          timeout=timeout)


def _leftovers(folder: Path):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.name.endswith(".tmp"))


def _terminate(argv, cwd, wait_line, group=False, timeout=120):
    """Start the CLI, send SIGTERM once ``wait_line`` was printed (stdout or stderr, merged)
    and a moment more; return (exit status, output)."""
    proc = subprocess.Popen(CLI + argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=_env(), start_new_session=True)
    out = []
    t_end = time.time() + timeout
    for line in proc.stdout:
        out.append(line)
        if wait_line in line or time.time() > t_end:
            break
    time.sleep(1.0)
    assert proc.poll() is None, "the command ended before it was terminated:\n" + "".join(out)
    if group:
        os.killpg(proc.pid, signal.SIGTERM)        # as a session manager or `kill -- -PGID` does
    else:
        proc.send_signal(signal.SIGTERM)
    rest, _ = proc.communicate(timeout=60)
    return proc.returncode, "".join(out) + rest


def test_sigterm_ends_simulate_like_sigint_and_leaves_no_temporary_files(tmp_path):
    rc, out = _terminate(["simulate", str(NOMINAL), "--steps", "400", "--out", "walk"], tmp_path, "step   1:")
    assert rc == 143, out
    assert out.rstrip().splitlines()[-1] == "exuwalker: terminated" and "Traceback" not in out
    assert _leftovers(tmp_path) == []
    assert not (tmp_path / "walk" / "trajectory.csv").exists()


@pytest.mark.parametrize("group", [False, True], ids=["driver", "process_group"])
def test_sigterm_ends_a_pool_study_like_sigint(tmp_path, group):
    rc, out = _terminate(["study", "design_2d", "--workers", "2", "--out", "res", "--no-progress"], tmp_path,
                         "study design_2d:", group=group)
    assert rc == 143, out
    assert "exuwalker: terminated" in out and "Traceback" not in out
    assert "resource_tracker" not in out and "leaked" not in out
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("argv, limit, name", [
    (["simulate", str(NOMINAL), "--steps", "30", "--out", "walk"], 100_000, "walk/trajectory.csv"),
    (["validate", str(NOMINAL), "--steps", "2", "--out", "val"], 20_000, "val/fig6_validation.png"),
    (["study", "ci_small", "--workers", "1", "--out", "res", "--no-progress"], 3_000, "res/"),
], ids=["simulate", "validate", "study"])
def test_file_size_limit_is_one_line_and_nothing_partial(tmp_path, argv, limit, name):
    r = _run(argv, tmp_path, fsize=limit)
    assert r.returncode == 74, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("exuwalker: cannot write ") and name in last and "File too large" in last, r.stderr
    assert "Traceback" not in r.stderr
    assert _leftovers(tmp_path) == []
    if argv[0] == "simulate":          # all of trajectory.csv, .npz and simulation.json, or none
        assert not (tmp_path / "walk").exists() or not any((tmp_path / "walk").iterdir())
    if argv[0] == "validate":
        assert not (tmp_path / "val" / "validation.json").exists()


def test_json_stdout_is_one_object_on_a_write_failure(tmp_path):
    r = _run(["simulate", str(NOMINAL), "--steps", "30", "--out", "walk", "--json"], tmp_path, fsize=100_000)
    assert r.returncode == 74
    d = json.loads(r.stdout)
    assert "File too large" in d["error"] and d["exit_status"] == 74


@pytest.mark.parametrize("argv, status, text", [
    (["gait", str(NOMINAL), "--json", "--slope", "abc"], 2, "--slope"),
    (["simulate", "missing.yaml", "--json"], 2, "missing.yaml"),
    (["validate", str(NOMINAL), "--json", "--out", ""], 2, "--out must name a folder"),
    (["simulate", "", "--json"], 2, "MODEL must name"),
])
def test_json_stdout_is_one_object_on_bad_input(tmp_path, argv, status, text):
    r = _run(argv, tmp_path)
    assert r.returncode == status
    d = json.loads(r.stdout)
    assert text in d["error"] and d["exit_status"] == status
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("argv, text", [
    (["simulate", str(NOMINAL), "--out", ""], "--out must name a folder, got ''"),
    (["simulate", str(NOMINAL), "--out", "  "], "--out must name a folder"),
    (["study", "ci_small", "--scheduler", ""], "--scheduler must be a Dask scheduler address"),
    (["render", str(NOMINAL), "--frames", ""], "--frames must name a file"),
    (["render-study", ""], "OUT_DIR must name"),
])
def test_empty_option_values_are_refused(tmp_path, argv, text):
    r = _run(argv, tmp_path)
    assert r.returncode == 2 and text in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_scheduler_without_the_cluster_extra_names_the_extra(tmp_path):
    code = ("import sys\n"
            "for m in ('dask', 'distributed', 'dask.distributed'): sys.modules[m] = None\n"
            "from exuwalker.cli import main\n"
            "sys.exit(main(['study', 'ci_small', '--scheduler', 'local', '--out', 'res']))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=_env())
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'exuwalker[cluster]'" in lines[0], r.stderr
    assert not (tmp_path / "res").exists()


@pytest.mark.parametrize("sig, status, word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_json_stdout_is_one_object_when_stopped(tmp_path, sig, status, word):
    proc = subprocess.Popen(CLI + ["validate", str(NOMINAL), "--steps", "200", "--json"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(4.0)
    assert proc.poll() is None
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == status
    assert json.loads(out) == {"error": word, "exit_status": status}
    assert err.strip() == f"exuwalker: {word}"
