"""Trial figures (benchmark/figures.py): the title names method, rule, fault and size in L/min;
alarms are the counted runs of benchmark.metrics, marked on the channel above its level only;
a statistic's unit follows the rule; measured and estimated are both drawn; 100 dpi; and
importing the module does not import matplotlib."""
from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from benchmark import figures as F
from methods.base import Detections

DT = 0.01
N = 2000  # 20 s at 100 Hz
DECISION = {"warmup_s": 4.0, "reference_s": [4.0, 10.0]}
METRICS = {"hold_s": 0.5}


def _trial(onset=12.0, kind="external_1"):
    """One synthetic trial: chamber 1's moving average rises past its level from 13 s, chamber
    2's stays below; a raw alarm blip of 0.2 s at 11 s (shorter than the hold: not counted)."""
    t = np.arange(N) * DT
    rng = np.random.default_rng(0)
    p = 6.9e6 + 1e6 * np.sin(np.pi * t)
    batch = SimpleNamespace(t_s=t, p1_pa=(p + 2e4 * rng.standard_normal(N))[None, :],
                            p2_pa=(p[::-1] + 2e4 * rng.standard_normal(N))[None, :],
                            trials=pd.DataFrame({"fault_kind": [kind], "index": [3],
                                                 "onset_s": [onset], "mean_leak_lpm": [0.42],
                                                 "coefficient_m3pspa": [1.6e-12]}))
    stat = np.full((1, N, 2), 4e4)
    stat[0, t >= 13.0, 0] = 9e4
    alarm = (t >= 13.0)[None, :].copy()
    alarm[0, (t >= 11.0) & (t < 11.2)] = True
    det = Detections(residual=rng.standard_normal((1, N, 2)) * 2e4, statistic=stat, alarm=alarm,
                     isolated=np.where(alarm, 1, -1).astype(np.int8),
                     fault_size_indicator=np.zeros(1), status=np.array(["ok"], object),
                     estimates={"p1_hat_pa": p[None, :], "p2_hat_pa": p[::-1][None, :]},
                     threshold=np.array([2e4, 2e4]))
    row = {"method": "ekf", "decision": "ma", "fault_kind": kind, "index": 3,
           "onset_s": onset, "mean_leak_lpm": 0.42, "coefficient_m3pspa": 1.6e-12,
           "status": "ok", "detection_delay_s": 1.5, "isolated_kind": kind, "early_alarm": False}
    return t, batch, det, row


def _shaded(ax):
    """The counted-run shading of a panel (the fill_between collections labelled so)."""
    return [c for c in ax.collections if c.get_label() == "counted alarm run"]


def test_counted_run_mask_keeps_runs_that_held_and_drops_short_blips():
    t, _, det, _ = _trial()
    mask = F.counted_run_mask(det.alarm[0], t, METRICS["hold_s"], 10.0)
    assert mask[t >= 13.0].all() and not mask[t < 13.0].any()  # the 0.2 s blip at 11 s is not


def test_trial_title_names_method_rule_fault_size_in_lpm_and_outcome():
    _, _, _, row = _trial()
    title = F.trial_title(row, "ekf", "ma")
    assert title.startswith("ekf / ma: external_1 leak of 0.42 L/min") and "trial 3" in title
    assert "detected at 13.50 s (delay 1.50 s), isolated external_1" in title
    healthy = F.trial_title({"fault_kind": "none", "index": 0, "status": "ok", "false_alarm": 0},
                            "ekf_aug", "none")
    assert healthy == "ekf_aug: healthy trial, trial 0: no false alarm"
    # a non-leak fault's alarm is not a detection
    bias = dict(row, fault_kind="bias_p2", mean_leak_lpm=float("nan"), coefficient_m3pspa=float("nan"),
                fault_size=2e5, fault_size_unit="Pa")
    title = F.trial_title(bias, "arx", "ma")
    assert "bias_p2 of 2e+05 Pa from" in title and "alarm at 13.50 s (delay 1.50 s)" in title and "detected" not in title
    assert "no alarm" in F.trial_title(dict(bias, detection_delay_s=float("nan")), "arx", "ma")


@pytest.mark.parametrize("rule,method,unit", [("ma", "ekf", "kPa"), ("cusum", "arx", "-"),
                                              ("glr", "ekf", "-"), ("chi2", "linear_kf", "-"),
                                              ("none", "ekf_aug", "-"), ("none", "mlp", "-")])
def test_a_statistic_is_drawn_in_its_own_unit(rule, method, unit):
    view = F.statistic_view(rule, method, 5 if rule in ("cusum", "glr", "chi2") else 4)
    assert view.unit == unit  # a dimensionless statistic is never labelled in Pa
    assert view.scale == (1e-3 if unit == "kPa" else 1.0)


def test_only_the_channel_above_its_level_is_marked_and_nothing_before_the_onset(tmp_path):
    plt = F.pyplot()
    t, batch, det, row = _trial()
    fig = F.trial_figure(plt, t, batch, det, 0, row, "ekf", "ma", DECISION, METRICS)
    try:
        axes = fig.axes
        stat1, stat2 = axes[4], axes[5]  # the two chambers' moving averages
        assert stat1.get_ylabel() == stat2.get_ylabel() == "moving average of |e| (kPa)"
        marked = _shaded(stat1)
        assert marked and not _shaded(stat2)
        xs = np.concatenate([p.vertices[:, 0] for c in marked for p in c.get_paths()])
        assert xs.min() >= 12.9  # no mark before the counted run (the blip at 11 s is not one)
        top = axes[0]
        labels = [ln.get_label() for ln in top.get_lines()]
        assert "measured" in labels and "estimated" in labels
        assert any(txt.get_text() == "onset 12 s" for txt in top.texts)
        assert fig.get_suptitle().startswith("ekf / ma: external_1 leak of 0.42 L/min")
        # legends sit above the panels, outside the data
        fig.canvas.draw()
        for ax in axes:
            leg = ax.get_legend()
            if leg is not None:
                assert leg.get_window_extent().y0 >= ax.get_window_extent().y1 - 1
    finally:
        plt.close(fig)


def test_paper_style_writes_100_dpi_pngs_with_legible_fonts(tmp_path):
    from PIL import Image

    t, batch, det, row = _trial()
    paths = F.paper_style(batch, det, tmp_path, DECISION, METRICS, rows=pd.DataFrame([row]))
    assert [p.name for p in paths] == ["trial_external_1_3.png"]
    with Image.open(paths[0]) as im:
        assert im.size[0] >= 1100  # 11.5 in at 100 dpi
    assert F.STYLE["font.size"] >= 9 and F.STYLE["legend.fontsize"] >= 8 and F.DPI >= 100


def test_importing_the_figures_module_does_not_import_matplotlib():
    r = subprocess.run([sys.executable, "-c", "import sys, benchmark.figures; "
                        "print('matplotlib' in sys.modules)"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stderr


def test_a_long_title_breaks_after_the_trial_description():
    from benchmark.figures import TITLE_CHARS, wrapped_title

    title = ("observer / cusum: external_1 leak of 0.597 L/min (k = 1.59e-12 m³/(s·Pa)) from "
             "18 s, trial 0: detected at 18.53 s (delay 0.53 s), isolated external_1")
    first, second = wrapped_title(title).split("\n")
    assert first.endswith("trial 0:") and second.startswith("detected at 18.53 s")
    assert len(first) <= TITLE_CHARS and wrapped_title("ekf: healthy trial") == "ekf: healthy trial"
