"""Metric definitions: pure functions from detections and labels to per-trial and aggregate numbers.

Arrays are over a batch of k trials of n samples: ``alarm (k, n) bool`` (a detector's raw alarm),
``isolated (k, n) int8`` (-1 = no decision, else a label code), ``t_s (n,)`` uniform sample
times (s). ``onset_s (k,)`` is NaN on healthy trials.

Counting convention: an alarm counts when it holds for
``hold_s``, i.e. for m = max(1, round(hold_s / dt)) consecutive samples, and it is counted at
the START of that run (the first sample of a raw-alarm run that then holds m samples). The
same m is what `methods.decision` calibrates its thresholds against.

Label codes: 0 healthy, 1 external_1, 2 external_2, 3 internal; codes >= 4 are non-leak kinds
(confounders), never a correct leak isolation.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import stats
from sklearn.metrics import confusion_matrix, roc_auc_score

__all__ = ["auroc", "bootstrap_ci", "confusion_matrix_4x4", "detected_within", "detection_delay",
           "detection_rate", "false_alarm", "false_alarm_rate", "false_alarms_per_h",
           "final_isolated_kind", "first_alarm_time", "held_alarm", "isolated_kind_at_detection",
           "isolation_accuracy", "LABELS", "LEAK_CODES", "level_monotonicity", "LevelTrend",
           "majority_isolated_kind", "minimum_detectable_leak", "missed_detection_rate",
           "time_to_isolate", "us_per_sample_per_trial", "window_change"]

LEAK_CODES = (1, 2, 3)
LABELS = (0, 1, 2, 3)


def _hold_samples(dt_s: float, hold_s: float) -> int:
    """m = max(1, round(hold_s / dt)): the samples an alarm must hold to count."""
    return max(1, int(round(float(hold_s) / float(dt_s))))


def _dt(t_s) -> float:
    return float(t_s[1] - t_s[0])


def _per_trial(value, k: int) -> np.ndarray:
    """A scalar or (k,) value as a (k,) float array."""
    return np.broadcast_to(np.asarray(value, dtype=np.float64), (k,))


# --------------------------------------------------------------------------------------------
# Counted alarms
# --------------------------------------------------------------------------------------------
def held_alarm(alarm, dt_s: float, hold_s: float) -> np.ndarray:
    """held (k, n) bool: True at sample i where ``alarm`` is True on all of [i - m + 1, i].

    m = max(1, round(hold_s / dt_s)). The first True of a held run is m - 1 samples after the
    run's start; the counted alarm time is that start (`first_alarm_time`).
    """
    alarm = np.asarray(alarm, dtype=bool)
    m = _hold_samples(dt_s, hold_s)
    idx = np.arange(alarm.shape[-1])
    # index of the latest non-alarm sample at or before i; the run length is i minus it
    last_off = np.maximum.accumulate(np.where(alarm, -1, idx), axis=-1)
    return (idx - last_off) >= m


def _first_counted_index(alarm, t_s, hold_s, t_from) -> np.ndarray:
    """(k,) int: start index of the first run of m alarm samples at or after t_from; -1 if none."""
    alarm = np.asarray(alarm, dtype=bool)
    t_s = np.asarray(t_s, dtype=np.float64)
    k = alarm.shape[0]
    t_from = _per_trial(-np.inf if t_from is None else t_from, k)
    m = _hold_samples(_dt(t_s), hold_s)
    # samples before t_from are ignored, so a run that started earlier counts from t_from on
    # (NaN t_from: no sample qualifies)
    masked = alarm & (t_s[None, :] >= t_from[:, None])
    held = held_alarm(masked, _dt(t_s), hold_s)
    any_held = held.any(axis=1)
    return np.where(any_held, held.argmax(axis=1) - (m - 1), -1)


def first_alarm_time(alarm, t_s, hold_s: float, t_from=None) -> np.ndarray:
    """(k,) float: time (s) of the first counted alarm at or after ``t_from``; NaN if none.

    A counted alarm at time t_i: the raw alarm is True on the m = max(1, round(hold_s / dt))
    samples i .. i + m - 1, and t_i >= t_from. ``t_from`` is a scalar or (k,) (default -inf;
    NaN gives NaN). A run that starts before t_from and continues past it is counted at the
    first sample at or after t_from, provided it holds m samples from there: only what happens
    from t_from on is looked at.
    """
    t_s = np.asarray(t_s, dtype=np.float64)
    idx = _first_counted_index(alarm, t_s, hold_s, t_from)
    return np.where(idx >= 0, t_s[np.maximum(idx, 0)], np.nan)


def detection_delay(first_alarm_s, onset_s) -> np.ndarray:
    """(k,) delay (s) = first counted alarm at or after onset minus onset; NaN = missed.

    Pass ``first_alarm_s = first_alarm_time(alarm, t_s, hold_s, t_from=onset_s)``. An undetected
    trial is a miss (NaN), never a delay; a healthy trial (onset NaN) has NaN too.
    """
    return np.asarray(first_alarm_s, dtype=np.float64) - np.asarray(onset_s, dtype=np.float64)


def detected_within(delay_s, within_s: float) -> np.ndarray:
    """(k,) bool: detected with delay <= within_s (s); a miss (NaN) is False."""
    delay_s = np.asarray(delay_s, dtype=np.float64)
    return np.isfinite(delay_s) & (delay_s <= within_s)


def false_alarm(alarm, t_s, hold_s: float, warmup_s: float, onset_s):
    """(false_alarm (k,) bool, early_alarm (k,) bool).

    false_alarm: on a healthy trial (onset NaN), a counted alarm at or after warmup_s.
    early_alarm: on a faulty trial, a counted alarm at or after warmup_s whose start is before
    the onset (the run may continue past the onset; the trial may then also be detected, at
    the onset, by `first_alarm_time` with t_from = onset). Each is False on the other kind.
    """
    onset_s = _per_trial(onset_s, np.shape(alarm)[0])
    first = first_alarm_time(alarm, t_s, hold_s, t_from=warmup_s)
    healthy = np.isnan(onset_s)
    return healthy & np.isfinite(first), ~healthy & (first < onset_s)


# --------------------------------------------------------------------------------------------
# Rates
# --------------------------------------------------------------------------------------------
def _rate(flags, among=None) -> float:
    flags = np.asarray(flags, dtype=bool)
    if among is not None:
        flags = flags[np.asarray(among, dtype=bool)]
    return float(flags.mean()) if flags.size else float("nan")


def false_alarm_rate(false_alarm_flags, healthy=None) -> float:
    """Fraction of healthy trials with a false alarm (`false_alarm`); ``healthy`` (k,) bool selects
    them (default: all given trials). NaN when there is none."""
    return _rate(false_alarm_flags, healthy)


def false_alarms_per_h(n_false_alarm_trials, monitored_hours) -> float:
    """False alarms per hour = healthy trials with a false alarm / monitored healthy hours.

    A trial counts once however many alarms it raises, so for rates where p = rate * T_trial is
    not small this is below the Poisson rate -ln(1 - p) / T_trial. monitored_hours is the total
    healthy time after warm-up, e.g. n_healthy * (duration - warmup_s) / 3600. NaN if 0 h.
    """
    hours = float(monitored_hours)
    return float(n_false_alarm_trials) / hours if hours > 0 else float("nan")


def detection_rate(detected, faulty=None) -> float:
    """Fraction of faulty trials detected (a counted alarm at or after onset); ``faulty`` (k,) bool
    selects them (default: all given trials). NaN when there is none."""
    return _rate(detected, faulty)


def missed_detection_rate(detected, faulty=None) -> float:
    """1 - `detection_rate`: fraction of faulty trials with no counted alarm at or after onset."""
    return 1.0 - detection_rate(detected, faulty)


# --------------------------------------------------------------------------------------------
# Isolation
# --------------------------------------------------------------------------------------------
def isolated_kind_at_detection(isolated, t_s, first_alarm_s, hold_s: float) -> np.ndarray:
    """(k,) int: the isolated code when the detection is counted; -1 where not detected.

    That is the code at sample i + m - 1, i the first counted alarm's sample (``first_alarm_s``)
    and m = max(1, round(hold_s / dt)): the first sample at which the alarm has held, i.e. what
    an operator would be told when the alarm goes off. `majority_isolated_kind` gives the
    majority over the alarmed samples from then on, `final_isolated_kind` the last word.
    """
    isolated = np.asarray(isolated)
    t_s = np.asarray(t_s, dtype=np.float64)
    k, n = isolated.shape
    first = _per_trial(first_alarm_s, k)
    hit = np.isfinite(first)
    m = _hold_samples(_dt(t_s), hold_s)
    start = np.rint((np.where(hit, first, t_s[0]) - t_s[0]) / _dt(t_s)).astype(np.int64)
    at = np.clip(start + m - 1, 0, n - 1)
    return np.where(hit, isolated[np.arange(k), at], -1).astype(np.int64)


def majority_isolated_kind(isolated, t_s, t_from) -> np.ndarray:
    """(k,) int: the most frequent decided code at or after ``t_from``; -1 if none.

    Decided samples are those with isolated != -1 (alarmed samples) and t >= t_from (scalar or
    (k,), e.g. the first counted alarm; NaN gives -1). Ties go to the lower code. Unlike
    `isolated_kind_at_detection` it uses the whole alarmed remainder of the trial, so one
    ambiguous sample at the alarm's start does not decide the trial's isolation.
    """
    isolated = np.asarray(isolated)
    t_s = np.asarray(t_s, dtype=np.float64)
    k = isolated.shape[0]
    t_from = _per_trial(t_from, k)
    decided = (isolated != -1) & (t_s[None, :] >= t_from[:, None])
    n_codes = int(max(isolated.max(initial=0), 0)) + 1
    # one count per code (a handful of codes): vectorised over trials and samples
    counts = np.stack([(decided & (isolated == c)).sum(axis=1) for c in range(n_codes)], axis=1)
    return np.where(counts.max(axis=1) > 0, counts.argmax(axis=1), -1).astype(np.int64)


def final_isolated_kind(isolated) -> np.ndarray:
    """(k,) int: each trial's last decided code (last sample with isolated != -1); -1 if none."""
    isolated = np.asarray(isolated)
    n = isolated.shape[1]
    decided = isolated != -1
    last = n - 1 - np.argmax(decided[:, ::-1], axis=1)
    return np.where(decided.any(axis=1), isolated[np.arange(isolated.shape[0]), last], -1)


def time_to_isolate(isolated, t_s, true_code, onset_s) -> np.ndarray:
    """(k,) time (s) from onset until the isolated kind becomes the true code and stays so.

    Only samples at or after the onset with a decision (isolated != -1) are looked at; samples
    without a decision (the alarm dropped) neither break nor make the isolation. With L the last
    such sample whose code differs from ``true_code`` (scalar or (k,)), the time is that of the
    first decided sample after L (all of which carry the true code) minus the onset. NaN when
    the trial's last decision is wrong, when it has none, or on healthy trials (onset NaN).
    """
    isolated = np.asarray(isolated)
    t_s = np.asarray(t_s, dtype=np.float64)
    k, n = isolated.shape
    onset_s = _per_trial(onset_s, k)
    true_code = np.broadcast_to(np.asarray(true_code), (k,))
    idx = np.arange(n)
    decided = (isolated != -1) & (t_s[None, :] >= onset_s[:, None])
    wrong = decided & (isolated != true_code[:, None])
    last_wrong = np.where(wrong, idx, -1).max(axis=1)
    right = decided & ~wrong & (idx[None, :] > last_wrong[:, None])
    found = right.any(axis=1)
    return np.where(found, t_s[right.argmax(axis=1)] - onset_s, np.nan)


def isolation_accuracy(true_codes, isolated_codes, detected) -> float:
    """Fraction of detected leak trials (true code 1-3) whose isolated code equals the true one.

    Healthy and non-leak (code >= 4) trials are left out; NaN when no leak trial was detected.
    """
    true_codes = np.asarray(true_codes)
    isolated_codes = np.asarray(isolated_codes)
    among = np.isin(true_codes, LEAK_CODES) & np.asarray(detected, dtype=bool)
    return _rate(isolated_codes == true_codes, among)


def confusion_matrix_4x4(true_codes, predicted_codes, detected=None):
    """(matrix, labels): rows are true codes, columns predicted codes, over all trials given.

    Predicted is 0 ("healthy") where not detected (``detected`` False, or a predicted code -1),
    so healthy rows count false alarms off the diagonal. labels = [0, 1, 2, 3] plus any
    non-leak code >= 4 present; a detector never predicts those, so non-leak rows have no
    correct cell other than predicted 0 (column 0 there means "rightly no leak").
    """
    true_codes = np.asarray(true_codes, dtype=np.int64)
    predicted = np.asarray(predicted_codes, dtype=np.int64)
    if detected is not None:
        predicted = np.where(np.asarray(detected, dtype=bool), predicted, 0)
    predicted = np.where(predicted < 0, 0, predicted)
    extra = sorted(set(np.unique(np.concatenate([true_codes, predicted])).tolist()) - set(LABELS))
    labels = list(LABELS) + [int(c) for c in extra]
    return confusion_matrix(true_codes, predicted, labels=labels), labels


# --------------------------------------------------------------------------------------------
# Sizes, levels
# --------------------------------------------------------------------------------------------
def window_change(statistic, t_s, onset_s, reference_start_s, duration_s, settle_s: float = 4.0,
                  before_s: float = 10.0, until_s=None) -> np.ndarray:
    """(k, c) change of the statistic (its unit, Pa for pressures) across the onset.

    mean over t in [onset + settle_s, min(duration_s, until_s)] minus mean over
    t in [max(reference_start_s, onset - before_s), onset): 22-40 s minus 8-18 s on the default
    scenario. ``until_s`` (scalar or (k,), NaN = no limit) ends the after-window early, e.g. at
    end-stop contact. Scalars or (k,) arrays for onset, reference start and duration. NaN when
    a window holds no sample (healthy trials with onset NaN: pass a nominal onset to get a
    healthy change) or a NaN statistic in it.
    """
    statistic = np.asarray(statistic)
    t_s = np.asarray(t_s, dtype=np.float64)
    k = statistic.shape[0]
    onset = _per_trial(onset_s, k)[:, None]
    end = _per_trial(duration_s, k)
    if until_s is not None:
        until = _per_trial(until_s, k)
        end = np.where(np.isnan(until), end, np.minimum(end, until))
    before_start = np.maximum(_per_trial(reference_start_s, k)[:, None], onset - before_s)
    t = t_s[None, :]
    after = (t >= onset + settle_s) & (t <= end[:, None])
    before = (t >= before_start) & (t < onset)

    def window_mean(mask):
        count = mask.sum(axis=1)
        # where() keeps a NaN outside the window from poisoning the sum
        total = np.where(mask[:, :, None], statistic, 0.0).sum(axis=1, dtype=np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count[:, None] > 0, total / count[:, None], np.nan)

    return window_mean(after) - window_mean(before)


class LevelTrend(NamedTuple):
    """levels (L,) ascending coefficients; spearman_rho: rank correlation of coefficient and
    fault_size_indicator over trials (NaN below min_levels); median_delay_s (L,) per level
    (a miss counts as +inf); delay_nonincreasing: the medians never rise with the level (None
    below min_levels)."""

    levels: np.ndarray
    spearman_rho: float
    median_delay_s: np.ndarray
    delay_nonincreasing: bool | None


def level_monotonicity(coefficients, indicators, delays, min_levels: int = 4) -> LevelTrend:
    """Does a method's size measure and speed follow the leak level?

    spearman_rho = scipy.stats.spearmanr(coefficient, fault_size_indicator) over the trials with
    finite values of both, when they span >= min_levels distinct coefficients (NaN otherwise).
    delay_nonincreasing: the median detection delay per level, a missed trial counting as +inf
    (so a level mostly missed is "slower"), is non-increasing as the coefficient rises.
    """
    coefficients = np.asarray(coefficients, dtype=np.float64)
    indicators = np.asarray(indicators, dtype=np.float64)
    delays = np.asarray(delays, dtype=np.float64)
    levels = np.unique(coefficients[np.isfinite(coefficients)])
    med = np.array([np.median(np.where(np.isnan(d), np.inf, d))
                    for d in (delays[coefficients == c] for c in levels)])
    if levels.size < min_levels:
        return LevelTrend(levels, float("nan"), med, None)
    ok = np.isfinite(coefficients) & np.isfinite(indicators)
    rho = float(stats.spearmanr(coefficients[ok], indicators[ok]).statistic) \
        if np.unique(coefficients[ok]).size >= min_levels else float("nan")
    return LevelTrend(levels, rho, med, bool(np.all(med[1:] <= med[:-1])))


def minimum_detectable_leak(coefficients, mean_leak_lpm, detected_within_flags,
                            min_rate: float = 0.95):
    """(coefficient, mean_leak_lpm): the smallest level detected within the limit in >= min_rate.

    Levels are the distinct finite coefficients > 0 (healthy trials are left out). The level
    found is the smallest L such that L and every larger level have a detection-within rate
    >= min_rate: a level that passes by luck below a failing one is not a detectable leak.
    Its flow is the mean of ``mean_leak_lpm`` (L/min) over its trials. (NaN, NaN) if the
    largest level fails.
    """
    coefficients = np.asarray(coefficients, dtype=np.float64)
    lpm = np.asarray(mean_leak_lpm, dtype=np.float64)
    hit = np.asarray(detected_within_flags, dtype=bool)
    leak = np.isfinite(coefficients) & (coefficients > 0)
    levels = np.unique(coefficients[leak])
    passes = np.array([hit[coefficients == c].mean() >= min_rate for c in levels], dtype=bool)
    # the passing suffix: levels from the last failure on
    failing = np.flatnonzero(~passes)
    first = failing[-1] + 1 if failing.size else 0
    if first >= levels.size:
        return float("nan"), float("nan")
    c = levels[first]
    return float(c), float(np.nanmean(lpm[coefficients == c]))


# --------------------------------------------------------------------------------------------
# Scores, uncertainty, cost
# --------------------------------------------------------------------------------------------
def auroc(scores_healthy, scores_faulty) -> float:
    """Area under the ROC curve of trial scores, faulty the positive class (sklearn roc_auc_score).

    NaN scores are dropped; +-inf are allowed (the AUROC depends only on ranks, so the scores
    are replaced by their ranks first). NaN if either class is empty.
    """
    h = np.asarray(scores_healthy, dtype=np.float64)
    f = np.asarray(scores_faulty, dtype=np.float64)
    h, f = h[~np.isnan(h)], f[~np.isnan(f)]
    if h.size == 0 or f.size == 0:
        return float("nan")
    ranks = stats.rankdata(np.concatenate([h, f]))
    labels = np.concatenate([np.zeros(h.size), np.ones(f.size)])
    return float(roc_auc_score(labels, ranks))


def bootstrap_ci(values, statistic=np.mean, n_boot: int = 1000, alpha: float = 0.05, seed=0):
    """(lo, hi): percentile bootstrap (1 - alpha) interval of ``statistic`` of ``values``.

    NaN values are dropped first (for delays: the interval is then conditional on detection).
    ``statistic`` is called as statistic(resamples, axis=1) on an (n_boot, n) array, or per
    resample if it takes no axis. (NaN, NaN) when no finite value is left.
    """
    values = np.asarray(values, dtype=np.float64).ravel()
    values = values[~np.isnan(values)]
    if values.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    resamples = values[rng.integers(0, values.size, size=(n_boot, values.size))]
    try:
        boot = np.asarray(statistic(resamples, axis=1), dtype=np.float64)
    except TypeError:
        boot = np.array([statistic(r) for r in resamples], dtype=np.float64)
    lo, hi = np.quantile(boot, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(lo), float(hi)


def us_per_sample_per_trial(run_s: float, n_trials: int, n_samples: int) -> float:
    """Cost in microseconds per sample per trial: run_s * 1e6 / (n_trials * n_samples)."""
    return float(run_s) * 1e6 / (int(n_trials) * int(n_samples))
