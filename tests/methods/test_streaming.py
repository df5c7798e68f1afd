"""Streaming equals batch (issue 11): `start(detector).step` over a trial gives bit-identical
alarms, isolated kinds and statistics to `detector.run`, with constant memory."""
import numpy as np
import pytest

from benchmark.compose import compose_job
from benchmark.fitted import fitted_detector
from datasets.cache import TrialCache
from datasets.simulator import simulate
from methods.streaming import start

SHORT = ["scenario.duration_s=16", "fault.onset_s=11", "metrics.settle_s=1", "calibration_trials=6",
         "progress=false"]


def stream_over(det, m, i):
    s = start(det)
    n = m.n_samples
    alarm, iso, stat = np.zeros(n, bool), np.zeros(n, np.int8), np.zeros((n, 2))
    cols = [np.asarray(a[i], np.float64).tolist() for a in (m.u_v, m.x_m, m.p1_pa, m.p2_pa)]
    for j, (u, x, p1, p2) in enumerate(zip(*cols)):
        a, k, st = s.step(float(m.t_s[j]), u, x, p1, p2)
        alarm[j], iso[j], stat[j] = a, k, st
    return s, alarm, iso, stat


@pytest.mark.parametrize("fault,isolation", [("internal", "default"), ("external_1", "default"),
                                             ("external_2", "paper")])
def test_ekf_stream_bit_identical_to_run(tmp_path, fault, isolation):
    job, _ = compose_job([f"fault={fault}", "fault.level=high", f"decision.isolation={isolation}"] + SHORT)
    cache = TrialCache(tmp_path)
    det, *_ = fitted_detector(job, cache)
    b = TrialBatch_concat(simulate(job.scenario, 0, 2, range(1), cache=cache),
                          simulate(job.healthy, 0, 5, range(1), cache=cache))
    m = b.measurements()
    D = det.run(m)
    assert D.alarm[0].any()  # the faulty trial alarms: the comparison is not vacuous
    for i in range(m.n_trials):
        s, alarm, iso, stat = stream_over(det, m, i)
        np.testing.assert_array_equal(alarm, D.alarm[i])
        np.testing.assert_array_equal(iso, D.isolated[i])
        np.testing.assert_array_equal(stat, D.statistic[i])
        assert s.status == D.status[i] == "ok"


def TrialBatch_concat(*parts):
    from datasets.batch import TrialBatch

    return TrialBatch.concat(parts)


def test_memory_is_constant(tmp_path):
    job, _ = compose_job(SHORT[:1] + SHORT[2:])
    det, *_ = fitted_detector(job, TrialCache(tmp_path))
    s = start(det)
    size = s.memory_bytes
    rng = np.random.default_rng(0)
    for j in range(30000):  # longer than the ring and the reference window
        s.step(j * 1e-3, 0.0, 0.21, 6.9e6 + 2e4 * rng.standard_normal(), 6.9e6)
    assert s.memory_bytes == size and s.buf.shape == start(det).buf.shape
    assert s.n_samples == 30000


def test_off_grid_sample_raises(tmp_path):
    job, _ = compose_job(SHORT[:1] + SHORT[2:])
    det, *_ = fitted_detector(job, TrialCache(tmp_path))
    s = start(det)
    s.step(0.0, 0.0, 0.21, 6.9e6, 6.9e6)
    with pytest.raises(ValueError, match="off the"):
        s.step(0.005, 0.0, 0.21, 6.9e6, 6.9e6)
