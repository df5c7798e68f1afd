"""The score rules of methods that decide for themselves (`methods.decision.score`): built from
a decision group's calibration keys, calibrated as every rule, and the z-score rule's batch and
stream on synthetic estimates."""
import numpy as np
import pytest

from datasets.errors import ConfigError
from methods.decision import Cusum, ScoreThreshold, ZScore

DT = 0.01
T = np.arange(300) * DT  # 3 s at 100 Hz, reference [0.5, 1.0) s, monitored from 1.0 s
SHORT = dict(warmup_s=0.5, reference_s=(0.5, 1.0), hold_s=0.05)


def estimates(seed):
    """(x, sd) (2, n, 3) float32 (as a filter's outputs), with 0/0, +-1/0 and a NaN in trial 0."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(2, T.size, 3)).astype(np.float32)
    sd = np.abs(rng.normal(size=(2, T.size, 3))).astype(np.float32)
    x[0, 10] = [0.0, 1.0, -1.0]
    sd[0, 10] = [0.0, 0.0, 0.0]
    x[0, 11, 1] = np.nan
    return x, sd


def test_zscores_are_numpys_division_with_zero_over_zero_zero():
    x, sd = estimates(5)
    z, zmax, kind = ZScore.scores(x, sd)
    with np.errstate(divide="ignore", invalid="ignore"):
        want = x.astype(np.float64) / sd.astype(np.float64)
    want = np.where((x == 0) & (sd == 0), 0.0, want)
    np.testing.assert_array_equal(z, want)
    np.testing.assert_array_equal(zmax, want.max(axis=-1))
    np.testing.assert_array_equal(kind, np.argmax(np.where(np.isnan(want), -np.inf, want), -1) + 1)


def test_zscore_stream_step_equals_the_batch_rule():
    x, sd = estimates(6)
    rule = ZScore(**SHORT)
    win = rule.windows(T)
    _, zmax, kind = rule.scores(x, sd)
    rule.calibrate(rule.peaks(zmax, win), win)
    alarm = rule.alarm(zmax, win)
    assert alarm.any()  # the comparison is not vacuous
    z = rule.scores(x, sd)[0]
    for i in range(2):
        # the generator's outputs (x then sd) at the start of the buffer, the rule's state after
        state, n_stat = rule.stream_state(DT, generator_output=0)
        buf = np.concatenate([np.zeros(6), state, np.zeros(n_stat)])
        o, so = 6, 6 + state.size
        for j in range(T.size):
            buf[:3], buf[3:6] = x[i, j], sd[i, j]
            a, iso = ZScore.stream_step(buf, o, float(T[j]), 0.0, 0.0, 0.0, 0.0, so)
            assert (a == 1) == alarm[i, j] and iso == (kind[i, j] if alarm[i, j] else -1)
            np.testing.assert_array_equal(buf[so:so + 3], z[i, j])
            np.testing.assert_array_equal(buf[so + 3], zmax[i, j])


def test_a_zscore_stream_needs_the_generators_outputs():
    rule = ZScore(**SHORT)
    win = rule.windows(T)
    rule.calibrate(np.ones(10), win)
    with pytest.raises(ValueError, match="generator_output"):
        rule.stream_state(DT)


def test_score_rule_takes_only_the_calibration_keys_of_a_decision_group():
    cfg = {"_target_": "methods.decision.GLR", "window_s": 2.0, "grid_s": 0.1, "warmup_s": 1.0,
           "reference_s": [1.0, 3.0], "target_fa_per_h": 2.0, "hold_s": 0.2, "tail": "gev",
           "tags": {"needs": ["dp_sign"]}}
    rule = ScoreThreshold.from_config(cfg)
    assert rule.get_params() == {"warmup_s": 1.0, "reference_s": [1.0, 3.0],
                                 "target_fa_per_h": 2.0, "hold_s": 0.2, "tail": "gev"}
    with pytest.raises(ConfigError) as err:  # a rule names its own keyword
        ScoreThreshold.from_config({"target_fa_per_h": -1.0})
    assert err.value.key == "target_fa_per_h"


def test_score_rule_calibrates_as_every_rule():
    """The same held excursions give the same threshold through ScoreThreshold as through a rule."""
    rng = np.random.default_rng(0)
    res = rng.normal(0.0, 2e4, (400, T.size, 2))
    ctx = {"dp_sign": np.where(rng.random((400, T.size)) < 0.5, 1, -1).astype(np.int8)}
    rule = Cusum(drift=0.2, mean_window_s=0.4, target_fa_per_h=200.0, **SHORT).fit(
        res, T, context=ctx)
    comb = rule.statistic(res, T, context=ctx)[:, :, 4]
    score = ScoreThreshold(target_fa_per_h=200.0, **SHORT)
    win = score.windows(T)
    score.calibrate(score.excursions(comb, win, np.isfinite(comb[:, win.monitored]).all(axis=1)),
                    win)
    assert score.threshold_ == rule.threshold_ and score.n_calibration_ == rule.n_calibration_
    assert score.calibration_method_ == rule.calibration_method_ == "empirical"
