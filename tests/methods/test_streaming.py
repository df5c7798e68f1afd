"""Streaming equals batch (issue 11): for every residual method (every `conf/method/*.yaml`
whose class is a `ResidualDetector`, so a new one is covered the moment it exists) and every
decision rule it supports, and for the leak-augmented EKF (its own rule),
`start(detector).step` over each sample of a trial gives alarms and isolated kinds
bit-identical to `detector.run` on the same trial, with constant memory."""
from pathlib import Path

import numpy as np
import pytest
from hydra.utils import get_class

from benchmark.compose import compose_job
from benchmark.fitted import build_detector, fitted_detector
from datasets.batch import TrialBatch
from datasets.cache import TrialCache
from datasets.simulator import simulate
from methods.base import ResidualDetector
from methods.decision import RULES
from methods.streaming import start

CONF = Path(__file__).resolve().parents[2] / "conf"
SHORT = ["scenario.duration_s=16", "fault.onset_s=11", "metrics.settle_s=1",
         "calibration_trials=6", "progress=false"]
# The printed tuning of the paper does not work (PAPER_NOTES finding 6): it raises no alarm
# with most rules and its healthy trials diverge; its stream must still equal `run`.
NOT_ALARMING = {"ekf_paper"}


def _residual_methods():
    import yaml

    out = []
    for p in sorted((CONF / "method").glob("*.yaml")):
        cls = get_class((yaml.safe_load(p.read_text()) or {})["_target_"])
        if issubclass(cls, ResidualDetector):
            out.append((p.stem, cls))
    return out


def _pairs():
    """(method, rule) for every residual method and every rule whose needs it can meet."""
    pairs = []
    for name, cls in _residual_methods():
        for rule, rcls in RULES.items():
            if all(k in cls.context_provided for k in getattr(rcls, "needs", ())):
                pairs.append((name, rule))
    return pairs


PAIRS = _pairs()
VARIANTS = [("ekf", "ma", ["decision.isolation=paper"]),
            ("ekf", "cusum", ["decision.isolation=ratio"]),
            ("arx", "glr", ["decision.isolation=ratio", "decision.covariance=per_sample"]),
            ("linear_kf", "chi2", ["decision.isolation=ratio", "decision.relative=false"])]


def stream_over(det, m, i):
    """Every sample of trial i of `m` through a fresh stream: (stream, alarm, isolated, stat)."""
    s = start(det)
    n = m.n_samples
    alarm, iso = np.zeros(n, bool), np.zeros(n, np.int8)
    stat = np.zeros((n, s.n_statistic))
    t = np.asarray(m.t_s, np.float64).tolist()
    cols = [np.asarray(a[i], np.float64).tolist() for a in (m.u_v, m.x_m, m.p1_pa, m.p2_pa)]
    for j, (u, x, p1, p2) in enumerate(zip(*cols)):
        alarm[j], iso[j], stat[j] = s.step(t[j], u, x, p1, p2)
    return s, alarm, iso, stat


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return TrialCache(tmp_path_factory.mktemp("stream_cache"))


def _fitted(cache, method, rule, extra=()):
    job, _ = compose_job([f"method={method}", f"decision={rule}", "fault=internal",
                          "fault.level=high", *extra] + SHORT)
    det, *_ = fitted_detector(job, cache)
    # two leaking trials whose alarm fires after the onset and two healthy ones; one batch of
    # four, so that `run` sees a trial as it does in an evaluation (several trials per block)
    b = TrialBatch.concat([simulate(job.scenario, 0, 2, range(2), cache=cache),
                           simulate(job.healthy, 0, 5, range(2), cache=cache)])
    return det, b.measurements()


def _check_equal(det, m, alarming, n_stat_float32=False):
    D = det.run(m)
    if alarming:
        assert D.alarm[:2].any(axis=1).all()  # the leaking trials alarm: not vacuous
    compared = 0
    for i in range(m.n_trials):
        s, alarm, iso, stat = stream_over(det, m, i)
        if D.status[i] != "ok":
            # `run` clears a diverged trial's alarms; the stream says so and alarms no more
            # from the sample it happened on (the first NaN residual is the sample after)
            assert s.status == D.status[i]
            first_nan = int(np.argmax(np.isnan(D.residual[i]).any(axis=1)))
            assert not alarm[first_nan - 1:].any()
            continue
        compared += 1
        assert s.status == "ok"
        np.testing.assert_array_equal(alarm, D.alarm[i])
        np.testing.assert_array_equal(iso, D.isolated[i])
        want = D.statistic[i]
        if n_stat_float32:  # ekf_aug: its statistic is float32 in the batch
            np.testing.assert_array_equal(stat.astype(np.float32), want)
        elif stat.shape[1] == 2:  # the moving averages (Pa): the same float64 numbers
            np.testing.assert_array_equal(stat, want)
        else:  # from the reference end on: combined float64, per-channel float32 as the batch
            mon = np.asarray(m.t_s) >= float(det.decision_.reference_s[1])
            np.testing.assert_array_equal(stat[mon, 4], want[mon, 4])
            np.testing.assert_array_equal(stat[mon, :4].astype(np.float32),
                                          want[mon, :4].astype(np.float32))
    assert compared >= 2


@pytest.mark.parametrize("method,rule", PAIRS, ids=[f"{m}-{r}" for m, r in PAIRS])
def test_stream_step_gives_run_alarms_and_isolated_kinds_bit_for_bit(cache, method, rule):
    det, m = _fitted(cache, method, rule)
    _check_equal(det, m, alarming=method not in NOT_ALARMING)


@pytest.mark.parametrize("method,rule,extra", VARIANTS,
                         ids=[f"{m}-{r}-{'-'.join(e.split('=')[1] for e in x)}"
                              for m, r, x in VARIANTS])
def test_stream_equals_run_with_other_isolation_and_rule_options(cache, method, rule, extra):
    det, m = _fitted(cache, method, rule, extra)
    _check_equal(det, m, alarming=True)


@pytest.mark.parametrize("fault", ["internal", "external_1"])
def test_ekf_aug_stream_gives_run_alarms_isolated_kinds_and_z_scores(cache, fault):
    job, _ = compose_job(["method=ekf_aug", f"fault={fault}", "fault.level=high"] + SHORT)
    det, *_ = fitted_detector(job, cache)
    b = TrialBatch.concat([simulate(job.scenario, 0, 2, range(2), cache=cache),
                           simulate(job.healthy, 0, 5, range(2), cache=cache)])
    _check_equal(det, b.measurements(), alarming=True, n_stat_float32=True)


def test_every_residual_method_has_a_stream():
    names = {m for m, _ in PAIRS}
    assert {"ekf", "ekf_paper", "linear_kf", "arx", "observer"} <= names
    assert {r for _, r in PAIRS} == set(RULES)


@pytest.mark.parametrize("method,rule", [("ekf", "ma"), ("ekf", "cusum"), ("arx", "glr"),
                                         ("linear_kf", "chi2"), ("ekf_aug", "ma")])
def test_stream_memory_does_not_grow_with_the_number_of_samples(cache, method, rule):
    det, _ = _fitted(cache, method, rule)
    s = start(det)
    size, shape = s.memory_bytes, s.buf.shape
    rng = np.random.default_rng(0)
    n = 40000  # longer than every ring and than the buffer up to the reference end
    for j in range(n):
        t = j * 1e-3
        s.step(t, 3.0 * np.sin(np.pi * t), 0.3 + 0.05 * np.sin(np.pi * t),
               6.9e6 + 2e4 * rng.standard_normal(), 6.8e6 + 2e4 * rng.standard_normal())
    assert s.memory_bytes == size and s.buf.shape == shape == start(det).buf.shape
    assert s.n_samples == n


def test_off_grid_sample_raises(cache):
    det, _ = _fitted(cache, "ekf", "ma")
    s = start(det)
    s.step(0.0, 0.0, 0.21, 6.9e6, 6.9e6)
    with pytest.raises(ValueError, match="off the"):
        s.step(0.005, 0.0, 0.21, 6.9e6, 6.9e6)


def test_start_refuses_a_method_without_a_streaming_form():
    job, _ = compose_job(["method=mlp", "fault=internal"] + SHORT)
    with pytest.raises(NotImplementedError, match="not a residual method"):
        start(build_detector(job.method, job.decision))
