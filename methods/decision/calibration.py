"""The one threshold calibration of every rule and every method that decides for itself.

A rule (or a method's own score) gives, per healthy calibration trial j, a statistic z(t) whose
alarm is z(t) > lambda at monitored samples. `benchmark.metrics` counts each maximal alarm run
once it holds hold_s (n_hold samples, `held_samples`), and a false alarm per hour is a counted
run per monitored healthy hour. The held statistic h(t) = min of z over the last n_hold
samples (`held_minimum`) exceeds lambda exactly where a counted run stands, so the counted runs
of trial j at lambda, N_j(lambda), are the separate excursions of h above lambda
(`excursions.held_excursions` keeps them for every lambda at once) and M_j = max h
(`held_peak`) is the highest level at which trial j still alarms.

The threshold targets the COUNTED rate: with T_h the monitored hours of a trial, a fresh
healthy trial should carry mu = target_fa_per_h * T_h counted runs on average. A statistic
that re-alarms (a CUSUM that climbs back over lambda, a moving average that hovers at it) has
several runs in an alarmed trial, so P(M > lambda) = mu alone would give a multiple of the
target; `threshold_at_rate` holds the count itself (its tail branch asks `calibrate_threshold`
for a quantile of M); `Threshold` is its result.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from methods.decision.excursions import Excursions, held_peak

__all__ = ["CALIBRATION_METHODS", "CLUSTER_TRIALS", "MIN_EXCEEDANCES", "TAILS", "Threshold",
           "calibrate_threshold", "count_threshold", "first_counted_start", "held_minimum",
           "held_peak", "runs_per_alarm", "threshold_at_rate", "trial_alarm_probability",
           "votes_from"]

TAILS = ("gumbel", "gev")
CALIBRATION_METHODS = ("empirical",) + TAILS
# Below this many expected exceedances in the calibration set an empirical quantile is mostly
# the luck of a few trials, so the tail is extrapolated instead.
MIN_EXCEEDANCES = 5


def held_minimum(z, n_hold: int) -> np.ndarray:
    """h[:, i] = min(z[:, i - n_hold + 1 : i + 1]) of ``z (k, n)``; -inf while fewer samples exist.

    h > lambda exactly where z has exceeded lambda for the last n_hold samples, i.e. where
    `benchmark.metrics.held_alarm` of (z > lambda) is True; max_t h is the highest threshold that
    a trial would still cross with a counted alarm. NaN counts as -inf (never an alarm).

    Computed exactly (a minimum rounds nothing) by the van Herk / Gil-Werman scheme in numpy:
    the series, led by n_hold - 1 samples of -inf, is cut into blocks of n_hold samples; the
    window ending at i is the union of a suffix of one block and a prefix of the next, so h is
    the smaller of a running minimum from each block's end and one from its start (the same
    numbers as `scipy.ndimage.minimum_filter1d` with a trailing window and cval -inf, without
    importing scipy.ndimage on every job's path).
    """
    z = np.where(np.isnan(z), -np.inf, np.asarray(z, dtype=np.float64))
    if n_hold <= 1:
        return z
    m = int(n_hold)
    lead, n = z.shape[:-1], z.shape[-1]
    blocks = -(-(n + m - 1) // m)
    y = np.full(lead + (blocks * m,), np.inf)
    y[..., :m - 1] = -np.inf
    y[..., m - 1:m - 1 + n] = z
    y = y.reshape(lead + (blocks, m))
    from_start = np.minimum.accumulate(y, axis=-1).reshape(lead + (blocks * m,))
    from_end = np.minimum.accumulate(y[..., ::-1], axis=-1)[..., ::-1].reshape(lead + (blocks * m,))
    return np.minimum(from_end[..., :n], from_start[..., m - 1:m - 1 + n])


def first_counted_start(alarm, n_hold: int) -> np.ndarray:
    """(k,) the first sample of each trial's first counted alarm run in ``alarm (k, n)`` bool: the
    first run of raw alarms that has held n_hold samples (`held_samples`); n where none has."""
    alarm = np.asarray(alarm, dtype=bool)
    n = alarm.shape[1]
    held = held_minimum(np.where(alarm, 1.0, 0.0), n_hold) > 0.5
    return np.where(held.any(axis=1), np.argmax(held, axis=1) - (max(int(n_hold), 1) - 1), n)


def votes_from(isolated, after, codes) -> np.ndarray:
    """(k, len(codes)) int: per trial, the samples of ``after (k, n)`` bool (those from its first
    counted alarm on, `first_counted_start`) that ``isolated (k, n)`` gives each label code of
    ``codes``. A method reports the majority kind of its decided samples from its first counted
    alarm on (the rule `trials.csv`'s isolated_kind follows), not the last sample's, so that one
    flip at a trial's end does not change the kind it sizes."""
    isolated = np.asarray(isolated)
    return np.stack([(after & (isolated == c)).sum(axis=1) for c in codes], axis=1)


def trial_alarm_probability(target_fa_per_h: float, monitored_h: float) -> float:
    """p = 1 - exp(-rate * T_h): the chance that a healthy trial monitored for T_h hours has any
    counted alarm when false alarms arrive as a Poisson process of ``rate`` per hour."""
    return float(-math.expm1(-float(target_fa_per_h) * float(monitored_h)))


def calibrate_threshold(maxima, p: float, tail: str = "gev",
                        min_exceedances: float = MIN_EXCEEDANCES):
    """Threshold lambda that a fresh healthy trial's maximum exceeds with probability p
    (`threshold_at_rate` asks for it where its count rests on too few trials).

    ``maxima`` are the per-trial maxima M_j (over the monitored samples) of a rule's held,
    normalised statistic on n healthy calibration trials; a trial has a counted alarm at lambda
    iff M_j > lambda, so the target is the (1 - p) quantile of the distribution of M.

    - n * p >= ``min_exceedances``: the empirical quantile, numpy's 'higher' method, i.e. the
      order statistic M_(r) with r = ceil((n - 1)(1 - p)) + 1. A fresh trial exceeds it with
      probability (n + 1 - r) / (n + 1) <= p (for continuous M): conservative by at most 1/(n+1).
    - otherwise the target lies in or beyond the sample's last few points, where an order
      statistic is mostly luck: fit an extreme-value law to the M_j by maximum likelihood and
      take its (1 - p) quantile. The tail model is chosen from the data: ``tail='gev'`` (the
      default of every decision YAML; `scipy.stats.genextreme`, its shape fitted, by
      `gev.genextreme_fit`: scipy's fit, the same numbers, at a fraction of its cost) follows a
      heavy tail as well as a light one. ``tail='gumbel'`` (`scipy.stats.gumbel_r`, shape 0)
      is conservative when M's tail is lighter than Gumbel's (0.3-0.7x the target rate on
      maxima of moving averages of Gaussian noise) but anti-conservative when it is heavier:
      the linear Kalman filter's GLR maxima have a fitted GEV shape of about +0.37, and its
      Gumbel threshold gave 3.1 false alarms per hour where it claimed 1. If the GEV fit fails
      the Gumbel law is used.

    The threshold's own sampling spread: an empirical quantile resting on r = n * p expected
    exceedances gives a realised rate that scatters by about 1/sqrt(r) (the exceedance
    probability of the order statistic is Beta(r, n + 1 - r) distributed: 500 trials of 30
    monitored seconds at 1 per hour give r = 4.2, a 90 % range of 0.35-1.9x the target); an
    extrapolated tail scatters at least as much. `results/calibration.md` verifies every
    threshold on fresh healthy hours.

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
    # here, not at the top: scipy.stats costs about a second of start-up, and a job whose
    # threshold is empirical (or loaded from the fit cache) never needs it
    from scipy import stats

    from methods.decision.gev import genextreme_fit

    if tail == "gev":
        try:
            with np.errstate(all="ignore"):
                shape, loc, scale = genextreme_fit(maxima)  # scipy's genextreme.fit, faster
                lam = float(stats.genextreme.ppf(1.0 - p, shape, loc=loc, scale=scale))
            if math.isfinite(lam):
                return lam, "gev"
        except (RuntimeError, ValueError, FloatingPointError):
            pass
    loc, scale = stats.gumbel_r.fit(maxima)
    return float(stats.gumbel_r.ppf(1.0 - p, loc=loc, scale=scale)), "gumbel"


# The runs per alarmed trial are read where this many calibration trials alarm: enough trials
# for a mean, and high enough in the sample that the excursions are those of the tail.
CLUSTER_TRIALS = (10, 40)


def count_threshold(exc: Excursions, total_runs: float) -> float:
    """The lowest lambda at which the pooled counted runs sum_j N_j(l) of the trials ``exc``
    stay <= ``total_runs`` for every l >= lambda: the empirical threshold of a count.

    N(l) = #{death <= l < birth} over every kept excursion is piecewise constant and
    right-continuous, changing only at births and deaths, so it is evaluated there; lambda is
    the level just above the highest one where the count exceeds ``total_runs`` (the lowest
    level if none does)."""
    rows = np.isfinite(exc.peak)
    b = exc.birth[rows].ravel()
    d = exc.death[rows].ravel()
    kept = np.isfinite(b)  # -inf births pad a trial's list: no excursion
    b_sorted = np.sort(b[kept])
    d_sorted = np.sort(d[kept])
    levels = np.unique(np.concatenate([b_sorted, d_sorted[np.isfinite(d_sorted)]]))
    count = (np.searchsorted(d_sorted, levels, side="right")
             - np.searchsorted(b_sorted, levels, side="right"))
    over = np.flatnonzero(count > total_runs)
    return float(levels[0] if over.size == 0 else levels[over[-1] + 1])


def runs_per_alarm(exc: Excursions) -> float:
    """c >= 1: the mean number of counted runs in a calibration trial that alarms, the largest
    over the levels at which `CLUSTER_TRIALS` (10 to 40) of the trials alarm (all levels of a
    smaller sample). A statistic that never re-alarms has c = 1; the largest of these levels'
    means is taken because re-alarms thin out as the level rises, so c read lower in the sample
    can only overstate the runs at the threshold (a conservative threshold)."""
    finite = np.isfinite(exc.peak)
    peaks = exc.peak[finite]
    order = np.sort(peaks)[::-1]
    n = order.size
    best = 1.0
    for r in range(min(CLUSTER_TRIALS[0], n - 1), min(CLUSTER_TRIALS[1], n - 1) + 1):
        if r < 1:
            continue
        lam = order[r]  # the (r + 1)-th largest maximum: about r trials alarm above it
        alarmed = int((peaks > lam).sum())
        if alarmed:
            best = max(best, float(exc.runs(lam)[finite].sum()) / alarmed)
    return best


@dataclass(frozen=True)
class Threshold:
    """A calibrated threshold: lambda, the number of calibration trials it rests on, how it was
    reached (an index of CALIBRATION_METHODS), the per-trial probability p of a counted alarm it
    targets (mu / c) and the runs per alarmed trial c it assumed."""

    threshold: float
    n_calibration: int
    method_code: int
    probability: float
    runs_per_alarm: float


def threshold_at_rate(excursions, target_fa_per_h: float, monitored_h: float,
                      tail: str, min_exceedances: float = MIN_EXCEEDANCES) -> Threshold:
    """lambda at which healthy trials monitored for ``monitored_h`` hours each carry
    ``target_fa_per_h`` counted false alarms per hour, from their ``excursions``
    (`excursions.Excursions`, or an array of per-trial maxima: one run per alarmed trial; a
    trial with a NaN or infinite maximum is left out).

    With n trials and mu = target_fa_per_h * monitored_h counted runs expected per trial:

    - empirical: lambda_e = `count_threshold` at n * mu pooled runs, i.e. the lowest level at
      which the calibration trials themselves hold the target count. Used when at least
      ``min_exceedances`` trials alarm at lambda_e: the count then rests on that many
      independent trials (runs within one trial are not independent).
    - otherwise the target lies in or beyond the sample's last few trials: a trial's runs are
      split into whether it alarms (its maximum M > lambda) and how often it then does (c,
      `runs_per_alarm`), and lambda = `calibrate_threshold` of the maxima at p = mu / c, the
      extreme-value tail (``tail``) fitted to the M_j. E[N] = P(M > lambda) * c = mu.

    The tail's lambda is never below lambda_e: below it the calibration trials themselves carry
    more than the target count. Either way lambda is raised, if need be, to every trial's
    `Excursions.floor`, where its counts stop being exact. ValueError if no maximum is finite.
    """
    exc = excursions if isinstance(excursions, Excursions) else Excursions.from_maxima(excursions)
    finite = np.isfinite(exc.peak)
    if not finite.any():
        raise ValueError("every calibration trial has a non-finite statistic")
    if tail not in TAILS:
        raise ValueError(f"tail must be one of {', '.join(TAILS)}, got {tail!r}")
    n = int(finite.sum())
    mu = float(target_fa_per_h) * float(monitored_h)
    if not mu > 0:
        raise ValueError(f"target runs per trial must be > 0, got {mu}")
    lam = count_threshold(exc, mu * n)
    alarmed = int((exc.peak[finite] > lam).sum())
    if alarmed >= min_exceedances:
        c = float(exc.runs(lam)[finite].sum()) / alarmed
        method = "empirical"
    else:
        c = runs_per_alarm(exc)
        # a p of 1 or more (a huge target on a tiny sample) is every trial alarming
        p = min(mu / c, 1.0 - 0.5 / (n + 1))
        tail_lam, method = calibrate_threshold(exc.peak[finite], p, tail, min_exceedances)
        # a tail below lambda_e would put more runs than the target on the calibration trials
        # themselves (a fit that fails on a ragged sample: ekf_paper's NIS gave -1.7e6)
        lam = max(tail_lam, lam)
    floor = exc.floor[finite]
    if np.isfinite(floor).any():
        lam = max(lam, float(np.nanmax(floor[np.isfinite(floor)])))
    return Threshold(float(lam), n, CALIBRATION_METHODS.index(method), min(mu / c, 1.0), c)
