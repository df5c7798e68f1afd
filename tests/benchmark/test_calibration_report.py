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


def test_conditions_give_a_table_each_and_hold_limited_only_where_calibrated():
    """With a condition column, one table per variability and condition; a rule always on
    under a load is not named hold-limited (that is a property of its healthy statistic
    under the conditions it was calibrated in)."""
    rows = [dict(_row("ekf", "ma", 0.001), condition="default"),
            dict(_row("ekf", "ma", 1.0, failed=True), condition="load=spring")]
    text = markdown(pd.DataFrame(rows))
    assert "(method x rule x variability x condition)" in text
    assert "## variability=paper, default" in text and "## variability=paper, load=spring" in text
    assert "Hold-limited" not in text
    assert [ln for ln in text.splitlines() if ln.startswith("| ekf")][1].endswith("**failed** |")


def test_verify_under_a_condition_calibrates_under_the_default_ones(monkeypatch):
    """Each row names its condition; every detector is fitted on the default conditions'
    calibration trials (the same scenario under every condition), and verified on trials of
    its condition."""
    import benchmark.reports.calibration as C

    fitted, verified = [], []
    real_fit, real_sim = C.fitted_detector, C.simulate

    def fit(job, cache):
        fitted.append(job.calibration)
        return real_fit(job, cache)

    def sim(scenario, *a, **k):
        verified.append(scenario)
        return real_sim(scenario, *a, **k)

    monkeypatch.setattr(C, "fitted_detector", fit)
    monkeypatch.setattr(C, "simulate", sim)
    df = C.verify(("paper",), hours=0.02, pairs=[("random", "ma")],
                  extra=("calibration_trials=20",), conditions=["default", "load=spring"])
    assert list(df["condition"]) == ["default", "load=spring"]
    assert (df["monitored_h"] > 0).all()
    assert len(fitted) == 2 and fitted[0] == fitted[1]
    assert verified[0] == fitted[0] and verified[-1] != fitted[0]


def test_bad_methods_conditions_and_overrides_are_refused_before_any_work(tmp_path, capsys):
    from benchmark.reports.calibration import main

    out = tmp_path / "out"
    for argv, named in ((["--methods", "nope"], "--methods=nope"),
                        (["--conditions", "load=nope"], "--conditions=load=nope"),
                        (["--methods", "ekf", "--override", "method.window_s=-1"],
                         "method.window_s=-1"),
                        (["--update"], "--update: needs --methods"),
                        (["--update", "--methods", "ekf"], "no table to update")):
        assert main([*argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and named in err[0]
    assert not out.exists()


def test_an_update_replaces_its_methods_cells_in_place_and_redoes_holm_over_the_table():
    from benchmark.reports.calibration import replace_rows

    def cell(method, variability, p, rate):
        return {"method": method, "decision": "ma", "variability": variability,
                "target_fa_per_h": 1.0, "p_above_target": p, "fa_per_h": rate, "failed": False}

    previous = pd.DataFrame([cell("a", "paper", 0.02, 2.0), cell("b", "paper", 0.5, 1.0),
                             cell("a", "rig", 0.9, 0.5), cell("b", "rig", 0.04, 1.8)])
    previous["failed"] = holm(previous["p_above_target"].to_numpy())
    assert not previous["failed"].any()  # 0.02 > 0.05 / 4: nothing rejected in a family of four
    new = pd.DataFrame([cell("b", "rig", 0.001, 3.0), cell("b", "paper", 0.6, 0.9),
                        cell("b", "other", 0.7, 0.8)])
    out = replace_rows(previous, new)
    assert list(zip(out["method"], out["variability"])) == [
        ("a", "paper"), ("b", "paper"), ("a", "rig"), ("b", "rig"), ("b", "other")]
    assert out["fa_per_h"].tolist() == [2.0, 0.9, 0.5, 3.0, 0.8]
    # the family is the whole table: 0.001 <= 0.05 / 5 rejects, then 0.02 > 0.05 / 4 stops
    assert out["failed"].tolist() == [False, False, False, True, False]
