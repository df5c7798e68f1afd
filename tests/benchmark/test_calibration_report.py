"""benchmark.reports.calibration: Holm's step-down and the table's verdicts."""
import numpy as np
import pandas as pd

from benchmark.reports.calibration import HOLD_LIMITED, holm, markdown


def test_holm_rejects_in_step_down_order_only():
    p = np.array([0.001, 0.04, 0.012, 0.5])
    # alpha / 4 = 0.0125: 0.001 and 0.012 rejected; then 0.04 > 0.05 / 2 stops
    np.testing.assert_array_equal(holm(p), [True, False, True, False])


def _row(method, rule, raw, failed=False):
    return {"method": method, "decision": rule, "variability": "paper", "target_fa_per_h": 1.0,
            "false_alarms": 12, "alarmed_trials": 3, "runs_per_alarmed_trial": 4.0,
            "monitored_h": 8.1, "fa_per_h": 1.48, "ci_lo": 0.3, "ci_hi": 4.3,
            "poisson_lo": 0.8, "poisson_hi": 2.6, "p_above_target": 0.2, "failed": failed,
            "above_interval": False, "raw_alarm_fraction": raw,
            "calibration_method": "gev", "calibration_trials": 500}


def test_a_rule_whose_raw_alarm_is_mostly_on_is_named_hold_limited():
    df = pd.DataFrame([_row("linear_kf", "cusum", 0.8), _row("ekf", "ma", 0.001, failed=True)])
    text = markdown(df)
    assert f"raw alarm on over {HOLD_LIMITED:.0%}" in text
    assert "): linear_kf/cusum." in text
    lines = {ln.split(" | ")[0] + ln.split(" | ")[1]: ln for ln in text.splitlines()
             if ln.startswith("| linear_kf") or ln.startswith("| ekf")}
    assert lines["| linear_kfcusum"].endswith("holds, hold-limited |")
    assert lines["| ekfma"].endswith("**failed** |")
    assert "12 (3)" in lines["| ekfma"] and "80.0%" in lines["| linear_kfcusum"]
