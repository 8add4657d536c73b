"""Failure injection for study tests (no hooks in the library): ``run_task_failing`` replaces
``exuwalker.study.worker.run_task`` via monkeypatch; pool workers import it from here by name."""
from exuwalker.study import worker

_REAL_RUN_TASK = worker.run_task
#: task ids whose computation raises (the pool workers see the same module-level default)
FAIL_SUFFIX = "-001"


def _boom(spec):
    raise RuntimeError("injected failure")


def run_task_failing(spec):
    """worker.run_task, but the computation of tasks whose id ends in FAIL_SUFFIX raises."""
    if not spec["task"]["id"].endswith(FAIL_SUFFIX):
        return _REAL_RUN_TASK(spec)
    real = worker._compute
    worker._compute = _boom
    try:
        return _REAL_RUN_TASK(spec)
    finally:
        worker._compute = real
