"""The one calibration path: excursions count the metrics' runs; thresholds hold the counted rate."""
import numpy as np
import pytest
from scipy import stats

from benchmark.metrics import counted_runs
from methods.decision import (Excursions, held_excursions, held_peak, held_samples,
                              threshold_at_rate)
from methods.decision.calibration import count_threshold

N = 50  # samples per synthetic trial; hold 0 (one sample), every sample monitored


def draw(law, k, rng):
    """(k, N) i.i.d. statistics of a known law: Pareto(2) (heavy tail) or Gaussian (light)."""
    return rng.pareto(2.0, (k, N)) + 1.0 if law == "heavy" else rng.standard_normal((k, N))


def echoed(x):
    """A statistic that re-alarms: each value is seen again two samples later, so an exceedance
    of x gives two separate counted runs (one sample apart) about as often as one."""
    z = x.copy()
    z[:, 2:] = np.maximum(x[:, 2:], x[:, :-2])
    return z


def runs_at(z, lam):
    """Counted runs (hold 0) per trial at threshold lam."""
    a = z > lam
    return a[:, 0].astype(int) + (a[:, 1:] & ~a[:, :-1]).sum(axis=1)


def test_excursions_count_the_runs_the_metrics_count():
    """At every threshold above a trial's floor, N_j(lambda) equals the number of runs
    `benchmark.metrics.counted_runs` confirms on z > lambda: holds, unmonitored starts and NaN
    samples included; the highest excursion is `held_peak`'s maximum."""
    rng = np.random.default_rng(1)
    dt = 0.01
    for case in range(60):
        n = int(rng.integers(40, 300))
        hold = float(rng.choice([0.0, 0.02, 0.05]))
        z = np.round(rng.standard_normal((4, n)).cumsum(axis=1) * 0.3, 1)  # with ties
        if case % 3 == 0:
            z[:, rng.integers(0, n, 4)] = np.nan
        start = int(rng.integers(0, n // 2))
        mon = np.arange(n) >= start
        t = np.arange(n) * dt
        exc = held_excursions(z, mon, held_samples(hold, dt), keep=5)
        np.testing.assert_array_equal(exc.peak, held_peak(z, mon, held_samples(hold, dt)))
        for lam in np.linspace(np.nanmin(z) - 0.1, np.nanmax(z) + 0.1, 40):
            ref = counted_runs(z > lam, t, hold, t[start]).confirmed.sum(axis=1)
            exact = lam >= exc.floor
            np.testing.assert_array_equal(exc.runs(lam)[exact], ref[exact])


def test_count_threshold_by_hand():
    # trial 0 peaks at 5 and, after a dip to 1, again at 3; trial 1 peaks once at 4
    exc = Excursions(np.array([[5.0, 3.0], [4.0, -np.inf]]),
                     np.array([[-np.inf, 1.0], [-np.inf, -np.inf]]), np.full(2, -np.inf))
    assert exc.runs(3.5).tolist() == [1, 1] and exc.runs(2.0).tolist() == [2, 1]
    assert count_threshold(exc, 1) == 4.0   # one run in all: above the second trial's peak
    assert count_threshold(exc, 2) == 3.0   # two runs: the second peak of trial 0 must not count
    assert count_threshold(exc, 0) == 5.0


@pytest.mark.parametrize("law", ["heavy", "light"])
@pytest.mark.parametrize("realarms", [False, True])
def test_calibrated_rate_holds_on_fresh_trials(law, realarms):
    """Calibrated on 40000 trials of a known law at 0.02 counted runs per trial (800 runs in
    the sample: the empirical count), 10000 fresh trials carry the target: their runs per
    alarmed trial (c) divided out, the count lies in the Poisson 99% interval of the target's
    alarmed trials. A re-alarming statistic has c near 2, and calibrating on the trials'
    maxima alone (one run per alarmed trial) gives it about twice the target."""
    mu = 0.02
    rng = np.random.default_rng(7)
    make = echoed if realarms else (lambda x: x)
    cal, fresh = make(draw(law, 40000, rng)), make(draw(law, 10000, rng))
    th = threshold_at_rate(held_excursions(cal, np.ones(N, bool), 1), mu, 1.0, "gev")
    assert th.method_code == 0 and th.n_calibration == 40000  # empirical
    assert th.runs_per_alarm == pytest.approx(2.0 if realarms else 1.0, abs=0.15)
    runs = runs_at(fresh, th.threshold).sum()
    lo, hi = stats.poisson.interval(0.99, mu * fresh.shape[0] / th.runs_per_alarm)
    assert lo <= runs / th.runs_per_alarm <= hi
    by_maxima = threshold_at_rate(cal.max(axis=1), mu, 1.0, "gev")
    if realarms:
        assert runs_at(fresh, by_maxima.threshold).sum() > 1.5 * mu * fresh.shape[0]
    else:
        assert by_maxima.threshold == pytest.approx(th.threshold, rel=0.02)


def test_beyond_the_sample_the_tail_carries_the_runs_per_alarm():
    """With 2 runs expected in the whole calibration sample the threshold comes from the fitted
    tail at p = mu / c: the re-alarming statistic's p is half the other's."""
    rng = np.random.default_rng(3)
    x = draw("heavy", 4000, rng)
    once = threshold_at_rate(held_excursions(x, np.ones(N, bool), 1), 5e-4, 1.0, "gev")
    twice = threshold_at_rate(held_excursions(echoed(x), np.ones(N, bool), 1), 5e-4, 1.0, "gev")
    assert once.method_code == twice.method_code == 2  # gev
    assert twice.runs_per_alarm > 1.8 and once.runs_per_alarm < 1.2
    assert twice.probability == pytest.approx(5e-4 / twice.runs_per_alarm)
    assert twice.threshold > once.threshold


def test_a_tail_never_lies_below_the_samples_own_count():
    """A ragged sample (most maxima far below a few, as a diverging filter's NIS gives) can
    fit a tail whose quantile falls below the calibration trials themselves; the threshold is
    then the empirical count's level, where the sample carries no more than the target."""
    rng = np.random.default_rng(5)
    maxima = np.concatenate([-np.exp(rng.uniform(0, 14, 296)), rng.normal(3.0, 0.1, 4)])
    exc = Excursions.from_maxima(maxima)
    th = threshold_at_rate(exc, 1.0, 30 / 3600, "gev")
    mu_total = 30 / 3600 * maxima.size
    assert exc.runs(th.threshold).sum() <= mu_total
    assert th.threshold >= count_threshold(exc, mu_total)


def test_first_counted_start_is_the_first_run_that_held_and_the_votes_count_from_it():
    from methods.decision import first_counted_start, votes_from

    alarm = np.zeros((3, 12), bool)
    alarm[0, 2:4] = True    # a blip of 2 samples: not held with 3
    alarm[0, 6:10] = True   # held from 6: counted, starting at 6
    alarm[1, 0:3] = True    # held from the first sample
    # trial 2: no alarm at all
    start = first_counted_start(alarm, 3)
    assert start.tolist() == [6, 0, 12]
    # the metrics' counted runs (what trials.csv scores) begin at the same samples
    t = np.arange(12) * 1e-3
    assert held_samples(2e-3, 1e-3) == 3
    runs = counted_runs(alarm, t, 2e-3)
    first = [int(runs.start[i][runs.confirmed[i]][0]) if runs.confirmed[i].any() else 12
             for i in range(3)]
    assert first == start.tolist()
    isolated = np.full((3, 12), -1)
    isolated[0, 2:4] = 3    # before the counted run: not a vote
    isolated[0, 6:10] = [1, 2, 2, 1]
    isolated[0, 11] = 2
    isolated[1, 0:3] = 3
    after = np.arange(12)[None, :] >= start[:, None]
    votes = votes_from(isolated, after, (1, 2, 3))
    assert votes.tolist() == [[2, 3, 0], [0, 0, 3], [0, 0, 0]]
