"""The results folder under faults (issue 37, class 8): no self-contradicting message about a
task file, and a folder deleted under a running study lets no second study in (the lock is
also keyed by the folder's path, outside it) while the first stops with one line."""
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from exuwalker.study.store import check_record

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("rec, why", [
    ({"id": "a", "task": {"id": "b"}, "status": "ok", "rows": []}, "holds the definition of task 'b', not 'a'"),
    ({"id": "a", "status": "ok", "rows": []}, "has no task definition"),
    ({"id": "a", "task": "x", "status": "ok", "rows": []}, "has no task definition"),
    ({"id": "b", "task": {"id": "b"}, "status": "ok", "rows": []}, "holds task 'b', not 'a'"),
])
def test_task_file_messages_say_what_is_wrong(rec, why):
    msg = check_record(rec, "a", None, 0)
    assert msg == why
    assert "'a', not 'a'" not in msg


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="flock and POSIX processes")
def test_a_folder_deleted_under_a_running_study_lets_no_second_study_in(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cli = [sys.executable, "-m", "exuwalker.cli", "study", "design_2d", "--workers", "1", "--out", "res",
           "--no-progress"]
    first = subprocess.Popen(cli, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        for line in first.stderr:
            if line.startswith("study design_2d:"):
                break
        time.sleep(1.0)
        assert first.poll() is None
        shutil.rmtree(tmp_path / "res")
        second = subprocess.run(cli, cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120)
        assert second.returncode == 2
        assert "in use by a running study" in second.stderr and len(second.stderr.strip().splitlines()) == 1
        _, err = first.communicate(timeout=300)
        assert first.returncode == 2, err
        assert err.strip().splitlines()[-1].endswith("the results folder was removed while the study ran; "
                                                     "stopped (run the study again)")
        assert not list((tmp_path / "res").rglob("manifest.json"))
    finally:
        if first.poll() is None:
            first.kill()
