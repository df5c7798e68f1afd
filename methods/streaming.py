"""On-line monitoring: a fitted detector's streaming form, its generator's step composed with
its rule's step.

    stream = start(detector)      # any fitted detector whose class streams
    alarm, isolated, statistic = stream.step(t_s, u_v, x_m, p1_pa, p2_pa)

A stream composes two per-sample steps on one constant state, both numba functions:

1. the generator's, the detector class's ``stream_step`` on the state its ``stream_state``
   packs: the measured sample (SI: s, V, m, Pa, Pa) -> its status (`methods.stream_common`)
   and the chamber residuals e1, e2 (Pa), plus the NIS if the rule needs it;
2. the rule's, ``stream_step`` of the class of the fitted rule ``detector.decision_``
   (`methods.decision.base`): (t, e1, e2, sgn, nis) -> (alarm, isolated code) and its
   statistic, with sgn = sign(p1 - p2) of the measured pressures (the ``dp_sign`` context of
   `methods.base.ResidualDetector`). A rule on the generator's own outputs (the leak-augmented
   EKF's z-scores) reads them at the index the class names by ``stream_output_offset``.

`composed_step` builds, per (generator step, rule step) pair, the numba function of one sample
calling both: a module generated from `methods.stream_template` with the pair bound in, which
numba caches on disk (compiled once, then loaded by every later process). Both
replicate the batch arithmetic in
its order (each shares its per-sample function with its batch kernel), so alarms and isolated
kinds are bit-identical to `detector.run` on the same trial while the generator stays ok.
`run` clears every alarm of a trial whose generator later diverges (or gives a non-finite
residual), which a stream cannot know in advance: a stream reports ``status`` 'diverged' (or
'error') from the sample it happens on, raises no alarm from that sample on, and stops the
generator.

The whole state (a header, the generator's state, the rule's, the statistic) is one float64
array, its size fixed at `start` (rings of the rule's windows and a buffer of the samples up to
the reference end), so memory does not grow with the stream and the cost per sample is
constant (plus a one-off pass over the buffer at the reference end).

`step` returns ``alarm`` (bool, the raw alarm: the metrics count one that holds ``hold_s``),
``isolated`` (int, -1 or a label code of `datasets.faults.KINDS`) and ``statistic``, a tuple of
the rule's statistic at the sample (its ``stream_state`` says how many). Samples must come at
the calibration's period: a gap or another rate raises ValueError.

Bad samples (`methods.bad_samples`: a value or the time not finite, or a value outside the
physical bounds of the detector's nominal plant) are skipped as `run` skips them: the
generator steps through one with the last good input (it starts at the first good sample)
and no measurement (NaN, a class with ``predicts_missing``) or the last good one held (any
other), the rule holds its state, and `step` returns the last good sample's alarm, isolated
kind and statistic (NaN before the first good sample). ``last_bad`` says whether the sample
just stepped was bad, `why_bad` why, ``n_bad`` how many were; a bad sample with a finite time
still has to lie on the grid, one without takes the next slot of it.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.util
import inspect
import math
import os
import sys
from pathlib import Path

import numpy as np
from numba import njit

from datasets.numba_cache import composed_dir
from datasets.sample_bounds import sample_bounds, why_bad
from methods.decision.base import STREAM_BUFFER_FULL
from methods.stream_common import ST_OK, STATUS

__all__ = ["Stream", "composed_step", "sample_ok", "start"]

# Header of the state array: sample count, first time, period, half period (the grid
# tolerance), generator status, offsets of the rule's state and of the statistic, its length,
# the generator's own sample count, the last good input, the held alarm and isolated code, the
# last sample's bad flag, the count of bad samples, whether the grid has started, the last good
# measurements x, p1, p2, then the bad-sample bounds (`datasets.sample_bounds.BOUND_NAMES`)
(H_J, H_T0, H_DT, H_HALF, H_STATUS, H_ROFF, H_SO, H_NSTAT, H_GJ, H_U, H_ALARM, H_ISO, H_BAD,
 H_NBAD, H_T0SET, H_X, H_P1, H_P2, H_BOUNDS) = range(19)
H_SIZE = H_BOUNDS + 5
ERR_GRID = -2  # a sample off the sample grid
BAD_FLAG = 2  # added to the composed step's alarm (0/1) for a bad sample


@njit(cache=True, inline="always")
def sample_ok(buf, t, u, x, p1, p2):
    """Whether a stream sample is good: its time finite and its values within the bounds at
    buf[H_BOUNDS:] (NaN compares False), as `datasets.sample_bounds.bad_sample_mask`."""
    b = H_BOUNDS
    return (math.isfinite(t) and abs(u) <= buf[b + 4] and x >= buf[b + 2] and x <= buf[b + 3]
            and p1 >= buf[b] and p1 <= buf[b + 1] and p2 >= buf[b] and p2 <= buf[b + 1])


@functools.lru_cache(maxsize=None)
def composed_step(generator_step, rule_step, predicts_missing=True):
    """The numba function ``(buf, t, u, x, p1, p2) -> (alarm 0/1, isolated code)`` of one stream
    sample, the generator's step composed with the rule's (`methods.stream_template` says what
    it does): a copy of that template bound to this pair, written once per version of the
    kernels' sources (`datasets.numba_cache.composed_dir`) and imported, so that numba caches
    the composition on disk. Both steps must be module-level numba functions (ValueError)."""
    # the two steps' own source files enter the module's text (and so its name): numba checks
    # only the generated file, and a step from outside datasets/ and methods/ (a plugin's) is
    # not in the kernel digest that names the directory
    sources = hashlib.sha256(b"".join(Path(inspect.getfile(f.py_func)).read_bytes()
                                      for f in (generator_step, rule_step))).hexdigest()[:16]
    lines = {"sources": f"# steps' sources: {sources}",
             "generator": f"from {_where(generator_step)} import {generator_step.__name__} as generator_step",
             "rule": f"from {_where(rule_step)} import {rule_step.__name__} as rule_step",
             "predicts_missing": f"PREDICTS_MISSING = {bool(predicts_missing)}"}
    source = []
    for line in _TEMPLATE.read_text().splitlines():
        tag = line.rsplit("# @", 1)[1] if "# @" in line else None
        source.append(lines[tag] + f"  # @{tag}" if tag in lines else line)
    text = "\n".join(source) + "\n"
    name = "leakbench_stream_" + hashlib.sha256(text.encode()).hexdigest()[:16]
    path = composed_dir() / f"{name}.py"
    if not path.exists() or path.read_text() != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)  # atomic: another process may be writing the same text
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module.step


_TEMPLATE = Path(__file__).with_name("stream_template.py")


def _where(fn) -> str:
    """The module that holds the numba function ``fn`` under its own name; ValueError else."""
    py = getattr(fn, "py_func", None)
    module = getattr(py, "__module__", None)
    if py is None or module is None or "<locals>" in py.__qualname__ \
            or getattr(sys.modules.get(module), py.__name__, None) is not fn:
        raise ValueError(f"a stream step must be a module-level numba function, got {fn!r}")
    return module


def _stream_steps(detector):
    """(generator step, fitted rule, rule step) of a detector; NotImplementedError naming a
    detector (or rule) whose class has no stream step, RuntimeError for an unfitted one."""
    cls = type(detector)
    name = getattr(detector, "name", cls.__name__)
    gen_step = getattr(cls, "stream_step", None)
    if gen_step is None:
        raise NotImplementedError(f"no streaming form for {name}: {cls.__name__} has no "
                                  f"stream_step")
    rule = getattr(detector, "decision_", None)
    if rule is None:
        raise RuntimeError(f"start() needs a fitted detector ({name} is not fitted)")
    rule_step = getattr(type(rule), "stream_step", None)
    if rule_step is None:
        raise NotImplementedError(f"no streaming form for {name}'s decision rule "
                                  f"{type(rule).__name__}")
    return gen_step, rule, rule_step


class Stream:
    """The streaming form of a fitted detector (see the module doc)."""

    def __init__(self, detector):
        gen_step, rule, rule_step = _stream_steps(detector)
        dt = float(rule.dt_s_)
        gstate = np.asarray(detector.stream_state(dt, tuple(rule.needs)), dtype=np.float64)
        out = getattr(type(detector), "stream_output_offset", None)
        rstate, n_stat = rule.stream_state(dt, -1 if out is None else H_SIZE + int(out))
        head = np.zeros(H_SIZE)
        head[H_DT] = dt
        head[H_HALF] = 0.5 * dt
        head[H_STATUS] = ST_OK
        head[H_ROFF] = H_SIZE + gstate.size
        head[H_SO] = H_SIZE + gstate.size + rstate.size
        head[H_NSTAT] = n_stat
        head[H_ISO] = -1
        self.bounds = sample_bounds(detector.plant_)
        head[H_BOUNDS:H_BOUNDS + 5] = self.bounds
        # NaN until the first good sample, as the batch's statistic before it
        self.buf = np.ascontiguousarray(np.concatenate([head, gstate, rstate,
                                                        np.full(n_stat, np.nan)]))
        self.dt_s = dt
        self.n_statistic = int(n_stat)
        self.method = getattr(detector, "name", type(detector).__name__)
        self.rule = getattr(rule, "name", type(rule).__name__)
        self._step = composed_step(gen_step, rule_step,
                                   bool(getattr(type(detector), "predicts_missing", False)))
        # the statistic's slots, read as Python floats (a memoryview is the cheapest way)
        so = int(head[H_SO])
        self._statistic = memoryview(self.buf)[so:so + self.n_statistic]
        self.last_bad = False  # whether the last sample stepped was bad (`methods.bad_samples`)

    @property
    def n_samples(self) -> int:
        return int(self.buf[H_J])

    @property
    def status(self) -> str:
        return STATUS[int(self.buf[H_STATUS])]

    @property
    def memory_bytes(self) -> int:
        return self.buf.nbytes

    @property
    def n_bad(self) -> int:
        """The number of bad samples so far."""
        return int(self.buf[H_NBAD])

    def slot_time(self, j: int):
        """The grid time (s) of the stream's sample j (None before any finite time)."""
        return float(self.buf[H_T0] + j * self.dt_s) if self.buf[H_T0SET] else None

    def why_bad(self, t_s, u_v, x_m, p1_pa, p2_pa) -> str:
        """Why a sample is bad ('' if it is good): its first offending value and the bound."""
        if not np.isfinite(t_s):
            return f"t_s={float(t_s)!r} not finite"
        return why_bad(self.bounds, u_v, x_m, p1_pa, p2_pa)

    def step(self, t_s, u_v, x_m, p1_pa, p2_pa):
        """(alarm, isolated, statistic) after the sample at t_s (s) with input u_v (V),
        position x_m (m) and pressures p1_pa, p2_pa (Pa)."""
        flags, iso = self._step(self.buf, t_s, u_v, x_m, p1_pa, p2_pa)
        if iso < -1:
            self._raise(iso, t_s)
        self.last_bad = flags >= BAD_FLAG
        return (flags & 1) == 1, iso, tuple(self._statistic)

    def advance(self, t_s, u_v, x_m, p1_pa, p2_pa):
        """`step` without the statistic, (alarm, isolated): for a caller that reads
        `statistic` only now and then (the monitor, at its events). The same lines as `step`
        rather than a call from it: a Python call is a tenth of a step's cost."""
        flags, iso = self._step(self.buf, t_s, u_v, x_m, p1_pa, p2_pa)
        if iso < -1:
            self._raise(iso, t_s)
        self.last_bad = flags >= BAD_FLAG
        return (flags & 1) == 1, iso

    @property
    def statistic(self) -> tuple:
        """The statistic after the last sample (floats; NaN before the first good sample)."""
        return tuple(self._statistic)

    def _raise(self, code, t_s):
        j = self.n_samples
        if code == ERR_GRID:
            raise ValueError(f"sample {j} at t = {t_s} s is off the {self.dt_s:g} s grid "
                             f"started at {self.buf[H_T0]} s (a gap or another sample rate)")
        if code == STREAM_BUFFER_FULL:
            raise ValueError(f"sample {j} at t = {t_s} s: the stream began before t = 0 s, "
                             f"earlier than its buffer up to the reference end holds")
        raise ValueError(f"sample {j} at t = {t_s} s: stream error {code}")


def start(detector) -> Stream:
    """The streaming form of a fitted detector: its class's ``stream_step`` composed with its
    fitted rule's (see the module doc). NotImplementedError for a detector whose class has no
    stream step; RuntimeError for an unfitted one."""
    return Stream(detector)
