"""The shared decision layer on synthetic residuals (no simulation)."""
import numpy as np
import pytest
from scipy import stats

from benchmark import metrics
from datasets.errors import ConfigError
from datasets.faults import CODES
from methods import decision
from methods.decision import DecisionOutput, MovingAverage, calibrate_threshold, held_minimum

# Short trials: 3 s at 100 Hz, reference [0.5, 1.0) s, monitored from 1.0 s (200 samples).
DT = 0.01
T = np.arange(300) * DT
SHORT = dict(window_s=0.1, warmup_s=0.5, reference_s=(0.5, 1.0), hold_s=0.05)
MONITORED_H = 2.0 / 3600
SIGMA = 2e4


def rate_for(p):
    """target_fa_per_h whose per-trial probability on the short trials is p."""
    return -np.log1p(-p) / MONITORED_H


def healthy(k, seed, n=T.size):
    return np.random.default_rng(seed).normal(0.0, SIGMA, (k, n, 2))


def fitted(seed=0, k=400, **kw):
    return MovingAverage(**{**SHORT, **kw}).fit(healthy(k, seed), T)


def stepped(jump1, jump2, base=5e4, at_s=2.0):
    """One trial of constant |e| = base in both channels, jumping by (jump1, jump2) Pa at at_s."""
    r = np.full((1, T.size, 2), base)
    r[0, T >= at_s, 0] += jump1
    r[0, T >= at_s, 1] += jump2
    return r


def test_codes_match_datasets():
    assert (decision.HEALTHY, decision.EXTERNAL_1, decision.EXTERNAL_2, decision.INTERNAL) == \
        tuple(CODES[k] for k in ("none", "external_1", "external_2", "internal"))


def test_moving_average_matches_naive_loop():
    x = np.abs(np.random.default_rng(1).normal(size=(3, 17, 2))).astype(np.float32)
    for n_w in (1, 4, 17, 30):
        naive = np.stack([x[:, max(0, i - n_w + 1):i + 1].astype(np.float64).mean(axis=1)
                          for i in range(17)], axis=1)
        np.testing.assert_allclose(decision.moving_average(x, n_w), naive, rtol=1e-12)
    rule = MovingAverage(**SHORT)  # window 0.1 s = 10 samples at 100 Hz
    r = healthy(2, 3)
    np.testing.assert_allclose(rule.statistic(r, T), decision.moving_average(np.abs(r), 10))


def test_held_minimum_matches_naive_loop():
    z = np.random.default_rng(2).normal(size=(2, 25))
    z[1, 7] = np.nan
    for m in (1, 2, 5):
        naive = np.array([[np.min(np.nan_to_num(z[j, i - m + 1:i + 1], nan=-np.inf))
                           if i >= m - 1 else -np.inf for i in range(25)] for j in range(2)])
        np.testing.assert_array_equal(held_minimum(z, m), naive)


def test_output_shapes_and_fields():
    rule = fitted()
    out = rule.apply(healthy(5, 9), T)
    assert isinstance(out, DecisionOutput)
    assert out.statistic.shape == (5, T.size, 2) and out.alarm.shape == (5, T.size)
    assert out.alarm.dtype == bool and out.isolated.dtype == np.int8
    assert out.fault_size_indicator.shape == out.score.shape == (5,)
    assert out.reference.shape == (5, 2)
    np.testing.assert_allclose(out.threshold, rule.threshold_ * rule.scale_)
    assert not out.alarm[:, T < 1.0].any()  # t_mon = max(warmup 0.5, reference end 1.0)
    assert ((out.isolated == -1) == ~out.alarm).all()


def test_constant_residual_gives_no_alarm():
    out = fitted().apply(stepped(0.0, 0.0), T)
    assert not out.alarm.any() and (out.isolated == -1).all()
    assert out.fault_size_indicator[0] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("isolation", ["default", "paper"])
@pytest.mark.parametrize("jumps, kind", [((4e4, 0.0), "external_1"), ((0.0, 4e4), "external_2"),
                                         ((4e4, 4e4), "internal")])
def test_step_alarms_and_isolates(isolation, jumps, kind):
    out = fitted(isolation=isolation).apply(stepped(*jumps), T)
    alarmed = out.alarm[0]
    assert alarmed.any() and not alarmed[T < 2.0].any()
    assert (out.isolated[0, alarmed] == CODES[kind]).all()
    assert out.fault_size_indicator[0] == pytest.approx(4e4)
    assert out.score[0] > 1


def test_rules_differ_on_an_unequal_rise():
    # chamber 1 rises 5x more than chamber 2, which still passes its own threshold
    rule = fitted()
    small = 2 * rule.per_channel_threshold_[1]
    r = stepped(5 * small, small)
    assert set(rule.apply(r, T).isolated[0][T > 2.2]) == {CODES["external_1"]}
    paper = fitted(isolation="paper")
    assert set(paper.apply(r, T).isolated[0][T > 2.2]) == {CODES["internal"]}


@pytest.mark.parametrize("isolation", ["default", "paper"])
def test_a_fall_of_both_is_internal(isolation):
    out = fitted(isolation=isolation).apply(stepped(-4e4, -4e4), T)
    assert out.alarm.any() and (out.isolated[out.alarm] == CODES["internal"]).all()
    one_sided = fitted(isolation=isolation, two_sided=False).apply(stepped(-4e4, -4e4), T)
    assert not one_sided.alarm.any()


def test_isolation_functions():
    d = np.array([[10.0, 2.0], [10.0, 4.0], [-1.0, 5.0], [-3.0, -2.0], [10.0, -50.0]])
    np.testing.assert_array_equal(decision.isolate_ratio(d, 3.0), [1, 3, 2, 3, 1])
    np.testing.assert_array_equal(decision.isolate_paper(d, np.array([5.0, 3.0])), [1, 3, 2, 3, 1])


def test_false_alarm_rate_on_fresh_sequences_empirical():
    """Calibrated on 10000 short healthy sequences (empirical), 4000 fresh ones carry the
    target's counted runs per trial within a 99.9% normal interval of their own spread, and the
    fraction that alarms is the targeted probability mu / c."""
    mu = -np.log1p(-0.05)  # counted runs expected per trial
    rule = fitted(seed=10, k=10000, target_fa_per_h=rate_for(0.05))
    assert rule.calibration_method_ == "empirical" and rule.n_calibration_ == 10000
    assert rule.runs_per_alarm_ >= 1
    assert rule.target_probability_ == pytest.approx(mu / rule.runs_per_alarm_)
    n_fresh = 4000
    out = rule.apply(healthy(n_fresh, 11), T)
    # the alarms the metrics count are the ones the score announces
    first = metrics.first_alarm_time(out.alarm, T, SHORT["hold_s"], t_from=SHORT["warmup_s"])
    np.testing.assert_array_equal(np.isfinite(first), out.score > 1)
    runs = metrics.counted_runs(out.alarm, T, SHORT["hold_s"], SHORT["warmup_s"]).confirmed.sum(1)
    assert abs(runs.mean() - mu) <= 3.3 * runs.std() / np.sqrt(n_fresh)
    lo, hi = stats.binom.interval(0.99, n_fresh, rule.target_probability_)
    assert lo <= np.isfinite(first).sum() <= hi


def test_tiny_target_extrapolates_beyond_the_sample():
    p = 1e-4  # 2000 trials * p = 0.2 expected exceedances: beyond the sample
    rule = fitted(seed=12, k=2000, target_fa_per_h=rate_for(p), tail="gumbel")
    assert rule.calibration_method_ == "gumbel"
    out = rule.apply(healthy(2000, 12), T)  # the calibration set itself
    assert np.nanmax(out.score) < 1  # threshold above every calibration trial's maximum
    gev = fitted(seed=12, k=2000, target_fa_per_h=rate_for(p), tail="gev")
    assert gev.calibration_method_ == "gev" and gev.threshold_ > 0


def test_calibrate_threshold_branches():
    m = np.arange(1.0, 101.0)
    assert calibrate_threshold(m, 0.1) == (91.0, "empirical")
    sample = np.random.default_rng(0).gumbel(size=100)
    lam, method = calibrate_threshold(sample, 0.01, tail="gumbel")
    assert method == "gumbel" and lam == pytest.approx(stats.gumbel_r.ppf(0.99), rel=0.3)
    lam, method = calibrate_threshold(sample, 0.01)  # the default tail: GEV, shape fitted
    assert method == "gev" and lam == pytest.approx(stats.gumbel_r.ppf(0.99), rel=0.3)
    assert calibrate_threshold(np.full(10, 2.0), 0.01) == (2.0, "gev")
    with pytest.raises(ValueError):
        calibrate_threshold([np.nan], 0.1)


def test_state_round_trip():
    rule = fitted(isolation="paper")
    state = rule.state()
    assert all(isinstance(v, np.ndarray) and v.dtype.kind in "fiub" for v in state.values())
    again = MovingAverage.from_state(rule.get_params(), state)
    assert again.calibration_method_ == rule.calibration_method_
    r = np.concatenate([stepped(4e4, 0.0), stepped(0.0, 4e4), healthy(3, 5)])
    a, b = rule.apply(r, T), again.apply(r, T)
    for name in DecisionOutput.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_reference_as_list_config():
    omegaconf = pytest.importorskip("omegaconf")
    ref = omegaconf.OmegaConf.create({"r": [0.5, 1.0]}).r
    rule = MovingAverage(**{**SHORT, "reference_s": ref}).fit(healthy(50, 0), T)
    assert rule.reference_s is ref
    np.testing.assert_array_equal(rule.apply(stepped(4e4, 0), T).alarm,
                                  fitted(k=50).apply(stepped(4e4, 0), T).alarm)


@pytest.mark.parametrize("key, value", [
    ("isolation", "ratio"), ("window_s", 0.0), ("window_s", -1.0), ("window_s", "4"),
    ("target_fa_per_h", 0.0), ("target_fa_per_h", float("inf")), ("warmup_s", -1.0),
    ("reference_s", (10.0, 4.0)), ("reference_s", (4.0,)), ("reference_s", "4,10"),
    ("reference_s", (-1.0, 4.0)), ("isolation_ratio", 0.5), ("hold_s", -0.1),
    ("two_sided", "yes"), ("tail", "weibull"), ("window_s", True),
])
def test_bad_keywords_raise_config_error(key, value):
    with pytest.raises(ConfigError) as err:
        MovingAverage(**{key: value})
    assert err.value.key == key


def test_trial_too_short_for_monitoring_raises():
    with pytest.raises(ValueError, match="duration"):
        MovingAverage(**{**SHORT, "reference_s": (0.5, 2.99)}).fit(healthy(5, 0), T)
    with pytest.raises(ConfigError):
        MovingAverage(**{**SHORT, "reference_s": (5.0, 6.0)}).fit(healthy(5, 0), T)


def test_other_sample_period_is_refused():
    with pytest.raises(ValueError, match="sample period"):
        fitted().apply(healthy(2, 0, n=150), np.arange(150) * 2 * DT)


def test_nan_trials_raise_no_alarm_and_no_crash():
    cal = healthy(200, 0)
    cal[3] = np.nan
    cal[7, 250:] = np.nan
    rule = MovingAverage(**SHORT).fit(cal, T)
    assert rule.n_calibration_ == 198 and np.isfinite(rule.threshold_)
    r = np.concatenate([stepped(4e4, 0.0), stepped(4e4, 0.0), stepped(4e4, 0.0)])
    r[1] = np.nan
    r[2, 150:] = np.nan  # diverges before the step
    out = rule.apply(r, T)
    assert out.alarm[0].any()
    assert not out.alarm[1:].any() and (out.isolated[1:] == -1).all()
    assert np.isnan(out.score[1:]).all() and np.isfinite(out.score[0])
