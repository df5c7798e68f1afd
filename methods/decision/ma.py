"""The paper's rule: the moving average of |e| per chamber against the trial's own level.

`ma_sample` is the rule's one per-sample function: a channel's causal moving mean
(`windows.moving_mean_step`) and its running sum over the reference window. The batch kernel
(`_ma_kernel`, parallel over trials) loops over it per channel; the stream
(`ma_stream_step`) calls it for |e1| and |e2| (`ma_core_step`) and then compares, so both give
the same float64 numbers. The signed rules reuse the core for their ratio isolation.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from datasets.errors import ConfigError
from methods.checks import check_number
from methods.decision.base import DecisionOutput, DecisionRule
from methods.decision.calibration import held_peak
from methods.decision.excursions import Excursions, held_excursions
from methods.decision.isolation import (NO_DECISION, isolate_paper, isolate_ratio, paper_code,
                                            ratio_code)
from methods.decision.windows import (MonitorWindows, moving_mean_step, sample_period,
                                          held_samples, samples_in, trial_blocks)

__all__ = ["ISOLATION_RULES", "MovingAverage", "ma_core_state", "ma_core_step",
           "ma_sample", "ma_stream_step", "moving_average_of_abs", "MC_REF", "MC_REFDONE"]

ISOLATION_RULES = ("default", "paper")

# ---- the moving-average core of a stream (offsets from its start) --------------------------
MC_NW, MC_TOT, MC_REFSUM, MC_REFN, MC_REFDONE, MC_REF, MC_J, MC_RING = 0, 1, 3, 5, 6, 7, 9, 10


def ma_core_state(n_w: int) -> np.ndarray:
    """Initial state of `ma_core_step` for a window of n_w samples."""
    s = np.zeros(MC_RING + 2 * n_w)
    s[MC_NW] = n_w
    return s


@njit(cache=True, inline="always")
def ma_sample(buf, i_total, i_slot, full, count, a, i_refsum, in_reference):
    """The rule's per-sample function, one channel: the causal moving mean of ``a``
    (`windows.moving_mean_step` on the running total buf[i_total] and the ring slot
    buf[i_slot]), added to the running reference sum buf[i_refsum] if ``in_reference``."""
    v = moving_mean_step(buf, i_total, i_slot, full, count, a)
    if in_reference:
        buf[i_refsum] += v
    return v


@njit(cache=True, inline="always")
def ma_core_step(buf, o, t, r0, r1, a1, a2):
    """(st1, st2): `ma_sample` of a1, a2 over the last n_w samples (state at buf[o:]), the
    reference sums over r0 <= t < r1; the reference level buf[o + MC_REF:o + MC_REF + 2] is
    set at the first sample with t >= r1 (sum / count, NaN if the window held no sample)."""
    nw = int(buf[o + MC_NW])
    j = int(buf[o + MC_J])
    slot = o + MC_RING + 2 * (j % nw)
    cnt = float(min(j + 1, nw))
    pending = buf[o + MC_REFDONE] == 0.0
    in_ref = pending and t >= r0 and t < r1
    st1 = ma_sample(buf, o + MC_TOT, slot, j >= nw, cnt, a1, o + MC_REFSUM, in_ref)
    st2 = ma_sample(buf, o + MC_TOT + 1, slot + 1, j >= nw, cnt, a2, o + MC_REFSUM + 1, in_ref)
    if in_ref:
        buf[o + MC_REFN] += 1.0
    elif pending and t >= r1:
        n_ref = buf[o + MC_REFN]
        buf[o + MC_REF] = buf[o + MC_REFSUM] / n_ref if n_ref > 0 else np.nan
        buf[o + MC_REF + 1] = buf[o + MC_REFSUM + 1] / n_ref if n_ref > 0 else np.nan
        buf[o + MC_REFDONE] = 1.0
    buf[o + MC_J] = j + 1
    return st1, st2


@njit(parallel=True, cache=True)
def _ma_kernel(x, n_w, reference, stat, ref):
    """stat (k, n, c) float64: the causal moving means of x (k, n, c) over n_w samples, one
    `ma_sample` per sample and channel; ref (k, c): their mean over the samples where
    ``reference (n,)`` is True (a running sum in sample order, NaN if none)."""
    k, n, c = x.shape
    for i in prange(k):
        s = np.zeros(2 * c + c * n_w)  # totals, reference sums, the ring of the last n_w totals
        n_ref = 0
        for j in range(n):
            cnt = float(min(j + 1, n_w))
            slot = 2 * c + (j % n_w) * c
            for ch in range(c):
                stat[i, j, ch] = ma_sample(s, ch, slot + ch, j >= n_w, cnt, float(x[i, j, ch]),
                                           c + ch, reference[j])
            if reference[j]:
                n_ref += 1
        for ch in range(c):
            ref[i, ch] = s[c + ch] / n_ref if n_ref > 0 else np.nan


def moving_average_of_abs(residual, n_w: int, reference):
    """(stat (k, n, c) float64, ref (k, c)): the causal moving average of |residual| over n_w
    samples (`windows.moving_average` of np.abs, bit for bit) and its mean over ``reference``."""
    # float64 whatever the residual's dtype: the kernel reads each sample as float64 anyway,
    # and one signature is one compilation (and one cache load) instead of two
    a = np.ascontiguousarray(np.abs(residual), dtype=np.float64)
    k, n, c = a.shape
    stat = np.empty((k, n, c))
    ref = np.empty((k, c))
    _ma_kernel(a, int(n_w), np.ascontiguousarray(reference, dtype=np.bool_), stat, ref)
    return stat, ref


# ---- the stream's state (offsets from its start) ---------------------------------------------
MA_LAM, MA_SCALE, MA_PCT, MA_RATIO, MA_PAPER, MA_TWO, MA_R0, MA_R1, MA_TMON, MA_CORE = (
    0, 1, 3, 5, 6, 7, 8, 9, 10, 11)


@njit(cache=True)
def ma_stream_step(buf, o, t, e1, e2, sgn, nis, so):
    """`MovingAverage.apply` at one sample: statistic (st1, st2) into buf[so:so+2]; returns
    (alarm 0/1, isolated code or -1). ``sgn`` and ``nis`` are not used."""
    c = o + MA_CORE
    st1, st2 = ma_core_step(buf, c, t, buf[o + MA_R0], buf[o + MA_R1], abs(e1), abs(e2))
    buf[so] = st1
    buf[so + 1] = st2
    alarm = False
    iso = -1
    if buf[c + MC_REFDONE] != 0.0 and t >= buf[o + MA_TMON]:
        d1 = st1 - buf[c + MC_REF]
        d2 = st2 - buf[c + MC_REF + 1]
        q1 = d1 / buf[o + MA_SCALE]
        q2 = d2 / buf[o + MA_SCALE + 1]
        if buf[o + MA_TWO] != 0.0:
            q1 = abs(q1)
            q2 = abs(q2)
        if not (math.isnan(q1) or math.isnan(q2)):
            alarm = (q1 if q1 >= q2 else q2) > buf[o + MA_LAM]
        if alarm:
            if buf[o + MA_PAPER] != 0.0:
                iso = paper_code(d1, d2, buf[o + MA_PCT], buf[o + MA_PCT + 1])
            else:
                iso = ratio_code(d1, d2, buf[o + MA_RATIO])
    return (1 if alarm else 0), iso


class MovingAverage(DecisionRule):
    """The paper's rule: the moving average of |e| per chamber, compared with the trial's own level.

    Parameters (stored unchanged)
    ----------
    window_s : float        moving-average window (s); n_w = round(window_s / dt) samples
    isolation : str         'default' (`isolate_ratio`) or 'paper' (`isolate_paper`)
    isolation_ratio : float the ratio of the default rule (>= 1)
    two_sided : bool        alarm on rises and falls of the moving average (else rises only)
    warmup_s, reference_s, target_fa_per_h, hold_s, tail: the calibration keywords of
    `DecisionRule`

    Definitions (per trial, per channel c; Pa unless said)
    -----------
    stat_c(t)  causal moving average of |e_c| over the last window_s (`moving_average`)
    ref_c      mean of stat_c over the reference window [r0, r1)
    d_c(t)     stat_c(t) - ref_c, the change from the trial's own healthy level; a constant
               plant deviation cancels in it
    t_mon      max(warmup_s, r1): alarms are possible only at t >= t_mon, since the reference
               must be complete before the trial is compared with it (10 s by default)
    s_c        per-channel scale learned by `fit`: the median over calibration trials of the
               per-trial max |d_c| over monitored samples
    z(t)       max_c |d_c(t)| / s_c if two_sided, else max_c d_c(t) / s_c (dimensionless)
    h(t)       min of z over the last round(hold_s / dt) samples (`held_minimum`)
    M          max over monitored t of h(t): the trial has a counted alarm at lambda iff M > lambda

    `fit` sets ``lambda`` so that healthy trials carry target_fa_per_h * T_h counted alarm runs
    each on average, T_h the monitored length in hours (see `fit`).
    """

    _fitted = ("scale_", "threshold_", "per_channel_threshold_", "n_calibration_",
               "calibration_method_code_", "target_probability_", "runs_per_alarm_", "dt_s_")
    name = "ma"
    stream_step = staticmethod(ma_stream_step)

    def __init__(self, window_s=4.0, warmup_s=4.0, reference_s=(4.0, 10.0), target_fa_per_h=1.0,
                 isolation="default", isolation_ratio=3.0, hold_s=0.5, two_sided=True,
                 tail="gev"):
        self.window_s = window_s
        self.isolation = isolation
        self.isolation_ratio = isolation_ratio
        self.two_sided = two_sided
        self._init_calibration(warmup_s, reference_s, target_fa_per_h, hold_s, tail)
        self._validate()

    # ---- keywords ---------------------------------------------------------------------------
    def _validate(self) -> None:
        """`ConfigError` naming the keyword for any invalid keyword value."""
        check_number("window_s", self.window_s, "must be > 0", lambda v: v > 0)
        check_number("isolation_ratio", self.isolation_ratio, "must be >= 1", lambda v: v >= 1)
        if self.isolation not in ISOLATION_RULES:
            raise ConfigError("isolation", self.isolation,
                              f"must be one of {', '.join(ISOLATION_RULES)}")
        if not isinstance(self.two_sided, (bool, np.bool_)):
            raise ConfigError("two_sided", self.two_sided, "must be true or false")
        super()._validate()

    # ---- pieces -----------------------------------------------------------------------------
    def _check(self, residual, t_s) -> np.ndarray:
        residual = np.asarray(residual)
        if residual.ndim != 3 or residual.shape[1] != np.shape(t_s)[0] or residual.shape[2] < 2:
            raise ValueError(f"residual must be (k, n, c >= 2) with n = len(t_s) = "
                             f"{np.shape(t_s)[0]}, got shape {residual.shape}")
        return residual

    def statistic(self, residual, t_s) -> np.ndarray:
        """stat (k, n, c): causal moving average of |e| over the last window_s (Pa), float64."""
        residual = self._check(residual, t_s)
        n_w = samples_in(self.window_s, sample_period(t_s))
        return moving_average_of_abs(residual, n_w, np.zeros(residual.shape[1], bool))[0]

    def _change(self, residual, win: MonitorWindows):
        """(stat, ref, d) of one block: statistic (k, n, c), reference (k, c), change (k, n, c)."""
        stat, ref = moving_average_of_abs(residual, samples_in(self.window_s, win.dt_s),
                                          win.reference)
        return stat, ref, stat - ref[:, None, :]

    def _normalised(self, change, scale) -> np.ndarray:
        """z (k, n): the combined normalised change max_c |d_c| / s_c (or max_c d_c / s_c).

        Channel by channel (the same divisions and the same maximum as a reduction over the
        channel axis, without a (k, n, c) temporary or numpy's slow reduction over an axis of
        two)."""
        scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), change.shape[-1:])
        z = None
        for c in range(change.shape[-1]):
            r = change[..., c] / scale[c]
            if self.two_sided:
                np.abs(r, out=r)
            z = r if z is None else np.maximum(z, r, out=z)
        return z

    def _held_peak(self, z, win: MonitorWindows) -> np.ndarray:
        return held_peak(z, win.monitored, held_samples(self.hold_s, win.dt_s))

    def _isolate(self, change) -> np.ndarray:
        if self.isolation == "paper":
            return isolate_paper(change, self.per_channel_threshold_)
        return isolate_ratio(change, float(self.isolation_ratio))

    # ---- fit / apply ------------------------------------------------------------------------
    def fit(self, residual, t_s, context=None) -> "MovingAverage":
        """Calibrate the scales and the threshold on HEALTHY calibration residuals (k, n, c).

        1. s_c = median over trials of max_{t >= t_mon} |d_c(t)| (Pa): puts the channels on one
           footing so that one threshold serves both (a unit scale where a channel never moves).
        2. the excursions of h(t), t >= t_mon, per trial j (`excursions.held_excursions`): its
           counted alarm runs N_j(lambda) at every threshold (an alarm that holds hold_s, as
           `benchmark.metrics` counts it), and its maximum M_j.
        3. lambda = `calibration.threshold_at_rate`: the level at which the trials carry
           target_fa_per_h * T_h counted runs each, T_h = (duration - t_mon) / 3600 h;
           empirical when at least 5 trials alarm there, else an extreme-value law (``tail``)
           fitted to the M_j with the runs per alarmed trial read from the sample (500 trials
           of 30 monitored s at 1 per h expect 4.2 runs in all). The realised rate scatters
           around the target by the finite sample.

        Trials with any non-finite value in their monitored statistic are left out
        (``n_calibration_`` counts the trials used). ``context`` is accepted and not used.
        Learns ``scale_ (c,)``, ``threshold_`` (lambda), ``per_channel_threshold_ (c,)`` =
        lambda * s_c (Pa of change), ``n_calibration_``, ``calibration_method_`` ('empirical' |
        'gumbel' | 'gev'), ``target_probability_`` (p), ``runs_per_alarm_`` (c) and ``dt_s_``.
        """
        self._validate()
        residual = self._check(residual, t_s)
        win = self.windows(t_s)
        k, n, c = residual.shape
        blocks = trial_blocks(k, n, c)
        mon = win.monitored

        # the monitored samples are a suffix t >= t_mon: a slice (a view) picks the same ones
        first = int(np.argmax(mon)) if mon.any() else mon.size
        mon = slice(first, None) if mon[first:].all() else mon
        peaks = np.empty((k, c))
        for b in blocks:
            d = self._change(residual[b], win)[2]
            peaks[b] = np.abs(d, out=d)[:, mon, :].max(axis=1)
        finite = np.isfinite(peaks).all(axis=1)
        if not finite.any():
            raise ValueError("every calibration trial has a non-finite residual")
        scale = np.median(peaks[finite], axis=0)
        # a channel that never moved on healthy data would divide by zero; 1 Pa keeps its
        # threshold finite (lambda Pa of change) without affecting the other channels
        scale = np.where(scale > 0, scale, 1.0)

        n_hold = held_samples(self.hold_s, win.dt_s)
        excursions = Excursions.concat(
            held_excursions(self._normalised(self._change(residual[b], win)[2], scale),
                            win.monitored, n_hold) for b in blocks)
        self._set_threshold(excursions.where(finite), win)
        self.scale_ = scale
        self.per_channel_threshold_ = self.threshold_ * scale
        return self

    def apply(self, residual, t_s, context=None) -> DecisionOutput:
        """Alarms and isolated kinds on residuals (k, n, c) sampled at t_s, with the fitted rule.
        ``context`` is accepted and not used.

        alarm = (z(t) > lambda) & (t >= t_mon); isolated = the isolation rule's code on (d1, d2)
        at each alarmed sample, -1 elsewhere; score = M / lambda (> 1 iff a counted alarm);
        fault_size_indicator = max_c d_c(t_end): the mean of |e_c| over the trial's last
        window_s minus its reference level, the larger over the chambers (Pa). Trials with
        non-finite residuals raise no alarm where the statistic is NaN; their score is NaN.
        """
        residual = self._check(residual, t_s)
        win = self.windows(t_s)
        self.check_period(win.dt_s)
        k, n, c = residual.shape
        out_dtype = np.result_type(residual.dtype, np.float32)
        statistic = np.empty((k, n, c), dtype=out_dtype)
        alarm = np.zeros((k, n), dtype=bool)
        isolated = np.full((k, n), NO_DECISION, dtype=np.int8)
        size = np.empty(k)
        score = np.empty(k)
        reference = np.empty((k, c))
        lam = float(self.threshold_)
        for b in trial_blocks(k, n, c):
            stat, ref, d = self._change(residual[b], win)
            z = self._normalised(d, self.scale_)
            alarm[b] = (z > lam) & win.monitored  # NaN compares False: no alarm
            isolated[b] = np.where(alarm[b], self._isolate(d), NO_DECISION)
            finite = np.isfinite(d[:, win.monitored, :]).all(axis=(1, 2))
            with np.errstate(divide="ignore", invalid="ignore"):
                score[b] = np.where(finite, self._held_peak(z, win) / lam, np.nan)
            size[b] = d[:, -1, :].max(axis=-1)
            statistic[b] = stat
            reference[b] = ref
        return DecisionOutput(statistic=statistic, alarm=alarm, isolated=isolated,
                              fault_size_indicator=size, score=score,
                              threshold=np.asarray(self.per_channel_threshold_, dtype=np.float64),
                              reference=reference)

    # ---- stream -----------------------------------------------------------------------------
    def stream_state(self, dt_s: float, generator_output: int = -1):
        """(state, 2) of `ma_stream_step` at period dt_s: statistic = the two chambers' moving
        averages of |e| (Pa)."""
        self.check_period(dt_s)
        head = np.zeros(MA_CORE)
        head[MA_LAM] = float(self.threshold_)
        head[MA_SCALE:MA_SCALE + 2] = np.asarray(self.scale_, np.float64)[:2]
        head[MA_PCT:MA_PCT + 2] = np.asarray(self.per_channel_threshold_, np.float64)[:2]
        head[MA_RATIO] = float(self.isolation_ratio)
        head[MA_PAPER] = 1.0 if self.isolation == "paper" else 0.0
        head[MA_TWO] = 1.0 if self.two_sided else 0.0
        head[MA_R0], head[MA_R1] = self.reference_window
        head[MA_TMON] = self.t_monitor_s
        return np.concatenate([head, ma_core_state(samples_in(self.window_s, dt_s))]), 2
