"""The `random` reference baseline: alarms blind to the data, at the target rate.

Each trial gets counted alarm runs as a Poisson process of rate ``decision.target_fa_per_h``
over its monitored time, [max(warmup_s, reference end), end): their number is
Poisson(rate * T_h), their starts uniform over the monitored samples, each run lasting exactly
`held_samples(hold_s)` samples (so each is confirmed once, as the metrics count alarms), and
each run isolates one of the three leak kinds drawn uniformly. Its false alarms per hour are
therefore the target in expectation, and its detection rate is what a blind alarm at that rate
scores: a method that does no better than `random` has found nothing.

The draws are a function of ``seed`` and of each trial's own measurements (their bytes hashed),
never of the other trials of the batch: the same trial gives the same alarms in any batch.
"""
from __future__ import annotations

import hashlib

import numpy as np

from datasets.batch import Measurements
from datasets.plant import PlantParams
from methods.base import BaseDetector, Detections
from methods.decision import NO_DECISION, ScoreThreshold, held_samples, sample_period

__all__ = ["RandomAlarmDetector"]

LEAK_CODES = (1, 2, 3)  # external_1, external_2, internal


class RandomAlarmDetector(BaseDetector):
    """Alarms at the target rate at random times; ``seed`` (int) seeds the draws together with
    each trial's data; ``decision``: the decision group's calibration keys (warm-up, reference
    window, target rate, hold)."""

    supervised = False
    score_rule = ScoreThreshold

    def __init__(self, name="random", seed=0, decision=None):
        self.name = name
        self.seed = seed
        self.decision = ScoreThreshold() if decision is None else decision

    def fit(self, calibration: Measurements, plant: PlantParams, training=None, validation=None):
        self.plant_ = plant
        self.n_calibration_ok_ = int(calibration.n_trials)
        return self

    def _trial_rng(self, data: Measurements, i: int) -> np.random.Generator:
        h = hashlib.sha256()
        for a in (data.u_v, data.x_m, data.p1_pa, data.p2_pa):
            h.update(np.ascontiguousarray(a[i]).tobytes())
        entropy = int.from_bytes(h.digest()[:8], "little")
        return np.random.default_rng(np.random.SeedSequence([int(self.seed), entropy]))

    def run(self, data: Measurements) -> Detections:
        rule = self.decision
        t = np.asarray(data.t_s, dtype=np.float64)
        k, n = data.n_trials, data.n_samples
        dt = sample_period(t)
        first = int(np.searchsorted(t, rule.t_monitor_s - 1e-9 * dt))
        m = held_samples(rule.hold_s, dt)
        alarm = np.zeros((k, n), bool)
        isolated = np.full((k, n), NO_DECISION, np.int8)
        n_mon = max(n - first, 0)
        hours = n_mon * dt / 3600.0
        for i in range(k):
            rng = self._trial_rng(data, i)
            count = rng.poisson(float(rule.target_fa_per_h) * hours)
            if n_mon <= m or count == 0:
                continue
            starts = np.sort(rng.integers(first, n - m + 1, size=count))
            kinds = rng.choice(LEAK_CODES, size=count)
            for s, code in zip(starts, kinds):
                alarm[i, s:s + m] = True
                isolated[i, s:s + m] = code
        zeros = np.zeros((k, n, 2), dtype=np.float32)
        return Detections(residual=zeros, statistic=zeros.copy(), alarm=alarm, isolated=isolated,
                          fault_size_indicator=np.zeros(k),
                          status=np.array(["ok"] * k, dtype=object),
                          score=alarm.any(axis=1).astype(np.float64) * 2.0,
                          estimated_leak_lpm=np.full(k, np.nan))

    def state(self) -> dict:
        return {"n_calibration_ok": self.n_calibration_ok_}

    def _set_state(self, state: dict) -> None:
        self.n_calibration_ok_ = int(state["n_calibration_ok"])
