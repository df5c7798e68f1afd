"""The shared decision layer of residual methods: statistic, threshold calibration, isolation.

A residual method hands its pressure residuals ``residual (k, n, c)`` (Pa; channel 0 is the
chamber-1 residual e1, channel 1 the chamber-2 residual e2) and the sample times ``t_s (n,)``
(s, uniform) to a decision rule, which turns them into raw alarms and isolated fault kinds.

As in TimeEval (``timeeval/metrics/thresholding.py``) the pieces are kept apart, so each rule is
a sibling class that reuses all but its statistic:

- the *time windows* every rule shares (`monitor_windows`): each trial's own reference window,
  and the monitored part of the trial where alarms are possible;
- the *statistic* (the scorer): `moving_average` of |e| in `MovingAverage` (the paper's rule,
  ``decision=ma``); two-sided CUSUMs in `Cusum` (``decision=cusum``); a mean-change GLR in
  `GLR` (``decision=glr``); the windowed normalised innovation squared in `Chi2`
  (``decision=chi2``). The last three work on the signed channels [e1, e2, e1 sgn, e2 sgn],
  sgn = sign(p1 - p2) of the measured pressures, each in its trial's reference-window units
  (`signed_channels`, `reference_normalise`), and share `_SignedRule`;
- the *threshold* (`calibrate_threshold`): from the per-trial maxima of a rule's held,
  normalised statistic on healthy calibration trials, at a target false-alarm rate per hour
  (the same machinery for every rule, so rules compare at one false-alarm rate);
- the *isolation rules* (`isolate_ratio`, `isolate_paper`, and the signed rule
  `isolate_signed` / `signed_evidence` of PAPER_NOTES finding 11): a label code per alarmed
  sample.

Rules may need per-sample *context* beyond the residual (`CONTEXT`: ``dp_sign``, ``nis``),
named by their class attribute ``needs`` and passed as ``fit/apply(..., context={...})``;
`methods.base.ResidualDetector` supplies it and refuses a rule whose needs its generator cannot
meet. `MovingAverage` needs none and ignores a context. `RULES` maps config names to classes.
The recursive and windowed statistics are numba kernels parallel over trials (below).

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
from numba import njit, prange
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
    `fit(residual, t_s, context=None) -> self` on healthy calibration residuals,
    `apply(residual, t_s, context=None)`, and the fitted state as a flat dict of numbers and
    arrays (no pickle).

    ``context`` is a dict of per-sample side information, each ``(k, n)`` over the same trials
    as the residual, that a rule may need beyond the residual (`CONTEXT` lists the keys); the
    class attribute ``needs`` names the keys a rule uses, and `methods.base.ResidualDetector`
    hands over exactly those (and refuses, with a `ConfigError`, a rule whose needs its
    generator cannot meet). ``name`` is the rule's name in the ``decision`` config group.
    """

    _key = "decision"
    _fitted: tuple = ()  # names of the learned attributes that `state` holds
    name = "rule"
    needs: tuple = ()    # context keys the rule uses (see `CONTEXT`)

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

    # Shared by every rule: the reference window, the calibration method, the monitor windows.
    def _validate_reference(self, k: str) -> None:
        """reference_s must be a pair [start, end] with 0 <= start < end (s)."""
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

    def _windows(self, t_s) -> MonitorWindows:
        return monitor_windows(t_s, self._reference, self.warmup_s, self.hold_s, self._key)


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
    name = "ma"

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
        self._validate_reference(k)

    # ---- pieces -----------------------------------------------------------------------------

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
    def fit(self, residual, t_s, context=None) -> "MovingAverage":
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
        (``n_calibration_`` counts the trials used). ``context`` is accepted and not used.
        Learns ``scale_ (c,)``, ``threshold_`` (lambda), ``per_channel_threshold_ (c,)`` = lambda * s_c (Pa of change),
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

    def apply(self, residual, t_s, context=None) -> DecisionOutput:
        """Alarms and isolated kinds on residuals (k, n, c) sampled at t_s, with the fitted rule.
        ``context`` is accepted and not used.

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


# ============================================================================================
# Rules on the signed residual channels: CUSUM, GLR, chi-square
# ============================================================================================
# Context keys a rule may need (`DecisionRule.needs`), each a (k, n) array over the trials:
CONTEXT = {
    "dp_sign": "sign(p1 - p2) of the MEASURED pressures (-1, 0, 1), per sample",
    "nis": "the filter's normalised innovation squared e^T S^-1 e, with its own innovation "
           "covariance S, per sample",
}
# The four channels of the signed rules, in this order: the pressure residuals e1, e2 (Pa) and
# the sign-corrected residuals s_i = e_i * sign(p1 - p2) (PAPER_NOTES finding 11).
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


def signed_evidence(change) -> np.ndarray:
    """(..., 3) evidence for [external_1, external_2, internal] from signed changes (..., 4) of
    the channels [e1, e2, s1, s2] (any unit common to the four, e.g. reference stds).

    With the falls a1 = -d_e1, a2 = -d_e2, b1 = -d_s1 and the rise b2 = +d_s2:
    internal = min(b1, b2); external_1 = a1 - max(b2, 0); external_2 = a2 - max(b1, 0).

    Why (finding 11): the residual is measurement minus the filter's prediction, and a leak
    takes flow the filter does not know of. An external leak lowers its chamber's pressure
    below the prediction, so that chamber's residual falls (at every sample: the drop p_i - pe
    never changes sign). An internal leak moves flow k_i (p1 - p2) from chamber 1 into chamber
    2: it lowers p1 and raises p2 along sign(p1 - p2), so s1 = e1 * sign falls and s2 = e2 *
    sign rises, while e1, e2 alternate with the sign of the drop. Where the sign stays put over
    the window, an internal leak also lowers e1 (or e2) as an external leak would; what tells
    them apart is the other chamber's sign-corrected rise (s2 rising: internal, not
    external_1; s1 falling: internal, not external_2), hence the penalties.
    """
    change = np.asarray(change, dtype=np.float64)
    a1, a2 = -change[..., 0], -change[..., 1]
    b1, b2 = -change[..., 2], change[..., 3]
    return np.stack([a1 - np.maximum(b2, 0.0), a2 - np.maximum(b1, 0.0),
                     np.minimum(b1, b2)], axis=-1)


def isolate_signed(change) -> np.ndarray:
    """The signed rule: the label code of the largest `signed_evidence` (ties: the lower code).

    ``change (..., 4)``: signed changes of [e1, e2, s1, s2]. Codes 1, 2, 3 = external_1,
    external_2, internal; a pattern that fits none (e.g. a rise of e1) still gets the kind
    whose evidence is least negative, so every alarmed sample has a decision.
    """
    return (np.argmax(signed_evidence(change), axis=-1) + 1).astype(np.int8)


# --------------------------------------------------------------------------------------------
# numba kernels of the recursive / windowed statistics (parallel over trials)
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _signed_code(a1, a2, b1, b2):
    """The code of the largest `signed_evidence` from the falls a1 (e1), a2 (e2), b1 (s1) and
    the rise b2 (s2); ties go to the lower code."""
    code = 1
    top = a1 - (b2 if b2 > 0.0 else 0.0)
    ev = a2 - (b1 if b1 > 0.0 else 0.0)
    if ev > top:
        code = 2
        top = ev
    ev = b1 if b1 < b2 else b2
    if ev > top:
        code = 3
    return code


@njit(cache=True, inline="always")
def _lindley(s, v):
    """max(0, s + v) that keeps NaN (Python's max(0, nan) would drop it)."""
    a = s + v
    if a > 0.0:
        return a
    if a == a:
        return 0.0
    return np.nan


# Per-sample functions: each is the one step of a batch kernel below and of the rule's stream
# (`methods.stream_rules`), so the two are the same arithmetic.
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


@njit(cache=True, inline="always")
def cusum_sample(sp, sm, z0, z1, z2, z3, drift, per):
    """One sample of the two-sided CUSUMs: S+ = max(0, S+ + z - drift), S- = max(0, S- - z -
    drift) per channel in place (sp, sm (4,), NaN kept); per (4,) = max(S+, S-); returns the
    combined max over channels (NaN if any is NaN)."""
    best = 0.0
    for ch in range(4):
        v = z0 if ch == 0 else (z1 if ch == 1 else (z2 if ch == 2 else z3))
        sp[ch] = _lindley(sp[ch], v - drift)
        sm[ch] = _lindley(sm[ch], -v - drift)
        m = sp[ch] if sp[ch] > sm[ch] else sm[ch]
        if not (m == m):
            best = np.nan
        elif m > best:
            best = m
        per[ch] = m
    return best


@njit(parallel=True, cache=True)
def _signed_z_kernel(res, sgn, i0, i1, z, mean, std):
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


@njit(parallel=True, cache=True)
def _window_means_kernel(z, n_w, means, iso):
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
            iso[i, j] = _signed_code(-m0, -m1, -m2, m3)


@njit(parallel=True, cache=True)
def _cusum_kernel(z, i_mon, drift, comb, per, iso):
    """Two-sided CUSUMs of z (k, n, 4) from sample i_mon on (zero before), one `cusum_sample`
    per sample.

    S+_t = max(0, S+_{t-1} + z_t - drift), S-_t = max(0, S-_{t-1} - z_t - drift) per channel;
    comb (k, n) = max over channels of max(S+, S-). If per has n columns also per (k, n, 4) =
    max(S+, S-) per channel and iso (k, n) = the signed rule's code (`_signed_code`) from the
    directional CUSUMs: falls S-_e1, S-_e2, S-_s1 and rise S+_s2. NaN propagates.
    """
    k, n, c = z.shape
    want = per.shape[1] > 0
    for i in prange(k):
        sp = np.zeros(4)
        sm = np.zeros(4)
        pv = np.empty(4)
        for j in range(n):
            if j < i_mon:
                comb[i, j] = 0.0
                if want:
                    for ch in range(4):
                        per[i, j, ch] = 0.0
                    iso[i, j] = 1
                continue
            comb[i, j] = cusum_sample(sp, sm, z[i, j, 0], z[i, j, 1], z[i, j, 2], z[i, j, 3],
                                      drift, pv)
            if want:
                for ch in range(4):
                    per[i, j, ch] = pv[ch]
                iso[i, j] = _signed_code(sm[0], sm[1], sm[2], sp[3])


@njit(parallel=True, cache=True)
def _glr_moments(z, i_mon, lengths, stride, sums, counts):
    """Second moments of the L-sample window means of z (k, n, 4) for each L in lengths.

    For trial i and length index l: sums[i, l] += m m^T, counts[i, l] += 1 over the window ends
    t = i_mon + L - 1, ... (every `stride` samples), m = mean of z over [t - L + 1, t].
    """
    k, n, c = z.shape
    nl = lengths.shape[0]
    for i in prange(k):
        C = np.zeros((n + 1, 4))
        for j in range(n):
            for ch in range(4):
                C[j + 1, ch] = C[j, ch] + (z[i, j, ch] if j >= i_mon else 0.0)
        for l in range(nl):
            L = lengths[l]
            for a in range(4):
                for b in range(4):
                    sums[i, l, a, b] = 0.0
            counts[i, l] = 0.0
            for j in range(i_mon + L - 1, n, stride):
                m0 = (C[j + 1, 0] - C[j + 1 - L, 0]) / L
                m1 = (C[j + 1, 1] - C[j + 1 - L, 1]) / L
                m2 = (C[j + 1, 2] - C[j + 1 - L, 2]) / L
                m3 = (C[j + 1, 3] - C[j + 1 - L, 3]) / L
                sums[i, l, 0, 0] += m0 * m0
                sums[i, l, 0, 1] += m0 * m1
                sums[i, l, 0, 2] += m0 * m2
                sums[i, l, 0, 3] += m0 * m3
                sums[i, l, 1, 1] += m1 * m1
                sums[i, l, 1, 2] += m1 * m2
                sums[i, l, 1, 3] += m1 * m3
                sums[i, l, 2, 2] += m2 * m2
                sums[i, l, 2, 3] += m2 * m3
                sums[i, l, 3, 3] += m3 * m3
                counts[i, l] += 1.0
            for a in range(4):
                for b in range(a):
                    sums[i, l, a, b] = sums[i, l, b, a]


@njit(cache=True, inline="always")
def glr_sample(C, now, lengths, qc, marg, avail, bad, per):
    """One window end of the GLR: (comb, code) and per (4,).

    C (m, 4) holds cumulative sums of z, C[now] the one at this sample and C[now - L] the one L
    samples before (a stream keeps a doubled ring, so that now - L >= 0); lengths (nl,)
    ascending, only L <= avail tried;
    qc (nl, 10) the distinct coefficients of each quad[l] (off-diagonals doubled), marg (nl, 4).
    comb = 0.5 max_L d^T quad[l] d with d = C[now] - C[now - L] (0 if no L fits, NaN if
    ``bad``); per = the marginal GLRs 0.5 d_c^2 marg[l, c] at the maximising L (0, or NaN if
    bad, where none); code = the signed rule's code on m = d / L (1 where none)."""
    nl = lengths.shape[0]
    c0 = C[now, 0]
    c1 = C[now, 1]
    c2 = C[now, 2]
    c3 = C[now, 3]
    best = 0.0
    lb = -1
    if not bad:
        for l in range(nl):
            L = int(lengths[l])
            if L > avail:
                break
            past = now - L
            d0 = c0 - C[past, 0]
            d1 = c1 - C[past, 1]
            d2 = c2 - C[past, 2]
            d3 = c3 - C[past, 3]
            g = (d0 * (qc[l, 0] * d0 + qc[l, 4] * d1 + qc[l, 5] * d2 + qc[l, 6] * d3)
                 + d1 * (qc[l, 1] * d1 + qc[l, 7] * d2 + qc[l, 8] * d3)
                 + d2 * (qc[l, 2] * d2 + qc[l, 9] * d3) + qc[l, 3] * d3 * d3)
            if g > best:
                best = g
                lb = l
    comb = np.nan if bad else 0.5 * best
    if lb < 0 or bad:
        for ch in range(4):
            per[ch] = 0.0 if not bad else np.nan
        return comb, 1
    L = int(lengths[lb])
    past = now - L
    for ch in range(4):
        d = C[now, ch] - C[past, ch]
        per[ch] = 0.5 * d * d * marg[lb, ch]
    m0 = (C[now, 0] - C[past, 0]) / L
    m1 = (C[now, 1] - C[past, 1]) / L
    m2 = (C[now, 2] - C[past, 2]) / L
    m3 = (C[now, 3] - C[past, 3]) / L
    return comb, _signed_code(-m0, -m1, -m2, m3)


@njit(cache=True)
def glr_coefficients(quad):
    """qc (nl, 10) of `glr_sample` from quad (nl, 4, 4): the diagonal, then the doubled
    off-diagonals 01, 02, 03, 12, 13, 23."""
    nl = quad.shape[0]
    qc = np.empty((nl, 10))
    for l in range(nl):
        q = quad[l]
        qc[l, 0] = q[0, 0]
        qc[l, 1] = q[1, 1]
        qc[l, 2] = q[2, 2]
        qc[l, 3] = q[3, 3]
        qc[l, 4] = 2.0 * q[0, 1]
        qc[l, 5] = 2.0 * q[0, 2]
        qc[l, 6] = 2.0 * q[0, 3]
        qc[l, 7] = 2.0 * q[1, 2]
        qc[l, 8] = 2.0 * q[1, 3]
        qc[l, 9] = 2.0 * q[2, 3]
    return qc


@njit(parallel=True, cache=True)
def _glr_kernel(z, i_mon, lengths, quad, marg, comb, per, iso):
    """GLR of a mean change over the last L samples, maximised over L in lengths (ascending).

    With d = sum of z over [t - L + 1, t] (from cumulative sums; only samples >= i_mon count,
    and only L <= t - i_mon + 1 are tried): g_L = 0.5 d^T quad[l] d, quad[l] = Sigma_L^+ / L^2
    (Sigma_L the healthy covariance of an L-sample mean); comb (k, n) = max_L g_L (0 where no L
    fits; NaN from the first NaN of z on). If per has n columns also, at the maximising L:
    per (k, n, 4) = 0.5 d_c^2 marg[l, c] (marginal GLR of channel c, marg = 1 / (L^2 Sigma_cc))
    and iso (k, n) = the signed rule's code on the mean m = d / L. One `glr_sample` per
    sample.
    """
    k, n, c = z.shape
    want = per.shape[1] > 0
    qc = glr_coefficients(quad)
    for i in prange(k):
        C = np.zeros((n + 1, 4))
        for j in range(n):
            for ch in range(4):
                C[j + 1, ch] = C[j, ch] + (z[i, j, ch] if j >= i_mon else 0.0)
        bad = False
        pv = np.empty(4)
        for j in range(n):
            avail = 0
            if j >= i_mon and not bad:
                tot = C[j + 1, 0] + C[j + 1, 1] + C[j + 1, 2] + C[j + 1, 3]
                if not (tot == tot) or abs(tot) == np.inf:
                    bad = True
                avail = j - i_mon + 1
            comb[i, j], code = glr_sample(C, j + 1, lengths, qc, marg, avail, bad, pv)
            if want:
                for ch in range(4):
                    per[i, j, ch] = pv[ch]
                iso[i, j] = code


def cusum_statistic(z, drift: float, i_mon: int = 0):
    """(comb (k, n), per (k, n, 4) float32, iso (k, n) int8): the two-sided CUSUMs of
    ``z (k, n, 4)`` from sample ``i_mon`` on (`_cusum_kernel`; `Cusum` for the definitions)."""
    z = np.ascontiguousarray(z, dtype=np.float64)
    k, n, _ = z.shape
    comb = np.empty((k, n))
    per = np.empty((k, n, 4), dtype=np.float32)
    iso = np.empty((k, n), dtype=np.int8)
    _cusum_kernel(z, int(i_mon), float(drift), comb, per, iso)
    return comb, per, iso


def glr_matrices(sigma, lengths, cutoff: float = 1e-9):
    """(quad (L, 4, 4), marg (L, 4)) of `_glr_kernel` from the covariances ``sigma (L, 4, 4)``
    of the window means of each length: quad = Sigma^+ / L^2 (eigenvalues below ``cutoff``
    times the largest dropped), marg = 1 / (L^2 Sigma_cc) (0 where Sigma_cc = 0)."""
    sigma = np.asarray(sigma, dtype=np.float64)
    lengths = np.asarray(lengths)
    quad = np.empty((lengths.size, 4, 4))
    marg = np.empty((lengths.size, 4))
    for l, L in enumerate(lengths):
        w, v = np.linalg.eigh(sigma[l])
        keep = w > cutoff * max(w.max(), 0.0)
        quad[l] = ((v[:, keep] / w[keep]) @ v[:, keep].T) / float(L) ** 2
        dg = np.diag(sigma[l])
        marg[l] = np.where(dg > 0, 1.0 / (float(L) ** 2 * np.where(dg > 0, dg, 1.0)), 0.0)
    return quad, marg


def glr_statistic(z, lengths, sigma, i_mon: int = 0):
    """(comb (k, n), per (k, n, 4) float32, iso (k, n) int8): the GLR of ``z (k, n, 4)`` over
    change lengths ``lengths`` (samples, ascending) with window-mean covariances ``sigma
    (L, 4, 4)``, from sample ``i_mon`` on (`_glr_kernel`; `GLR` for the definitions)."""
    z = np.ascontiguousarray(z, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.int64)
    quad, marg = glr_matrices(sigma, lengths)
    k, n, _ = z.shape
    comb = np.empty((k, n))
    per = np.empty((k, n, 4), dtype=np.float32)
    iso = np.empty((k, n), dtype=np.int8)
    _glr_kernel(z, int(i_mon), lengths, quad, marg, comb, per, iso)
    return comb, per, iso


# --------------------------------------------------------------------------------------------
# The shared skeleton of the signed-channel rules
# --------------------------------------------------------------------------------------------
class _SignedRule(DecisionRule):
    """Common keywords, windows, calibration and outputs of `Cusum`, `GLR` and `Chi2`.

    Subclasses implement `_evaluate(block, want) -> (comb (kb, n) float64, per (kb, n, 4),
    iso (kb, n) int8)`: the combined alarm statistic and, if ``want``, the per-channel
    statistic and the signed rule's code per sample; `_learn(blocks, win)` (optional) learns
    what the statistic needs from the calibration trials before the threshold is set.

    Shared keywords: warmup_s, reference_s, target_fa_per_h, hold_s, tail as `MovingAverage`;
    isolation 'signed' (the rule's own signed rule, see the subclass) or 'ratio'
    (`isolate_ratio` on the moving-average change of |e| over ``mean_window_s``, as
    `MovingAverage` isolates); isolation_ratio (the ratio rule's ratio, >= 1); mean_window_s
    (s): the window of the channel means that size the leak (`fault_size_indicator`) and that
    the ratio rule (and `Chi2`'s signed rule) use.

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

    _common_fitted = ("threshold_", "n_calibration_", "calibration_method_code_",
                      "target_probability_", "dt_s_")
    needs = ("dp_sign",)

    def _init_common(self, warmup_s, reference_s, target_fa_per_h, isolation, isolation_ratio,
                     mean_window_s, hold_s, tail):
        self.warmup_s = warmup_s
        self.reference_s = reference_s
        self.target_fa_per_h = target_fa_per_h
        self.isolation = isolation
        self.isolation_ratio = isolation_ratio
        self.mean_window_s = mean_window_s
        self.hold_s = hold_s
        self.tail = tail

    # ---- keywords ---------------------------------------------------------------------------
    def _validate(self) -> None:
        k = self._key
        _number(f"{k}.warmup_s", self.warmup_s, "must be >= 0", lambda v: v >= 0)
        _number(f"{k}.target_fa_per_h", self.target_fa_per_h, "must be > 0", lambda v: v > 0)
        _number(f"{k}.isolation_ratio", self.isolation_ratio, "must be >= 1", lambda v: v >= 1)
        _number(f"{k}.mean_window_s", self.mean_window_s, "must be > 0", lambda v: v > 0)
        _number(f"{k}.hold_s", self.hold_s, "must be >= 0", lambda v: v >= 0)
        if self.isolation not in SIGNED_ISOLATION_RULES:
            raise ConfigError(f"{k}.isolation", self.isolation,
                              f"must be one of {', '.join(SIGNED_ISOLATION_RULES)}")
        if self.tail not in TAILS:
            raise ConfigError(f"{k}.tail", self.tail, f"must be one of {', '.join(TAILS)}")
        self._validate_reference(k)

    # ---- pieces -----------------------------------------------------------------------------

    def _check(self, residual, t_s, context):
        residual = np.asarray(residual)
        if residual.ndim != 3 or residual.shape[1] != np.shape(t_s)[0] or residual.shape[2] < 2:
            raise ValueError(f"residual must be (k, n, c >= 2) with n = len(t_s) = "
                             f"{np.shape(t_s)[0]}, got shape {residual.shape}")
        context = {} if context is None else context
        for key in self.needs:
            if key not in context:
                raise ConfigError(self._key, self.name,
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
        _signed_z_kernel(np.ascontiguousarray(res[:, :, :2]), sgn, int(i_ref[0]),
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
        bad = np.logical_or.accumulate(~np.isfinite(blk["z"]).all(axis=-1), axis=1)
        if bad.any():
            comb = np.where(bad, np.nan, comb)
        return comb, per, iso

    def _held_peak(self, comb, win: MonitorWindows) -> np.ndarray:
        comb = np.where(win.monitored, comb, -np.inf)
        return held_minimum(comb, samples_in(self.hold_s, win.dt_s)).max(axis=-1)

    def _i_mon(self, win: MonitorWindows) -> int:
        return int(np.argmax(win.monitored))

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
        win = self._windows(t_s)
        k, n, _ = residual.shape
        out = np.empty((k, n, 5))
        for b in _blocks(k, n, 4):
            comb, per, _ = self._statistics(self._block(residual, context, b, win), win, True)
            out[b, :, :4] = per
            out[b, :, 4] = comb
        return out

    # ---- fit / apply ------------------------------------------------------------------------
    def fit(self, residual, t_s, context=None):
        """Calibrate on HEALTHY calibration residuals (k, n, c) and their context.

        As `MovingAverage.fit`, on this rule's combined statistic z: M_j = max over monitored
        t of the held z of trial j; lambda = `calibrate_threshold` of the finite M_j at the
        per-trial probability p = 1 - exp(-target_fa_per_h * T_h) (`trial_alarm_probability`).
        Trials with a non-finite residual or context in their reference or monitored part are
        left out (``n_calibration_``). Subclasses first learn what their statistic needs
        (`GLR`: the healthy covariances).
        """
        self._validate()
        residual, context = self._check(residual, t_s, context)
        win = self._windows(t_s)
        k, n, _ = residual.shape
        blocks = _blocks(k, n, 4)
        self.dt_s_ = win.dt_s
        self._learn(residual, context, blocks, win)
        maxima = np.empty(k)
        for b in blocks:
            blk = self._block(residual, context, b, win)
            comb, _, _ = self._statistics(blk, win, want=False)
            finite = np.isfinite(comb[:, win.monitored]).all(axis=1)
            maxima[b] = np.where(finite, self._held_peak(comb, win), np.nan)
        finite = np.isfinite(maxima)
        if not finite.any():
            raise ValueError("every calibration trial has a non-finite residual")
        p = trial_alarm_probability(self.target_fa_per_h, win.monitored_h)
        threshold, method = calibrate_threshold(maxima[finite], p, self.tail)
        self.threshold_ = threshold
        self.n_calibration_ = int(finite.sum())
        self.calibration_method_code_ = CALIBRATION_METHODS.index(method)
        self.target_probability_ = p
        return self

    def apply(self, residual, t_s, context=None) -> DecisionOutput:
        """Alarms, isolated kinds, statistic, size and score with the fitted rule (see the class
        doc). Trials with non-finite residuals raise no alarm where the statistic is NaN; their
        score is NaN."""
        if not hasattr(self, "threshold_"):
            raise RuntimeError(f"{type(self).__name__}.apply before fit")
        residual, context = self._check(residual, t_s, context)
        win = self._windows(t_s)
        if not math.isclose(win.dt_s, self.dt_s_, rel_tol=1e-6):
            raise ValueError(f"sample period {win.dt_s:g} s differs from the calibration's "
                             f"{self.dt_s_:g} s")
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
        for b in _blocks(k, n, 4):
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


class Cusum(_SignedRule):
    """Two-sided CUSUM on the pressure residuals and on the sign-corrected residuals.

    Parameters (stored unchanged): drift (reference-std units per sample, >= 0) and the
    shared keywords of `_SignedRule` (warmup_s, reference_s, target_fa_per_h, isolation,
    isolation_ratio, mean_window_s, hold_s, tail).

    Definitions (per trial; channels c of [e1, e2, s1, s2], s_i = e_i * sign(p1 - p2) with the
    sign of the measured pressures, context key ``dp_sign``)
    -----------
    z_c(t)     (x_c(t) - mean_c) / std_c: mean and std of x_c over the trial's reference window
               (`reference_normalise`)
    S+_c, S-_c S+_c(t) = max(0, S+_c(t-1) + z_c(t) - drift), S-_c(t) = max(0, S-_c(t-1) -
               z_c(t) - drift), from S = 0 at t_mon = max(warmup_s, reference end); 0 before
    z(t)       max_c max(S+_c(t), S-_c(t)), the alarm statistic (statistic channel 4; channels
               0-3 are max(S+_c, S-_c) per channel)

    Isolation 'signed' (finding 11; `signed_evidence` with the directional CUSUMs as the falls
    and rises): argmax of [S-_e1 - S+_s2 (e1 fell: external_1), S-_e2 - S-_s1 (external_2),
    min(S-_s1, S+_s2) (s1 fell and s2 rose: internal)] at each alarmed sample.
    """

    _fitted = _SignedRule._common_fitted
    name = "cusum"

    def __init__(self, drift=0.02, warmup_s=4.0, reference_s=(4.0, 10.0), target_fa_per_h=1.0,
                 isolation="signed", isolation_ratio=3.0, mean_window_s=4.0, hold_s=0.5,
                 tail="gumbel"):
        self.drift = drift
        self._init_common(warmup_s, reference_s, target_fa_per_h, isolation, isolation_ratio,
                          mean_window_s, hold_s, tail)
        self._validate()

    def _validate(self) -> None:
        super()._validate()
        _number(f"{self._key}.drift", self.drift, "must be >= 0", lambda v: v >= 0)

    def _evaluate(self, blk, win, want):
        z = np.ascontiguousarray(blk["z"])
        kb, n, _ = z.shape
        comb = np.empty((kb, n))
        per = np.empty((kb, n if want else 0, 4), dtype=np.float32)
        iso = np.empty((kb, n if want else 0), dtype=np.int8)
        _cusum_kernel(z, self._i_mon(win), float(self.drift), comb, per, iso)
        return comb, per, iso


class GLR(_SignedRule):
    """Generalised likelihood ratio test for a mean change of unknown size and start.

    Parameters (stored unchanged): window_s (s), the longest change window; grid_s (s), the
    step of the change-start grid; covariance 'per_length' (default) or 'per_sample'; and
    the shared keywords of `_SignedRule`.

    Definitions (per trial; z (n, 4) the reference-normalised channels [e1, e2, s1, s2] as in
    `Cusum`, context key ``dp_sign``)
    -----------
    L          a change that began L samples ago: L in {g, 2g, ..., W} (and W itself), with
               g = round(grid_s / dt) and W = round(window_s / dt), i.e. change times tau on a
               grid every grid_s back from t; only changes that start at or after t_mon count
    m_L(t)     mean of z over the last L samples (from cumulative sums, float64)
    Sigma_L    the healthy covariance of m_L (4 x 4), learned by `fit` on the calibration
               trials: the second moment of m_L over all of their monitored window ends
               (every 10th). With covariance='per_sample', Sigma_L = Sigma_1 / L, the textbook
               GLR for white noise: g_L = (L/2) m^T Sigma^-1 m. The filter's innovations are not
               white (the default scenario's residual repeats with the 2 s input period, so a
               half-period mean has ~40x the white-noise variance and a full-period mean ~1/6
               of it); per_length gives every L its own null and is much more powerful.
    g_L(t)     (1/2) m_L^T Sigma_L^+ m_L (pseudo-inverse: eigenvalues below 1e-9 of the largest
               are dropped, so identical channels, e.g. dp_sign == 1 throughout, do no harm)
    z(t)       max over L of g_L(t) (statistic channel 4); channels 0-3 are the marginal
               GLRs (1/2) m_c^2 / Sigma_L[c, c] at the maximising L

    Isolation 'signed': `isolate_signed` on m at the maximising L (e1 fell: external_1; e2 fell:
    external_2; s1 fell and s2 rose: internal).
    Cost: about 25 flops per sample per grid length (W / g = 20 lengths by default).
    """

    _fitted = _SignedRule._common_fitted + ("lengths_", "glr_quad_", "glr_marginal_")
    name = "glr"
    COVARIANCES = ("per_length", "per_sample")
    MOMENT_STRIDE = 10  # window ends between samples of the covariance estimate
    EIG_CUTOFF = 1e-9   # relative eigenvalue below which a direction is dropped

    def __init__(self, window_s=2.0, grid_s=0.1, covariance="per_length", warmup_s=4.0,
                 reference_s=(4.0, 10.0), target_fa_per_h=1.0, isolation="signed",
                 isolation_ratio=3.0, mean_window_s=4.0, hold_s=0.5, tail="gumbel"):
        self.window_s = window_s
        self.grid_s = grid_s
        self.covariance = covariance
        self._init_common(warmup_s, reference_s, target_fa_per_h, isolation, isolation_ratio,
                          mean_window_s, hold_s, tail)
        self._validate()

    def _validate(self) -> None:
        super()._validate()
        k = self._key
        w = _number(f"{k}.window_s", self.window_s, "must be > 0", lambda v: v > 0)
        _number(f"{k}.grid_s", self.grid_s, "must be > 0 and <= window_s",
                lambda v: 0 < v <= w)
        if self.covariance not in self.COVARIANCES:
            raise ConfigError(f"{k}.covariance", self.covariance,
                              f"must be one of {', '.join(self.COVARIANCES)}")

    def lengths(self, dt_s: float) -> np.ndarray:
        """The change lengths L (samples, ascending) at sample period dt_s."""
        g = samples_in(self.grid_s, dt_s)
        w = max(samples_in(self.window_s, dt_s), g)
        out = list(range(g, w + 1, g))
        if out[-1] != w:
            out.append(w)
        return np.array(out, dtype=np.int64)

    def _learn(self, residual, context, blocks, win):
        lengths = self.lengths(win.dt_s)
        if self.covariance == "per_sample":
            lengths_m = np.array([1], dtype=np.int64)
        else:
            lengths_m = lengths
        nl = lengths_m.size
        sums = np.zeros((nl, 4, 4))
        counts = np.zeros(nl)
        i_mon = self._i_mon(win)
        for b in blocks:
            blk = self._block(residual, context, b, win)
            z = np.ascontiguousarray(blk["z"])
            ok = np.isfinite(z[:, win.reference | win.monitored]).all(axis=(1, 2))
            if not ok.any():
                continue
            z = np.ascontiguousarray(z[ok])
            s = np.empty((z.shape[0], nl, 4, 4))
            c = np.empty((z.shape[0], nl))
            stride = 1 if self.covariance == "per_sample" else self.MOMENT_STRIDE
            _glr_moments(z, i_mon, lengths_m, stride, s, c)
            sums += s.sum(axis=0)
            counts += c.sum(axis=0)
        if not (counts > 0).all():
            raise ValueError("GLR: no finite calibration trial long enough for window_s")
        sigma = sums / counts[:, None, None]
        if self.covariance == "per_sample":
            sigma = sigma[0][None] / lengths[:, None, None]
        quad, marg = glr_matrices(sigma, lengths, self.EIG_CUTOFF)
        self.lengths_ = lengths
        self.glr_quad_ = quad
        self.glr_marginal_ = marg

    def _evaluate(self, blk, win, want):
        if not np.array_equal(self.lengths_, self.lengths(win.dt_s)):
            raise ValueError("GLR: change lengths differ from the calibration's")
        z = np.ascontiguousarray(blk["z"])
        kb, n, _ = z.shape
        comb = np.empty((kb, n))
        per = np.empty((kb, n if want else 0, 4), dtype=np.float32)
        iso = np.empty((kb, n if want else 0), dtype=np.int8)
        _glr_kernel(z, self._i_mon(win), np.asarray(self.lengths_, dtype=np.int64),
                    np.ascontiguousarray(self.glr_quad_), np.ascontiguousarray(self.glr_marginal_),
                    comb, per, iso)
        return comb, per, iso


class Chi2(_SignedRule):
    """Windowed chi-square test of the filter's normalised innovation squared (NIS).

    Parameters (stored unchanged): window_s (s), the NIS window; relative (bool): subtract
    each trial's own reference level (default) or test the absolute windowed NIS; and the
    shared keywords of `_SignedRule`.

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

    _fitted = _SignedRule._common_fitted
    name = "chi2"
    needs = ("dp_sign", "nis")

    def __init__(self, window_s=1.0, relative=True, warmup_s=4.0, reference_s=(4.0, 10.0),
                 target_fa_per_h=1.0, isolation="signed", isolation_ratio=3.0,
                 mean_window_s=4.0, hold_s=0.5, tail="gumbel"):
        self.window_s = window_s
        self.relative = relative
        self._init_common(warmup_s, reference_s, target_fa_per_h, isolation, isolation_ratio,
                          mean_window_s, hold_s, tail)
        self._validate()

    def _validate(self) -> None:
        super()._validate()
        _number(f"{self._key}.window_s", self.window_s, "must be > 0", lambda v: v > 0)
        if not isinstance(self.relative, (bool, np.bool_)):
            raise ConfigError(f"{self._key}.relative", self.relative, "must be true or false")

    def _evaluate(self, blk, win, want):
        c = moving_average(np.asarray(blk["nis"], dtype=np.float64)[:, :, None],
                           samples_in(self.window_s, win.dt_s))[:, :, 0]
        ref = c[:, win.reference].mean(axis=1) if self.relative else np.zeros(c.shape[0])
        blk["level_ref"] = ref
        comb = c - ref[:, None]
        if not want:
            return comb, None, None
        kb, n, _ = blk["z"].shape
        means = np.empty((kb, n, 4), dtype=np.float32)
        iso = np.empty((kb, n), dtype=np.int8)
        _window_means_kernel(blk["z"], samples_in(self.mean_window_s, win.dt_s), means, iso)
        return comb, means, iso

    def _channel_threshold(self, lam: float) -> np.ndarray:
        return np.array([np.nan] * 4 + [lam])


RULES = {cls.name: cls for cls in (MovingAverage, Cusum, GLR, Chi2)}
