"""How `python -m benchmark` leaves: its exit handlers, then no interpreter teardown.

After the command's work, CPython's finalization (clearing every module's globals and
collecting what numba, llvmlite, pandas and Hydra built) took 0.25-0.30 s of the main job's
2.7 s, and nothing in it is the benchmark's: every file a job writes is closed when written.
`leave` runs what an exit must run (the ``atexit`` handlers: logging's flush and close,
Hydra's log files among them, the status line's erasure, multiprocessing's join of its
children), flushes stdout and stderr, and ends the process with ``os._exit``. Where another
thread or a child process is still alive (a launcher's pool), it leaves as Python does
(``sys.exit``), so that nothing is cut short. Only the command line's own process leaves so:
`benchmark.cli.main` called in a process of its own (a test, a notebook) returns or raises as
before.
"""
from __future__ import annotations

import atexit
import multiprocessing
import os
import sys
import threading

__all__ = ["exit_status", "leave"]


def exit_status(code) -> int:
    """The process status of a `SystemExit` code: None 0, an int itself, anything else 1
    (Python prints that message to stderr; `leave` does too)."""
    if code is None:
        return 0
    return code if isinstance(code, int) else 1


def leave(code=None) -> None:
    """End the process with ``code`` (as `SystemExit` takes it) after the exit handlers,
    skipping the interpreter's teardown when no other thread or child process is alive."""
    if threading.active_count() > 1 or multiprocessing.active_children():
        sys.exit(code)
    if code is not None and not isinstance(code, int):
        print(code, file=sys.stderr)
    status = exit_status(code)
    try:
        atexit._run_exitfuncs()  # what Python runs at exit, in its order (last registered first)
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe has nothing left to flush into
                pass
        os._exit(status)
