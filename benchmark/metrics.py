"""Metric definitions: pure functions from detections and labels to per-trial and aggregate numbers.

Arrays are over a batch of k trials of n samples: ``alarm (k, n) bool`` (a detector's raw alarm),
``isolated (k, n) int8`` (-1 = no decision, else a label code), ``t_s (n,)`` uniform sample
times (s). ``onset_s (k,)`` is NaN on healthy trials.

Counting convention (docs/metrics.md): an alarm run is a maximal run of raw alarm samples
from the monitoring start, max(warm-up, reference end). A run that begins at sample i counts
once it has held ``hold_s``: it is confirmed at the first sample j with t_j - t_i >= hold_s,
which is when a monitor raises the alarm. A counted run that begins before a fault's onset is
an early alarm, never a detection; the detection is the first counted run that begins at or
after the onset, and its delay is its confirmation time minus the onset (the hold included).
False alarms are counted runs on healthy trials, per monitored healthy hour.

Label codes (`datasets.faults.ALL_KINDS`): 0 healthy, 1 external_1, 2 external_2, 3 internal;
4 bias_p1, 5 bias_p2, 6 bias_x, 7 supply_drop are the non-leak faults: an alarm on one is never a
leak detection, and a leak isolated on one is a false isolation.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

# scipy.stats and sklearn.metrics are imported by the few functions that use them: together
# they cost more start-up than a warm evaluation job's whole run, which needs neither.

from datasets.faults import ALL_KINDS
from methods.decision.windows import held_samples

__all__ = ["auroc", "bootstrap_ci", "confusion_matrix", "confusion_matrix_4x4", "CONFUSION_LABELS", "counted_runs", "CountedRuns",
           "detected_within", "detection_delay", "detection_rate", "detection_time",
           "false_alarm", "false_alarm_count", "false_alarm_rate", "false_alarms_per_h",
           "final_isolated_kind", "first_alarm_time", "hold_samples", "isolated_kind_at_detection",
           "isolation_accuracy", "LABELS", "LEAK_CODES", "level_monotonicity", "LevelTrend",
           "majority_isolated_kind", "minimum_detectable_leak", "missed_detection_rate",
           "clustered_rate_interval", "clustered_rate_pvalue", "poisson_interval", "time_to_isolate", "us_per_sample_per_trial", "window_change"]

LEAK_CODES = (1, 2, 3)
LABELS = (0, 1, 2, 3)
CONFUSION_LABELS = ALL_KINDS  # the rows and columns of `confusion_matrix`, in code order


def hold_samples(dt_s: float, hold_s: float) -> int:
    """m: the samples after a run's first sample i at which it is confirmed, j = i + m.

    A run is confirmed at the first sample j with t_j - t_i >= hold_s, so a confirmed run has
    held m + 1 raw alarm samples: `methods.decision.held_samples`, the one definition the
    calibration of every rule shares. hold_s = 0 confirms a run at its first sample.
    """
    return held_samples(hold_s, dt_s) - 1


def _dt(t_s) -> float:
    return float(t_s[1] - t_s[0])


def _per_trial(value, k: int) -> np.ndarray:
    """A scalar or (k,) value as a (k,) float array."""
    return np.broadcast_to(np.asarray(value, dtype=np.float64), (k,))


# --------------------------------------------------------------------------------------------
# Alarm runs: counted, confirmed, early or detecting
# --------------------------------------------------------------------------------------------
class CountedRuns(NamedTuple):
    """The counted alarm runs of a batch, as masks over its samples (k, n).

    confirmed: True at the confirmation sample j of each counted run (one True per run);
    start: at every sample, the index of the first sample of the run it belongs to (-1 off a
    run). A run's start time is ``t_s[start[j]]`` and its confirmation time ``t_s[j]``.
    """

    confirmed: np.ndarray
    start: np.ndarray


def counted_runs(alarm, t_s, hold_s: float, monitor_from_s=None) -> CountedRuns:
    """The counted alarm runs of ``alarm (k, n)`` monitored from ``monitor_from_s``.

    An alarm run is a maximal run of raw alarm samples. Samples before ``monitor_from_s``
    (scalar or (k,), default -inf; NaN: nothing is monitored) are not monitored, so a run
    already on there begins, for the monitor, at its first monitored sample. A run that begins
    at sample i counts once it has held ``hold_s``: it is confirmed at the first sample j with
    t_j - t_i >= hold_s (`hold_samples`); a shorter run is not counted.
    """
    alarm = np.asarray(alarm, dtype=bool)
    t_s = np.asarray(t_s, dtype=np.float64)
    k, n = alarm.shape
    t_from = _per_trial(-np.inf if monitor_from_s is None else monitor_from_s, k)
    on = alarm & (t_s[None, :] >= t_from[:, None])
    idx = np.arange(n)
    # the latest monitored non-alarm sample at or before i; the run begins one after it
    last_off = np.maximum.accumulate(np.where(on, -1, idx)[:, :], axis=-1) if n else \
        np.zeros((k, 0), np.int64)
    start = np.where(on, last_off + 1, -1)
    m = hold_samples(_dt(t_s), hold_s)
    return CountedRuns(confirmed=on & (idx[None, :] - start == m), start=start)


def _first(mask) -> np.ndarray:
    """(k,) index of the first True per row, -1 where none."""
    mask = np.asarray(mask, dtype=bool)
    return np.where(mask.any(axis=1), mask.argmax(axis=1), -1)


def _time_at(t_s, idx) -> np.ndarray:
    t_s = np.asarray(t_s, dtype=np.float64)
    return np.where(idx >= 0, t_s[np.maximum(idx, 0)], np.nan)


def first_alarm_time(alarm, t_s, hold_s: float, t_from=None) -> np.ndarray:
    """(k,) confirmation time (s) of the first counted run monitored from ``t_from``; NaN if none.

    ``t_from`` is the monitoring start (scalar or (k,), default -inf; NaN gives NaN): a run
    already on there begins at ``t_from`` for the monitor (`counted_runs`). The time is when a
    monitor raises the alarm: the run's start plus at least ``hold_s``.
    """
    runs = counted_runs(alarm, t_s, hold_s, t_from)
    return _time_at(t_s, _first(runs.confirmed))


def detection_time(alarm, t_s, hold_s: float, monitor_from_s, onset_s) -> np.ndarray:
    """(k,) confirmation time (s) of the first counted run that begins at or after the onset.

    A counted run that begins before ``onset_s`` (scalar or (k,)) is an early alarm, never a
    detection, even if the fault keeps it on; the detection is the next run that begins at or
    after the onset. NaN when there is none, and on healthy trials (onset NaN).
    """
    alarm = np.asarray(alarm, dtype=bool)
    t_s = np.asarray(t_s, dtype=np.float64)
    k = alarm.shape[0]
    onset = _per_trial(onset_s, k)
    runs = counted_runs(alarm, t_s, hold_s, monitor_from_s)
    begins = _time_at(t_s, runs.start.ravel()).reshape(runs.start.shape)
    with np.errstate(invalid="ignore"):
        after = runs.confirmed & (begins >= onset[:, None])
    return _time_at(t_s, _first(after))


def detection_delay(detection_s, onset_s) -> np.ndarray:
    """(k,) delay (s) = `detection_time` minus onset: it includes the hold; NaN = missed.

    An undetected trial is a miss (NaN), never a delay; a healthy trial (onset NaN) has NaN too.
    """
    return np.asarray(detection_s, dtype=np.float64) - np.asarray(onset_s, dtype=np.float64)


def detected_within(delay_s, within_s: float) -> np.ndarray:
    """(k,) bool: detected with delay <= within_s (s); a miss (NaN) is False."""
    delay_s = np.asarray(delay_s, dtype=np.float64)
    return np.isfinite(delay_s) & (delay_s <= within_s)


def false_alarm_count(alarm, t_s, hold_s: float, monitor_from_s, onset_s) -> np.ndarray:
    """(k,) int: counted runs on healthy trials (onset NaN) from the monitoring start; 0 on
    faulty trials. Each counted run is one false alarm."""
    k = np.shape(alarm)[0]
    healthy = np.isnan(_per_trial(onset_s, k))
    runs = counted_runs(alarm, t_s, hold_s, monitor_from_s)
    return np.where(healthy, runs.confirmed.sum(axis=1), 0).astype(np.int64)


def false_alarm(alarm, t_s, hold_s: float, monitor_from_s, onset_s):
    """(false_alarm (k,) bool, early_alarm (k,) bool).

    false_alarm: a healthy trial (onset NaN) with at least one counted run from the monitoring
    start. early_alarm: a faulty trial with a counted run that begins before the onset (it is
    never that trial's detection). Each is False on the other kind.
    """
    alarm = np.asarray(alarm, dtype=bool)
    t_s = np.asarray(t_s, dtype=np.float64)
    k = alarm.shape[0]
    onset = _per_trial(onset_s, k)
    healthy = np.isnan(onset)
    runs = counted_runs(alarm, t_s, hold_s, monitor_from_s)
    begins = _time_at(t_s, runs.start.ravel()).reshape(runs.start.shape)
    with np.errstate(invalid="ignore"):
        early = (runs.confirmed & (begins < onset[:, None])).any(axis=1)
    return healthy & runs.confirmed.any(axis=1), ~healthy & early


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


def false_alarms_per_h(n_false_alarms, monitored_hours) -> float:
    """False alarms per hour = counted runs on healthy trials / monitored healthy hours.

    ``n_false_alarms`` is the number of counted runs (`false_alarm_count` summed), so a trial
    that alarms twice counts twice; monitored_hours is the total healthy time from the
    monitoring start, n_healthy * (duration - max(warmup_s, reference end)) / 3600. NaN if 0 h.
    """
    hours = float(monitored_hours)
    return float(n_false_alarms) / hours if hours > 0 else float("nan")


def poisson_interval(count: int, exposure: float, alpha: float = 0.05) -> tuple[float, float]:
    """Exact (Garwood) two-sided 1 - alpha interval of a Poisson rate: ``count`` events over
    ``exposure`` (e.g. monitored hours), from the chi-square quantiles
    chi2(alpha/2; 2c)/2 and chi2(1 - alpha/2; 2c + 2)/2, divided by the exposure."""
    from scipy import stats

    c = int(count)
    lo = 0.0 if c == 0 else stats.chi2.ppf(alpha / 2.0, 2 * c) / 2.0
    hi = stats.chi2.ppf(1.0 - alpha / 2.0, 2 * c + 2) / 2.0
    e = float(exposure)
    return (lo / e, hi / e) if e > 0 else (float("nan"), float("nan"))


def _dispersion(runs: int, runs_squared: int) -> float:
    """phi = sum r_j^2 / sum r_j >= 1 over trials j with r_j runs (1 without a run)."""
    return max(float(runs_squared) / float(runs), 1.0) if runs > 0 else 1.0


def clustered_rate_interval(runs: int, runs_squared: int, exposure: float,
                            alpha: float = 0.05) -> tuple[float, float]:
    """Two-sided 1 - alpha interval of a false-alarm rate whose runs come in clusters.

    A healthy trial that alarms often alarms again (a CUSUM climbing back over its threshold),
    so the ``runs`` = sum_j r_j over trials j are not independent events and the plain Poisson
    interval on them is too narrow. With alarmed trials a Poisson process and r_j runs each
    (a compound Poisson count), Var(N) = phi E[N], phi = E[r^2] / E[r], estimated as
    ``runs_squared`` / ``runs`` (``runs_squared`` = sum_j r_j^2). The interval is the exact
    (Garwood) interval of the effective count n_e = N / phi, in its continuous (gamma) form,
    times phi, over the ``exposure``: [phi G^-1(alpha/2; n_e), phi G^-1(1 - alpha/2; n_e + 1)]
    / exposure (lower end 0 without a run). With no trial alarming twice (phi = 1) it is
    `poisson_interval`. Its coverage falls short of 1 - alpha where phi rests on few alarmed
    trials (0.91 at a nominal 0.95 with 8 alarmed trials of mean 5 runs; the plain Poisson
    interval covers 0.5 there, tests/benchmark/test_metrics.py)."""
    from scipy import stats

    phi = _dispersion(runs, runs_squared)
    n_e = float(runs) / phi
    e = float(exposure)
    if not e > 0:
        return float("nan"), float("nan")
    lo = 0.0 if runs == 0 else phi * stats.gamma.ppf(alpha / 2.0, n_e)
    hi = phi * stats.gamma.ppf(1.0 - alpha / 2.0, n_e + 1.0)
    return lo / e, hi / e


def clustered_rate_pvalue(runs: int, runs_squared: int, exposure: float, target: float) -> float:
    """One-sided p-value of "rate above ``target``" for clustered runs
    (`clustered_rate_interval`): P(X >= n_e) for X Poisson of mean target x exposure / phi,
    in the continuous form P(Gamma(n_e) <= mean) (1 without a run)."""
    from scipy import stats

    if runs <= 0:
        return 1.0
    phi = _dispersion(runs, runs_squared)
    return float(stats.gamma.cdf(float(target) * float(exposure) / phi, float(runs) / phi))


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
def isolated_kind_at_detection(isolated, t_s, detection_s) -> np.ndarray:
    """(k,) int: the isolated code at the confirmation sample ``detection_s``; -1 where NaN.

    What an operator is told when the alarm goes off. `majority_isolated_kind` gives the
    majority over the alarmed samples from then on, `final_isolated_kind` the last word.
    """
    isolated = np.asarray(isolated)
    t_s = np.asarray(t_s, dtype=np.float64)
    k, n = isolated.shape
    first = _per_trial(detection_s, k)
    hit = np.isfinite(first)
    at = np.clip(np.rint((np.where(hit, first, t_s[0]) - t_s[0]) / _dt(t_s)).astype(np.int64),
                 0, n - 1)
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


def time_to_isolate(isolated, t_s, true_code, onset_s, detection_s=None) -> np.ndarray:
    """(k,) time (s) from onset until the monitor reports the true kind and keeps reporting it.

    Only samples at or after the onset with a decision (isolated != -1) are looked at; samples
    without a decision (the alarm dropped) neither break nor make the isolation. With L the last
    such sample whose code differs from ``true_code`` (scalar or (k,)), the isolation time is
    that of the first decided sample after L (all of which carry the true code). A monitor
    reports a kind only once its alarm is confirmed, so the time is the later of that and the
    detection's confirmation ``detection_s`` (when given), minus the onset. NaN when the
    trial's last decision is wrong, when it has none, when it is not detected, or on healthy
    trials (onset NaN).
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
    t_right = np.where(found, t_s[right.argmax(axis=1)], np.nan)
    if detection_s is not None:
        t_right = np.maximum(t_right, _per_trial(detection_s, k))  # NaN in either: NaN
    return t_right - onset_s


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
    from sklearn.metrics import confusion_matrix

    return confusion_matrix(true_codes, predicted, labels=labels), labels


def confusion_matrix(true_codes, isolated_codes, alarmed=None) -> np.ndarray:
    """(8, 8) int counts: entry [i, j] is the number of trials of true kind i isolated as kind j.

    Rows and columns are the label codes 0-7 in `CONFUSION_LABELS` order (none, external_1,
    external_2, internal, bias_p1, bias_p2, bias_x, supply_drop). The true kind of a trial is its
    fault's code (0 healthy). Its isolated kind is its isolated code (e.g. the majority isolated
    kind, `majority_isolated_kind`) where it has a counted alarm (``alarmed`` (k,) bool: detected
    on a faulty trial, a false alarm on a healthy one; default: wherever the code is >= 0), and
    column 0 ("none") where it has none, or an alarm without an isolated kind (code -1).
    So row 0 holds the false alarms off its diagonal; on a leak row the diagonal is a correct
    isolation; on a non-leak row (4-7) columns 1-3 are false isolations (the detector took the
    sensor or supply fault for a leak), column 0 is "no alarm", and the diagonal counts a
    detector that isolates that non-leak kind. Codes outside 0-7 are a ValueError.
    """
    true_codes = np.asarray(true_codes, dtype=np.int64).ravel()
    iso = np.asarray(isolated_codes, dtype=np.int64).ravel()
    if alarmed is not None:
        iso = np.where(np.asarray(alarmed, dtype=bool).ravel(), iso, -1)
    iso = np.where(iso < 0, 0, iso)
    n = len(CONFUSION_LABELS)
    if true_codes.shape != iso.shape:
        raise ValueError("true and isolated codes differ in length")
    for name, codes in (("true", true_codes), ("isolated", iso)):
        if codes.size and (codes.min() < 0 or codes.max() >= n):
            raise ValueError(f"{name} codes must lie in 0..{n - 1}")
    out = np.zeros((n, n), dtype=np.int64)
    np.add.at(out, (true_codes, iso), 1)
    return out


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
    from scipy import stats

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
    from scipy import stats
    from sklearn.metrics import roc_auc_score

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
