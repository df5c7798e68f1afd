"""`benchmark.chunked_trials.ChunkedMeasurements`: a calibration set made a chunk at a time gives
each detector exactly what the whole set gives, and never holds the whole set.

Short trials (14 s, reference [4, 8) s) in chunks of 3, so that 8 calibration trials span three
chunks and a detector's own blocks of trials (`methods.base.CHUNK_TRIALS`, set to 3 here too)
straddle them (`methods.base.CALIBRATION_BLOCK`, 2 here: blocks of two inside chunks of three)."""
from __future__ import annotations

import numpy as np
import pytest

import methods.base
from benchmark import registry
from benchmark.chunked_trials import ChunkedMeasurements
from benchmark.compose import compose_job
from benchmark.fitted import build_detector
from benchmark.protocol import ROLE_CALIBRATION
from datasets.cache import TrialCache
from datasets.simulator import simulate

N_CAL, CHUNK = 8, 3
SHORT = ["scenario.duration_s=14", "decision.reference_s=[4.0,8.0]", "progress=false"]
UNSUPERVISED = [n for n, e in registry.methods().items() if not e.supervised]
CASES = [(n, None) for n in UNSUPERVISED] + [("ekf", "cusum"), ("ekf", "chi2"), ("arx", "glr")]


@pytest.fixture(scope="module")
def job():
    return compose_job(SHORT)[0]


@pytest.fixture(scope="module")
def whole(job):
    return simulate(job.calibration, job.seed, ROLE_CALIBRATION, range(N_CAL)).measurements()


def chunked(job, root, **kw):
    return ChunkedMeasurements(job.calibration, job.seed, ROLE_CALIBRATION, N_CAL,
                               cache=TrialCache(root), chunk=CHUNK, **kw)


def test_select_gives_the_whole_sets_rows_in_the_order_asked(job, whole, tmp_path):
    data = chunked(job, tmp_path)
    assert (data.n_trials, data.n_samples, data.dt_s) == (N_CAL, whole.n_samples, whole.dt_s)
    np.testing.assert_array_equal(data.t_s, whole.t_s)
    for idx in ([0, 1, 2], [7, 0, 5, 3], [6], [2, 3, 4, 5, 6, 7]):
        got, want = data.select(idx), whole.select(idx)
        for name in ("u_v", "x_m", "p1_pa", "p2_pa"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    np.testing.assert_array_equal(data.p1_pa, whole.p1_pa)  # the whole array, on demand


def test_older_chunks_are_reloaded_from_the_cache_not_kept(job, tmp_path):
    data = chunked(job, tmp_path)
    cache = data.cache
    for _ in range(2):
        for i in range(N_CAL):
            data.select([i])
    assert cache.misses == 3  # each chunk simulated once ...
    assert cache.hits >= 2  # ... and, walked over again, loaded back from the cache


@pytest.mark.parametrize("name,rule", CASES, ids=[f"{n}-{r or 'default'}" for n, r in CASES])
def test_a_detector_fits_the_same_state_on_chunks_as_on_the_whole_set(name, rule, job, whole,
                                                                       tmp_path, monkeypatch):
    monkeypatch.setattr(methods.base, "CHUNK_TRIALS", CHUNK)
    monkeypatch.setattr(methods.base, "CALIBRATION_BLOCK", CHUNK - 1)
    one = compose_job([f"method={name}", *SHORT] + ([f"decision={rule}"] if rule else []))[0]
    a = build_detector(one.method, one.decision).fit(whole, one.plant).state()
    b = build_detector(one.method, one.decision).fit(chunked(one, tmp_path), one.plant).state()
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)
