"""benchmark.rows: a job's aggregates."""
import warnings

import numpy as np
import pandas as pd

from benchmark.rows import summarize


def _rows(change):
    n = len(change)
    return pd.DataFrame({
        "fault_kind": ["external_1"] * n + ["none"], "status": ["ok"] * (n + 1),
        "detected": [True] * n + [False], "false_alarm": [False] * n + [False],
        "early_alarm": [False] * (n + 1), "isolated_kind": ["external_1"] * n + [None],
        "detection_delay_s": [0.6] * n + [np.nan],
        "change_p1_pa": list(change) + [np.nan], "change_p2_pa": [1.0] * n + [np.nan]})


def test_a_change_cut_away_in_every_trial_is_none_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = summarize(_rows([np.nan, np.nan]), 30 / 3600)
    assert out["mean_change_p1_pa"] is None and out["mean_change_p2_pa"] == 1.0


def test_the_mean_change_skips_the_trials_whose_window_was_cut():
    assert summarize(_rows([2.0, np.nan, 4.0]), 30 / 3600)["mean_change_p1_pa"] == 3.0
