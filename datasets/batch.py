"""The data types that cross package boundaries: `Measurements` and `TrialBatch`.

Arrays are `(n_trials, n_samples)`. Measured signals are stored as float32-representable values
(sensor resolution is far coarser than float32's), so a batch loaded from the cache is
bit-identical to a freshly simulated one; truth signals are float64.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

MEASURED = ("u_v", "x_m", "p1_pa", "p2_pa")
# measured channels of an added sensor, absent (None) unless the scenario asks for the sensor
# (`sensors=supply_pressure`); no detector needs them, so a batch without them is complete
OPTIONAL_MEASURED = ("ps_pa",)
TRUTH = ("x_true_m", "v_true_mps", "p1_true_pa", "p2_true_pa", "xsp_true_m",
         "q_el1_m3ps", "q_el2_m3ps", "q_i_m3ps")


@dataclass(frozen=True)
class Measurements:
    """All a detector may see: time (s), sample period (s), input (V), position (m), pressures (Pa).

    No truth, labels, seeds or onsets. `u_v, x_m, p1_pa, p2_pa` are `(k, n)` float arrays;
    `ps_pa` (k, n) is the measured supply pressure (Pa) where a supply-pressure transducer was
    added (`sensors=supply_pressure`, or a recording's `ps_pa` column), else None.
    """

    t_s: np.ndarray
    dt_s: float
    u_v: np.ndarray
    x_m: np.ndarray
    p1_pa: np.ndarray
    p2_pa: np.ndarray
    ps_pa: np.ndarray | None = None

    @property
    def n_trials(self) -> int:
        return self.u_v.shape[0]

    @property
    def n_samples(self) -> int:
        return self.u_v.shape[1]

    def select(self, idx) -> "Measurements":
        idx = np.atleast_1d(np.asarray(idx))
        return Measurements(self.t_s, self.dt_s, self.u_v[idx], self.x_m[idx],
                            self.p1_pa[idx], self.p2_pa[idx], _rows(self.ps_pa, idx))

    @staticmethod
    def concat(parts) -> "Measurements":
        parts = list(parts)
        first = parts[0]
        cat = lambda name: np.concatenate([getattr(p, name) for p in parts], axis=0)  # noqa: E731
        return Measurements(first.t_s, first.dt_s, cat("u_v"), cat("x_m"), cat("p1_pa"), cat("p2_pa"),
                            _cat_optional(parts, "ps_pa"))


def _rows(a, idx):
    """a[idx], or None for an absent channel."""
    return None if a is None else a[idx]


def _cat_optional(parts, name):
    """The parts' channel `name` stacked, None when every part lacks it; a channel some parts
    have and others lack is a ValueError (the trials were measured with different sensors)."""
    have = [getattr(p, name) is not None for p in parts]
    if not any(have):
        return None
    if not all(have):
        raise ValueError(f"{name}: some batches have this channel and some do not")
    return np.concatenate([getattr(p, name) for p in parts], axis=0)


@dataclass
class TrialBatch:
    """A batch of labelled trials.

    t_s (n,) sample times (s); u_v, x_m, p1_pa, p2_pa (k, n) measured signals; label (k, n) int8
    codes (0 healthy or before onset, 1 external_1, 2 external_2, 3 internal, 4-7 the non-leak
    faults, `datasets.faults.CODES`); trials: one row per trial (seed, role, index, fault, drawn
    plant deviations, mean_leak_lpm, end_stop_s); truth: the true states and leak flows (`TRUTH`
    names) when they were asked for, else None; ps_pa (k, n): the measured supply pressure (Pa)
    where the scenario added that sensor, else None.
    """

    t_s: np.ndarray
    u_v: np.ndarray
    x_m: np.ndarray
    p1_pa: np.ndarray
    p2_pa: np.ndarray
    label: np.ndarray
    trials: pd.DataFrame
    truth: dict | None = field(default=None)
    ps_pa: np.ndarray | None = field(default=None)

    @property
    def dt_s(self) -> float:
        return float(self.t_s[1] - self.t_s[0])

    @property
    def n_trials(self) -> int:
        return self.u_v.shape[0]

    @property
    def n_samples(self) -> int:
        return self.u_v.shape[1]

    def measurements(self) -> Measurements:
        return Measurements(self.t_s, self.dt_s, self.u_v, self.x_m, self.p1_pa, self.p2_pa, self.ps_pa)

    def select(self, idx) -> "TrialBatch":
        idx = np.atleast_1d(np.asarray(idx))
        truth = None if self.truth is None else {k: v[idx] for k, v in self.truth.items()}
        return TrialBatch(self.t_s, self.u_v[idx], self.x_m[idx], self.p1_pa[idx], self.p2_pa[idx],
                          self.label[idx], self.trials.iloc[idx].reset_index(drop=True), truth,
                          _rows(self.ps_pa, idx))

    @staticmethod
    def concat(parts) -> "TrialBatch":
        parts = list(parts)
        cat = lambda name: np.concatenate([getattr(p, name) for p in parts], axis=0)  # noqa: E731
        truth = None
        if all(p.truth is not None for p in parts):
            truth = {k: np.concatenate([p.truth[k] for p in parts]) for k in parts[0].truth}
        return TrialBatch(parts[0].t_s, cat("u_v"), cat("x_m"), cat("p1_pa"), cat("p2_pa"),
                          cat("label"), pd.concat([p.trials for p in parts], ignore_index=True), truth,
                          _cat_optional(parts, "ps_pa"))
