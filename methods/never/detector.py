"""The `never` reference baseline: it never alarms and never isolates.

It anchors a table from below: its detection rate is 0 and its false alarms per hour are 0, so
a method is only worth its place where it beats both `never` and `random` (which alarms at the
target rate). Its residual and statistic are zeros (2 channels, so every table column exists),
its score and size indicator are 0 and its leak estimate NaN.
"""
from __future__ import annotations

import numpy as np

from datasets.batch import Measurements
from datasets.plant import PlantParams
from methods.base import BaseDetector, Detections
from methods.decision import NO_DECISION, ScoreThreshold

__all__ = ["NeverDetector"]


class NeverDetector(BaseDetector):
    """Never alarms. ``decision``: the decision group's calibration keys (unused but kept, so
    the baseline is monitored over the same window as every method)."""

    supervised = False
    score_rule = ScoreThreshold

    def __init__(self, name="never", decision=None):
        self.name = name
        self.decision = ScoreThreshold() if decision is None else decision

    def fit(self, calibration: Measurements, plant: PlantParams, training=None, validation=None):
        self.plant_ = plant
        self.n_calibration_ok_ = int(calibration.n_trials)
        return self

    def run(self, data: Measurements) -> Detections:
        k, n = data.n_trials, data.n_samples
        zeros = np.zeros((k, n, 2), dtype=np.float32)
        return Detections(residual=zeros, statistic=zeros.copy(), alarm=np.zeros((k, n), bool),
                          isolated=np.full((k, n), NO_DECISION, np.int8),
                          fault_size_indicator=np.zeros(k),
                          status=np.array(["ok"] * k, dtype=object), score=np.zeros(k),
                          estimated_leak_lpm=np.full(k, np.nan))

    def state(self) -> dict:
        return {"n_calibration_ok": self.n_calibration_ok_}

    def _set_state(self, state: dict) -> None:
        self.n_calibration_ok_ = int(state["n_calibration_ok"])
