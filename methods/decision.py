"""The shared decision layer of residual methods: statistic, threshold calibration, isolation.

A residual method hands its pressure residuals ``residual (k, n, c)`` (Pa; channel 0 is the
chamber-1 residual e1, channel 1 the chamber-2 residual e2) and the sample times ``t_s (n,)``
(s, uniform) to a decision rule, which turns them into raw alarms and isolated fault kinds.

As in TimeEval (``timeeval/metrics/thresholding.py``) the pieces are kept apart, so a later rule
(CUSUM, GLR, chi-square) is a sibling class that reuses all but its statistic:

- the *time windows* every rule shares (`monitor_windows`): each trial's own reference window,
  and the monitored part of the trial where alarms are possible;
- the *statistic* (the scorer), e.g. `moving_average` in `MovingAverage`;
- the *threshold* (`calibrate_threshold`): from the per-trial maxima of a rule's held,
  normalised statistic on healthy calibration trials, at a target false-alarm rate per hour;
- the *isolation rules* (`isolate_ratio`, `isolate_paper`): a label code per alarmed sample.

Timing conventions shared with `benchmark.metrics`: a duration ``T`` in seconds is
``samples_in(T, dt) = max(1, round(T / dt))`` samples, and an alarm is counted once it has held
for ``hold_s``, i.e. for ``samples_in(hold_s, dt)`` consecutive samples.

Label codes are `datasets.faults.CODES`: 0 healthy, 1 external_1, 2 external_2, 3 internal;
-1 in ``isolated`` means "no decision" (no alarm at that sample).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

import numpy as np
from scipy import stats
from scipy.ndimage import minimum_filter1d

from datasets.errors import ConfigError
from datasets.faults import CODES

HEALTHY, EXTERNAL_1, EXTERNAL_2, INTERNAL = (CODES[k] for k in ("none", "external_1", "external_2",
                                                               "internal"))
NO_DECISION = -1
ISOLATION_RULES = ("default", "paper")
TAILS = ("gumbel", "gev")
CALIBRATION_METHODS = ("empirical",) + TAILS
# Below this many expected exceedances in the calibration set an empirical quantile is mostly
# the luck of a few trials (PAPER_NOTES finding 19), so the tail is extrapolated instead.
MIN_EXCEEDANCES = 5
# Elements per (trials, samples, channels) block processed at once: bounds the memory of the
# float64 temporaries on long calibrations (about 50 trials of 40 s at 1 kHz, 2 channels).
_BLOCK_ELEMENTS = 1 << 22


# --------------------------------------------------------------------------------------------
# Time: sample counts and the windows every rule shares
# --------------------------------------------------------------------------------------------
def samples_in(duration_s: float, dt_s: float) -> int:
    """Number of samples that a duration (s) spans at period dt (s): max(1, round(T / dt))."""
    return max(1, int(round(float(duration_s) / float(dt_s))))


def sample_period(t_s) -> float:
    """The sample period dt = t[1] - t[0] (s) of uniform sample times; ValueError otherwise."""
    t_s = np.asarray(t_s, dtype=np.float64)
    if t_s.ndim != 1 or t_s.size < 2:
        raise ValueError(f"t_s must be a 1-d array of >= 2 sample times, got shape {t_s.shape}")
    dt = float(t_s[1] - t_s[0])
    steps = np.diff(t_s)
    # float32-stored times drift by ~1e-7 relative; anything beyond that is a non-uniform grid
    if not dt > 0 or not np.allclose(steps, dt, rtol=1e-5, atol=0.0):
        raise ValueError("t_s must be increasing and uniformly sampled")
    return dt


@dataclass(frozen=True)
class MonitorWindows:
    """The windows a decision rule uses on trials sampled at ``t_s``.

    dt_s         sample period (s)
    reference    (n,) bool: samples in the reference window [r0, r1), where each trial's own
                 healthy level is taken
    monitored    (n,) bool: samples t >= t_monitor_s, where alarms are possible
    t_monitor_s  max(warmup_s, r1) (s): the first time an alarm is possible; the reference
                 must be complete before the trial is compared with it
    """

    dt_s: float
    reference: np.ndarray
    monitored: np.ndarray
    t_monitor_s: float

    @property
    def monitored_h(self) -> float:
        """Monitored length of one trial (h): number of monitored samples times dt."""
        return float(self.monitored.sum()) * self.dt_s / 3600.0


def monitor_windows(t_s, reference_s, warmup_s: float, hold_s: float,
                    key: str = "decision") -> MonitorWindows:
    """The reference and monitored windows of trials sampled at ``t_s`` (s).

    Raises `ConfigError` (``{key}.reference_s``) when the reference window holds no sample, and
    `ConfigError` (``scenario.duration_s``, a ValueError) when the trial is shorter than
    t_monitor + hold_s, so that no alarm could ever be counted.
    """
    t_s = np.asarray(t_s, dtype=np.float64)
    dt = sample_period(t_s)
    r0, r1 = (float(v) for v in reference_s)
    reference = (t_s >= r0) & (t_s < r1)
    if not reference.any():
        raise ConfigError(f"{key}.reference_s", [r0, r1],
                          f"holds no sample of the trial ({t_s[0]:g} to {t_s[-1]:g} s)")
    t_mon = max(float(warmup_s), r1)
    monitored = t_s >= t_mon
    if monitored.sum() < samples_in(hold_s, dt):
        duration = float(t_s[-1] - t_s[0] + dt)
        raise ConfigError("scenario.duration_s", duration,
                          f"must be at least t_monitor + hold = {t_mon:g} + {float(hold_s):g} s "
                          f"({key}: max(warmup_s, reference end) + hold_s)")
    return MonitorWindows(dt, reference, monitored, t_mon)


# --------------------------------------------------------------------------------------------
# Statistics
# --------------------------------------------------------------------------------------------
def moving_average(x, n_window: int) -> np.ndarray:
    """Causal moving average along axis 1 of ``x (k, n, ...)`` over the last ``n_window`` samples.

    out[:, i] = mean(x[:, max(0, i - n_window + 1) : i + 1]): the first samples average over
    what is available. float64 cumulative sums (float32 would lose ~1 Pa on 40 s at 1 kHz).
    A NaN propagates to every later sample of its trial (a diverged trial stays NaN).
    """
    x = np.asarray(x)
    n = x.shape[1]
    csum = np.cumsum(x, axis=1, dtype=np.float64)
    out = csum.copy()
    if n_window < n:
        out[:, n_window:] -= csum[:, :-n_window]
    count = np.minimum(np.arange(1, n + 1), n_window).astype(np.float64)
    return out / count.reshape((1, n) + (1,) * (x.ndim - 2))


def reference_level(statistic, reference) -> np.ndarray:
    """Per-trial reference level (k, c): mean of ``statistic (k, n, c)`` over reference samples."""
    return statistic[:, reference, :].mean(axis=1)


def held_minimum(z, n_hold: int) -> np.ndarray:
    """h[:, i] = min(z[:, i - n_hold + 1 : i + 1]) of ``z (k, n)``; -inf while fewer samples exist.

    h > lambda exactly where z has exceeded lambda for the last n_hold samples, i.e. where
    `benchmark.metrics.held_alarm` of (z > lambda) is True; max_t h is the highest threshold that
    a trial would still cross with a counted alarm. NaN counts as -inf (never an alarm).
    """
    z = np.where(np.isnan(z), -np.inf, np.asarray(z, dtype=np.float64))
    if n_hold <= 1:
        return z
    # origin (n_hold - 1) // 2 shifts scipy's centred window to the trailing one [i - m + 1, i]
    return minimum_filter1d(z, n_hold, axis=-1, mode="constant", cval=-np.inf,
                            origin=(n_hold - 1) // 2)


# --------------------------------------------------------------------------------------------
# Threshold calibration from per-trial maxima
# --------------------------------------------------------------------------------------------
def trial_alarm_probability(target_fa_per_h: float, monitored_h: float) -> float:
    """p = 1 - exp(-rate * T_h): the chance that a healthy trial monitored for T_h hours has any
    counted alarm when false alarms arrive as a Poisson process of ``rate`` per hour."""
    return float(-math.expm1(-float(target_fa_per_h) * float(monitored_h)))


def calibrate_threshold(maxima, p: float, tail: str = "gumbel",
                        min_exceedances: float = MIN_EXCEEDANCES):
    """Threshold lambda that a fresh healthy trial's maximum exceeds with probability p.

    ``maxima`` are the per-trial maxima M_j (over the monitored samples) of a rule's held,
    normalised statistic on n healthy calibration trials; a trial has a counted alarm at lambda
    iff M_j > lambda, so the target is the (1 - p) quantile of the distribution of M.

    - n * p >= ``min_exceedances``: the empirical quantile, numpy's 'higher' method, i.e. the
      order statistic M_(r) with r = ceil((n - 1)(1 - p)) + 1. A fresh trial exceeds it with
      probability (n + 1 - r) / (n + 1) <= p (for continuous M): conservative by at most 1/(n+1).
    - otherwise the target lies in or beyond the sample's last few points (PAPER_NOTES finding
      19), where an order statistic is mostly luck: fit an extreme-value law to the M_j by
      maximum likelihood and take its (1 - p) quantile. ``tail='gumbel'`` (`scipy.stats.gumbel_r`,
      the limit law of maxima of many weakly dependent light-tailed samples) is stable but
      conservative when M's tail is lighter than Gumbel's: on maxima of 150-sample moving
      averages of Gaussian noise it gave 0.3-0.7x the target rate. ``tail='gev'``
      (`scipy.stats.genextreme`, the shape fitted too) was unbiased there (median 1.0-1.2x)
      with a wider spread (0.55-2.1x, 90% range); if its fit fails the Gumbel law is used.

    Returns (lambda, method) with method 'empirical', 'gumbel' or 'gev'. Non-finite maxima are
    dropped.
    """
    maxima = np.asarray(maxima, dtype=np.float64)
    maxima = maxima[np.isfinite(maxima)]
    n = maxima.size
    if n == 0:
        raise ValueError("no finite per-trial maximum to calibrate a threshold on")
    if not 0.0 < p < 1.0:
        raise ValueError(f"target probability must be in (0, 1), got {p}")
    if tail not in TAILS:
        raise ValueError(f"tail must be one of {', '.join(TAILS)}, got {tail!r}")
    if n * p >= min_exceedances:
        return float(np.quantile(maxima, 1.0 - p, method="higher")), "empirical"
    if np.ptp(maxima) == 0.0:  # a degenerate (constant) sample has no tail to extrapolate
        return float(maxima[0]), tail
    if tail == "gev":
        try:
            with np.errstate(all="ignore"):
                shape, loc, scale = stats.genextreme.fit(maxima)
                lam = float(stats.genextreme.ppf(1.0 - p, shape, loc=loc, scale=scale))
            if math.isfinite(lam):
                return lam, "gev"
        except (RuntimeError, ValueError, FloatingPointError):
            pass
    loc, scale = stats.gumbel_r.fit(maxima)
    return float(stats.gumbel_r.ppf(1.0 - p, loc=loc, scale=scale)), "gumbel"


# --------------------------------------------------------------------------------------------
# Isolation rules: label code per sample from the changes d1, d2 (Pa)
# --------------------------------------------------------------------------------------------
def isolate_ratio(change, ratio: float) -> np.ndarray:
    """The default ratio rule (PAPER_NOTES finding 11) on the changes ``(..., >=2)`` d1, d2 (Pa).

    external_1 if d1 > 0 and d1 > ratio * max(d2, 0); external_2 if d2 > 0 and
    d2 > ratio * max(d1, 0); otherwise internal (both rise comparably, or both fall).

    Why it works: an external leak takes flow out of one chamber only, so with a filter whose
    pressure process noise is high (tuning B) the innovation grows mainly in that chamber's
    pressure; an internal leak moves flow from one chamber into the other, coupling both. A fall
    of both is the internal leak's signature where it damps a limit cycle (finding 2). With
    ratio >= 1 the two external cases exclude each other.
    """
    d1, d2 = change[..., 0], change[..., 1]
    ext1 = (d1 > 0) & (d1 > ratio * np.maximum(d2, 0))
    ext2 = (d2 > 0) & (d2 > ratio * np.maximum(d1, 0))
    return np.where(ext1, EXTERNAL_1, np.where(ext2, EXTERNAL_2, INTERNAL)).astype(np.int8)


def isolate_paper(change, per_channel_threshold) -> np.ndarray:
    """The paper's rule as printed, on ``change (..., >=2)`` (Pa) against thresholds (c,) (Pa).

    A chamber "rises" when its change exceeds its own threshold: only chamber 1 rises ->
    external_1; only chamber 2 -> external_2; both -> internal. When the combined alarm fired
    but neither chamber rose (a two-sided rule alarmed on a fall) the paper has no answer; we
    say internal, as the default rule does for falls (an internal leak lowers the residuals on
    the oscillating plant, findings 2 and 20).
    """
    up1 = change[..., 0] > per_channel_threshold[0]
    up2 = change[..., 1] > per_channel_threshold[1]
    return np.where(up1 & ~up2, EXTERNAL_1,
                    np.where(up2 & ~up1, EXTERNAL_2, INTERNAL)).astype(np.int8)


# --------------------------------------------------------------------------------------------
# Rules
# --------------------------------------------------------------------------------------------
@dataclass
class DecisionOutput:
    """What a decision rule says about k trials of n samples with c residual channels.

    statistic (k, n, c)        the rule's statistic per channel (MovingAverage: the moving average
                               of |e|, Pa), in the residual's float dtype (at least float32)
    alarm (k, n) bool          raw alarm (the metrics count it once it holds `hold_s`)
    isolated (k, n) int8       -1 where not alarmed, else the isolated label code at that sample
    fault_size_indicator (k,)  the rule's measure of the leak's size (MovingAverage: Pa, see its
                               docstring)
    score (k,)                 one number per trial for AUROC: max held statistic / threshold
                               (> 1 iff the trial has a counted alarm); NaN on non-finite trials
    threshold (c,)             per-channel alarm level (MovingAverage: Pa of change from the
                               trial's reference), for figures
    reference (k, c)           each trial's reference level of the statistic (Pa)
    """

    statistic: np.ndarray
    alarm: np.ndarray
    isolated: np.ndarray
    fault_size_indicator: np.ndarray
    score: np.ndarray
    threshold: np.ndarray
    reference: np.ndarray


def _number(key, value, why, ok) -> float:
    """float(value) if it is a real, finite number satisfying ``ok``; ConfigError otherwise."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.number)):
        raise ConfigError(key, value, "must be a number")
    value = float(value)
    if not math.isfinite(value) or not ok(value):
        raise ConfigError(key, value, why)
    return value


def _blocks(k: int, n: int, c: int):
    """Slices over the trials so that each block holds about `_BLOCK_ELEMENTS` elements."""
    step = max(1, _BLOCK_ELEMENTS // max(1, n * c))
    return [slice(i, min(i + step, k)) for i in range(0, k, step)]


class DecisionRule:
    """Base of decision rules: constructor keywords stored unchanged (scikit-learn style),
    `fit(residual, t_s) -> self` on healthy calibration residuals, `apply(residual, t_s)`,
    and the fitted state as a flat dict of numbers and arrays (no pickle)."""

    _key = "decision"
    _fitted: tuple = ()  # names of the learned attributes that `state` holds

    def get_params(self) -> dict:
        import inspect

        sig = inspect.signature(type(self).__init__)
        return {p: getattr(self, p) for p in sig.parameters if p != "self"}

    def state(self) -> dict:
        """Fitted attributes (arrays and scalars only), for `from_state`."""
        if not hasattr(self, "threshold_"):
            raise RuntimeError(f"{type(self).__name__} is not fitted")
        return {name: np.array(getattr(self, name)) for name in self._fitted}

    @classmethod
    def from_state(cls, params: dict, state: dict):
        """A fitted rule from its constructor keywords and `state()`."""
        rule = cls(**params)
        for name in cls._fitted:
            rule._restore(name, np.asarray(state[name]))
        return rule

    def _restore(self, name: str, value: np.ndarray) -> None:
        setattr(self, name, value.item() if value.ndim == 0 else value.copy())


class MovingAverage(DecisionRule):
    """The paper's rule: the moving average of |e| per chamber, compared with the trial's own level.

    Parameters (stored unchanged)
    ----------
    window_s : float        moving-average window (s); n_w = round(window_s / dt) samples
    warmup_s : float        no alarm before this time (s)
    reference_s : (r0, r1)  each trial's reference window [r0, r1) (s); any sequence of 2
    target_fa_per_h : float target false alarms per hour of monitored healthy operation
    isolation : str         'default' (`isolate_ratio`) or 'paper' (`isolate_paper`)
    isolation_ratio : float the ratio of the default rule (>= 1)
    hold_s : float          an alarm counts once it holds this long (s); must equal the
                            metrics' hold_s for the calibrated rate to be the counted rate
    two_sided : bool        alarm on rises and falls of the moving average (else rises only)
    tail : str              extreme-value law for targets beyond the calibration sample:
                            'gumbel' or 'gev' (see `calibrate_threshold`)

    Definitions (per trial, per channel c; Pa unless said)
    -----------
    stat_c(t)  causal moving average of |e_c| over the last window_s (`moving_average`)
    ref_c      mean of stat_c over the reference window [r0, r1)
    d_c(t)     stat_c(t) - ref_c, the change from the trial's own healthy level; a constant
               plant deviation cancels in it (PAPER_NOTES finding 10)
    t_mon      max(warmup_s, r1): alarms are possible only at t >= t_mon, since the reference
               must be complete before the trial is compared with it (10 s by default)
    s_c        per-channel scale learned by `fit`: the median over calibration trials of the
               per-trial max |d_c| over monitored samples
    z(t)       max_c |d_c(t)| / s_c if two_sided, else max_c d_c(t) / s_c (dimensionless)
    h(t)       min of z over the last round(hold_s / dt) samples (`held_minimum`)
    M          max over monitored t of h(t): the trial has a counted alarm at lambda iff M > lambda

    `fit` sets ``lambda`` so that a healthy trial has a counted alarm with probability
    p = 1 - exp(-target_fa_per_h * T_h), T_h the monitored length in hours (see `fit`).
    """

    _fitted = ("scale_", "threshold_", "per_channel_threshold_", "n_calibration_",
               "calibration_method_code_", "target_probability_", "dt_s_")

    def __init__(self, window_s=4.0, warmup_s=4.0, reference_s=(4.0, 10.0), target_fa_per_h=1.0,
                 isolation="default", isolation_ratio=3.0, hold_s=0.5, two_sided=True,
                 tail="gumbel"):
        self.window_s = window_s
        self.warmup_s = warmup_s
        self.reference_s = reference_s
        self.target_fa_per_h = target_fa_per_h
        self.isolation = isolation
        self.isolation_ratio = isolation_ratio
        self.hold_s = hold_s
        self.two_sided = two_sided
        self.tail = tail
        self._validate()

    # ---- keywords ---------------------------------------------------------------------------
    def _validate(self) -> None:
        """ConfigError naming ``decision.<keyword>`` for any invalid keyword value."""
        k = self._key
        _number(f"{k}.window_s", self.window_s, "must be > 0", lambda v: v > 0)
        _number(f"{k}.warmup_s", self.warmup_s, "must be >= 0", lambda v: v >= 0)
        _number(f"{k}.target_fa_per_h", self.target_fa_per_h, "must be > 0", lambda v: v > 0)
        _number(f"{k}.isolation_ratio", self.isolation_ratio, "must be >= 1", lambda v: v >= 1)
        _number(f"{k}.hold_s", self.hold_s, "must be >= 0", lambda v: v >= 0)
        if self.isolation not in ISOLATION_RULES:
            raise ConfigError(f"{k}.isolation", self.isolation,
                              f"must be one of {', '.join(ISOLATION_RULES)}")
        if self.tail not in TAILS:
            raise ConfigError(f"{k}.tail", self.tail, f"must be one of {', '.join(TAILS)}")
        if not isinstance(self.two_sided, (bool, np.bool_)):
            raise ConfigError(f"{k}.two_sided", self.two_sided, "must be true or false")
        ref = self.reference_s
        if isinstance(ref, (str, bytes)) or not hasattr(ref, "__len__") or len(ref) != 2:
            raise ConfigError(f"{k}.reference_s", ref, "must be a pair [start, end] in s")
        r0 = _number(f"{k}.reference_s", ref[0], "start must be >= 0", lambda v: v >= 0)
        _number(f"{k}.reference_s", ref[1], "must be increasing: end > start", lambda v: v > r0)

    @property
    def _reference(self) -> tuple:
        return tuple(float(v) for v in self.reference_s)

    @property
    def calibration_method_(self) -> str:
        """'empirical', 'gumbel' or 'gev': how `fit` reached the target (`calibrate_threshold`)."""
        return CALIBRATION_METHODS[int(self.calibration_method_code_)]

    # ---- pieces -----------------------------------------------------------------------------
    def _windows(self, t_s) -> MonitorWindows:
        return monitor_windows(t_s, self._reference, self.warmup_s, self.hold_s, self._key)

    def _check(self, residual, t_s) -> np.ndarray:
        residual = np.asarray(residual)
        if residual.ndim != 3 or residual.shape[1] != np.shape(t_s)[0] or residual.shape[2] < 2:
            raise ValueError(f"residual must be (k, n, c >= 2) with n = len(t_s) = "
                             f"{np.shape(t_s)[0]}, got shape {residual.shape}")
        return residual

    def statistic(self, residual, t_s) -> np.ndarray:
        """stat (k, n, c): causal moving average of |e| over the last window_s (Pa), float64."""
        n_w = samples_in(self.window_s, sample_period(t_s))
        return moving_average(np.abs(self._check(residual, t_s)), n_w)

    def _change(self, residual, win: MonitorWindows):
        """(stat, ref, d) of one block: statistic (k, n, c), reference (k, c), change (k, n, c)."""
        stat = moving_average(np.abs(residual), samples_in(self.window_s, win.dt_s))
        ref = reference_level(stat, win.reference)
        return stat, ref, stat - ref[:, None, :]

    def _normalised(self, change, scale) -> np.ndarray:
        """z (k, n): the combined normalised change max_c |d_c| / s_c (or max_c d_c / s_c)."""
        ratio = change / scale
        return (np.abs(ratio) if self.two_sided else ratio).max(axis=-1)

    def _held_peak(self, z, win: MonitorWindows) -> np.ndarray:
        """M (k,): max over monitored t of the held statistic h (-inf if never finite)."""
        z = np.where(win.monitored, z, -np.inf)
        return held_minimum(z, samples_in(self.hold_s, win.dt_s)).max(axis=-1)

    def _isolate(self, change) -> np.ndarray:
        if self.isolation == "paper":
            return isolate_paper(change, self.per_channel_threshold_)
        return isolate_ratio(change, float(self.isolation_ratio))

    # ---- fit / apply ------------------------------------------------------------------------
    def fit(self, residual, t_s) -> "MovingAverage":
        """Calibrate the scales and the threshold on HEALTHY calibration residuals (k, n, c).

        1. s_c = median over trials of max_{t >= t_mon} |d_c(t)| (Pa): puts the channels on one
           footing so that one threshold serves both (a unit scale where a channel never moves).
        2. M_j = max_{t >= t_mon} h(t) per trial j: M_j > lambda iff trial j has a counted alarm
           at threshold lambda (an alarm that holds hold_s, as `benchmark.metrics` counts it).
        3. A healthy trial is monitored for T_h = (number of samples at t >= t_mon) * dt / 3600 h,
           i.e. (duration - t_mon) / 3600. With false alarms a Poisson process at the target rate,
           it has a counted alarm with p = 1 - exp(-target_fa_per_h * T_h)
           (`trial_alarm_probability`), so lambda is the (1 - p) quantile of the distribution
           of M, estimated from the n finite M_j by `calibrate_threshold`: the empirical 'higher'
           quantile when n * p >= 5,
           else the quantile of an extreme-value law (``tail``) fitted to the M_j, since the
           target then lies in the sample's last few points or beyond them (500 trials of 30
           monitored s at 1 per h give n * p = 4.2). The realised rate scatters around the
           target by the finite sample (PAPER_NOTES finding 19).

        Trials with any non-finite value in their monitored statistic are left out
        (``n_calibration_`` counts the trials used). Learns ``scale_ (c,)``, ``threshold_``
        (lambda), ``per_channel_threshold_ (c,)`` = lambda * s_c (Pa of change),
        ``n_calibration_``, ``calibration_method_`` ('empirical' | 'gumbel' | 'gev'),
        ``target_probability_`` (p) and ``dt_s_``.
        """
        self._validate()
        residual = self._check(residual, t_s)
        win = self._windows(t_s)
        k, n, c = residual.shape
        blocks = _blocks(k, n, c)
        mon = win.monitored

        peaks = np.empty((k, c))
        for b in blocks:
            peaks[b] = np.abs(self._change(residual[b], win)[2][:, mon, :]).max(axis=1)
        finite = np.isfinite(peaks).all(axis=1)
        if not finite.any():
            raise ValueError("every calibration trial has a non-finite residual")
        scale = np.median(peaks[finite], axis=0)
        # a channel that never moved on healthy data would divide by zero; 1 Pa keeps its
        # threshold finite (lambda Pa of change) without affecting the other channels
        scale = np.where(scale > 0, scale, 1.0)

        maxima = np.empty(k)
        for b in blocks:
            maxima[b] = self._held_peak(self._normalised(self._change(residual[b], win)[2], scale),
                                        win)
        p = trial_alarm_probability(self.target_fa_per_h, win.monitored_h)
        threshold, method = calibrate_threshold(maxima[finite], p, self.tail)

        self.scale_ = scale
        self.threshold_ = threshold
        self.per_channel_threshold_ = threshold * scale
        self.n_calibration_ = int(finite.sum())
        self.calibration_method_code_ = CALIBRATION_METHODS.index(method)
        self.target_probability_ = p
        self.dt_s_ = win.dt_s
        return self

    def apply(self, residual, t_s) -> DecisionOutput:
        """Alarms and isolated kinds on residuals (k, n, c) sampled at t_s, with the fitted rule.

        alarm = (z(t) > lambda) & (t >= t_mon); isolated = the isolation rule's code on (d1, d2)
        at each alarmed sample, -1 elsewhere; score = M / lambda (> 1 iff a counted alarm);
        fault_size_indicator = max_c d_c(t_end): the mean of |e_c| over the trial's last
        window_s minus its reference level, the larger over the chambers (Pa). Trials with
        non-finite residuals raise no alarm where the statistic is NaN; their score is NaN.
        """
        if not hasattr(self, "threshold_"):
            raise RuntimeError("MovingAverage.apply before fit")
        residual = self._check(residual, t_s)
        win = self._windows(t_s)
        if not math.isclose(win.dt_s, self.dt_s_, rel_tol=1e-6):
            raise ValueError(f"sample period {win.dt_s:g} s differs from the calibration's "
                             f"{self.dt_s_:g} s")
        k, n, c = residual.shape
        out_dtype = np.result_type(residual.dtype, np.float32)
        statistic = np.empty((k, n, c), dtype=out_dtype)
        alarm = np.zeros((k, n), dtype=bool)
        isolated = np.full((k, n), NO_DECISION, dtype=np.int8)
        size = np.empty(k)
        score = np.empty(k)
        reference = np.empty((k, c))
        lam = float(self.threshold_)
        for b in _blocks(k, n, c):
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
