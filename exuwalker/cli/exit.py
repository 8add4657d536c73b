"""How an ``exuwalker`` command ends: its exit status, the one line on stderr, and with
``--json`` a JSON object on stdout also when it fails.

Exit statuses (docs: README, "Exit status"):

=====  ==============================================================================
0      done: the walk, the gait, the validation, the study as asked
1      a physical or numerical outcome: the walker fell, no (stable) gait, a validation
       beyond its tolerance, tasks of a study failed
2      bad input (model or study file, arguments, output paths), before any work;
       also a missing optional extra
74     an output could not be written (disk full, file-size limit, read-only): nothing
       partial is left behind (EX_IOERR of sysexits.h)
130    interrupted (Ctrl-C, SIGINT)
143    terminated (SIGTERM): handled exactly as SIGINT
=====  ==============================================================================

SIGTERM is turned into SIGINT's path: the handler records it and raises
:class:`Terminated` (a ``KeyboardInterrupt``), so that every place that cleans up after a
Ctrl-C (worker pools killed, temporary files removed, Exudyn's solver left) does the same.
"""
from __future__ import annotations

import contextlib
import errno
import json
import signal
import sys
import threading

__all__ = ["EXIT_OK", "EXIT_OUTCOME", "EXIT_BAD_INPUT", "EXIT_WRITE_FAILED", "EXIT_INTERRUPTED",
           "EXIT_TERMINATED", "Terminated", "sigterm_as_interrupt", "run_guarded", "json_requested",
           "WRITE_ERRNOS"]

EXIT_OK, EXIT_OUTCOME, EXIT_BAD_INPUT = 0, 1, 2
EXIT_WRITE_FAILED = 74
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 128 + signal.SIGTERM

#: errors of a write that the environment refused (not a bug): one line, exit 74
WRITE_ERRNOS = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EROFS, errno.EIO}


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where SIGINT raises KeyboardInterrupt."""


_TERMINATED = threading.Event()


def terminated() -> bool:
    """Has this process received SIGTERM (since :func:`sigterm_as_interrupt` was entered)?"""
    return _TERMINATED.is_set()


@contextlib.contextmanager
def sigterm_as_interrupt():
    """In the main thread: SIGTERM takes SIGINT's path. The SIGTERM handler records the signal
    and calls the SIGINT handler in place at that moment (the default one raises
    KeyboardInterrupt; a study's or Exudyn's own handler sets its flag and raises), so a
    terminated run stops and cleans up as an interrupted one does."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _TERMINATED.clear()

    def handler(signum, frame):
        _TERMINATED.set()
        h = signal.getsignal(signal.SIGINT)
        if callable(h) and h is not signal.default_int_handler:
            h(signal.SIGINT, frame)          # a handler of our own: it raises, or defers as for Ctrl-C
            return
        raise Terminated                     # default or ignored SIGINT: stop here

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def json_requested(argv) -> bool:
    """Did the command line ask for ``--json`` (also when it did not parse)?"""
    return any(a == "--json" for a in argv or ())


class _Tracked:
    """stdout, remembering whether anything was written (the JSON of a command that failed
    after printing it is not followed by a second object)."""

    def __init__(self, stream):
        self._s, self.written = stream, False

    def write(self, text):
        if text:
            self.written = True
        return self._s.write(text)

    def __getattr__(self, name):
        return getattr(self._s, name)


def _write_error(err: OSError) -> str:
    where = err.filename if err.filename else "an output file"
    return f"cannot write {where}: {err.strerror or err}"


def run_guarded(func, args, want_json: bool, model_error) -> int:
    """Run ``func(args)`` and map how it ends to the exit status and the one-line message
    (module docstring); with ``want_json`` a failure also prints ``{"error": ..., "exit_status":
    ...}`` on stdout unless the command printed its JSON already."""
    out = _Tracked(sys.stdout)
    sys.stdout = out
    try:
        with sigterm_as_interrupt():
            try:
                return func(args)
            except KeyboardInterrupt:
                if isinstance(sys.exc_info()[1], Terminated) or terminated():
                    raise Terminated from None
                raise
    except model_error as err:
        msg, rc = str(err), EXIT_BAD_INPUT
    except Terminated:
        msg, rc = "terminated", EXIT_TERMINATED
    except KeyboardInterrupt:
        msg, rc = ("terminated", EXIT_TERMINATED) if terminated() else ("interrupted", EXIT_INTERRUPTED)
    except BrokenPipeError:
        return EXIT_OK
    except OSError as err:
        if err.errno not in WRITE_ERRNOS:
            raise
        msg, rc = _write_error(err), EXIT_WRITE_FAILED
    finally:
        sys.stdout = out._s
    print(f"exuwalker: {msg}", file=sys.stderr)
    if want_json and not out.written:
        print(json.dumps({"error": msg, "exit_status": rc}))
    return rc
