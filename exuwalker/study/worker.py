"""The per-task algorithm (paper Sec. IV, Fig. 7), run in a worker process or in the driver.

For one parameter value (1-D sweep) or value pair (2-D sweep), :func:`run_task`:

1. parameter continuation at the base model's slope: from the base gait (``initial_state``
   refined by Newton) to the task's value in a few substeps (more for values far from nominal);
2. the anchor gait moved to the grid slope nearest the nominal one (joint angles turned with
   the ground), then continuation along the slope grid in both directions while Newton
   converges, warm-started from the neighbour (secant guess, its Jacobian as ``jacobian0``);
3. seeding: every coarse-grid slope (``slopes.seed_every_deg``) not yet tried is solved from
   the nearest found fixed point, and continued from if it converges, so that disjoint
   windows are not missed. Slopes neither reached nor seeded are recorded as not attempted.

Every (value, slope) point becomes one row: converged, stable (``None`` = stability unknown),
multipliers, max |multiplier|, period, step length, speed, fixed point, or the failure reason.
Rows depend only on the task (deterministic), so 1 worker, N workers and Dask agree.

The grid algorithm is :mod:`.scan`, the boundaries tasks are :mod:`.boundary_tasks`, the
process's step maps and interrupt flag are :mod:`.process`.

An exception inside a task becomes ``status: failed`` with its reason and traceback;
``KeyboardInterrupt`` (and any other BaseException) propagates and nothing is returned.
"""
from __future__ import annotations

import os
import time
import traceback
from pathlib import Path

from .boundary_tasks import _arc, _boundaries, _probe, _seed_pass
from .process import check_interrupt
from .scan import _map_at, scan_task

__all__ = ["run_task"]


def _compute(spec) -> dict:
    """One task: the slope scan, and for ``method: boundaries`` the located window ends."""
    if spec.get("arc") is not None:
        return _arc(spec)
    if spec.get("probe_hints") is not None:
        return _probe(spec)
    if spec.get("seed_hints") is not None:
        return _seed_pass(spec)
    scan = scan_task(spec)
    out = dict(rows=scan.rows, log=scan.log, anchor_converged=scan.anchor_ok)
    if spec.get("method") == "boundaries":
        out.update(_boundaries(spec, scan))
    if spec.get("robustness"):                  # the measures at every stable gait point
        from .robustness import add_robustness
        add_robustness(spec["robustness"], out["rows"], _map_at(spec), check_interrupt)
    return out


def run_task(spec) -> dict:
    """Run one task in this process. An Exception becomes ``status: failed`` with its reason
    (type, message, file:line) and the traceback; BaseExceptions (KeyboardInterrupt,
    SystemExit) propagate. ``meta`` (wall time, pid) is the only part that varies between runs."""
    t0 = time.perf_counter()
    task = spec["task"]
    try:
        out = _compute(spec)
        res = dict(id=task["id"], task=task, status="ok", reason="", **out)
    except Exception as err:                        # noqa: BLE001 - recorded with its traceback
        tb = traceback.extract_tb(err.__traceback__)
        where = f" ({Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
        res = dict(id=task["id"], task=task, status="failed",
                   reason=f"{type(err).__name__}: {err}{where}".replace("\n", " "), rows=[], log=[],
                   traceback="".join(traceback.format_exception(type(err), err, err.__traceback__)))
    check_interrupt()
    res["meta"] = dict(wall_s=time.perf_counter() - t0, pid=os.getpid(),
                       points=sum(1 for r in res["rows"] if r.get("attempted")))
    return res
