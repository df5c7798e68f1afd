"""The detection curve (benchmark/reports/curve.py): its grid is sweep=curve's, and its tables."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_rgba

from benchmark import registry
from benchmark.reports import curve as C
from benchmark.sweep_grid import sweep_jobs

KINDS = ("external_1", "external_2", "internal")
# nominal mean flow per unit coefficient on the default scenario (L/min per m^3/(s Pa)), from
# Table 2's low levels (results/paper_table2.csv): the mean |dp| across each leak's path
LPM_PER_COEF = {"external_1": 0.597 / 1.589e-12, "external_2": 0.628 / 1.676e-12,
                "internal": 1.74 / 8.854e-12}


def _jobs():
    return [dict(o.split("=", 1) for o in j) for j in sweep_jobs("curve")]


@pytest.mark.parametrize("kind", KINDS)
def test_grid_has_eight_sizes_per_kind_between_0p01_and_2_lpm(kind):
    coefs = sorted({float(j["fault.coefficient"]) for j in _jobs() if j["fault"] == kind})
    flows = np.array(coefs) * LPM_PER_COEF[kind]
    inside = flows[(flows >= 0.0095) & (flows <= 2.1)]
    assert len(inside) >= 8
    assert inside.min() < 0.012 and inside.max() > 1.8  # "about 0.01 to 2 L/min"


def test_orifice_and_ramp_curves_are_the_leak_estimators_only_and_every_curve_is_labelled():
    labels = {}
    for j in sweep_jobs("curve"):
        labels.setdefault(C.condition_label(j), set()).add(dict(o.split("=", 1) for o in j)["method"])
    assert set(labels) == {"variability=paper", "variability=rig", "law=orifice", "profile=ramp"}
    estimators = {m for m, e in registry.methods().items() if e.estimates_leak}
    assert estimators and labels["law=orifice"] == labels["profile=ramp"] == estimators
    assert labels["variability=paper"] == labels["variability=rig"] == set(registry.methods())


SMOKE = ["trials=1", "calibration_trials=8", "scenario.duration_s=32.0"]
# a supervised method trains on a handful of trials for two epochs: the rows are checked, not
# the network (its own tests train it)
SMOKE_TRAINING = ["method.training.trials=8", "method.training.validation_trials=4", "method.epochs=2"]


def test_in_process_rows_label_rule_and_condition_and_read_back_from_a_sweep_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("LEAKBENCH_CACHE", str(tmp_path / "cache"))
    big = [j for j in C.jobs(SMOKE) if "fault=internal" in j and "fault.coefficient=1.02e-11" in j]
    picked = [j for j in big if "variability=paper" in j and "fault.profile=step" in j
              and ("method=ekf" in j or "method=mlp" in j)][:5]
    picked += [j for j in big if "fault.profile=ramp" in j]
    picked = [j + SMOKE_TRAINING if "method=mlp" in j else j for j in picked]
    assert {o for j in picked for o in j if o.startswith("decision=")} >= {"decision=ma", "decision=cusum"}
    rows, lags = C.run_jobs(picked)
    # each leak estimator's estimate behind the ramp (ekf_aug's k_i_hat, mh_ekf's theta_internal):
    # one lag per faulty trial of its ramp job, finite
    estimators = {m for m, e in registry.methods().items() if e.estimates_leak}
    assert sorted(lags["method"]) == sorted(estimators) and np.isfinite(lags["lag_s"]).all()
    assert set(rows["condition"]) == {"variability=paper", "profile=ramp"}
    rows = rows[rows.condition == "variability=paper"]
    picked = picked[:-1]
    assert set(rows["condition"]) == {"variability=paper"}
    assert set(rows.loc[rows.method == "mlp", "rule"]) == {"own"}
    assert {"ma", "cusum"} <= set(rows.loc[rows.method == "ekf", "rule"])
    # the same rows written as a sweep's job directories read back the same
    for k, j in enumerate(picked):
        d = tmp_path / "sweep" / f"job{k}"
        (d / ".hydra").mkdir(parents=True)
        (d / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in j))
        sub = rows.iloc[2 * k:2 * k + 2].drop(columns=["rule", "condition"])
        sub.to_csv(d / "trials.csv", index=False)
    back = C.from_sweep(tmp_path / "sweep")
    assert list(back["rule"]) == list(rows["rule"]) and list(back["condition"]) == list(rows["condition"])
    fa = C.fa_table(rows)
    # 1 false alarm per hour over the monitored 10-32 s of a smoke trial, as a per-trial chance
    assert np.allclose(fa["target_per_trial"], -np.expm1(-22.0 / 3600.0))
    assert (fa["n_healthy"] == 1).all()
    table = C.curve_table(rows, 5.0)
    assert set(table["rule"]) == set(rows.loc[rows.fault_kind != "none", "rule"])


def _synthetic_curve(n_methods=10):
    """A curve table: n_methods methods with rule ma and two with their own score, 4 sizes per
    kind, P(detect) rising with the size."""
    recs = []
    pairs = [(f"m{i}", "ma") for i in range(n_methods)] + [("s0", "own"), ("s1", "own")]
    for m, r in pairs:
        for kind in KINDS:
            for j, lpm in enumerate((0.01, 0.05, 0.2, 1.0)):
                p = min(1.0, j / 3 + 0.01 * len(m))
                recs.append({"condition": "variability=paper", "method": m, "rule": r,
                             "kind": kind, "coefficient_m3pspa": lpm * 1e-12, "n": 10,
                             "mean_leak_lpm": lpm, "p_detect_within": p, "p_lo": p * 0.8,
                             "p_hi": min(1.0, p * 1.2), "median_delay_s": 5.0 / (j + 1),
                             "delay_lo": 4.0 / (j + 1), "delay_hi": 6.0 / (j + 1)})
    return pd.DataFrame(recs)


def test_curve_figure_has_a_panel_per_kind_at_most_8_distinct_series_and_legends_outside():
    from benchmark.figures import pyplot

    curve = _synthetic_curve()
    rows = C.curve_rows(curve)
    assert [(r, len(m)) for r, m in rows] == [("ma", 8), ("ma", 2), ("own", 2)]
    fig = C.curve_figure(curve, "variability=paper")
    try:
        fig.canvas.draw()
        axes = fig.axes
        assert len(axes) == 6 * len(rows)
        assert [a.get_title() for a in axes[:6]] == list(KINDS) * 2
        boxes = [a.get_window_extent() for a in axes]
        for a in axes:
            lines = [ln for ln in a.get_lines() if len(ln.get_xdata()) > 1]
            assert 1 <= len(lines) <= C.MAX_SERIES
            colours = {tuple(np.round(to_rgba(ln.get_color()), 4)) for ln in lines}
            assert len(colours) == len(lines)  # distinct colours within a panel
        legends = [a.get_legend() for a in axes if a.get_legend() is not None]
        assert len(legends) == len(rows)
        for leg in legends:
            box = leg.get_window_extent()
            assert not any(box.overlaps(b) for b in boxes)  # outside every panel's data
    finally:
        pyplot().close(fig)


def test_write_figures_writes_both_variability_curves_at_100_dpi(tmp_path):
    from PIL import Image

    curve = _synthetic_curve(3)
    rig = curve.assign(condition="variability=rig")
    C.write_figures(pd.concat([curve, rig]), tmp_path / "detection_curve")
    for name in ("paper", "rig"):
        with Image.open(tmp_path / f"detection_curve_{name}.png") as im:
            assert im.size[0] >= 1700  # 17 in at 100 dpi
