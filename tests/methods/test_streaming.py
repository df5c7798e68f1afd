"""Streaming equals batch: for every method whose registry tags say it streams
(`conf/method/*.yaml` ``tags.streams``) and every decision rule whose needs
(`conf/decision/*.yaml` ``tags.needs``) its context (``tags.context``) meets, or its own score
rule for a method that decides for itself (``tags.kind: scorer``), `start(detector).step` over
each sample of a trial gives alarms, isolated kinds and statistics bit-identical to
`detector.run` on the same trial, with constant memory. A method that does not stream is not
enrolled; its `start` refuses it."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from benchmark import registry
from benchmark.compose import compose_job
from benchmark.fitted import build_detector, fitted_detector
from datasets.batch import Measurements, TrialBatch
from datasets.cache import TrialCache
from datasets.simulator import simulate
from methods.decision import RULES
from methods.streaming import start

CONF = Path(__file__).resolve().parents[2] / "conf"
# six calibration trials keep these comparisons quick; six maxima cannot carry the GEV tail's
# fitted shape (its extrapolated threshold then lies far above any leak here), so the
# two-parameter Gumbel tail calibrates them: stream == batch holds whatever the tail
# split=dev: the calibration trials these checks were written on (and the trials `simulate`
# gives without a split below); on test seeds a 6-trial calibration leaves a leaking trial of
# ekf_paper/glr without an alarm, which makes the comparison of alarms vacuous
SHORT = ["scenario.duration_s=16", "fault.onset_s=11", "metrics.settle_s=1",
         "calibration_trials=6", "progress=false", "decision.tail=gumbel", "split=dev"]
OWN = "own"  # the pair of a method that thresholds its own score


def _tags(group):
    return {p.stem: (yaml.safe_load(p.read_text()) or {}).get("tags", {})
            for p in sorted((CONF / group).glob("*.yaml"))}


# the repository's methods and those of installed plugins (`benchmark.registry`): a method is
# enrolled here by its tags, wherever it comes from
METHODS = {name: e.tags() for name, e in registry.methods(include_plugins=True).items()}
RULE_NEEDS = {name: set(tags.get("needs", ())) for name, tags in _tags("decision").items()}


def _pairs():
    """(method, rule) of every streaming method with every rule it can use (``own``: its own
    score rule)."""
    pairs = []
    for name, tags in METHODS.items():
        if not tags.get("streams"):
            continue
        if tags.get("kind") == "residual":
            pairs += [(name, rule) for rule, needs in RULE_NEEDS.items()
                      if needs <= set(tags.get("context", ()))]
        else:
            pairs.append((name, OWN))
    return pairs


PAIRS = _pairs()
# each rule's other options, on a streaming method that can use the rule (a different one for
# each rule where the registry has several)
OPTIONS = {"ma": ["decision.isolation=paper"], "cusum": ["decision.isolation=ratio"],
           "glr": ["decision.isolation=ratio", "decision.covariance=per_sample"],
           "chi2": ["decision.isolation=ratio", "decision.relative=false"]}


def _variants():
    out = []
    for i, (rule, extra) in enumerate(OPTIONS.items()):
        methods = [m for m, r in PAIRS if r == rule]
        out.append((methods[i % len(methods)], rule, extra))
    return out


# the residual bank's envelope (on by default) adds sixteen moving means to its test state:
# the stream without it too
VARIANTS = _variants() + [("residual_bank", OWN, ["method.envelope_supply_rel=0",
                                                  "method.envelope_beta_rel=0"])]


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
    return TrialCache(tmp_path_factory.mktemp("stream_trials"))


def _fitted(cache, method, rule, extra=(), fault="internal"):
    job, _ = compose_job([f"method={method}"] + ([f"decision={rule}"] if rule != OWN else [])
                         + [f"fault={fault}", "fault.level=high", *extra] + SHORT)
    det, *_ = fitted_detector(job, cache)
    # two leaking trials whose alarm fires after the onset and two healthy ones; one batch of
    # four, so that `run` sees a trial as it does in an evaluation (several trials per block)
    b = TrialBatch.concat([simulate(job.scenario, 0, 2, range(2), cache=cache),
                           simulate(job.healthy, 0, 5, range(2), cache=cache)])
    return det, b.measurements()


def _check_equal(det, m):
    """Stream == run on every trial whose generator stays ok; returns whether a leaking trial
    alarmed (the comparison of alarms was not vacuous)."""
    D = det.run(m)
    compared = 0
    ref_end = float(det.decision_.reference_s[1])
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
        # before the reference end a stream cannot know what the batch computes from the whole
        # reference window (NaN there); from then on every statistic is the batch's
        known = (np.asarray(m.t_s) >= ref_end)[:, None] | ~np.isnan(stat)
        for c in range(want.shape[1]):
            k = known[:, c]
            # in the batch's float32 where it stores float32, else the same float64 numbers
            np.testing.assert_array_equal(stat[k, c].astype(np.float32),
                                          want[k, c].astype(np.float32))
            if not np.array_equal(want[k, c], want[k, c].astype(np.float32)):
                np.testing.assert_array_equal(stat[k, c], want[k, c])
    assert compared >= 2
    return bool(D.alarm[:2].any(axis=1).all())


ALARMED = {}


@pytest.mark.parametrize("method,rule", PAIRS, ids=[f"{m}-{r}" for m, r in PAIRS])
def test_stream_step_gives_run_alarms_isolated_kinds_and_statistics_bit_for_bit(cache, method,
                                                                               rule):
    det, m = _fitted(cache, method, rule)
    ALARMED[(method, rule)] = _check_equal(det, m)


@pytest.mark.parametrize("method,rule,extra", VARIANTS,
                         ids=[f"{m}-{r}-{'-'.join(e.split('=')[1] for e in x)}"
                              for m, r, x in VARIANTS])
def test_stream_equals_run_with_other_isolation_and_rule_options(cache, method, rule, extra):
    det, m = _fitted(cache, method, rule, extra)
    assert _check_equal(det, m)


@pytest.mark.parametrize("method", [m for m, r in PAIRS if r == OWN])
def test_a_method_with_its_own_rule_streams_another_leak_kind_too(cache, method):
    det, m = _fitted(cache, method, OWN, fault="external_1")
    assert _check_equal(det, m)


def test_the_stream_comparisons_are_not_vacuous():
    """Most pairs alarm on their leaking trials (a method whose printed tuning does not work
    may not): the alarms compared above are not all silent."""
    if len(ALARMED) < len(PAIRS):
        pytest.skip("needs the whole parametrised comparison in this run")
    assert sum(ALARMED.values()) >= 0.75 * len(PAIRS)


def test_every_rule_and_every_streaming_method_are_enrolled():
    assert {r for _, r in PAIRS} - {OWN} == set(RULES)
    assert {m for m, _ in PAIRS} == {m for m, tags in METHODS.items() if tags.get("streams")}


@pytest.mark.parametrize("method,rule", [next((m, r) for m, r in PAIRS if r == rule)
                                         for rule in dict.fromkeys(r for _, r in PAIRS)])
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
    det, _ = _fitted(cache, *PAIRS[0])
    s = start(det)
    s.step(0.0, 0.0, 0.21, 6.9e6, 6.9e6)
    with pytest.raises(ValueError, match="off the"):
        s.step(0.005, 0.0, 0.21, 6.9e6, 6.9e6)


@pytest.mark.parametrize("method", [m for m, tags in METHODS.items() if not tags.get("streams")])
def test_start_refuses_a_method_without_a_streaming_form(method):
    extra = ["method.training.onset_range_s=[11.0,14.0]"] if METHODS[method].get("supervised") else []
    job, _ = compose_job([f"method={method}", "fault=internal"] + SHORT + extra)
    with pytest.raises(NotImplementedError, match=f"no streaming form for {method}"):
        start(build_detector(job.method, job.decision))


def _with_bad_samples(m):
    """``m`` with bad samples (`methods.bad_samples`) in three of its four trials, and the
    (trial, sample) pairs whose time a stream gets as NaN too (a whole line of NaN)."""
    u, x, p1, p2 = (np.array(a) for a in (m.u_v, m.x_m, m.p1_pa, m.p2_pa))

    def at(t_s):
        return int(round(t_s / m.dt_s))

    for a in (u, x, p1, p2):  # a line of NaN inside the reference window
        a[0, at(5.0)] = np.nan
    p1[0, at(12.0)] = 1e12      # impossible pressure after the onset
    u[0, at(13.0):at(13.0) + 3] = np.inf  # a run of three non-finite inputs
    x[1, at(8.0)] = 2.0         # beyond the stroke
    p2[1, at(14.5)] = -5e5      # below vacuum
    p1[2, :3] = np.nan          # a healthy trial whose first three samples are bad
    u[2, at(9.0)] = 40.0        # beyond the amplifier's range
    bad = Measurements(m.t_s, m.dt_s, u, x, p1, p2)
    return bad, {(0, at(5.0))}


def _stream_bad(det, m, i, nan_time):
    s = start(det)
    n = m.n_samples
    alarm, iso = np.zeros(n, bool), np.zeros(n, np.int8)
    stat = np.zeros((n, s.n_statistic))
    skipped = np.zeros(n, bool)
    t = np.asarray(m.t_s, np.float64).tolist()
    cols = [np.asarray(a[i], np.float64).tolist() for a in (m.u_v, m.x_m, m.p1_pa, m.p2_pa)]
    for j, (u, x, p1, p2) in enumerate(zip(*cols)):
        tj = float("nan") if (i, j) in nan_time else t[j]
        alarm[j], iso[j], stat[j] = s.step(tj, u, x, p1, p2)
        skipped[j] = s.last_bad
    return s, alarm, iso, stat, skipped


@pytest.mark.parametrize("method,rule", PAIRS, ids=[f"{m}-{r}" for m, r in PAIRS])
def test_stream_and_run_skip_the_same_bad_samples_and_hold_the_same_decisions(cache, method,
                                                                             rule):
    """Bad samples (non-finite, impossible pressure, position, input; a leading run; a line
    whose time is NaN too): `run` and the stream skip the same samples, and give the same
    alarms, isolated kinds and statistics, held over each bad sample."""
    det, clean = _fitted(cache, method, rule)
    m, nan_time = _with_bad_samples(clean)
    D = det.run(m)
    assert D.bad_sample is not None and D.bad_sample.sum() == 11
    ref_end = float(det.decision_.reference_s[1])
    compared = 0
    for i in range(m.n_trials):
        s, alarm, iso, stat, skipped = _stream_bad(det, m, i, nan_time)
        np.testing.assert_array_equal(skipped, D.bad_sample[i])
        assert s.n_bad == int(D.bad_sample[i].sum())
        assert s.status == D.status[i]
        if D.status[i] != "ok":
            continue
        compared += 1
        np.testing.assert_array_equal(alarm, D.alarm[i])
        np.testing.assert_array_equal(iso, D.isolated[i])
        held = np.flatnonzero(D.bad_sample[i][1:]) + 1
        np.testing.assert_array_equal(D.alarm[i][held], D.alarm[i][held - 1])
        want = D.statistic[i]
        known = (np.asarray(m.t_s) >= ref_end)[:, None] | ~np.isnan(stat)
        for c in range(want.shape[1]):
            k = known[:, c]
            np.testing.assert_array_equal(stat[k, c].astype(np.float32),
                                          want[k, c].astype(np.float32))
    # not vacuous: the trials whose filter stays ok on the clean data were compared
    assert compared >= min(2, (det.run(clean).status == "ok").sum())
    assert not D.alarm[2, :3].any() and np.isnan(D.statistic[2, :3]).all()


@pytest.mark.parametrize("method,rule", [("ekf", "ma"), ("arx", "cusum")])
def test_a_leak_after_bad_samples_is_still_detected_and_clean_trials_are_unchanged(cache,
                                                                                  method, rule):
    det, clean = _fitted(cache, method, rule)
    m, _ = _with_bad_samples(clean)
    D, C = det.run(m), det.run(clean)
    assert D.alarm[0, int(11.0 / m.dt_s):].any()  # the leak from 11 s, after the bad samples
    np.testing.assert_array_equal(D.alarm[3], C.alarm[3])
    np.testing.assert_array_equal(D.statistic[3], C.statistic[3])
    assert C.bad_sample is None



def test_a_composition_is_a_generated_module_numba_caches_on_disk(cache):
    """Each (generator, rule) pair's step is a module written from `methods.stream_template`
    and compiled with numba's disk cache: a later process loads it instead of compiling it."""
    import glob
    import os

    from datasets.numba_cache import composed_dir

    det, _ = _fitted(cache, *PAIRS[0])
    s = start(det)
    s.step(0.0, 0.0, 0.21, 6.9e6, 6.9e6)  # compiled (or loaded) by its first call
    module = s._step.py_func.__module__
    assert module.startswith("leakbench_stream_")
    assert (composed_dir() / f"{module}.py").is_file()
    index = glob.glob(os.path.join(os.environ["NUMBA_CACHE_DIR"], "**", f"{module}.step-*.nbi"),
                      recursive=True)
    assert index, "numba wrote no cache index for the composition"


def test_a_stream_step_that_is_not_a_module_level_numba_function_is_refused():
    from numba import njit

    from methods.streaming import composed_step

    @njit
    def local_step(buf, o, j, u, x, p1, p2):
        return 0, 0.0, 0.0, 0.0

    with pytest.raises(ValueError, match="module-level numba function"):
        composed_step(local_step, local_step)
