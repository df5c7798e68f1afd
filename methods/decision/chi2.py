"""Windowed chi-square test of the filter's normalised innovation squared (`Chi2`,
``decision=chi2``).

Per-sample functions shared by the batch and the stream: `windows.moving_mean_step` for the
windowed NIS (the batch's `_level_kernel`, the stream's `_chi2_level`) and
`window_means_sample` for the causal window means of the signed channels that isolate
(`window_means_kernel`; the stream over a ring of the last n_mean rows). The reference level of
the windowed NIS is numpy's mean over the reference samples in the batch and a running sum in
the stream: numpy's boolean indexing lays the selection of a block of two or more trials out
trial-minor, so that mean is a sequential sum too; on a block of ONE trial numpy sums the same
values pairwise, so `apply` on a single-trial batch may differ from the stream (and from a run
on a larger batch) in the level's last bit.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from datasets.errors import ConfigError
from methods.checks import check_number
from methods.decision.isolation import signed_code
from methods.decision.signed import (SG_J, SG_R0, SG_R1, SG_SPEC, SIGNED_READY,
                                         SIGNED_REFERENCE_DONE, SignedRule, signed_stream_begin,
                                         signed_stream_buffered, signed_stream_end,
                                         signed_stream_state, signed_stream_z)
from methods.decision.windows import moving_mean_step, samples_in

__all__ = ["Chi2", "chi2_stream_step", "window_means_kernel", "window_means_sample"]


@njit(cache=True, inline="always")
def window_means_sample(acc, z0, z1, z2, z3, old, has_old, cnt):
    """One sample of the causal window means of z: acc (4,) += z, then -= ``old`` (the sample
    that left the window) if ``has_old``; returns acc / cnt per channel."""
    acc[0] += z0
    if has_old:
        acc[0] -= old[0]
    acc[1] += z1
    if has_old:
        acc[1] -= old[1]
    acc[2] += z2
    if has_old:
        acc[2] -= old[2]
    acc[3] += z3
    if has_old:
        acc[3] -= old[3]
    return acc[0] / cnt, acc[1] / cnt, acc[2] / cnt, acc[3] / cnt


@njit(parallel=True, cache=True)
def window_means_kernel(z, n_w, means, iso):
    """Causal means of z (k, n, 4) over the last n_w samples (fewer at the start; NaN from the
    first NaN on) into means (k, n, 4) float32, and `isolate_signed` of them into iso (k, n)."""
    k, n, c = z.shape
    for i in prange(k):
        acc = np.zeros(4)
        for j in range(n):
            cnt = j + 1 if j + 1 < n_w else n_w
            old = z[i, j - n_w] if j >= n_w else z[i, j]
            m0, m1, m2, m3 = window_means_sample(acc, z[i, j, 0], z[i, j, 1], z[i, j, 2],
                                                 z[i, j, 3], old, j >= n_w, cnt)
            means[i, j, 0] = m0
            means[i, j, 1] = m1
            means[i, j, 2] = m2
            means[i, j, 3] = m3
            iso[i, j] = signed_code(-m0, -m1, -m2, m3)


@njit(parallel=True, cache=True)
def _level_kernel(nis, n_w, level):
    """level (k, n) float64: the causal moving mean of nis (k, n) over the last n_w samples, one
    `moving_mean_step` per sample (`windows.moving_average`, bit for bit)."""
    k, n = nis.shape
    for i in prange(k):
        s = np.zeros(1 + n_w)  # the running total, then the ring of the last n_w totals
        for j in range(n):
            level[i, j] = moving_mean_step(s, 0, 1 + j % n_w, j >= n_w, float(min(j + 1, n_w)),
                                           float(nis[i, j]))


# the rule's part of its stream state (offsets from o + buf[o + SG_SPEC]): window, running
# total, j, relative, ref, n_ref, reference sum, n_mean, j of the window means, means acc (4),
# c, then the NIS ring (nw) and the z ring (n_mean x 4)
(CH_NW, CH_TOT, CH_J, CH_REL, CH_REF, CH_NREF, CH_REFSUM, CH_NMEAN, CH_ZJ, CH_ACC,
 CH_C, CH_RING) = 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 13, 14


@njit(cache=True, inline="always")
def _chi2_level(buf, p, t, r0, r1, nis):
    """The moving average c of NIS (rounded to float32, as the batch's context) over the last
    window_s, and the running sum of c over the reference window."""
    nw = int(buf[p + CH_NW])
    j = int(buf[p + CH_J])
    c = moving_mean_step(buf, p + CH_TOT, p + CH_RING + (j % nw), j >= nw, float(min(j + 1, nw)),
                         np.float64(np.float32(nis)))
    if t >= r0 and t < r1:
        buf[p + CH_REFSUM] += c
        buf[p + CH_NREF] += 1.0
    buf[p + CH_J] = j + 1
    buf[p + CH_C] = c
    return c


@njit(cache=True, inline="always")
def _window_means(buf, p, z0, z1, z2, z3):
    """`window_means_sample` over a ring of the last n_mean z rows: the row that leaves the
    window is read before the new one takes its slot."""
    nm = int(buf[p + CH_NMEAN])
    j = int(buf[p + CH_ZJ])
    ring = p + CH_RING + int(buf[p + CH_NW])
    slot = ring + 4 * (j % nm)
    cnt = j + 1 if j + 1 < nm else nm
    m0, m1, m2, m3 = window_means_sample(buf[p + CH_ACC:p + CH_ACC + 4], z0, z1, z2, z3,
                                         buf[slot:slot + 4], j >= nm, cnt)
    buf[slot] = z0
    buf[slot + 1] = z1
    buf[slot + 2] = z2
    buf[slot + 3] = z3
    buf[p + CH_ZJ] = j + 1
    return m0, m1, m2, m3


@njit(cache=True)
def chi2_stream_step(buf, o, t, e1, e2, sgn, nis, so):
    """`Chi2.apply` at one sample: statistic (the window means of z, comb) into buf[so:so+5],
    NaN before the reference end; returns (alarm 0/1, isolated code)."""
    p = o + int(buf[o + SG_SPEC])
    c = _chi2_level(buf, p, t, buf[o + SG_R0], buf[o + SG_R1], nis)
    phase, st1, st2 = signed_stream_begin(buf, o, t, e1, e2, sgn, so, np.nan)
    if phase != SIGNED_READY and phase != SIGNED_REFERENCE_DONE:
        return 0, phase
    if phase == SIGNED_REFERENCE_DONE:  # the window means of the buffered samples' z
        for jb in range(int(buf[o + SG_J])):
            b1, b2, bs = signed_stream_buffered(buf, o, jb)
            y0, y1, y2, y3 = signed_stream_z(buf, o, b1, b2, bs)
            _window_means(buf, p, y0, y1, y2, y3)
        n_ref = int(buf[p + CH_NREF])
        if buf[p + CH_REL] == 0.0:
            buf[p + CH_REF] = 0.0
        elif n_ref > 0:
            buf[p + CH_REF] = buf[p + CH_REFSUM] / n_ref
        else:
            buf[p + CH_REF] = np.nan
    z0, z1, z2, z3 = signed_stream_z(buf, o, e1, e2, sgn)
    m0, m1, m2, m3 = _window_means(buf, p, z0, z1, z2, z3)
    buf[so] = m0
    buf[so + 1] = m1
    buf[so + 2] = m2
    buf[so + 3] = m3
    return signed_stream_end(buf, o, t, c - buf[p + CH_REF], signed_code(-m0, -m1, -m2, m3),
                             st1, st2, so)


class Chi2(SignedRule):
    """Windowed chi-square test of the filter's normalised innovation squared (NIS).

    Parameters (stored unchanged): window_s (s), the NIS window; relative (bool): subtract
    each trial's own reference level (default) or test the absolute windowed NIS; and the
    shared keywords of `SignedRule`.

    Definitions (per trial; context keys ``nis`` = e^T S^-1 e with the filter's own
    innovation covariance S, from a method that has one (the EKF), and ``dp_sign``)
    -----------
    c(t)       causal moving average of NIS over the last window_s (`moving_average`); for a
               consistent filter window_s * rate * c ~ chi-square with window_s * rate * 3
               degrees of freedom. The working EKF is not consistent (its healthy NIS averages
               about 10, not 3: its model misses the plant deviations), so the threshold is
               calibrated like every rule's, not read from a chi-square table
    ref        mean of c over the trial's reference window (0 if relative is false)
    z(t)       c(t) - ref: the alarm statistic (statistic channel 4), one-sided (a leak adds
               innovation energy)

    Isolation 'signed': NIS is blind to the sign of the innovation, so the kind comes from the
    signed rule (`isolate_signed`) on the means over the last ``mean_window_s`` of the
    reference-normalised channels [e1, e2, s1, s2] (statistic channels 0-3, reference stds).
    The default 4 s spans two periods of the default 0.5 Hz input, over which the residual's
    periodic part cancels.
    """

    _fitted = SignedRule._calibrated
    name = "chi2"
    needs = ("dp_sign", "nis")
    stream_step = staticmethod(chi2_stream_step)

    def __init__(self, window_s=1.0, relative=True, warmup_s=4.0, reference_s=(4.0, 10.0),
                 target_fa_per_h=1.0, isolation="signed", isolation_ratio=3.0,
                 mean_window_s=4.0, hold_s=0.5, tail="gev"):
        self.window_s = window_s
        self.relative = relative
        self._init_signed(warmup_s, reference_s, target_fa_per_h, isolation, isolation_ratio,
                          mean_window_s, hold_s, tail)
        self._validate()

    def _validate(self) -> None:
        check_number("window_s", self.window_s, "must be > 0", lambda v: v > 0)
        if not isinstance(self.relative, (bool, np.bool_)):
            raise ConfigError("relative", self.relative, "must be true or false")
        super()._validate()

    def _evaluate(self, blk, win, want):
        nis = np.ascontiguousarray(blk["nis"])
        c = np.empty(nis.shape)
        _level_kernel(nis, samples_in(self.window_s, win.dt_s), c)
        ref = c[:, win.reference].mean(axis=1) if self.relative else np.zeros(c.shape[0])
        blk["level_ref"] = ref
        comb = c - ref[:, None]
        if not want:
            return comb, None, None
        kb, n, _ = blk["z"].shape
        means = np.empty((kb, n, 4), dtype=np.float32)
        iso = np.empty((kb, n), dtype=np.int8)
        window_means_kernel(blk["z"], samples_in(self.mean_window_s, win.dt_s), means, iso)
        return comb, means, iso

    def _channel_threshold(self, lam: float) -> np.ndarray:
        return np.array([np.nan] * 4 + [lam])

    def stream_state(self, dt_s: float, generator_output: int = -1):
        """(state, 5) of `chi2_stream_step` at period dt_s."""
        self.check_period(dt_s)
        nw = samples_in(self.window_s, dt_s)
        n_mean = samples_in(self.mean_window_s, dt_s)
        head = np.zeros(CH_RING)
        head[CH_NW], head[CH_REL] = nw, 1.0 if self.relative else 0.0
        head[CH_NMEAN] = n_mean
        return signed_stream_state(self, dt_s, np.concatenate([head, np.zeros(nw + 4 * n_mean)])), 5
