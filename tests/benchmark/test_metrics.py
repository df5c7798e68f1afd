"""Metric definitions on hand-made alarm sequences."""
import numpy as np
import pytest

from benchmark import metrics as M

DT = 0.1
T = np.arange(20) * DT  # 0.0 .. 1.9 s
HOLD = 0.3  # 3 samples


def runs(*spans, n=T.size):
    """One alarm row, True on each [start, stop) sample span."""
    a = np.zeros(n, dtype=bool)
    for start, stop in spans:
        a[start:stop] = True
    return a


def test_a_run_is_confirmed_once_it_has_held_hold_s():
    # HOLD = 0.3 s at 0.1 s: a run beginning at sample i is confirmed at i + 3 (4 samples)
    assert M.hold_samples(DT, HOLD) == 3 and M.hold_samples(1e-3, 0.5) == 500
    assert M.hold_samples(DT, 0.0) == 0
    a = np.array([runs((2, 5), (6, 10), (12, 17)), runs()])
    r = M.counted_runs(a, T, HOLD)
    np.testing.assert_array_equal(np.flatnonzero(r.confirmed[0]), [9, 15])  # (2, 5) too short
    assert r.start[0, 9] == 6 and r.start[0, 15] == 12 and not r.confirmed[1].any()
    np.testing.assert_array_equal(M.counted_runs(a, T, 0.0).confirmed[0],
                                  np.isin(np.arange(20), [2, 6, 12]))


def test_first_alarm_time_is_the_confirmation_of_the_first_counted_run():
    a = np.array([runs((2, 4), (6, 10)),  # the 2-sample blip is not counted; 0.6 s run is, at 0.9
                  runs(),
                  runs((0, 20))])
    np.testing.assert_allclose(M.first_alarm_time(a, T, HOLD), [0.9, np.nan, 0.3])
    # monitoring from t_from: a run already on there begins at t_from for the monitor
    np.testing.assert_allclose(M.first_alarm_time(a, T, HOLD, t_from=0.7), [np.nan, np.nan, 1.0])
    np.testing.assert_allclose(M.first_alarm_time(a, T, HOLD, t_from=[0.0, 0.0, np.nan]),
                               [0.9, np.nan, np.nan])
    # a run ending at the last sample counts if it is confirmed by then
    assert M.first_alarm_time(runs((16, 20))[None], T, HOLD)[0] == pytest.approx(1.9)
    assert np.isnan(M.first_alarm_time(runs((17, 20))[None], T, HOLD)[0])


def test_a_run_that_begins_before_onset_is_an_early_alarm_and_never_a_detection():
    onset = np.array([1.0])
    a = runs((8, 20))[None]  # begins at 0.8 s, before the 1.0 s onset, and persists after it
    detection = M.detection_time(a, T, HOLD, 0.5, onset)
    assert np.isnan(detection[0]) and np.isnan(M.detection_delay(detection, onset)[0])
    fa, early = M.false_alarm(a, T, HOLD, 0.5, onset)
    assert early[0] and not fa[0]


def test_detection_delay_includes_the_hold():
    onset = np.array([1.0])
    a = runs((10, 20))[None]  # begins exactly at onset
    assert M.detection_delay(M.detection_time(a, T, HOLD, 0.5, onset), onset)[0] == \
        pytest.approx(HOLD)


def test_detection_and_false_alarms():
    onset = np.array([1.0, 1.0, 1.0, 1.0, np.nan, np.nan, np.nan])
    a = np.array([
        runs((10, 14)),           # begins at onset: confirmed 0.3 s later
        runs((5, 9), (12, 16)),   # early alarm, then detected: begins 1.2 s, confirmed 1.5 s
        runs((8, 13)),            # early alarm running into the onset: never a detection
        runs((11, 13)),           # blip after onset: missed
        runs(),                   # healthy, quiet
        runs((1, 5)),             # healthy, alarm only before monitoring (0.0 .. 0.5 s)
        runs((6, 10), (15, 19)),  # healthy, two false alarms
    ])
    detection = M.detection_time(a, T, HOLD, 0.5, onset)
    delay = M.detection_delay(detection, onset)
    np.testing.assert_allclose(delay, [0.3, 0.5, np.nan, np.nan, np.nan, np.nan, np.nan],
                               atol=1e-12)
    fa, early = M.false_alarm(a, T, HOLD, 0.5, onset)
    np.testing.assert_array_equal(fa, [0, 0, 0, 0, 0, 0, 1])
    np.testing.assert_array_equal(early, [0, 1, 1, 0, 0, 0, 0])
    np.testing.assert_array_equal(M.false_alarm_count(a, T, HOLD, 0.5, onset), [0] * 6 + [2])
    faulty = ~np.isnan(onset)
    detected = np.isfinite(detection)
    assert M.detection_rate(detected, faulty) == pytest.approx(0.5)
    assert M.missed_detection_rate(detected, faulty) == pytest.approx(0.5)
    assert M.false_alarm_rate(fa, ~faulty) == pytest.approx(1 / 3)
    assert M.false_alarms_per_h(2, 0.5) == 4.0 and np.isnan(M.false_alarms_per_h(0, 0.0))
    np.testing.assert_array_equal(M.detected_within(delay, 0.35), [1, 0, 0, 0, 0, 0, 0])


def test_poisson_interval_is_the_exact_garwood_interval():
    lo, hi = M.poisson_interval(0, 1.0)
    assert lo == 0.0 and hi == pytest.approx(3.6889, abs=1e-3)
    lo, hi = M.poisson_interval(10, 2.0)
    assert lo == pytest.approx(4.7954 / 2, abs=1e-3) and hi == pytest.approx(18.3904 / 2, abs=1e-3)


def test_all_trials_missed():
    a = np.zeros((4, T.size), dtype=bool)
    onset = np.full(4, 1.0)
    first = M.detection_time(a, T, HOLD, 0.0, onset)
    assert np.isnan(M.detection_delay(first, onset)).all()
    assert M.detection_rate(np.isfinite(first)) == 0.0
    assert M.missed_detection_rate(np.isfinite(first)) == 1.0
    assert np.isnan(M.detection_rate(np.isfinite(first), np.zeros(4, bool)))
    iso = np.full((4, T.size), -1, dtype=np.int8)
    np.testing.assert_array_equal(M.isolated_kind_at_detection(iso, T, first), [-1] * 4)
    assert np.isnan(M.isolation_accuracy([1, 1, 2, 3], [-1] * 4, np.isfinite(first)))


def test_isolated_kind_at_detection_and_final():
    iso = np.full((3, T.size), -1, dtype=np.int8)
    iso[0, 10:16] = [3, 3, 1, 1, 1, 1]  # confirmed at 1.2 s: external_1 is what is told
    iso[1, 5:8] = 2
    first = np.array([1.0, 0.5, np.nan])
    np.testing.assert_array_equal(M.isolated_kind_at_detection(iso, T, first + [0.2, 0, 0]),
                                  [1, 2, -1])
    np.testing.assert_array_equal(M.final_isolated_kind(iso), [1, 2, -1])
    np.testing.assert_array_equal(M.majority_isolated_kind(iso, T, first), [1, 2, -1])
    iso[0, 10:16] = [3, 3, 3, 1, 1, 1]  # a tie goes to the lower code
    np.testing.assert_array_equal(M.majority_isolated_kind(iso, T, first), [1, 2, -1])
    np.testing.assert_array_equal(M.majority_isolated_kind(iso, T, [1.3, 0.0, 0.0]), [1, 2, -1])
    np.testing.assert_array_equal(M.majority_isolated_kind(iso, T, 1.0), [1, -1, -1])


def test_time_to_isolate_with_flip_flop():
    iso = np.full((5, T.size), -1, dtype=np.int8)
    iso[0, 10:] = [3, 1, 3, 1, 1, -1, -1, 1, 1, 1]  # settles on 1 at 1.3 s (gaps don't break)
    iso[1, 10:] = [1, 1, 1, 1, 1, 1, 1, 1, 1, 3]  # last word wrong: never isolated
    iso[2, 4:] = 2  # wrong before onset is ignored; right from onset (1.0 s)
    iso[2, 4:10] = 3
    iso[3] = -1  # never decided
    iso[4, 12:] = 1  # healthy trial
    onset = np.array([1.0, 1.0, 1.0, 1.0, np.nan])
    ttl = M.time_to_isolate(iso, T, [1, 1, 2, 1, 0], onset)
    np.testing.assert_allclose(ttl, [0.3, np.nan, 0.0, np.nan, np.nan], atol=1e-12)
    # a monitor reports a kind only once its alarm is confirmed: the later of the two counts
    confirmed = np.array([1.5, 1.2, 1.2, np.nan, np.nan])
    np.testing.assert_allclose(M.time_to_isolate(iso, T, [1, 1, 2, 1, 0], onset, confirmed),
                               [0.5, np.nan, 0.2, np.nan, np.nan], atol=1e-12)


def test_isolation_accuracy_and_confusion_with_a_confounder():
    true = np.array([0, 1, 1, 2, 3, 3, 4, 4])
    pred = np.array([-1, 1, 3, 2, 3, 1, 1, -1])
    detected = pred >= 0
    # leak trials detected: 1->1, 1->3, 2->2, 3->3, 3->1: 3 of 5; the confounder is left out
    assert M.isolation_accuracy(true, pred, detected) == pytest.approx(0.6)
    cm, labels = M.confusion_matrix_4x4(true, pred, detected)
    assert labels == [0, 1, 2, 3, 4]
    expected = np.zeros((5, 5), dtype=int)
    for t, p in [(0, 0), (1, 1), (1, 3), (2, 2), (3, 3), (3, 1), (4, 1), (4, 0)]:
        expected[t, p] += 1
    np.testing.assert_array_equal(cm, expected)
    cm, labels = M.confusion_matrix_4x4([0, 1], [0, 2])
    assert labels == [0, 1, 2, 3] and cm.shape == (4, 4)


def test_confusion_matrix_is_8x8_over_every_kind_with_no_alarm_in_column_none():
    # (true, isolated, alarmed): a healthy trial quiet, and one false alarm isolated internal;
    # leaks right and wrong; a bias_p2 taken for external_2; bias_x quiet; a supply drop
    # alarmed without an isolated kind; an undetected leak whose code must not count
    trials = [(0, -1, False), (0, 3, True), (1, 1, True), (1, 3, True), (2, 2, True),
              (3, 3, True), (5, 2, True), (6, -1, False), (7, -1, True), (2, 2, False),
              (4, 1, True)]
    true, iso, alarmed = (np.array(c) for c in zip(*trials))
    cm = M.confusion_matrix(true, iso, alarmed)
    assert cm.shape == (8, 8) and cm.sum() == len(trials)
    expected = np.zeros((8, 8), dtype=int)
    for t, p in [(0, 0), (0, 3), (1, 1), (1, 3), (2, 2), (3, 3), (5, 2), (6, 0), (7, 0), (2, 0),
                 (4, 1)]:
        expected[t, p] += 1
    np.testing.assert_array_equal(cm, expected)
    assert M.CONFUSION_LABELS[4:] == ("bias_p1", "bias_p2", "bias_x", "supply_drop")
    # without `alarmed`, a code -1 is "none"; codes outside 0-7 are refused
    np.testing.assert_array_equal(M.confusion_matrix([4, 0], [-1, 2]),
                                  M.confusion_matrix([4, 0], [0, 2], [True, True]))
    with pytest.raises(ValueError):
        M.confusion_matrix([8], [0])
    with pytest.raises(ValueError):
        M.confusion_matrix([0, 1], [0])


def test_summary_holds_the_confusion_matrix_and_the_non_leak_rates():
    import pandas as pd

    from benchmark.rows import summarize

    rows = pd.DataFrame({
        "fault_kind": ["bias_x", "bias_x", "bias_x", "none", "none"],
        "detected": [True, True, False, None, None],
        "false_alarm": [None, None, None, 0, 2],
        "early_alarm": [False, False, False, None, None],
        "isolated_kind": ["internal", "", "", "", "external_1"],
        "status": ["ok"] * 5,
        "detection_delay_s": [1.0, 2.0, np.nan, np.nan, np.nan],
        "change_p1_pa": [1.0] * 5, "change_p2_pa": [1.0] * 5,
    })
    s = summarize(rows, 0.01)
    assert s["n_faulty"] == 0 and s["detection_rate"] is None  # a bias is never a detection
    assert s["n_nonleak"] == 3 and s["nonleak_alarm_rate"] == pytest.approx(2 / 3)
    assert s["false_isolation_rate"] == pytest.approx(1 / 3)
    cm = s["confusion_matrix"]
    assert cm["labels"] == list(M.CONFUSION_LABELS)
    counts = np.array(cm["counts"])
    assert counts[6, 3] == 1 and counts[6, 0] == 2  # bias_x: once taken for internal
    assert counts[0, 0] == 1 and counts[0, 1] == 1  # healthy: one false alarm on external_1
    assert counts.sum() == 5
    import json

    assert json.loads(json.dumps(s))["confusion_matrix"] == cm  # plain JSON


def test_window_change():
    t = np.arange(400) * 0.1  # 0 .. 39.9 s
    stat = np.zeros((3, t.size, 2))
    stat[:, :, 0] = np.where(t >= 18.0, 5.0, 1.0)
    stat[:, :, 1] = t  # a ramp: windows' means are their mid-times
    stat[2, 50, 1] = np.nan  # at 5 s, outside both windows of trial 2: harmless
    onset = np.array([18.0, 18.0, 18.0])
    ch = M.window_change(stat, t, onset, reference_start_s=4.0, duration_s=40.0)
    np.testing.assert_allclose(ch[:, 0], 4.0)
    np.testing.assert_allclose(ch[:, 1], (22.0 + 39.9) / 2 - (8.0 + 17.9) / 2)
    # reference start clips the before-window; until_s ends the after-window
    ch = M.window_change(stat, t, onset, reference_start_s=12.0, duration_s=40.0,
                         until_s=[30.0, np.nan, 30.0])
    np.testing.assert_allclose(ch[:, 1], [(22 + 30) / 2 - (12 + 17.9) / 2,
                                          (22 + 39.9) / 2 - (12 + 17.9) / 2,
                                          (22 + 30) / 2 - (12 + 17.9) / 2])
    assert np.isnan(M.window_change(stat, t, np.nan, 4.0, 40.0)).all()
    stat[1, 300, 0] = np.nan  # a diverged sample inside the after-window
    assert np.isnan(M.window_change(stat, t, onset, 4.0, 40.0)[1, 0])


def test_level_monotonicity():
    c = np.repeat([1.0, 2.0, 3.0, 4.0], 3)
    ind = c * 10 + np.tile([0.0, 1.0, -1.0], 4)
    delays = np.repeat([2.0, 1.0, 0.5, 0.5], 3)
    tr = M.level_monotonicity(c, ind, delays)
    assert tr.spearman_rho > 0.9 and tr.delay_nonincreasing is True
    np.testing.assert_array_equal(tr.median_delay_s, [2.0, 1.0, 0.5, 0.5])
    delays[:3] = [np.nan, np.nan, 3.0]  # lowest level mostly missed: slowest
    delays[6:9] = 1.5  # level 3 slower than level 2
    assert M.level_monotonicity(c, ind, delays).delay_nonincreasing is False
    few = M.level_monotonicity(c[:9], ind[:9], delays[:9])
    assert np.isnan(few.spearman_rho) and few.delay_nonincreasing is None


def test_minimum_detectable_leak():
    c = np.repeat([0.0, 1.0, 2.0, 3.0, 4.0], 20)
    lpm = c * 0.2 + np.tile(np.linspace(-0.01, 0.01, 20), 5)
    hit = np.ones(c.size, dtype=bool)
    hit[20:40][:5] = False   # level 1: 75%
    hit[40:60][:1] = False   # level 2: 95% passes
    hit[60:80][:2] = False   # level 3: 90% fails, so level 2 is not the MDL
    mdl, flow = M.minimum_detectable_leak(c, lpm, hit)
    assert mdl == 4.0 and flow == pytest.approx(0.8)
    hit[60:80] = True
    mdl, flow = M.minimum_detectable_leak(c, lpm, hit)
    assert mdl == 2.0 and flow == pytest.approx(0.4)
    hit[80:] = False  # no level passes at the top
    assert np.isnan(M.minimum_detectable_leak(c, lpm, hit)).all()
    assert np.isnan(M.minimum_detectable_leak(c, lpm, np.zeros(c.size, bool))).all()


def test_auroc():
    assert M.auroc([0.1, 0.2, np.nan], [0.5, np.inf]) == 1.0
    assert M.auroc([1.0, 2.0], [1.5, 2.5]) == pytest.approx(0.75)
    assert np.isnan(M.auroc([], [1.0]))


def test_bootstrap_ci():
    v = np.random.default_rng(0).normal(10.0, 1.0, 200)
    lo, hi = M.bootstrap_ci(np.append(v, np.nan))
    assert lo < v.mean() < hi and hi - lo == pytest.approx(2 * 1.96 / np.sqrt(200), rel=0.25)
    assert M.bootstrap_ci(v, seed=3) == M.bootstrap_ci(v, seed=3)
    lo, hi = M.bootstrap_ci(v, statistic=lambda x: float(np.median(x)), n_boot=200)
    assert lo < np.median(v) < hi
    assert np.isnan(M.bootstrap_ci([np.nan])).all()


def test_us_per_sample_per_trial():
    assert M.us_per_sample_per_trial(2.0, 10, 40000) == pytest.approx(5.0)


# --- trials.csv rows of a job whose onsets are drawn per trial, and the split ----------------

def _short_job(tmp_path, *extra):
    """A 16 s `method=never` job (2 calibration, 4 + 4 evaluation trials) and its evaluation."""
    from benchmark.compose import compose_job
    from benchmark.tasks.evaluate import evaluate
    from datasets.cache import TrialCache

    job, choices = compose_job(["fault=internal", "method=never", "trials=4", "calibration_trials=2",
                                "scenario.duration_s=16", "fault.onset_s=11.0", "progress=false",
                                f"cache_dir={tmp_path}", *extra])
    return job, evaluate(job, choices, TrialCache(tmp_path))


def test_rows_score_each_trial_against_its_own_drawn_onset(tmp_path):
    import dataclasses

    from benchmark.protocol import decision_windows
    from benchmark.rows import trial_rows

    job, ev = _short_job(tmp_path, "fault.onset_s=[10.5,11.5]")
    faulty = ev.rows["fault_kind"].to_numpy() == "internal"
    onsets = ev.rows["onset_s"].to_numpy(float)
    np.testing.assert_array_equal(onsets, ev.batch.trials["onset_s"].to_numpy(float))
    assert np.all((onsets[faulty] >= 10.5) & (onsets[faulty] <= 11.5))
    assert len(set(onsets[faulty])) == faulty.sum()
    # one alarm run from 11.0 s on every trial: a detection where the trial's own onset is at or
    # before 11 s (delay = confirmation - own onset), an early alarm where it is after
    t = ev.batch.t_s
    det = dataclasses.replace(ev.detections, alarm=np.broadcast_to(t >= 11.0, ev.detections.alarm.shape).copy())
    _, ref_start, _, t_mon = decision_windows(job.decision)
    rows = trial_rows(det, ev.batch, {"method": "x", "plant": "p", "variability": "v", "decision": "d",
                                      "conditions": "c", "level": "low", "split": job.split},
                      job.metrics, t_mon, ref_start, None)
    hold = job.metrics["hold_s"]
    confirm = t[np.flatnonzero(t >= 11.0 + hold - 1e-9)[0]]
    for j in np.flatnonzero(faulty):
        if onsets[j] <= 11.0:
            assert rows["detection_delay_s"][j] == pytest.approx(confirm - onsets[j])
            assert not rows["early_alarm"][j]
        else:
            assert np.isnan(rows["detection_delay_s"][j]) and rows["early_alarm"][j]
    assert (rows["split"] == "test").all()


def test_healthy_change_windows_sit_at_the_onsets_a_healthy_trial_draws(tmp_path):
    from benchmark.protocol import ROLE_EVAL_HEALTHY
    from benchmark.tasks.evaluate import healthy_onsets
    from datasets.simulator import trial_leaks

    job, _ = _short_job(tmp_path, "fault.onset_s=[10.5,11.5]")
    nominal = healthy_onsets(job, 2 * job.trials)
    assert np.isnan(nominal[:job.trials]).all()
    drawn = [trial_leaks(job.scenario.leaks, job.seed, ROLE_EVAL_HEALTHY, i, job.split)[0].onset_s
             for i in range(job.trials)]
    np.testing.assert_array_equal(nominal[job.trials:], drawn)
    assert np.all((nominal[job.trials:] >= 10.5) & (nominal[job.trials:] <= 11.5))
    fixed, _ = _short_job(tmp_path)  # a fixed onset: every healthy trial's windows at it
    assert (healthy_onsets(fixed, 8)[4:] == 11.0).all()


def test_split_dev_is_the_trials_of_before_and_test_is_a_fresh_namespace(tmp_path):
    from benchmark.fitted import _fit_key, build_detector
    from benchmark.protocol import ROLE_EVAL_FAULTY
    from datasets.simulator import simulate

    dev, ev_dev = _short_job(tmp_path, "split=dev")
    test, ev_test = _short_job(tmp_path)  # the default
    assert (dev.split, test.split) == ("dev", "test")
    # dev: the trials `simulate` gives without a split, i.e. the seeds of before splits existed
    before = simulate(dev.scenario, dev.seed, ROLE_EVAL_FAULTY, range(dev.trials))
    np.testing.assert_array_equal(ev_dev.batch.p1_pa[:dev.trials], before.p1_pa)
    assert not np.array_equal(ev_test.batch.p1_pa, ev_dev.batch.p1_pa)
    assert ev_dev.summary["split"] == "dev" and ev_test.summary["split"] == "test"
    assert ev_test.summary["config"]["split"] == "test"
    assert set(ev_dev.rows["split"]) == {"dev"}
    det = build_detector(dev.method, dev.decision)
    assert _fit_key(dev, det) != _fit_key(test, det)


def test_clustered_rate_interval_is_poisson_without_clusters():
    np.testing.assert_allclose(M.clustered_rate_interval(10, 10, 2.0), M.poisson_interval(10, 2.0))
    np.testing.assert_allclose(M.clustered_rate_interval(0, 0, 2.0), M.poisson_interval(0, 2.0))
    # P(Poisson(1) >= 3)
    assert M.clustered_rate_pvalue(3, 3, 1.0, 1.0) == pytest.approx(1 - 5 / (2 * np.e))


def test_clustered_rate_interval_covers_a_clustered_rate_the_poisson_interval_misses():
    # alarmed trials Poisson(8 per exposure 4 h), each with 1 + Geometric runs (mean 5): the
    # true rate is 8 * 5 / 4 = 10 runs per hour
    rng = np.random.default_rng(1)
    true_rate, hours = 10.0, 4.0
    cover = plain = 0
    reps = 400
    for _ in range(reps):
        a = rng.poisson(8)
        r = rng.geometric(1 / 5, size=a)
        runs = int(r.sum())
        lo, hi = M.clustered_rate_interval(runs, int((r ** 2).sum()), hours)
        cover += lo <= true_rate <= hi
        plo, phi = M.poisson_interval(runs, hours)
        plain += plo <= true_rate <= phi
    # about 0.91 over seeds 0-3 (phi is itself estimated from 8 clusters), the plain interval
    # about 0.5; bounds three binomial standard errors (0.014) away
    assert cover / reps >= 0.87
    assert plain / reps < 0.7
