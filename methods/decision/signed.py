"""The shared machinery of the rules on the signed residual channels (`Cusum`, `GLR`, `Chi2`).

The channels are [e1, e2, e1 sgn, e2 sgn]: the pressure residuals (Pa) and the sign-corrected
residuals s_i = e_i * sign(p1 - p2) of the measured pressures (`signed_channels`), each in units
of its own trial's reference window (`reference_normalise`: z = (x - mean) / std over the
reference samples). `SignedRule` holds what the three rules share: keywords, windows, blocks,
calibration and outputs; each rule adds its statistic.

Batch and stream share the per-sample functions: `reference_moments` (the two passes over the
reference samples that give each channel's mean and std) and `signed_z` (one sample's z). The
batch normalises whole trials at once (`signed_z_kernel`); a stream cannot know the reference
moments before the reference end, so it keeps e1, e2, sgn of every sample up to then (r1 / dt
samples, a size fixed by the config, not by the stream's length) and, at the first sample with
t >= r1, runs the same two passes (`signed_stream_begin`) and replays the buffered samples'
z for the non-finite flag of `SignedRule._statistics` (a rule that needs the buffered z too,
`Chi2`, replays them itself). Memory is constant and so is the cost per sample, except that
one-off pass.

A signed rule's stream step is `signed_stream_begin` (buffering, reference end, the ratio
isolation's moving averages), then `signed_stream_z`, the rule's own statistic, and
`signed_stream_end` (alarm and isolated code); its state is `signed_stream_state`'s header, the
rule's part at ``o + buf[o + SG_SPEC]``, the ratio isolation's moving-average core and the
buffer.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from datasets.errors import ConfigError
from methods.checks import check_number
from methods.decision.base import CONTEXT, STREAM_BUFFER_FULL, DecisionOutput, DecisionRule
from methods.decision.calibration import held_peak
from methods.decision.excursions import Excursions, held_excursions
from methods.decision.isolation import NO_DECISION, isolate_ratio, ratio_code, signed_evidence
from methods.decision.ma import MC_REF, ma_core_state, ma_core_step
from methods.decision.windows import (MonitorWindows, moving_average, reference_level,
                                          held_samples, samples_in, trial_blocks)

__all__ = ["SIGNED_BUFFERING", "SIGNED_CHANNELS", "SIGNED_ISOLATION_RULES", "SIGNED_READY",
           "SIGNED_REFERENCE_DONE", "SG_IMON", "SG_J", "SG_R0", "SG_R1", "SG_SPEC", "SignedRule",
           "reference_moments", "reference_normalise", "signed_channels", "signed_stream_begin",
           "signed_stream_buffered", "signed_stream_end", "signed_stream_state", "signed_stream_z", "signed_z",
           "signed_z_kernel"]

SIGNED_CHANNELS = ("e1", "e2", "s1", "s2")
SIGNED_ISOLATION_RULES = ("signed", "ratio")


def signed_channels(residual, dp_sign) -> np.ndarray:
    """x (k, n, 4) float64: [e1, e2, e1 * sgn, e2 * sgn] from ``residual (k, n, >=2)`` (Pa) and
    ``dp_sign (k, n)`` = sign(p1 - p2) of the measured pressures."""
    residual = np.asarray(residual)
    sgn = np.asarray(dp_sign, dtype=np.float64)
    if sgn.shape != residual.shape[:2]:
        raise ValueError(f"context['dp_sign'] must be (k, n) = {residual.shape[:2]}, "
                         f"got {sgn.shape}")
    k, n = sgn.shape
    x = np.empty((k, n, 4))
    x[:, :, 0] = residual[:, :, 0]
    x[:, :, 1] = residual[:, :, 1]
    np.multiply(x[:, :, 0], sgn, out=x[:, :, 2])
    np.multiply(x[:, :, 1], sgn, out=x[:, :, 3])
    return x


def reference_normalise(x, reference):
    """(z, mean, std): ``x (k, n, c)`` per trial and channel in units of its reference window.

    mean, std (k, c): over the samples where ``reference (n,)`` is True; z = (x - mean) / std.
    A channel with std 0 (or non-finite) over its reference gets std 1 (its own unit), as
    `MovingAverage` does for a channel that never moved: a constant channel then stays at
    z = 0 and a step on it still shows. A NaN in the reference makes the trial's z NaN.
    """
    ref = x[:, reference, :]
    mean = ref.mean(axis=1)
    std = ref.std(axis=1)
    std = np.where(std > 0, std, np.where(np.isnan(std), np.nan, 1.0))
    z = (x - mean[:, None, :]) / std[:, None, :]
    return z, mean, std


@njit(cache=True)
def reference_moments(res, sgn, i0, i1, mean, std):
    """mean, std (4,) of the signed channels [e1, e2, e1 sgn, e2 sgn] over the samples
    [i0, i1) of ``res (n, >=2)`` (Pa) and ``sgn (n,)``: two passes (the mean, then the mean
    squared deviation); a std that is not > 0 becomes 1 (NaN stays NaN)."""
    cnt = i1 - i0
    for ch in range(4):
        acc = 0.0
        for j in range(i0, i1):
            v = res[j, ch % 2] * (1.0 if ch < 2 else sgn[j])
            acc += v
        mu = acc / cnt
        acc = 0.0
        for j in range(i0, i1):
            v = res[j, ch % 2] * (1.0 if ch < 2 else sgn[j]) - mu
            acc += v * v
        sd = math.sqrt(acc / cnt)
        if not (sd > 0.0):
            sd = 1.0 if sd == sd else np.nan
        mean[ch] = mu
        std[ch] = sd


@njit(cache=True, inline="always")
def signed_z(e1, e2, g, m0, m1, m2, m3, d0, d1, d2, d3):
    """The reference-normalised channels z of one sample: residuals e1, e2 (Pa), g = sign(p1 -
    p2), reference means m and inverse stds d of [e1, e2, e1 g, e2 g]."""
    return (e1 - m0) * d0, (e2 - m1) * d1, (e1 * g - m2) * d2, (e2 * g - m3) * d3


@njit(parallel=True, cache=True)
def signed_z_kernel(res, sgn, i0, i1, z, mean, std):
    """`reference_normalise(signed_channels(res, sgn), reference)` in one pass per trial:
    reference = samples [i0, i1); z (k, n, 4) float64, mean and std (k, 4) float64."""
    k, n = sgn.shape
    for i in prange(k):
        reference_moments(res[i], sgn[i], i0, i1, mean[i], std[i])
        m0, m1, m2, m3 = mean[i, 0], mean[i, 1], mean[i, 2], mean[i, 3]
        d0, d1, d2, d3 = 1.0 / std[i, 0], 1.0 / std[i, 1], 1.0 / std[i, 2], 1.0 / std[i, 3]
        for j in range(n):
            z[i, j, 0], z[i, j, 1], z[i, j, 2], z[i, j, 3] = signed_z(
                float(res[i, j, 0]), float(res[i, j, 1]), float(sgn[i, j]),
                m0, m1, m2, m3, d0, d1, d2, d3)


# --------------------------------------------------------------------------------------------
# The stream: header of a signed rule's state (offsets from its start)
# --------------------------------------------------------------------------------------------
(SG_LAM, SG_R0, SG_R1, SG_TMON, SG_RATIO, SG_BAD, SG_REFDONE, SG_J, SG_CAP, SG_I0, SG_I1,
 SG_IMON, SG_MEAN, SG_INV, SG_SPEC, SG_MAC, SG_BUF) = (
    0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 16, 20, 21, 22)
SG_HEAD = 23
# `signed_stream_begin`'s phases
SIGNED_BUFFERING, SIGNED_READY, SIGNED_REFERENCE_DONE = -1, 0, 1


def signed_stream_state(rule, dt_s: float, spec) -> np.ndarray:
    """The stream state of a fitted signed rule at period dt_s whose own part is ``spec``."""
    r0, r1 = rule.reference_window
    cap = int(math.ceil(r1 / dt_s)) + 2  # samples from t = 0 up to the reference end
    mac = (ma_core_state(samples_in(rule.mean_window_s, dt_s)) if rule.isolation == "ratio"
           else np.zeros(0))
    head = np.zeros(SG_HEAD)
    head[SG_LAM] = float(rule.threshold_)
    head[SG_R0], head[SG_R1] = r0, r1
    head[SG_TMON] = rule.t_monitor_s
    head[SG_RATIO] = float(rule.isolation_ratio)
    head[SG_CAP] = cap
    head[SG_I0] = head[SG_I1] = head[SG_IMON] = -1.0
    head[SG_SPEC] = SG_HEAD
    head[SG_MAC] = SG_HEAD + spec.size if mac.size else -1.0
    head[SG_BUF] = SG_HEAD + spec.size + mac.size
    return np.concatenate([head, np.asarray(spec, np.float64), mac, np.zeros(3 * cap)])


@njit(cache=True, inline="always")
def signed_stream_z(buf, o, e1, e2, sgn):
    """`signed_z` of one sample with the stream's reference means and 1/std; a non-finite z
    sets the stream's non-finite flag (the batch's combined statistic is NaN from then on)."""
    m = o + SG_MEAN
    d = o + SG_INV
    z0, z1, z2, z3 = signed_z(e1, e2, sgn, buf[m], buf[m + 1], buf[m + 2], buf[m + 3], buf[d],
                              buf[d + 1], buf[d + 2], buf[d + 3])
    if not (math.isfinite(z0) and math.isfinite(z1) and math.isfinite(z2) and math.isfinite(z3)):
        buf[o + SG_BAD] = 1.0
    return z0, z1, z2, z3


@njit(cache=True)
def _finish_reference(buf, o):
    """At the reference end: `reference_moments` over the buffered reference samples [i0, i1),
    then z of every buffered sample (the non-finite flag)."""
    b = o + int(buf[o + SG_BUF])
    cap = int(buf[o + SG_CAP])
    i0 = int(buf[o + SG_I0])
    i1 = int(buf[o + SG_I1])
    rows = buf[b:b + 3 * cap].reshape((cap, 3))  # e1, e2, sgn per buffered sample
    if i0 < 0 or i1 <= i0:  # no reference sample (the batch refuses such a config)
        for ch in range(4):
            buf[o + SG_MEAN + ch] = np.nan
            buf[o + SG_INV + ch] = np.nan
    else:
        std = np.empty(4)
        reference_moments(rows, rows[:, 2], i0, i1, buf[o + SG_MEAN:o + SG_MEAN + 4], std)
        for ch in range(4):
            buf[o + SG_INV + ch] = 1.0 / std[ch]
    for j in range(int(buf[o + SG_J])):
        signed_stream_z(buf, o, rows[j, 0], rows[j, 1], rows[j, 2])
    buf[o + SG_REFDONE] = 1.0


@njit(cache=True)
def signed_stream_buffered(buf, o, j):
    """(e1, e2, sgn) of the j-th buffered sample (before the reference end)."""
    b = o + int(buf[o + SG_BUF]) + 3 * j
    return buf[b], buf[b + 1], buf[b + 2]


@njit(cache=True, inline="always")
def signed_stream_begin(buf, o, t, e1, e2, sgn, so, pre):
    """The common start of a signed rule's sample: (phase, st1, st2).

    Updates the ratio isolation's moving averages st1, st2 of |e1|, |e2| (0 without it).
    Before the reference end the sample is buffered, the statistic buf[so:so+5] set to ``pre``
    (what the batch has there) and the phase is SIGNED_BUFFERING (or STREAM_BUFFER_FULL if the
    stream began so early that the buffer is full); at the first sample with t >= r1 the
    reference moments are computed (SIGNED_REFERENCE_DONE); afterwards SIGNED_READY."""
    j = int(buf[o + SG_J])
    r0 = buf[o + SG_R0]
    r1 = buf[o + SG_R1]
    mac = int(buf[o + SG_MAC])
    st1 = st2 = 0.0
    if mac >= 0:
        st1, st2 = ma_core_step(buf, o + mac, t, r0, r1, abs(e1), abs(e2))
    phase = SIGNED_READY
    if buf[o + SG_REFDONE] == 0.0:
        if t >= r1:
            _finish_reference(buf, o)
            phase = SIGNED_REFERENCE_DONE
        else:
            if j >= int(buf[o + SG_CAP]):
                return STREAM_BUFFER_FULL, st1, st2
            b = o + int(buf[o + SG_BUF]) + 3 * j
            buf[b] = e1
            buf[b + 1] = e2
            buf[b + 2] = sgn
            if t >= r0:
                if buf[o + SG_I0] < 0:
                    buf[o + SG_I0] = j
                buf[o + SG_I1] = j + 1
            buf[o + SG_J] = j + 1
            for ch in range(5):
                buf[so + ch] = pre
            return SIGNED_BUFFERING, st1, st2
    if t >= buf[o + SG_TMON] and buf[o + SG_IMON] < 0:
        buf[o + SG_IMON] = j
    return phase, st1, st2


@njit(cache=True, inline="always")
def signed_stream_end(buf, o, t, comb, code, st1, st2, so):
    """The common end of a signed rule's sample: the combined statistic ``comb`` (NaN from the
    first non-finite z on) into buf[so + 4]; returns (alarm 0/1, isolated code: the rule's
    signed ``code`` or the ratio rule's on st1, st2, -1 without an alarm)."""
    if buf[o + SG_BAD] != 0.0:
        comb = np.nan
    buf[so + 4] = comb
    buf[o + SG_J] += 1.0
    alarm = t >= buf[o + SG_TMON] and comb > buf[o + SG_LAM]
    if not alarm:
        return 0, -1
    mac = int(buf[o + SG_MAC])
    if mac >= 0:
        m = o + mac
        return 1, ratio_code(st1 - buf[m + MC_REF], st2 - buf[m + MC_REF + 1], buf[o + SG_RATIO])
    return 1, code


# --------------------------------------------------------------------------------------------
# The shared skeleton of the signed-channel rules
# --------------------------------------------------------------------------------------------
class SignedRule(DecisionRule):
    """Common keywords, windows, calibration and outputs of `Cusum`, `GLR` and `Chi2`.

    Subclasses implement `_evaluate(block, win, want) -> (comb (kb, n) float64, per (kb, n, 4),
    iso (kb, n) int8)`: the combined alarm statistic and, if ``want``, the per-channel
    statistic and the signed rule's code per sample; `_learn(residual, context, blocks, win)`
    (optional) learns what the statistic needs from the calibration trials before the
    threshold is set.

    Keywords: the calibration keywords of `DecisionRule` (warmup_s, reference_s,
    target_fa_per_h, hold_s, tail); isolation 'signed' (the rule's own signed rule, see the
    subclass) or 'ratio' (`isolate_ratio` on the moving-average change of |e| over
    ``mean_window_s``, as `MovingAverage` isolates); isolation_ratio (the ratio rule's ratio,
    >= 1); mean_window_s (s): the window of the channel means that size the leak
    (`fault_size_indicator`) and that the ratio rule (and `Chi2`'s signed rule) use.

    Outputs (`DecisionOutput`): statistic (k, n, 5) = four per-channel statistics of
    [e1, e2, s1, s2] (see the subclass), then the combined alarm statistic z; alarm =
    (z > lambda) at monitored samples; score = M / lambda; threshold (5,) = lambda where a
    channel is on the alarm statistic's scale (NaN otherwise); reference (k, 5) = each trial's
    reference means of the four channels (Pa) and the reference level of channel 4 (0 for
    statistics that start at zero after the reference window); fault_size_indicator (k,) =
    the `signed_evidence` (Pa) over the trial's last ``mean_window_s`` of the kind isolated at
    its last alarmed sample (of the kind with the largest evidence if it never alarmed):
    -mean change of e1 (external_1), of e2 (external_2), or min(-change of s1, change of s2)
    (internal), changes from the trial's reference means.
    """

    needs = ("dp_sign",)

    def _init_signed(self, warmup_s, reference_s, target_fa_per_h, isolation, isolation_ratio,
                     mean_window_s, hold_s, tail):
        self.isolation = isolation
        self.isolation_ratio = isolation_ratio
        self.mean_window_s = mean_window_s
        self._init_calibration(warmup_s, reference_s, target_fa_per_h, hold_s, tail)

    # ---- keywords ---------------------------------------------------------------------------
    def _validate(self) -> None:
        check_number("isolation_ratio", self.isolation_ratio, "must be >= 1", lambda v: v >= 1)
        check_number("mean_window_s", self.mean_window_s, "must be > 0", lambda v: v > 0)
        if self.isolation not in SIGNED_ISOLATION_RULES:
            raise ConfigError("isolation", self.isolation,
                              f"must be one of {', '.join(SIGNED_ISOLATION_RULES)}")
        super()._validate()

    # ---- pieces -----------------------------------------------------------------------------
    def _check(self, residual, t_s, context):
        residual = np.asarray(residual)
        if residual.ndim != 3 or residual.shape[1] != np.shape(t_s)[0] or residual.shape[2] < 2:
            raise ValueError(f"residual must be (k, n, c >= 2) with n = len(t_s) = "
                             f"{np.shape(t_s)[0]}, got shape {residual.shape}")
        context = {} if context is None else context
        for key in self.needs:
            if key not in context:
                raise ConfigError("decision", self.name,
                                  f"needs context {key!r} ({CONTEXT[key]}); pass "
                                  f"context={{{key!r}: (k, n) array}}")
            if np.shape(context[key]) != residual.shape[:2]:
                raise ValueError(f"context[{key!r}] must be (k, n) = {residual.shape[:2]}, "
                                 f"got {np.shape(context[key])}")
        return residual, context

    def _block(self, residual, context, b, win: MonitorWindows) -> dict:
        """One block of trials: residual (Pa), the channels x (Pa), z (reference stds), their
        reference mean and std, and the context slices."""
        res = residual[b]
        sgn = np.ascontiguousarray(context["dp_sign"][b])
        if sgn.dtype.kind not in "iuf":
            sgn = sgn.astype(np.float64)
        i_ref = np.flatnonzero(win.reference)
        kb, n = res.shape[:2]
        z = np.empty((kb, n, 4))
        mean = np.empty((kb, 4))
        std = np.empty((kb, 4))
        # float64 whatever the residual's dtype: the kernel reads each sample as float64
        # anyway, and one signature is one compilation (and one cache load) instead of two
        signed_z_kernel(np.ascontiguousarray(res[:, :, :2], dtype=np.float64), sgn, int(i_ref[0]),
                        int(i_ref[-1]) + 1, z, mean, std)
        blk = {"residual": res, "z": z, "mean": mean, "std": std}
        for key in self.needs:
            blk[key] = context[key][b]
        return blk

    def _statistics(self, blk, win: MonitorWindows, want: bool):
        """`_evaluate`, with the combined statistic NaN from a trial's first non-finite channel
        value on (a rule on the context alone, as `Chi2`, would otherwise alarm on a trial
        whose residual diverged)."""
        comb, per, iso = self._evaluate(blk, win, want)
        z = blk["z"]
        # the per-sample test only on the trials with a non-finite z: a reduction over the
        # 4 channels alone costs some ten times one over whole trials. A trial whose sum is
        # finite holds no NaN or inf (one that overflows only gets the exact test)
        rows = np.flatnonzero(~np.isfinite(z.sum(axis=(1, 2))))
        if rows.size:
            zr = z[rows]
            finite = np.isfinite(zr[:, :, 0])
            for ch in range(1, zr.shape[2]):
                finite &= np.isfinite(zr[:, :, ch])
            bad = np.logical_or.accumulate(~finite, axis=1)
            comb = np.array(comb)
            comb[rows] = np.where(bad, np.nan, comb[rows])
        return comb, per, iso

    def _held_peak(self, comb, win: MonitorWindows) -> np.ndarray:
        return held_peak(comb, win.monitored, held_samples(self.hold_s, win.dt_s))

    def _learn(self, residual, context, blocks, win: MonitorWindows) -> None:
        """What the statistic needs from the calibration trials (nothing by default)."""

    def _channel_threshold(self, lam: float) -> np.ndarray:
        return np.full(5, lam)

    def _channel_reference(self, blk) -> np.ndarray:
        level = blk.get("level_ref", np.zeros(blk["mean"].shape[0]))
        return np.concatenate([blk["mean"], level[:, None]], axis=1)

    def _ratio_isolation(self, res, win: MonitorWindows) -> np.ndarray:
        stat = moving_average(np.abs(res[:, :, :2]), samples_in(self.mean_window_s, win.dt_s))
        d = stat - reference_level(stat, win.reference)[:, None, :]
        return isolate_ratio(d, float(self.isolation_ratio))

    def statistic(self, residual, t_s, context=None) -> np.ndarray:
        """stat (k, n, 5) float64: the per-channel statistics and the combined one (channel 4),
        as `apply` outputs them (`GLR` needs `fit` first: its covariances)."""
        residual, context = self._check(residual, t_s, context)
        win = self.windows(t_s)
        k, n, _ = residual.shape
        out = np.empty((k, n, 5))
        for b in trial_blocks(k, n, 4):
            comb, per, _ = self._statistics(self._block(residual, context, b, win), win, True)
            out[b, :, :4] = per
            out[b, :, 4] = comb
        return out

    # ---- fit / apply ------------------------------------------------------------------------
    def fit(self, residual, t_s, context=None):
        """Calibrate on HEALTHY calibration residuals (k, n, c) and their context.

        As `MovingAverage.fit`, on this rule's combined statistic z: M_j = max over monitored
        t of the held z of trial j and its excursions (`excursions.held_excursions`: its counted
        runs at every threshold); lambda = `calibration.threshold_at_rate` of the trials'
        counted runs.
        Trials with a non-finite residual or context in their reference or monitored part are
        left out (``n_calibration_``). Subclasses first learn what their statistic needs
        (`GLR`: the healthy covariances).
        """
        self._validate()
        residual, context = self._check(residual, t_s, context)
        win = self.windows(t_s)
        k, n, _ = residual.shape
        blocks = trial_blocks(k, n, 4)
        self.dt_s_ = win.dt_s
        self._learn(residual, context, blocks, win)
        n_hold = held_samples(self.hold_s, win.dt_s)
        parts = []
        for b in blocks:
            blk = self._block(residual, context, b, win)
            comb, _, _ = self._statistics(blk, win, want=False)
            finite = np.isfinite(comb[:, win.monitored]).all(axis=1)
            parts.append(held_excursions(comb, win.monitored, n_hold).where(finite))
        excursions = Excursions.concat(parts)
        if not np.isfinite(excursions.peak).any():
            raise ValueError("every calibration trial has a non-finite residual")
        self._set_threshold(excursions, win)
        return self

    def apply(self, residual, t_s, context=None) -> DecisionOutput:
        """Alarms, isolated kinds, statistic, size and score with the fitted rule (see the class
        doc). Trials with non-finite residuals raise no alarm where the statistic is NaN; their
        score is NaN."""
        if not hasattr(self, "threshold_"):
            raise RuntimeError(f"{type(self).__name__}.apply before fit")
        residual, context = self._check(residual, t_s, context)
        win = self.windows(t_s)
        self.check_period(win.dt_s)
        k, n, _ = residual.shape
        out_dtype = np.result_type(residual.dtype, np.float32)
        statistic = np.empty((k, n, 5), dtype=out_dtype)
        alarm = np.zeros((k, n), dtype=bool)
        isolated = np.full((k, n), NO_DECISION, dtype=np.int8)
        size = np.empty(k)
        score = np.empty(k)
        reference = np.empty((k, 5))
        lam = float(self.threshold_)
        n_mean = samples_in(self.mean_window_s, win.dt_s)
        for b in trial_blocks(k, n, 4):
            blk = self._block(residual, context, b, win)
            comb, per, iso = self._statistics(blk, win, want=True)
            a = (comb > lam) & win.monitored  # NaN compares False: no alarm
            alarm[b] = a
            if self.isolation == "ratio":
                iso = self._ratio_isolation(blk["residual"], win)
            isolated[b] = np.where(a, iso, NO_DECISION)
            finite = np.isfinite(comb[:, win.monitored]).all(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                score[b] = np.where(finite, self._held_peak(comb, win) / lam, np.nan)
            statistic[b, :, :4] = per
            statistic[b, :, 4] = comb
            reference[b] = self._channel_reference(blk)
            # size: evidence (Pa) over the last mean_window_s of the kind last isolated
            change = blk["z"][:, -n_mean:, :].mean(axis=1) * blk["std"]
            ev = signed_evidence(change)
            rows = np.arange(ev.shape[0])
            last = n - 1 - np.argmax(a[:, ::-1], axis=1)
            kind = np.where(a.any(axis=1), isolated[b][rows, last] - 1, np.argmax(ev, axis=1))
            size[b] = ev[rows, kind]
        return DecisionOutput(statistic=statistic, alarm=alarm, isolated=isolated,
                              fault_size_indicator=size, score=score,
                              threshold=self._channel_threshold(lam), reference=reference)
