"""Rules on a method's own score: the calibration of methods that decide for themselves.

A method that is not a residual generator plus a decision rule (the leak-augmented EKF's
z-scores, the MLP's class probabilities) still alarms when its per-sample score passes a
threshold, and the threshold is set by the same calibration as every rule's (`DecisionRule`:
the held score's excursions over the monitored window -> `calibration.threshold_at_rate` at
target_fa_per_h counted false alarms per hour), from the decision group's calibration keywords (`ScoreThreshold.from_config`),
so that every method runs at one false-alarm rate.

`ScoreThreshold` thresholds a score the method computes; `ZScore` also computes it, from
estimates and their standard deviations (z_j = x_j / sd_j, alarm on max_j z_j, isolated kind
1 + argmax_j z_j), with `zscore_sample` the one per-sample function of its batch kernel and of
its stream.
"""
from __future__ import annotations

import inspect
import math

import numpy as np
from numba import njit, prange

from methods.decision.base import DecisionRule
from methods.decision.calibration import held_peak
from methods.decision.excursions import Excursions, held_excursions
from methods.decision.windows import MonitorWindows, held_samples, samples_in

__all__ = ["ScoreThreshold", "ZScore", "zscore_sample", "zscore_stream_step"]


class ScoreThreshold(DecisionRule):
    """A threshold on a method's own per-sample score, calibrated on healthy trials.

    Parameters: the calibration keywords of `DecisionRule` (warmup_s, reference_s,
    target_fa_per_h, hold_s, tail). The method computes its score s (k, n) and, on its healthy
    calibration trials, hands the held score's excursions (`excursions`, chunk by chunk and
    joined by `Excursions.concat` if it likes) to `calibrate`; then alarm = (s > lambda) at monitored samples (`alarm`).
    `windows` gives the monitored window of the calibration keywords; a method whose first
    possible alarm comes later (the MLP's first complete window) passes its own
    `MonitorWindows`.
    """

    name = "score"

    def __init__(self, warmup_s=4.0, reference_s=(4.0, 10.0), target_fa_per_h=1.0, hold_s=0.5,
                 tail="gev"):
        self._init_calibration(warmup_s, reference_s, target_fa_per_h, hold_s, tail)
        self._validate()

    @classmethod
    def from_config(cls, config: dict | None):
        """The rule from a decision group's config: its calibration keywords, the rest of the
        group (a rule's own keys, ``_target_``, ``tags``) left out; the defaults without one."""
        params = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
        return cls(**{k: v for k, v in (config or {}).items() if k in params})

    def peaks(self, score, win: MonitorWindows, valid=None) -> np.ndarray:
        """M (k,): max over the monitored samples of the held ``score (k, n)`` (a trial alarms
        at lambda iff M > lambda), NaN where ``valid (k,)`` is False (left out of `calibrate`)."""
        m = held_peak(score, win.monitored, held_samples(self.hold_s, win.dt_s))
        return m if valid is None else np.where(valid, m, np.nan)

    def excursions(self, score, win: MonitorWindows, valid=None) -> Excursions:
        """The held ``score (k, n)``'s `Excursions` over the monitored samples (its counted runs
        at every threshold), the trials where ``valid (k,)`` is False left out of `calibrate`."""
        exc = held_excursions(score, win.monitored, held_samples(self.hold_s, win.dt_s))
        return exc if valid is None else exc.where(valid)

    def calibrate(self, excursions, win: MonitorWindows):
        """Set the threshold from the `excursions` of healthy calibration trials monitored as
        ``win`` (or their per-trial maxima, `peaks`: one run per alarmed trial); returns self."""
        self._set_threshold(excursions, win)
        return self

    def alarm(self, score, win: MonitorWindows) -> np.ndarray:
        """(k, n) bool: score > lambda at monitored samples (NaN never alarms)."""
        with np.errstate(invalid="ignore"):
            return (score > float(self.threshold_)) & win.monitored


@njit(cache=True, inline="always")
def zscore_sample(x, sd, z, to_float32):
    """One sample's z-scores of m estimates ``x (m,)`` with standard deviations ``sd (m,)``
    (each first rounded to float32 if ``to_float32``): z_j = x_j / sd_j into z (m,) (0 where
    both are 0; numpy's division otherwise: +-inf for sd = +-0, NaN from NaN); returns
    (max_j z_j, NaN if any z is NaN; 1 + argmax_j z_j, NaN as -inf, ties to the first)."""
    zmax = -np.inf
    nan_seen = False
    kind = 1
    top = -np.inf
    for c in range(x.shape[0]):
        kh = np.float64(np.float32(x[c])) if to_float32 else np.float64(x[c])
        s = np.float64(np.float32(sd[c])) if to_float32 else np.float64(sd[c])
        if kh == 0.0 and s == 0.0:
            v = 0.0
        elif s == 0.0:  # numba's float division by zero would raise; numpy's sign rule
            v = np.nan if kh != kh else math.copysign(np.inf, kh) * math.copysign(1.0, s)
        else:
            v = kh / s
        z[c] = v
        if v != v:
            nan_seen = True
        else:
            if v > zmax:
                zmax = v
            if v > top:
                top = v
                kind = c + 1
    if nan_seen:
        zmax = np.nan
    return zmax, kind


@njit(parallel=True, cache=True)
def _zscore_kernel(x, sd, z, zmax, kind):
    """`zscore_sample` at every sample of x, sd (k, n, m): z (k, n, m), zmax (k, n), kind."""
    k, n, m = x.shape
    for i in prange(k):
        for j in range(n):
            zmax[i, j], kind[i, j] = zscore_sample(x[i, j], sd[i, j], z[i, j], False)


# the stream's state: threshold, first monitored time, where the generator leaves x and sd
ZS_LAM, ZS_TMON, ZS_GOUT, ZS_SIZE = 0, 1, 2, 3


@njit(cache=True)
def zscore_stream_step(buf, o, t, e1, e2, sgn, nis, so):
    """`ZScore` at one sample on the generator's three estimates and their standard deviations
    at buf[g:g+3], buf[g+3:g+6] (g = buf[o + ZS_GOUT]), each rounded to float32 as the batch's
    filter outputs: statistic (z_1, z_2, z_3, max) into buf[so:so+4]; returns (alarm 0/1,
    isolated kind or -1). The residuals and context are not used."""
    g = int(buf[o + ZS_GOUT])
    zmax, kind = zscore_sample(buf[g:g + 3], buf[g + 3:g + 6], buf[so:so + 3], True)
    buf[so + 3] = zmax
    if t >= buf[o + ZS_TMON] and zmax > buf[o + ZS_LAM]:
        return 1, kind
    return 0, -1


class ZScore(ScoreThreshold):
    """Alarm when an estimate is significantly above zero by its own standard deviation.

    Definitions (per trial and sample; x_j, sd_j the method's m estimates and their standard
    deviations, e.g. the leak-augmented EKF's leak coefficients and sqrt of their posterior
    variances)
    -----------
    z_j(t)     x_j(t) / sd_j(t)
    z(t)       max_j z_j(t), the score thresholded as `ScoreThreshold`'s
    isolated   1 + argmax_j z_j at alarmed samples (the estimate's label code)

    The threshold is calibrated, not a fixed n-sigma rule: the law of z on healthy trials is
    not known in general (an estimate clamped at zero, a filter inconsistent on a deviating
    plant).
    """

    name = "zscore"
    stream_step = staticmethod(zscore_stream_step)

    @staticmethod
    def scores(x, sd):
        """(z (k, n, m) float64, zmax (k, n), kind (k, n) int8) of estimates x and standard
        deviations sd (k, n, m), one `zscore_sample` per sample."""
        x = np.ascontiguousarray(x)
        sd = np.ascontiguousarray(sd)
        k, n, m = x.shape
        z = np.empty((k, n, m))
        zmax = np.empty((k, n))
        kind = np.empty((k, n), dtype=np.int8)
        _zscore_kernel(x, sd, z, zmax, kind)
        return z, zmax, kind

    def stream_state(self, dt_s: float, generator_output: int = -1):
        """(state, 4) of `zscore_stream_step` at period dt_s, reading three estimates and their
        standard deviations at buf[generator_output:generator_output + 6]."""
        self.check_period(dt_s)
        if generator_output < 0:
            raise ValueError("ZScore's stream reads its estimates from the generator's outputs: "
                             "generator_output must be their index in the stream's state")
        s = np.zeros(ZS_SIZE)
        s[ZS_LAM] = float(self.threshold_)
        s[ZS_TMON] = self.t_monitor_s
        s[ZS_GOUT] = generator_output
        return s, 4
