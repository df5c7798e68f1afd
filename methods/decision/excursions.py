"""The counted alarm runs of a healthy trial at every threshold at once: its held excursions.

A rule's statistic z(t) alarms where z > lambda at monitored samples, and `benchmark.metrics`
counts each maximal alarm run that lasts n_hold samples (one false alarm per counted run). With
h(t) the held statistic (`calibration.held_minimum`: min of z over the last n_hold samples,
-inf at unmonitored or NaN samples and before n_hold samples exist), the counted runs at lambda
are exactly the maximal runs of h > lambda, i.e. the connected parts of the superlevel set
{t : h(t) > lambda}. Their number N(lambda) as a function of lambda is what calibration needs:
the false alarms per hour of a threshold are sum_j N_j(lambda) over the monitored hours.

That function is held exactly by h's excursions (the 0-dimensional persistence pairs of its
superlevel sets): every local peak of h, at level ``birth``, starts a run as lambda falls below
it, and that run merges into a run of a higher peak when lambda falls below ``death``, the
higher of the two lowest points between the peak and the nearest higher peak on either side
(-inf for the trial's highest peak, and on a side with no higher peak). So

    N(lambda) = #{excursions with death <= lambda < birth}.

`held_excursions` keeps each trial's ``EXCURSIONS_PER_TRIAL`` highest excursions and the level
below which that is not all of them (``floor``): N is exact for lambda >= floor. Only a local
peak of h can start an excursion, and a held statistic has few (a run must outlast the hold),
so each trial's h is first reduced to its peaks and the minima of the gaps between them
(`_turning_points`), and the nearest higher peaks are searched among those.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

__all__ = ["EXCURSIONS_PER_TRIAL", "Excursions", "held_excursions", "held_peak"]

# A trial with more separate excursions above a threshold than this would already give a rate
# of over 64 false alarms per trial there; calibration never chooses a threshold that low, so
# the top 64 hold every count it reads (and `Excursions.floor` says where that stops).
EXCURSIONS_PER_TRIAL = 64


@njit(cache=True)
def _held_series(z, monitored, m, h):
    """h[i] = min of y[i - m + 1 : i + 1], y = z where monitored and not NaN, else -inf; -inf
    for i < m - 1 (a monotonic queue of the window's candidate minima: only comparisons)."""
    n = z.shape[0]
    queue = np.empty(n, dtype=np.int64)
    vals = np.empty(n)
    head = 0
    tail = 0
    for i in range(n):
        v = z[i]
        if not monitored[i] or v != v:
            v = -np.inf
        vals[i] = v
        while tail > head and vals[queue[tail - 1]] >= v:
            tail -= 1
        queue[tail] = i
        tail += 1
        if queue[head] <= i - m:
            head += 1
        h[i] = vals[queue[head]] if i >= m - 1 else -np.inf


@njit(cache=True)
def _barriers(h, order, strict, out):
    """out[i] = min of h strictly between i and the nearest sample on the side given by
    ``order`` (indices in the order of the pass) whose value is >= h[i] (> h[i] if
    ``strict``), that sample's own value excluded and h[i] included; -inf if none. One pass
    with a stack of ascending-rank candidates, each carrying the min of h after it (amortised
    O(1) per sample)."""
    n = h.shape[0]
    stack = np.empty(n, dtype=np.int64)
    gap = np.empty(n)  # min of h between stack[s] and the next entry (or the current sample)
    sp = 0
    for q in range(n):
        i = order[q]
        x = h[i]
        while sp > 0 and (h[stack[sp - 1]] <= x if strict else h[stack[sp - 1]] < x):
            sp -= 1
            if sp > 0:
                g = min(gap[sp - 1], h[stack[sp]], gap[sp])
                gap[sp - 1] = g
        if sp > 0:
            out[i] = min(gap[sp - 1], x)
        else:
            out[i] = -np.inf
        stack[sp] = i
        gap[sp] = np.inf
        sp += 1


@njit(parallel=True, cache=True)
def _peak_rows(z, monitored, m, out):
    """out[r] = max of the held series (`_held_series`) of row r: `held_peak`, one trial per
    thread."""
    k, n = z.shape
    for r in prange(k):
        h = np.empty(n)
        _held_series(z[r], monitored, m, h)
        out[r] = h.max() if n else -np.inf


def held_peak(z, monitored, n_hold: int) -> np.ndarray:
    """M (k,): max over the ``monitored (n,)`` samples of the held ``z (k, n)``
    (`calibration.held_minimum` over n_hold samples; -inf if never finite). A trial has a
    counted alarm at lambda iff M > lambda; the same numbers as `held_excursions(...).peak`,
    without the excursions (numba, parallel over trials)."""
    z = np.asarray(z, dtype=np.float64)
    lead = z.shape[:-1]
    z2 = np.ascontiguousarray(z.reshape(-1, z.shape[-1]))
    mon = np.ascontiguousarray(np.broadcast_to(monitored, z.shape[-1:]), dtype=np.bool_)
    out = np.empty(z2.shape[0])
    _peak_rows(z2, mon, max(1, int(n_hold)), out)
    return out.reshape(lead)


@njit(cache=True)
def _turning_points(h, vals, peak):
    """The peaks of h (i with h[i - 1] < h[i] >= h[i + 1], a missing neighbour passing; the
    leftmost sample of a flat top) in order, each gap between them (and before the first,
    after the last) replaced by its minimum: vals[:m], peak[:m] True at the peaks; returns m.

    Only a peak can start an excursion (elsewhere a neighbour's value bounds the run), and the
    minimum of h between two samples is the minimum of the peaks and gap minima between them,
    so `_barriers` on these m values gives each peak the number it gives on h: the same
    value, and the same float but for the sign of a zero, which a minimum of +0.0 and -0.0
    picks by the order of its comparisons. Returns -1 (vals undefined) if h holds both zeros.
    """
    n = h.shape[0]
    m = 0
    low = np.inf
    in_gap = False
    zeros = 0  # bit 1: a +0.0 seen, bit 2: a -0.0
    for i in range(n):
        x = h[i]
        if x == 0.0:
            zeros |= 2 if math.copysign(1.0, x) < 0 else 1
        if x > -np.inf and (i == 0 or h[i - 1] < x) and (i == n - 1 or h[i + 1] <= x):
            if in_gap:
                vals[m] = low
                peak[m] = False
                m += 1
            vals[m] = x
            peak[m] = True
            m += 1
            low = np.inf
            in_gap = False
        else:
            if x < low:
                low = x
            in_gap = True
    if zeros == 3:
        return -1
    if in_gap:
        vals[m] = low
        peak[m] = False
        m += 1
    return m


@njit(parallel=True, cache=True)
def _excursion_rows(z, monitored, m, keep, every_sample, birth, death, floor):
    """`held_excursions` of each row of z (one trial per thread)."""
    k, n = z.shape
    for r in prange(k):
        h = np.empty(n)
        _held_series(z[r], monitored, m, h)
        vals = np.empty(n)
        peak = np.empty(n, dtype=np.bool_)
        nt = -1 if every_sample else _turning_points(h, vals, peak)
        if nt < 0:  # both zeros: the passes over every sample, whose minima pick the zero
            nt = n
            for i in range(n):
                vals[i] = h[i]
                peak[i] = h[i] > -np.inf
        v = vals[:nt]
        fwd = np.arange(nt)
        bwd = fwd[::-1].copy()
        left = np.empty(nt)
        right = np.empty(nt)
        # ties: the leftmost sample of a plateau carries its excursion, the others die at once
        _barriers(v, fwd, False, left)
        _barriers(v, bwd, True, right)
        b = np.empty(nt)
        d = np.empty(nt)
        c = 0
        for i in range(nt):
            lo = max(left[i], right[i])
            if peak[i] and lo < v[i]:
                b[c] = v[i]
                d[c] = lo
                c += 1
        idx = np.argsort(-b[:c], kind="mergesort")
        for q in range(keep):
            if q < c:
                birth[r, q] = b[idx[q]]
                death[r, q] = d[idx[q]]
            else:
                birth[r, q] = -np.inf
                death[r, q] = -np.inf
        floor[r] = b[idx[keep]] if c > keep else -np.inf


@dataclass(frozen=True)
class Excursions:
    """The highest excursions of k trials' held statistics (see the module doc).

    birth (k, K)  excursion peaks, descending per trial (-inf: no more excursions); birth[:, 0]
                  is the trial's maximum M (a counted alarm at lambda iff M > lambda); NaN
                  for a trial left out of calibration
    death (k, K)  the level at which each excursion merges with a higher one (-inf for the
                  highest)
    floor (k,)    N(lambda) of a trial is exact for lambda >= floor (-inf: all are kept)
    """

    birth: np.ndarray
    death: np.ndarray
    floor: np.ndarray

    @property
    def peak(self) -> np.ndarray:
        """M (k,): each trial's highest held statistic."""
        return self.birth[:, 0]

    @property
    def n_trials(self) -> int:
        return int(self.birth.shape[0])

    def runs(self, lam) -> np.ndarray:
        """(k,) int: each trial's counted alarm runs at threshold ``lam`` (scalar)."""
        return ((self.death <= lam) & (lam < self.birth)).sum(axis=1)

    def where(self, valid) -> "Excursions":
        """These excursions with the trials where ``valid (k,)`` is False left out (NaN)."""
        valid = np.asarray(valid, dtype=bool)
        return Excursions(np.where(valid[:, None], self.birth, np.nan),
                          np.where(valid[:, None], self.death, np.nan), self.floor)

    def select(self, rows) -> "Excursions":
        """The trials ``rows`` (an index or mask)."""
        return Excursions(self.birth[rows], self.death[rows], self.floor[rows])

    @classmethod
    def concat(cls, parts) -> "Excursions":
        """The trials of ``parts`` (Excursions with the same K) one after another."""
        parts = list(parts)
        return cls(np.concatenate([p.birth for p in parts]),
                   np.concatenate([p.death for p in parts]),
                   np.concatenate([p.floor for p in parts]))

    @classmethod
    def from_maxima(cls, maxima) -> "Excursions":
        """One excursion per trial, at its maximum: the runs of a statistic that never re-alarms
        (a trial's count is 1 below its maximum, 0 above it)."""
        m = np.asarray(maxima, dtype=np.float64).reshape(-1, 1)
        return cls(m.copy(), np.where(np.isnan(m), np.nan, -np.inf), np.full(m.shape[0], -np.inf))


def held_excursions(z, monitored, n_hold: int, keep: int = EXCURSIONS_PER_TRIAL,
                    every_sample: bool = False) -> Excursions:
    """`Excursions` of the held ``z (k, n)`` over the ``monitored (n,)`` samples, the ``keep``
    highest per trial (numba, parallel over trials); the counted runs of trial j at lambda are
    ``runs(lambda)[j]``, exactly those `benchmark.metrics.counted_runs` counts on
    ``z > lambda`` with the same hold and monitoring start.

    The barriers are found on the held series' peaks and gap minima (`_turning_points`);
    ``every_sample=True`` runs them over every sample instead, the same floats at some three
    times the cost (the reference the peaks are tested against)."""
    z = np.asarray(z, dtype=np.float64)
    z2 = np.ascontiguousarray(z.reshape(-1, z.shape[-1]))
    mon = np.ascontiguousarray(np.broadcast_to(monitored, z.shape[-1:]), dtype=np.bool_)
    k = z2.shape[0]
    birth = np.empty((k, keep))
    death = np.empty((k, keep))
    floor = np.empty(k)
    _excursion_rows(z2, mon, max(1, int(n_hold)), int(keep), bool(every_sample), birth, death,
                    floor)
    return Excursions(birth, death, floor)
