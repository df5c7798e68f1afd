"""A job's trial figures drawn in forked processes, matplotlib imported while the job evaluates.

The main job's two trial figures cost about a second in its own process: matplotlib's import
(about 0.4 s) and two renders (about 0.3 s each), after an evaluation that leaves the second
core idle. `FigureWorker` forks a process before the evaluation that imports matplotlib
meanwhile; once the detections exist it is sent the shown trials alone
(`benchmark.figures.shown_trials`: the batch, detections and rows of those trials) and draws
them, one figure per process (it forks once more per further figure), and the job waits for
every figure before it writes its summary. Where ``os.fork`` does not exist, or the worker is
disabled, `benchmark.figures.paper_style` runs in the job's own process: the figures are the
same bytes either way (tests/benchmark/test_figure_worker.py).

A forked process never returns into the job: it ends with ``os._exit`` (no atexit handler,
no buffered output of the job's flushed twice) and reports one pickled
``("ok", value)`` or ``("error", message)`` through a pipe.
"""
from __future__ import annotations

import os
import pickle
from functools import partial
from pathlib import Path

from benchmark import figures

__all__ = ["FigureError", "FigureWorker"]


class FigureError(RuntimeError):
    """A figure process failed; the message is its exception's first line."""


class _Child:
    """A forked process running one function; `result` waits for it and returns its value
    (or raises `FigureError` with its error)."""

    def __init__(self, fn, close=()):
        r, w = os.pipe()
        self.pid = os.fork()
        if self.pid == 0:  # the child: run, report, leave without returning into the job
            code = 1
            try:
                os.close(r)
                for fd in close:
                    os.close(fd)
                with os.fdopen(w, "wb") as out:
                    try:
                        value, code = ("ok", fn()), 0
                    except BaseException as e:  # noqa: BLE001 - reported to the job
                        first = (str(e).splitlines() or [""])[0]
                        value = ("error", f"{type(e).__name__}: {first}".rstrip(": "))
                    pickle.dump(value, out, protocol=pickle.HIGHEST_PROTOCOL)
            finally:
                os._exit(code)
        os.close(w)
        self._fd = r

    def result(self):
        with os.fdopen(self._fd, "rb") as f:
            data = f.read()
        _, status = os.waitpid(self.pid, 0)
        if not data:
            raise FigureError(f"the figure process ended without a result (wait status {status})")
        kind, value = pickle.loads(data)
        if kind == "error":
            raise FigureError(value)
        return value


def _draw(batch, det, out_dir, rule, metrics_cfg, rows) -> list:
    return [str(p) for p in figures.paper_style(batch, det, out_dir, rule, metrics_cfg, rows=rows)]


def _subset(job, idx) -> tuple:
    """The figure job (batch, detections, out_dir, rule, metrics_cfg, rows) of trials ``idx``
    of ``job``'s batch."""
    batch, det, out_dir, rule, metrics_cfg, rows = job
    return (batch.select(idx), det.select(idx), out_dir, rule, metrics_cfg,
            None if rows is None else rows.iloc[list(idx)].reset_index(drop=True))


def _serve(job_fd: int) -> list:
    """The worker: import matplotlib, wait for the job's shown trials, draw one figure per
    process. An empty job pipe (the job ended or failed first) draws nothing."""
    figures.pyplot()
    with os.fdopen(job_fd, "rb") as f:
        try:
            job = pickle.load(f)
        except EOFError:
            return []
    n = job[0].n_trials
    others = [_Child(partial(_draw, *_subset(job, [j]))) for j in range(1, n)]
    written = _draw(*_subset(job, [0])) if n else []
    for child in others:
        written += child.result()
    return written


class FigureWorker:
    """The trial figures of one job (`benchmark.figures.paper_style`'s), drawn by forked
    processes when ``enabled`` and ``os.fork`` exists, else in this process. Create it
    before the evaluation (the fork imports matplotlib meanwhile), call `draw` once, and
    leave it as a context manager (which ends an unused worker)."""

    def __init__(self, enabled: bool = True):
        self._child = self._job_fd = None
        if enabled and hasattr(os, "fork"):
            r, w = os.pipe()
            self._child = _Child(partial(_serve, r), close=(w,))
            os.close(r)
            self._job_fd = w

    def draw(self, batch, det, out_dir, rule, metrics_cfg, rows=None) -> list[Path]:
        """The PNGs of the batch's shown trials written into ``out_dir`` (arguments as
        `benchmark.figures.paper_style`'s); `FigureError` if a figure process failed."""
        if self._child is None:
            return figures.paper_style(batch, det, out_dir, rule, metrics_cfg, rows=rows)
        job = _subset((batch, det, Path(out_dir), rule, metrics_cfg, rows),
                      figures.shown_trials(batch.trials))
        fd, self._job_fd = self._job_fd, None
        with os.fdopen(fd, "wb") as f:
            pickle.dump(job, f, protocol=pickle.HIGHEST_PROTOCOL)
        child, self._child = self._child, None
        return [Path(p) for p in child.result()]

    def close(self) -> None:
        """End a worker that drew nothing (its job pipe closed: it returns at once)."""
        if self._job_fd is not None:
            os.close(self._job_fd)
            self._job_fd = None
        if self._child is not None:
            child, self._child = self._child, None
            try:
                child.result()
            except FigureError:
                pass  # a worker that was never given figures has nothing to report

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
