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
            for kind in ("bias_p1", "supply_drop"):
                recs.append(dict(method="m", conditions=cond, fault_kind=kind, seed=0, role=2, index=i,
                                 detected=True, false_alarm=None,
                                 isolated_kind="external_1" if kind == "bias_p1" else ""))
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
    # non-leak faults never count as detections; a leak isolated on one is a false isolation
    assert t.loc[("default", "nonleak_alarm_rate")]["value"] == 1.0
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


def _sweep(path, rows):
    path.mkdir(parents=True)
    rows.to_csv(path / "trials.csv", index=False)
    return path.parent


def test_an_update_of_one_method_gives_the_tables_of_a_sweep_of_both(tmp_path, monkeypatch):
    # the figures are drawn from the same tables (tested above): not drawn here, three times
    for name in ("write_confusion_figure", "write_method_confusion_figures", "write_heatmaps"):
        monkeypatch.setattr(R, name, lambda *a, **k: [])
    a, b = _rows().assign(method="a"), _rows().assign(method="b")
    b_new = b.assign(detected=b["detected"].where(b["fault_kind"] != "internal", False))
    R.write(_sweep(tmp_path / "both" / "j", pd.concat([a, b_new])), tmp_path / "full", command="c")
    R.write(_sweep(tmp_path / "old" / "j", pd.concat([a, b])), tmp_path / "upd", command="c")
    R.write(_sweep(tmp_path / "b" / "j", b_new), tmp_path / "upd", command="u", update=True)
    for name in ("ROBUSTNESS.csv", R.CONFUSION):
        assert (tmp_path / "upd" / name).read_bytes() == (tmp_path / "full" / name).read_bytes(), name
    # the page: the same tables, the full command kept as the regenerating one, the update named
    upd, full = ((tmp_path / d / "ROBUSTNESS.md").read_text().split("Each cell:", 1) for d in ("upd", "full"))
    assert upd[1] == full[1]
    assert "Regenerate with `c`. Updated at this commit by `u`" in upd[0]


def test_an_update_without_a_table_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        R.main(["--update", "--table-only", "--out-dir", str(tmp_path / "none")])
    assert e.value.code == 2 and not (tmp_path / "none").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--update" in err[0] and "ROBUSTNESS.csv" in err[0]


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
    # the three leaks, the four non-leak faults, then the simultaneous leaks
    assert cases == [[f"fault={k}"] for k in ("external_1", "external_2", "internal", "bias_p1",
                                               "bias_p2", "bias_x", "supply_drop",
                                               "external_1_internal")]
    # one condition at a time: the default (no change), then one axis each, as the table names them
    labels = ["default"] + [",".join(c) for c in conditions[1:]]
    assert conditions[0] == [] and labels == list(R.CONDITIONS)


def test_robustness_calibrates_under_the_default_conditions():
    job, _ = compose_job(["sweep=robustness", "load=spring", "method=ekf", "fault=internal"])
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


def test_every_case_of_the_sweep_composes_with_its_faults():
    """The non-leak cases hold one non-leak fault whose onset range is the leaks'; the
    simultaneous case holds external_1 and an internal leak with one onset range."""
    from benchmark.sweep_grid import sweep_jobs

    jobs = sweep_jobs("robustness")
    assert len(jobs) == len(registry.methods()) * 8 * len(R.CONDITIONS)
    got = {}
    for case in _axes()[1]:
        job, _ = compose_job(["sweep=robustness", "method=arx"] + case)
        got[case[0]] = job.scenario
    for kind in ("bias_p1", "bias_p2", "bias_x", "supply_drop"):
        sc = got[f"fault={kind}"]
        assert sc.leaks == () and [f.kind for f in sc.nonleak_faults] == [kind]
        assert sc.nonleak_faults[0].onset_s == got["fault=external_1"].leaks[0].onset_s == (14.3, 21.7)
    both = got["fault=external_1_internal"].leaks
    assert [lk.kind for lk in both] == ["external_1", "internal"]
    assert both[0].onset_s == both[1].onset_s == (14.3, 21.7)
    assert both[0].coefficient_m3pspa == got["fault=external_1"].leaks[0].coefficient_m3pspa
    assert both[1].coefficient_m3pspa == 8.854e-12  # Table 2's low internal


def _job(tmp_path, name, rows, config):
    import json

    d = tmp_path / "sweep" / name
    d.mkdir(parents=True)
    rows.to_csv(d / "trials.csv", index=False)
    (d / "summary.json").write_text(json.dumps({"config": config}))


def test_the_simultaneous_case_is_scored_on_its_own_and_counted_in_the_confusion(tmp_path):
    rows = _rows()
    rows = rows[rows.conditions == "default"]
    single = rows[rows.fault_kind.isin(["external_1", "none"])]
    _job(tmp_path, "single", single, {"fault": {"kind": "external_1"}})
    # the simultaneous job: 5 trials labelled external_1, 4 detected (2 isolated external_1,
    # 1 internal, 1 external_2: wrong, neither leak is in chamber 2's path), plus the shared
    # healthy trials
    both = single[single.fault_kind == "none"]
    leaks = pd.DataFrame([dict(method="m", conditions="default", fault_kind="external_1", seed=0,
                               role=2, index=i, detected=i < 4, false_alarm=None,
                               isolated_kind=["external_1", "external_1", "internal", "external_2", ""][i])
                          for i in range(5)])
    _job(tmp_path, "both", pd.concat([leaks, both]),
         {"fault": {"kind": "external_1", "with_internal": 8.854e-12}})
    got = R.collect(tmp_path / "sweep")
    assert (got.case == R.SIMULTANEOUS).sum() == 5 and (got.fault_kind == "none").sum() == 4
    t = R.table(got).set_index(["conditions", "metric"])
    assert t.loc[("default", "detection_rate")]["n"] == 4  # the single leak's trials only
    assert t.loc[("default", "detection_rate")]["value"] == 1.0
    assert t.loc[("default", "simultaneous_detection_rate")]["value"] == 0.8
    # either leak present is a correct isolation; external_2 is not
    assert t.loc[("default", "simultaneous_isolation_accuracy")]["value"] == 0.75
    c = R.confusion_table(got).set_index(["true_kind", "isolated_kind"])["count"]
    assert c[(R.SIMULTANEOUS, "external_1")] == 2 and c[(R.SIMULTANEOUS, "internal")] == 1
    assert c[(R.SIMULTANEOUS, "none")] == 1 and c[(R.SIMULTANEOUS, "external_2")] == 1
    assert c[("external_1", "external_1")] == 4  # the single-leak row holds no simultaneous trial


def test_confusion_table_counts_each_method_and_condition_over_its_trials(tmp_path):
    c = R.confusion_table(_rows())
    assert set(c.groupby(["method", "conditions"]).size()) == {64}  # no simultaneous case here
    d = c[c.conditions == "control=position"].set_index(["true_kind", "isolated_kind"])["count"]
    # 4 trials per kind: 2 of each leak detected and isolated; bias_p1 taken for external_1;
    # supply_drop alarmed without an isolated kind (column none); 1 of 4 healthy trials alarmed
    # without an isolated kind (none)
    assert d[("external_1", "external_1")] == 2 and d[("external_1", "none")] == 2
    assert d[("internal", "internal")] == 2 and d[("bias_p1", "external_1")] == 4
    assert d[("supply_drop", "none")] == 4 and d[("none", "none")] == 4
    assert d.sum() == 20
    R.write_sweep_tables  # noqa: B018 - the writer the sweep's callback names exists
    for j, kind in enumerate(("external_1", "bias_p1")):
        part = _rows()[lambda r: (r.fault_kind == kind) | (r.fault_kind == "none")]
        _job(tmp_path, f"job{j}", part, {"fault": {"kind": kind}})
    R.write(tmp_path / "sweep", tmp_path / "out", command="cmd")
    written = pd.read_csv(tmp_path / "out" / R.CONFUSION)
    assert list(written.columns) == ["method", "conditions", "true_kind", "isolated_kind", "count"]
    assert written["count"].sum() == 2 * (4 + 4 + 4)  # per condition: 4 leak, 4 bias, 4 healthy
    assert (tmp_path / "out" / R.CONFUSION_FIGURE).stat().st_size > 5_000


def test_confusion_figure_one_panel_per_method_with_the_counts_of_rows_that_have_trials():
    from benchmark.figures import pyplot

    c = R.confusion_table(pd.concat([_rows(), _rows().assign(method="n")], ignore_index=True))
    fig = R.confusion_figure(c)
    try:
        panels = [a for a in fig.axes if a.images]
        assert [a.get_title() for a in panels] == ["m", "n"]
        a = panels[0]
        assert a.images[0].get_array().shape == (8, 8)
        # five kinds have trials (none, external_1, internal, bias_p1, supply_drop): 5 x 8 cells
        assert len(a.texts) == 40
        ext1 = [t.get_text() for t in a.texts if t.get_position()[1] == 1]
        assert ext1 == ["0", "4", "0", "0", "0", "0", "0", "0"]  # under default: all isolated
    finally:
        pyplot().close(fig)


def test_each_method_has_a_confusion_figure_with_its_conditions_as_panels(tmp_path):
    from benchmark.figures import pyplot

    c = R.confusion_table(pd.concat([_rows(), _rows().assign(method="n")], ignore_index=True))
    fig = R.method_confusion_figure(c, "m")
    try:
        panels = [a for a in fig.axes if a.images]
        want = [k for k in R.CONDITIONS if k in set(c["conditions"])]
        assert [a.get_title() for a in panels] == want and len(want) > 1
        assert all(a.images[0].get_array().shape == (8, 8) for a in panels)
    finally:
        pyplot().close(fig)
    stale = tmp_path / R.CONFUSION_DIR / "gone.png"
    stale.parent.mkdir()
    stale.write_bytes(b"x")
    paths = R.write_method_confusion_figures(c, tmp_path)
    assert sorted(p.name for p in paths) == ["m.png", "n.png"] and not stale.exists()
    assert all(p.stat().st_size > 5_000 for p in paths)


def test_false_alarms_per_hour_count_runs_over_monitored_hours_with_the_clustered_interval():
    from benchmark import metrics as M

    h = pd.DataFrame({"fault_kind": ["none"] * 4, "false_alarm": [0, 2, 0, 1],
                      "monitored_h": [30 / 3600] * 4})
    got = R.false_alarms_per_hour(pd.concat([h, pd.DataFrame({"fault_kind": ["internal"],
                                                              "false_alarm": [None],
                                                              "monitored_h": [30 / 3600]})]))
    hours = 4 * 30 / 3600
    assert got["n"] == 4 and got["value"] == pytest.approx(3 / hours)
    assert (got["lo"], got["hi"]) == pytest.approx(M.clustered_rate_interval(3, 5, hours))
    none = R.false_alarms_per_hour(h.assign(false_alarm=0))
    assert none["value"] == 0 and none["hi"] == pytest.approx(M.clustered_rate_interval(0, 0, hours)[1])
    assert np.isnan(R.false_alarms_per_hour(h.drop(columns="monitored_h"))["value"])
