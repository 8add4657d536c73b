"""Where tasks run: in this process, in a pool of worker processes, or on a Dask cluster.

Every executor has ``run(fn, specs, finish)``: ``fn(spec)`` for each spec, ``finish(result)``
in the driver as results arrive, and ``close()``. Ctrl-C stops at once: worker processes
ignore SIGINT (the driver handles it), are killed, and no traceback is printed; results not
yet passed to ``finish`` are dropped (recomputed on resume). Pool workers die with the driver
(``PR_SET_PDEATHSIG`` on Linux, and a watchdog thread polling the driver's pid)."""
from __future__ import annotations

import collections
import contextlib
import logging
import os
import signal
import sys
import threading
import time

from ..walker.params import ModelError
from . import process, worker

__all__ = ["make_executor", "SerialExecutor", "PoolExecutor", "DaskExecutor", "CONNECT_TIMEOUT_S"]

#: seconds to wait for a Dask scheduler before giving up
CONNECT_TIMEOUT_S = 5


def failed_result(spec, why: str) -> dict:
    """The record of a task whose worker process died (no rows)."""
    t = spec["task"]
    return dict(id=t["id"], task=t, status="failed", reason=why.replace("\n", " "), rows=[], log=[],
                meta=dict(wall_s=None, pid=None, points=0))


@contextlib.contextmanager
def _sigint_sets_flag():
    """In the main thread: Ctrl-C sets process.INTERRUPTED (checked between solves) and raises
    KeyboardInterrupt as usual."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        process.INTERRUPTED.set()
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGINT, handler)
    process.INTERRUPTED.clear()
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if process.INTERRUPTED.is_set():
            process.INTERRUPTED.clear()
            raise KeyboardInterrupt


@contextlib.contextmanager
def _sigint_deferred():
    """In the main thread: a Ctrl-C inside the block only appends to the yielded list."""
    hit = []
    if threading.current_thread() is not threading.main_thread():
        yield hit
        return
    old = signal.signal(signal.SIGINT, lambda signum, frame: hit.append(signum))
    try:
        yield hit
    finally:
        signal.signal(signal.SIGINT, old)


class SerialExecutor:
    """Tasks one after the other in this process.

    Every executor's ``run(fn, specs, finish)`` calls ``finish(result)`` as each task ends;
    what ``finish`` returns (task specs, or None) is run in the same call, as further tasks
    (a pass whose next tasks depend on the results of earlier ones)."""

    def run(self, fn, specs, finish):
        todo = collections.deque(specs)
        with _sigint_sets_flag():
            while todo:
                res = fn(todo.popleft())
                process.check_interrupt()            # an interrupt swallowed inside the task
                todo.extend(finish(res) or ())

    def close(self):
        pass


# ----------------------------------------------------------------------------- process pool
def _die_with_parent(parent_pid: int) -> None:
    """Worker initializer: ignore SIGINT and SIGTERM (the driver handles both and kills the
    workers), die when the driver dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)        # PR_SET_PDEATHSIG: SIGKILL when the parent dies
    ppid = os.getppid()

    def watch():
        while True:
            if os.getppid() != ppid or not _alive(parent_pid):
                os._exit(1)
            time.sleep(0.5)
    threading.Thread(target=watch, name="exuwalker-watchdog", daemon=True).start()


def _alive(pid: int) -> bool:
    """Is process ``pid`` running (a zombie counts as dead)?"""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError:
        try:
            os.kill(pid, 0)
            return True
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
    except IndexError:
        return True


def _start_forkserver_sigint_blocked():
    """Start the forkserver with SIGINT and SIGTERM blocked (the mask is inherited through
    exec, and by the workers it forks): a Ctrl-C while it imports the model code stays pending
    there and is discarded when it ignores SIGINT, instead of printing a traceback; a SIGTERM
    to the whole process group (``kill -- -PGID``, a session manager) does not kill the server
    or the workers under the driver, which stops them as after a Ctrl-C. In the driver the signal stays pending
    only for the moment of the spawn and is delivered right after."""
    from multiprocessing import forkserver, resource_tracker
    if threading.current_thread() is not threading.main_thread():
        forkserver.ensure_running()
        return
    resource_tracker.ensure_running()   # first: it unblocks SIGINT after its own start (and ignores it)
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        forkserver.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class PoolExecutor:
    """``n`` worker processes (forkserver: forked from a clean server process that imported
    the model code once; no fork of a parent that may run threads)."""

    def __init__(self, n: int):
        self.n = n
        self._ex = None

    def _start(self):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        if "forkserver" in mp.get_all_start_methods():
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(["exuwalker.study.worker", "exuwalker.exudyn.bodies"])
            _start_forkserver_sigint_blocked()
        else:
            ctx = mp.get_context("spawn")
        self._ex = ProcessPoolExecutor(max_workers=self.n, mp_context=ctx, initializer=_die_with_parent,
                                       initargs=(os.getpid(),))

    def run(self, fn, specs, finish):
        from concurrent.futures import FIRST_COMPLETED, wait
        if not specs:
            return
        with _sigint_deferred() as hit:
            # starting the processes is not interrupted half-way (a worker whose parent
            # vanished during the handshake prints a traceback); a Ctrl-C stops right after
            if self._ex is None:
                self._start()
            futs = {self._ex.submit(fn, s): s for s in specs}
        try:
            if hit:
                raise KeyboardInterrupt
            while futs:
                done, _ = wait(futs, return_when=FIRST_COMPLETED)
                for f in done:
                    spec = futs.pop(f)
                    try:
                        res = f.result()
                    except Exception as err:           # the worker process died
                        res = failed_result(spec, f"worker failed: {type(err).__name__}: {err}")
                    for s_ in finish(res) or ():
                        futs[self._ex.submit(fn, s_)] = s_
        except BaseException:
            self.kill()
            raise

    def kill(self):
        """Stop at once: cancel what is queued, kill the worker processes."""
        ex, self._ex = self._ex, None
        if ex is None:
            return
        procs = list((getattr(ex, "_processes", None) or {}).values())
        manager = getattr(ex, "_executor_manager_thread", None)
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(Exception):
                p.kill()
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(5)
        with contextlib.suppress(Exception):
            ex.shutdown(wait=True)
        _forget_wakeup(manager)

    def close(self):
        if self._ex is not None:
            self._ex.shutdown(wait=True)
            self._ex = None


def _forget_wakeup(manager) -> None:
    """Drop a stopped pool's manager thread from concurrent.futures' exit hook. Python 3.11's
    hook writes to the wakeup pipe of every such thread still referenced at exit; the pipe of
    a pool killed on Ctrl-C is closed by then, and the hook printed "OSError: Bad file
    descriptor" after "exuwalker: interrupted" (seen once in CI, in the Ctrl-C test while the
    pool started: a traceback frame still held the thread)."""
    if manager is None:
        return
    with contextlib.suppress(Exception):
        import concurrent.futures.process as cfp
        if not manager.is_alive():
            cfp._threads_wakeups.pop(manager, None)


# ----------------------------------------------------------------------------- Dask
class DaskExecutor:
    """Tasks on a Dask cluster: ``scheduler`` an address (connected up front, with a short
    timeout) or ``"local"`` for a LocalCluster of ``workers`` processes. A worker that dies
    costs its running tasks only: the scheduler runs them again on another (or the restarted)
    worker, and a task is recorded as failed only where Dask gives up on it (KilledWorker,
    after ``distributed.scheduler.allowed-failures`` deaths); results already fetched are
    released, so they are not recomputed."""

    def __init__(self, scheduler: str, workers=None):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as err:
            raise ModelError(f"--scheduler {scheduler}: needs the optional extra 'cluster' (Dask): "
                             f"pip install 'exuwalker[cluster]' ({err})") from None
        self.cluster = None
        if scheduler == "local":
            # the cluster starts as a whole (an interrupt half-way left its nannies starting
            # and printed their tracebacks at exit); a Ctrl-C or SIGTERM stops right after
            self.client = None
            with _sigint_deferred() as hit:
                self.cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                            processes=True, dashboard_address=None)
                self.client = Client(self.cluster)
                self.client.register_plugin(_ignore_sigint_plugin())   # Ctrl-C is the driver's to handle
            if hit:
                self.close()
                raise KeyboardInterrupt
            return
        try:
            with _quiet("distributed"):
                self.client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as err:
            why = str(err).split("\n")[0] or type(err).__name__
            raise ModelError(f"--scheduler {scheduler}: cannot connect within {CONNECT_TIMEOUT_S} s "
                             f"({why})") from None
        except Exception as err:                       # noqa: BLE001 - a bad address, or not a scheduler
            why = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"[:200]
            raise ModelError(f"--scheduler {scheduler}: not the address of a Dask scheduler ({why})") from None

    def run(self, fn, specs, finish):
        from dask.distributed import as_completed
        by_key = {}

        def submit(s):
            f = self.client.submit(fn, s, key=f"exuwalker-task-{s['task']['id']}-{os.getpid()}-{id(specs)}",
                                   pure=False)
            by_key[f.key] = s
            return f
        futs = as_completed([submit(s) for s in specs])
        try:
            with _sigint_sets_flag():
                for f in futs:
                    try:
                        res = f.result()
                    except Exception as err:           # the worker died or the task was lost
                        res = failed_result(by_key[f.key], f"worker failed: {type(err).__name__}: {err}")
                    # the scheduler forgets a fetched result: a worker that dies later holding it
                    # costs nothing (Dask recomputes a lost result the client still references)
                    f.release()
                    for s_ in finish(res) or ():
                        futs.add(submit(s_))
        except BaseException:
            self.close()                               # drops the futures, stops a local cluster
            raise

    def close(self):
        with _quiet("distributed"), _quiet("tornado"), _quiet("asyncio"):
            if self.client is not None:
                with contextlib.suppress(Exception):
                    self.client.close()
                self.client = None
            if self.cluster is not None:
                with contextlib.suppress(Exception):
                    self.cluster.close()
                self.cluster = None


def _ignore_sigint_plugin():
    """Dask worker plugin for a local cluster: its worker processes share the terminal's
    process group, but Ctrl-C is the driver's to handle (it closes the cluster, which cancels
    the running tasks without a warning per task). The scheduler lives in the driver: a local
    worker that cannot reach it is one whose driver is exiting (seen under load after a
    Ctrl-C: "Failed to communicate with scheduler during heartbeat" with a traceback per
    worker), so the worker's own logger is silenced; task errors reach the driver through
    their futures."""
    from dask.distributed import WorkerPlugin

    class IgnoreSigint(WorkerPlugin):
        name = "exuwalker-ignore-sigint"

        def setup(self, worker):
            with contextlib.suppress(ValueError):          # not in the main thread
                signal.signal(signal.SIGINT, signal.SIG_IGN)
            logging.getLogger("distributed.worker.state_machine").setLevel(logging.ERROR)
            logging.getLogger("distributed.worker").setLevel(logging.CRITICAL + 1)
    return IgnoreSigint()


@contextlib.contextmanager
def _quiet(logger: str):
    """Silence a library logger (connection retries, shutdown chatter) for a moment."""
    lg = logging.getLogger(logger)
    old = lg.level
    lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        lg.setLevel(old)


def make_executor(workers=None, scheduler=None, n_tasks: int = 1):
    """The executor for ``workers`` processes (None: all cores; 1: this process) or a Dask
    ``scheduler``; a Dask scheduler is connected here (before any results are written)."""
    if scheduler:
        return DaskExecutor(scheduler, workers)
    n = workers or os.cpu_count() or 1
    n = max(1, min(n, n_tasks))
    return SerialExecutor() if n == 1 else PoolExecutor(n)
