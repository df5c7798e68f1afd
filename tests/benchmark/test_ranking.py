"""The ranking (benchmark/reports/ranking.py, critical_difference.py): the minimum detectable
leak on a synthetic detection table, the CD ranking on a synthetic score table with a known
order, and the report end to end on three methods at tiny settings."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from benchmark.reports import critical_difference as CD
from benchmark.reports import ranking as R


def _rows(method, kind, hits_per_size, n=10):
    """Per-trial rows: size i (coefficient i+1, flow 0.1 (i+1) L/min) detected in
    hits_per_size[i] of n trials."""
    out = []
    for i, hits in enumerate(hits_per_size):
        for j in range(n):
            out.append({"method": method, "kind": kind, "coefficient_m3pspa": float(i + 1),
                        "mean_leak_lpm": 0.1 * (i + 1), "detected": j < hits})
    return pd.DataFrame(out)


def test_mdl_is_the_smallest_size_detected_in_90_percent_with_every_larger_size_too():
    rows = pd.concat([
        _rows("a", "internal", [0, 9, 10, 10]),   # 90 % at size 2 and above: 0.2 L/min
        _rows("b", "internal", [10, 8, 9, 10]),   # passes by luck below a failing size: 0.3
        _rows("c", "internal", [10, 10, 10, 8]),  # the largest fails: none
    ], ignore_index=True)
    m = R.mdl_table(rows).set_index("method")
    assert m.loc["a", "mdl_lpm"] == pytest.approx(0.2)
    assert m.loc["b", "mdl_lpm"] == pytest.approx(0.3)
    assert np.isnan(m.loc["c", "mdl_lpm"])
    assert m.loc["a", "mdl_coefficient_m3pspa"] == 2.0


def test_cd_ranking_recovers_a_known_order():
    rng = np.random.default_rng(0)
    base = rng.uniform(1, 5, size=(12, 1))
    # lower is better: fast < medium < slow on every case, by a clear margin
    scores = pd.DataFrame(np.hstack([base, base + 3, base + 6]), columns=["fast", "medium", "slow"])
    res = CD.rank(scores, lower_is_better=True)
    ranks = CD.mean_ranks(res)
    assert list(ranks.index) == ["fast", "medium", "slow"]
    assert ranks.tolist() == [1.0, 2.0, 3.0]
    assert res.pvalue < 0.01 and res.cd > 0
    higher = CD.rank(-scores, lower_is_better=False)
    assert list(CD.mean_ranks(higher).index) == ["fast", "medium", "slow"]


def test_cd_ranking_refuses_too_few_cases():
    with pytest.raises(ValueError, match="cases"):
        CD.rank(pd.DataFrame(np.ones((4, 3)), columns=list("abc")))


def test_case_scores_count_a_miss_as_the_time_left():
    rows = pd.DataFrame({"method": ["a", "a"], "kind": ["internal"] * 2, "factor": [1.0, 1.0],
                         "detected": [True, False], "delay_s": [1.0, np.nan],
                         "duration_s": [40.0, 40.0], "onset_s": [18.0, 18.0]})
    assert R.case_scores(rows).loc[("internal", 1.0), "a"] == pytest.approx((1.0 + 22.0) / 2)


def test_report_end_to_end_on_three_methods(tmp_path, monkeypatch):
    monkeypatch.setenv("LEAKBENCH_CACHE", str(tmp_path / "cache"))
    assert R.main(["--methods", "arx", "never", "random", "--trials", "2", "--hours", "0.05",
                   "--kinds", "internal", "--ladder", "0.25", "0.5", "1", "2", "4",
                   "--out", str(tmp_path), "--robustness", str(tmp_path / "none.csv"),
                   "calibration_trials=16", "scenario.duration_s=26.0"]) == 0
    t = pd.read_csv(tmp_path / "ranking.csv")
    assert set(t["method"]) == {"arx", "never", "random"}
    assert t.set_index("method")["rule"].to_dict() == {"arx": "ma", "never": "own", "random": "own"}
    assert t["mean_rank"].is_monotonic_increasing
    assert "mdl_lpm_external_1" not in t and np.isnan(t.set_index("method").loc["never", "mdl_lpm_internal"])
    assert t["fa_ci_hi"].gt(0).all()
    md = (tmp_path / "ranking.md").read_text()
    assert "| rank | method | rule | MDL internal | delay internal | FA/h verified |" in md
    assert "Friedman" in md and "worst-condition" not in md
    assert (tmp_path / "critical_difference.png").stat().st_size > 5_000


def test_robustness_columns_read_the_worst_condition_and_the_held_out_input(tmp_path):
    rows = [("a", "default", "false_alarm_rate", 0.05), ("a", "load=mass", "false_alarm_rate", 0.2),
            ("a", "default", "nonleak_alarm_rate", 0.5),
            ("a", R.HELD_OUT, "detection_rate", 0.7), ("a", R.HELD_OUT, "false_alarm_rate", 0.1),
            ("b", "default", "false_alarm_rate", 0.0), ("b", "default", "nonleak_alarm_rate", 0.0)]
    path = tmp_path / "ROBUSTNESS.csv"
    pd.DataFrame(rows, columns=["method", "conditions", "metric", "value"]).to_csv(path, index=False)
    cols = R.robustness_columns(path).set_index("method")
    assert cols.loc["a", "worst_condition"] == "load=mass"
    assert cols.loc["a", "worst_condition_fa_rate"] == 0.2
    assert cols.loc["a", "held_out_detection_rate"] == 0.7 and cols.loc["a", "held_out_fa_rate"] == 0.1
    assert np.isnan(cols.loc["b", "held_out_detection_rate"])  # b was not run on the held-out input
    assert cols.loc["a", "nonleak_alarm_rate"] == 0.5 and cols.loc["b", "nonleak_alarm_rate"] == 0.0
    # a table written before the non-leak faults replaced the confounders: its name is read
    old = pd.DataFrame(rows, columns=["method", "conditions", "metric", "value"])
    old["metric"] = old["metric"].replace("nonleak_alarm_rate", "confounder_alarm_rate")
    old.to_csv(path, index=False)
    assert R.robustness_columns(path).set_index("method").loc["a", "nonleak_alarm_rate"] == 0.5
