"""The paper's EKF detector on the default scenario: it detects and isolates every kind.

Ten evaluation trials per case (each its own seed), thresholds calibrated on 200 healthy
calibration trials; the magnitudes are not tested (they are results/paper_table2.md).
"""
import numpy as np
import pytest

from benchmark import metrics as M
from benchmark.compose import compose_job
from benchmark.tasks.evaluate import evaluate

CASES = [(k, lv) for k in ("external_1", "external_2", "internal") for lv in ("low", "high")]
N_SEEDS = 10


@pytest.fixture(scope="module")
def evaluations(tmp_path_factory):
    cache = str(tmp_path_factory.mktemp("cache"))
    out = {}
    for kind, level in CASES:
        job, choices = compose_job([f"fault={kind}", f"fault.level={level}", f"trials={N_SEEDS}",
                                    "calibration_trials=200", f"cache_dir={cache}", "progress=false"])
        out[kind, level] = (job, evaluate(job, choices))
    return out


def contact_free_change(job, ev):
    """(k, 2) change of the statistic over [onset + 4 s, end-stop contact or the end]."""
    faulty = (ev.rows["fault_kind"] != "none").to_numpy()
    b = ev.batch
    return M.window_change(ev.detections.statistic[faulty], b.t_s, b.trials["onset_s"][faulty],
                           job.decision["reference_s"][0], job.scenario.duration_s,
                           until_s=b.trials["end_stop_s"][faulty].to_numpy())


@pytest.mark.parametrize("kind,level", CASES)
def test_default_rule_isolates_every_case(evaluations, kind, level):
    _, ev = evaluations[kind, level]
    f = ev.rows[ev.rows.fault_kind != "none"]
    assert f["detected"].all()
    assert (f["isolated_kind"] == kind).all(), f["isolated_kind"].tolist()


def test_no_false_alarm_on_healthy_trials(evaluations):
    for _, ev in evaluations.values():
        h = ev.rows[ev.rows.fault_kind == "none"]
        assert len(h) == N_SEEDS
        assert not h["false_alarm"].astype(bool).any()


@pytest.mark.parametrize("kind", ["external_1", "external_2"])
def test_external_leak_raises_its_own_chamber(evaluations, kind):
    own, other = (0, 1) if kind == "external_1" else (1, 0)
    for level in ("low", "high"):
        job, ev = evaluations[kind, level]
        ch = contact_free_change(job, ev)
        assert np.all(ch[:, own] >= 2.5 * np.abs(ch[:, other])), (level, ch)


@pytest.mark.parametrize("kind", ["external_1", "external_2", "internal"])
def test_high_level_changes_more_than_low(evaluations, kind):
    lo = contact_free_change(*evaluations[kind, "low"]).max(axis=1)
    hi = contact_free_change(*evaluations[kind, "high"]).max(axis=1)
    # the same trial index has the same noise and deviations at both levels (paired)
    assert np.all(hi > lo)


def test_internal_leak_raises_both_chambers(evaluations):
    for level in ("low", "high"):
        job, ev = evaluations["internal", level]
        assert np.all(contact_free_change(job, ev) > 0)


def test_diverging_filter_is_a_status_not_a_crash(tmp_path):
    # An absurd initial state and no trust in the model: the filter runs off to non-finite values.
    job, choices = compose_job(["fault=none", "trials=2", "calibration_trials=2",
                                "scenario.duration_s=12", "method.x0=[0,1e30,1e30,0,1e30,0]",
                                "method.p0_diag=[1e30,1e30,1e30,1e30,1e30,1e30]",
                                f"cache_dir={tmp_path}", "progress=false"])
    from benchmark.fitted import build_detector
    from datasets.simulator import simulate

    det = build_detector(job.method, job.decision)
    det.plant_ = job.plant
    b = simulate(job.healthy, 0, 5, range(2))
    _, _, status = det.residuals(b.measurements())
    assert list(status) == ["diverged", "diverged"]


def test_ekf_paper_runs_to_the_end_and_reports(tmp_path):
    job, choices = compose_job(["method=ekf_paper", "fault=internal", "trials=2",
                                "calibration_trials=4", "scenario.duration_s=24",
                                f"cache_dir={tmp_path}", "progress=false"])
    ev = evaluate(job, choices)
    assert len(ev.rows) == 4
    assert set(ev.rows["status"]) <= {"ok", "diverged", "error"}
    assert ev.summary["n_trials"] == 4
