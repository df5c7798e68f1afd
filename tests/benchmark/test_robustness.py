"""The robustness table (benchmark/reports/robustness.py) on synthetic rows, and its sweep commands."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from benchmark import registry
from benchmark.reports import robustness as R
from benchmark.compose import compose_job
from benchmark.sweep_grid import sweep_axes, sweeper_config


def _rows():
    recs = []
    for cond, det_rate, fa in (("default", 1.0, 0), ("control=position", 0.5, 1)):
        for i in range(4):
            for kind in ("external_1", "internal"):
                detected = i < 4 * det_rate
                recs.append(dict(method="m", conditions=cond, fault_kind=kind, seed=0, role=2, index=i,
                                 detected=detected, false_alarm=None,
                                 isolated_kind=kind if detected else ""))
            for kind in ("sensor_bias", "supply_drop"):
                recs.append(dict(method="m", conditions=cond, fault_kind=kind, seed=0, role=2, index=i,
                                 detected=True, false_alarm=None,
                                 isolated_kind="external_1" if kind == "sensor_bias" else ""))
            recs.append(dict(method="m", conditions=cond, fault_kind="none", seed=0, role=5, index=i,
                             detected=None, false_alarm=i < fa, isolated_kind=""))
    return pd.DataFrame(recs)


def test_table_rates_deltas_and_intervals():
    t = R.table(_rows()).set_index(["conditions", "metric"])
    d = t.loc[("default", "detection_rate")]
    assert d["value"] == 1.0 and d["n"] == 8 and (d["lo"], d["hi"]) == (1.0, 1.0)
    assert np.isnan(d["delta"])
    c = t.loc[("control=position", "detection_rate")]
    assert c["value"] == 0.5 and c["delta"] == -0.5 and c["delta_lo"] <= -0.5 <= c["delta_hi"]
    assert c["lo"] < 0.5 < c["hi"]
    assert t.loc[("control=position", "false_alarm_rate")]["value"] == 0.25
    assert t.loc[("default", "isolation_accuracy")]["value"] == 1.0
    # confounders never count as detections; a leak isolated on one is a false isolation
    assert t.loc[("default", "confounder_alarm_rate")]["value"] == 1.0
    assert t.loc[("default", "false_isolation_rate")]["value"] == 0.5
    assert t.loc[("default", "false_isolation_rate")]["n"] == 8


def test_collect_counts_shared_healthy_trials_once_and_writes(tmp_path):
    rows = _rows()
    for j, kind in enumerate(("external_1", "internal")):
        d = tmp_path / "sweep" / f"job{j}"
        d.mkdir(parents=True)
        part = rows[(rows.fault_kind == kind) | (rows.fault_kind == "none")]
        part.to_csv(d / "trials.csv", index=False)
    got = R.collect(tmp_path / "sweep")
    assert (got.fault_kind == "none").sum() == 8  # 4 per condition, not 8
    t = R.write(tmp_path / "sweep", tmp_path / "out", command="cmd")
    md = (tmp_path / "out" / "ROBUSTNESS.md").read_text()
    assert "## detection_rate" in md and "control=position" in md and "`cmd`" in md
    assert len(pd.read_csv(tmp_path / "out" / "ROBUSTNESS.csv")) == len(t)


def test_a_job_on_another_input_signal_is_its_own_condition(tmp_path):
    """Trials label load, loop and drift only; a job whose summary names a signal other than
    the sine (the held-out input) is collected under `signal=<kind>`, not under `default`."""
    import json

    rows = _rows()
    rows = rows[rows.conditions == "default"]
    for name, kind in (("sine", "sine"), ("chirp", "chirp")):
        d = tmp_path / "sweep" / name
        d.mkdir(parents=True)
        rows.to_csv(d / "trials.csv", index=False)
        (d / "summary.json").write_text(json.dumps({"config": {"signal": {"kind": kind}}}))
    got = R.collect(tmp_path / "sweep")
    assert sorted(set(got.conditions)) == ["default", "signal=chirp"]
    assert (got.conditions == "signal=chirp").sum() == (got.conditions == "default").sum()


def _axes():
    return sweep_axes(sweeper_config("robustness"), {}, "robustness")


def test_sweep_crosses_every_method_with_each_case_under_each_condition():
    methods, cases, conditions = _axes()
    assert [m for (m,) in methods] == [f"method={name}" for name in registry.methods()]
    # the three leaks with no confounder, then each confounder with fault=none
    assert [c for c in cases if "confounder=none" in c] == [
        ["fault=external_1", "confounder=none"], ["fault=external_2", "confounder=none"],
        ["fault=internal", "confounder=none"]]
    assert ["fault=none", "confounder=sensor_bias"] in cases and ["fault=none", "confounder=supply_drop"] in cases
    # one condition at a time: the default (no change), then one axis each, as the table names them
    labels = ["default"] + [",".join(c) for c in conditions[1:]]
    assert conditions[0] == [] and labels == list(R.CONDITIONS)


def test_robustness_calibrates_under_the_default_conditions():
    job, _ = compose_job(["sweep=robustness", "load=spring", "method=ekf", "fault=internal",
                          "confounder=none"])
    assert job.scenario.conditions.label == "load=spring"
    assert job.healthy.conditions.label == "load=spring"       # healthy evaluation trials: the condition's
    assert job.calibration.conditions.label == "default"       # calibration: the nominal conditions


def test_heatmaps_one_per_metric_every_cell_written_and_a_100_dpi_png(tmp_path):
    from PIL import Image

    from benchmark.figures import pyplot

    rows = pd.concat([_rows(), _rows().assign(method="n")], ignore_index=True)
    t = R.table(rows)
    fig = R.heatmap_figure(t)
    try:
        images = [a for a in fig.axes if a.images]
        assert [a.get_title() for a in images] == [m.replace("_", " ") for m in R.METRICS]
        for a in images:
            assert a.images[0].get_array().shape == (2, 2)  # methods x conditions
            assert len(a.texts) == 4
            assert [tk.get_text() for tk in a.get_xticklabels()] == ["default", "control=position"]
        # the change from default is written where its interval excludes 0
        assert sum("(-0.50)" in tx.get_text() for tx in images[0].texts) == 2  # both methods
    finally:
        pyplot().close(fig)
    path = R.write_heatmaps(t, tmp_path / R.FIGURE)
    with Image.open(path) as im:
        assert im.size[0] >= 800
    assert f"]({R.FIGURE})" in R.markdown(t, "cmd")
