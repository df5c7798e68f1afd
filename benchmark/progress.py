"""Progress on stderr: `tqdm` bars for the long phases of a job, off with `progress=false`.

- `bar(total, desc, enabled)`: a bar with a rate and an ETA (trials simulated, trials filtered,
  jobs of a sweep, evaluations of an identification). On a terminal it redraws in place; into a
  file or a pipe (CI logs, tests) it writes a line at most every `LOG_INTERVAL_S` and at the end,
  so a log holds a few lines per phase, not thousands.
- `JobLines(total, enabled)`: one line per job of a sweep as it starts, "sweep: job 3/12"
  with tqdm's meter (done, elapsed, time left, time per job): a sweep's jobs print their own
  lines and bars, which a redrawn bar would garble.
- `compile_notices(enabled)`: while numba compiles a kernel that its on-disk cache does not hold
  (the first run after an install or a change of the kernel's source), a line saying so: a
  compilation can take tens of seconds with nothing else to show for it. Its length cannot be
  known in advance, so the line gives the kernel's name and, once done, its time.

`tqdm` is imported on first use: a job that shows no bar does not pay for it.
"""
from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager

__all__ = ["JobLines", "LOG_INTERVAL_S", "Silent", "bar", "compile_notices", "is_terminal"]

LOG_INTERVAL_S = 10.0  # seconds between a bar's lines when stderr is not a terminal


def is_terminal(stream=None) -> bool:
    """True if ``stream`` (default stderr) is an interactive terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class Silent:
    """What `bar` gives when progress is off: counts like a bar and prints nothing (and does
    not import tqdm)."""

    def __init__(self, total=None):
        self.total = total
        self.n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def bar(total, desc: str, enabled: bool = True, unit: str = "trial"):
    """A `tqdm` bar on stderr over ``total`` units (None: unknown, no ETA), or a `Silent` one
    when not ``enabled``. Use as a context manager or call ``close()``."""
    if not enabled:
        return Silent(total)
    from tqdm import tqdm

    terminal = is_terminal()
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr,
                leave=True, dynamic_ncols=terminal, ncols=None if terminal else 100,
                mininterval=0.2 if terminal else LOG_INTERVAL_S,
                maxinterval=LOG_INTERVAL_S if not terminal else 10.0)


class JobLines:
    """Per-job progress lines of a sweep of ``total`` jobs (None: unknown) on stderr, from the
    process that made it only: a launcher that runs jobs in worker processes (joblib, submitit)
    hands each a copy, which knows nothing of the other jobs and stays silent."""

    def __init__(self, total, enabled: bool = True):
        self.total = total
        self.enabled = enabled
        self.done = 0
        self.t0 = time.perf_counter()
        self.pid = os.getpid()

    def line(self) -> str:
        """"job i/N" and the meter of the jobs done so far (elapsed<left, s/job)."""
        from tqdm import tqdm

        meter = tqdm.format_meter(self.done, self.total, time.perf_counter() - self.t0,
                                  unit="job", ncols=0)
        of = f"/{self.total}" if self.total else ""
        return f"sweep: job {self.done + 1}{of}; done {meter.strip()}"

    def started(self) -> None:
        if self.enabled and os.getpid() == self.pid:
            print(self.line(), file=sys.stderr, flush=True)

    def finished(self) -> None:
        if os.getpid() == self.pid:
            self.done += 1


def _write(line: str) -> None:
    """A line on stderr that a bar being drawn there does not garble (`tqdm.write`)."""
    from tqdm import tqdm

    tqdm.write(line, file=sys.stderr)
    sys.stderr.flush()


@contextmanager
def compile_notices(enabled: bool = True):
    """For the block, a stderr line per numba kernel compiled because its cache lacks it:
    "compiling <kernel> (first use; cached afterwards)", then its time. Nothing otherwise."""
    if not enabled:
        yield
        return
    from numba.core import event

    class Notices(event.Listener):
        def __init__(self):
            self.depth = 0
            self.t0 = 0.0

        def on_start(self, ev):
            self.depth += 1
            if self.depth == 1:  # the outermost compilation: the kernel a job called
                d = ev.data.get("dispatcher")
                name = getattr(getattr(d, "py_func", None), "__qualname__", "a kernel")
                module = getattr(getattr(d, "py_func", None), "__module__", "")
                self.t0 = time.perf_counter()
                _write(f"compiling {module}.{name} with numba (first use; cached afterwards)...")

        def on_end(self, ev):
            self.depth -= 1
            if self.depth == 0:
                _write(f"  compiled in {time.perf_counter() - self.t0:.1f} s")

    listener = Notices()
    event.register("numba:compile", listener)
    try:
        yield
    finally:
        event.unregister("numba:compile", listener)
