"""The measurements of many simulated trials, made a chunk at a time as a detector asks for them.

A calibration set is hundreds of 40 s trials (500 by default, 4 bytes x 4 signals x 40,000
samples each: 320 MB of measurements, and a residual generator's output is larger still). A
detector fits by walking over it a chunk of trials at a time (`select`), so nothing needs the
whole set in memory at once: `ChunkedMeasurements` simulates each chunk (or loads it from the
trial cache) when it is first selected, keeps the last `KEPT_CHUNKS` in memory (one: a walk
over the set in order reloads nothing, and a selection spread over chunks visits each once),
and reloads an older one from the cache. The chunks are the simulator's own
(`datasets.simulator.CHUNK` trials from index 0), so they are the cache's files whether a set
is simulated here or in one `simulate` call, and the numbers are the same either way.

It offers what a detector reads of a `datasets.batch.Measurements` (``t_s, dt_s, n_trials,
n_samples, select``); the whole arrays (``u_v, x_m, p1_pa, p2_pa``) are assembled on first use,
for a method that reads them whole. ``digest`` names the set exactly (scenario, seed, role,
trials and simulator version), so a residual generator's memo (`methods.base`) keys its output
by it instead of hashing the bytes.
"""
from __future__ import annotations

import hashlib
import time
from collections import OrderedDict

import numpy as np

from benchmark.progress import bar
from datasets.batch import Measurements, TrialBatch
from datasets.simulator import CHUNK, simulate

__all__ = ["ChunkedMeasurements", "KEPT_CHUNKS", "simulate_with_progress"]

KEPT_CHUNKS = 1  # chunks held in memory: a walk over the set in order reloads none


def simulate_with_progress(scenario, seed: int, role: int, n_trials: int, cache=None,
                           progress: bool = False, desc: str = "trials", split: str = "dev"):
    """`datasets.simulator.simulate` of trials ``range(n_trials)`` in seed namespace ``split``
    (the same chunks, the same TrialBatch), with a bar over the trials when they span more than
    one chunk."""
    if n_trials <= CHUNK:
        return simulate(scenario, seed, role, range(n_trials), cache=cache, split=split)
    parts = []
    with bar(n_trials, desc, enabled=progress) as shown:
        for lo in range(0, n_trials, CHUNK):
            parts.append(simulate(scenario, seed, role, range(lo, min(lo + CHUNK, n_trials)),
                                  cache=cache, split=split))
            shown.update(parts[-1].n_trials)
    return TrialBatch.concat(parts)


class ChunkedMeasurements:
    """Trials ``range(n_trials)`` of ``role`` under ``seed`` in ``scenario``, simulated (or
    loaded from ``cache``, a `datasets.cache.TrialCache` or None) a chunk at a time.

    ``chunk``: trials per chunk (default the simulator's, whose chunks are the cache's files).
    ``progress``: a bar over the trials made ready (simulated or loaded the first time).
    ``source_s``: the seconds spent simulating and loading so far, so that a caller can tell a
    fit's own time from the simulation it waited for.
    """

    def __init__(self, scenario, seed: int, role: int, n_trials: int, cache=None,
                 progress: bool = False, desc: str = "trials", chunk: int = CHUNK,
                 split: str = "dev"):
        if n_trials < 1 or chunk < 1:
            raise ValueError(f"n_trials and chunk must be >= 1, got {n_trials}, {chunk}")
        self.chunk = int(chunk)
        self._scenario = scenario  # private: a detector sees measurements only
        self._seed = int(seed)
        self._role = int(role)
        self._split = str(split)
        self._split_key = () if self._split == "dev" else (self._split,)  # as the trial cache
        self.n_trials = int(n_trials)
        self.cache = cache
        self.source_s = 0.0
        self._kept: OrderedDict = OrderedDict()
        self._made = set()
        self._whole = None
        self._bar = bar(self.n_trials, desc, enabled=progress)
        self.digest = hashlib.sha256(
            f"{scenario.key(self._seed, self._role, *self._split_key)}:{self.n_trials}".encode()).hexdigest()
        first = self._chunk(0)
        self.t_s = first.t_s
        self.dt_s = first.dt_s
        self.n_samples = first.n_samples

    # ---- chunks ---------------------------------------------------------------------------
    def _chunk(self, c: int):
        """The TrialBatch of chunk c (trials c*chunk .. min((c+1)*chunk, n) - 1)."""
        part = self._kept.get(c)
        if part is not None:
            self._kept.move_to_end(c)
            return part
        t0 = time.perf_counter()
        lo = c * self.chunk
        part = simulate(self._scenario, self._seed, self._role,
                        range(lo, min(lo + self.chunk, self.n_trials)), cache=self.cache,
                        split=self._split)
        self.source_s += time.perf_counter() - t0
        self._kept[c] = part
        while len(self._kept) > (self.n_chunks if self.cache is None else KEPT_CHUNKS):
            self._kept.popitem(last=False)  # without a cache every chunk stays: nothing reloads it
        if c not in self._made:
            self._made.add(c)
            self._bar.update(part.n_trials)
            if len(self._made) == self.n_chunks:
                self._bar.close()
        return part

    @property
    def n_chunks(self) -> int:
        return -(-self.n_trials // self.chunk)

    def close(self) -> None:
        """Close the progress bar (if not every chunk was made) and free the kept chunks."""
        self._bar.close()
        self._kept.clear()
        self._whole = None

    # ---- what a detector reads ------------------------------------------------------------
    def select(self, idx) -> Measurements:
        """The measurements of trials ``idx`` (in that order), made chunk by chunk."""
        idx = np.atleast_1d(np.asarray(idx, dtype=np.int64))
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_trials):
            raise IndexError(f"trial index out of range 0..{self.n_trials - 1}")
        chunks = idx // self.chunk
        if idx.size and chunks[0] == chunks[-1] and np.array_equal(idx, np.arange(idx[0], idx[-1] + 1)):
            # consecutive trials of one chunk (a detector's walk over the set): views, no copy,
            # as a detector gets an evaluation batch's own arrays
            m = self._chunk(int(chunks[0])).measurements()
            lo, hi = int(idx[0] - chunks[0] * self.chunk), int(idx[-1] - chunks[0] * self.chunk + 1)
            return Measurements(m.t_s, m.dt_s, m.u_v[lo:hi], m.x_m[lo:hi], m.p1_pa[lo:hi],
                                m.p2_pa[lo:hi], None if m.ps_pa is None else m.ps_pa[lo:hi])
        parts = {}
        for c in dict.fromkeys(chunks.tolist()):  # in order of first appearance
            m = self._chunk(c).measurements()
            parts[c] = m.select(idx[chunks == c] - c * self.chunk)
        if len(parts) == 1:
            return next(iter(parts.values()))
        # rows in the order asked: concatenate per chunk, then put each row back in its place
        order = np.concatenate([np.flatnonzero(chunks == c) for c in parts])
        joined = Measurements.concat(parts.values())
        inverse = np.empty_like(order)
        inverse[order] = np.arange(order.size)
        return joined.select(inverse)

    def _all(self) -> Measurements:
        if self._whole is None:
            self._whole = Measurements.concat(
                [self._chunk(c).measurements() for c in range(self.n_chunks)])
        return self._whole

    @property
    def u_v(self):
        return self._all().u_v

    @property
    def x_m(self):
        return self._all().x_m

    @property
    def p1_pa(self):
        return self._all().p1_pa

    @property
    def p2_pa(self):
        return self._all().p2_pa

    @property
    def ps_pa(self):
        return self._all().ps_pa
