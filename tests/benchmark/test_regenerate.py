"""benchmark.reports.regenerate: the leaderboard head's sentences are read from the cells."""
from types import SimpleNamespace

import pandas as pd

from benchmark.reports.regenerate import calibration_note, saturation_note


def _board(rates):
    return SimpleNamespace(methods=pd.DataFrame(
        [{"method": m, "decision": r, "detection_rate": d} for m, r, d in rates]))


def test_the_paper_grid_sentence_names_the_methods_below_full_detection():
    text = saturation_note(_board([("ekf", "ma", 1.0), ("ekf_paper", "ma", 0.0),
                                   ("never", "none", 0.0)]))
    assert "below 1 for ekf_paper/ma 0;" in text and "never" not in text
    assert "every method detects every leak" in saturation_note(_board([("ekf", "ma", 1.0)]))


def test_the_calibration_note_counts_failed_and_hold_limited_cells(tmp_path):
    pd.DataFrame([
        {"method": "ekf", "decision": "ma", "variability": "paper", "fa_per_h": 0.5,
         "failed": False, "raw_alarm_fraction": 0.001},
        {"method": "linear_kf", "decision": "cusum", "variability": "rig", "fa_per_h": 0.7,
         "failed": False, "raw_alarm_fraction": 0.8},
        {"method": "arx", "decision": "chi2", "variability": "rig", "fa_per_h": 9.0,
         "failed": True, "raw_alarm_fraction": 0.0},
    ]).to_csv(tmp_path / "calibration.csv", index=False)
    text = calibration_note(tmp_path)
    assert "2 of 3 cells hold" in text and "arx/chi2 under rig (9/h)" in text
    assert text.rstrip().endswith("): linear_kf/cusum.")
