"""The Detector API shared by every method, and the base class of residual methods.

A detector is fitted on healthy calibration trials (and, if `supervised`, on labelled training
and validation trials) and then turns `Measurements` into `Detections`. Residual methods are a
residual generator plus a decision rule from `methods.decision`; they subclass
`ResidualDetector` and implement only `residuals`.
"""
from __future__ import annotations

import copy

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from datasets.batch import Measurements, TrialBatch
from datasets.plant import PlantParams

STATUS = ("ok", "diverged", "error")
CHUNK_TRIALS = 64  # trials per residual-generator call: bounds memory on long calibrations


@dataclass
class Detections:
    """What a detector says about a batch of k trials of n samples.

    residual (k, n, c)   the residual channels (Pa for pressure residuals)
    statistic (k, n, c)  the decision statistic per channel (e.g. moving average of |e|, Pa)
    alarm (k, n) bool    raw alarm (the metrics count an alarm once it holds `metrics.hold_s`)
    isolated (k, n) int8 -1 where no decision, else the isolated label code
    fault_size_indicator (k,)  the method's own measure of leak size (units in its docstring)
    status (k,)          'ok' | 'diverged' | 'error'
    score (k,)           one number per trial for AUROC (peak statistic over its threshold)
    estimates            name -> (k, n) arrays for figures (e.g. estimated pressures)
    estimated_leak_lpm (k,) estimated mean leak flow (L/min), NaN where the method gives none
    """

    residual: np.ndarray
    statistic: np.ndarray
    alarm: np.ndarray
    isolated: np.ndarray
    fault_size_indicator: np.ndarray
    status: np.ndarray
    score: np.ndarray | None = None
    estimates: dict = field(default_factory=dict)
    estimated_leak_lpm: np.ndarray | None = None
    threshold: np.ndarray | None = None  # (c,) per-channel alarm level on `statistic`, for figures


@runtime_checkable
class Detector(Protocol):
    name: str
    supervised: bool

    def fit(self, calibration: Measurements, plant: PlantParams,
            training: TrialBatch | None = None,
            validation: TrialBatch | None = None) -> "Detector": ...

    def run(self, data: Measurements) -> Detections: ...

    def state(self) -> dict: ...

    @classmethod
    def from_state(cls, params: dict, state: dict) -> "Detector": ...


class BaseDetector:
    """scikit-learn conventions: constructor keywords stored unchanged, `get_params`, `fit` -> self."""

    name = "base"
    supervised = False

    def get_params(self) -> dict:
        import inspect

        sig = inspect.signature(type(self).__init__)
        return {p: getattr(self, p) for p in sig.parameters if p != "self"}

    def state(self) -> dict:
        """Fitted state: a flat dict of numpy arrays and scalars (no pickle)."""
        raise NotImplementedError

    def _set_state(self, state: dict) -> None:
        raise NotImplementedError

    @classmethod
    def from_state(cls, params: dict, state: dict):
        det = cls(**params)
        det._set_state(state)
        return det


class ResidualDetector(BaseDetector):
    """A residual generator plus a decision rule (`decision`, a `methods.decision` rule).

    Subclasses implement `residuals(data) -> (residual (k, n, c), estimates dict, status (k,))`
    and may implement `_fit_generator(calibration)` to learn the generator itself. `fit`
    calibrates the rule's thresholds on the residuals of healthy calibration trials only.
    """

    def __init__(self, decision):
        self.decision = decision

    def _fit_generator(self, calibration: Measurements) -> None:
        """Learn what the residual generator needs from healthy data (nothing by default)."""

    def residuals(self, data: Measurements):
        raise NotImplementedError

    def _residuals_chunked(self, data: Measurements):
        parts = [self.residuals(data.select(np.arange(i, min(i + CHUNK_TRIALS, data.n_trials))))
                 for i in range(0, data.n_trials, CHUNK_TRIALS)]
        residual = np.concatenate([p[0] for p in parts], axis=0)
        estimates = {k: np.concatenate([p[1][k] for p in parts]) for k in parts[0][1]}
        status = np.concatenate([p[2] for p in parts])
        return residual, estimates, status

    def _generator_state(self) -> dict:
        """What `_fit_generator` learned, as arrays and scalars (nothing by default)."""
        return {}

    def _set_generator_state(self, state: dict) -> None:
        pass

    def state(self) -> dict:
        out = {f"plant.{k}": v for k, v in self.plant_.to_dict().items()}
        out.update({f"decision.{k}": v for k, v in self.decision_.state().items()})
        out.update({f"generator.{k}": v for k, v in self._generator_state().items()})
        out["n_calibration_ok"] = self.n_calibration_ok_
        return out

    def _set_state(self, state: dict) -> None:
        def part(prefix):
            return {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}

        plant = {k: (str(v) if k == "name" else float(v)) for k, v in part("plant.").items()}
        self.plant_ = PlantParams.from_mapping(plant)
        rule = self.decision
        self.decision_ = type(rule).from_state(rule.get_params(), part("decision."))
        self._set_generator_state(part("generator."))
        self.n_calibration_ok_ = int(state["n_calibration_ok"])

    def fit(self, calibration: Measurements, plant: PlantParams, training=None, validation=None):
        self.plant_ = plant
        self._fit_generator(calibration)
        residual, _, status = self._residuals_chunked(calibration)
        ok = status == "ok"
        if not ok.any():
            raise RuntimeError(f"{self.name}: every calibration trial diverged; cannot calibrate")
        self.decision_ = copy.deepcopy(self.decision).fit(residual[ok].astype(np.float32), calibration.t_s)
        self.n_calibration_ok_ = int(ok.sum())
        return self

    def run(self, data: Measurements) -> Detections:
        residual, estimates, status = self._residuals_chunked(data)
        out = self.decision_.apply(residual, data.t_s)
        bad = status != "ok"
        out.alarm[bad] = False
        out.isolated[bad] = -1
        return Detections(residual=residual, statistic=out.statistic, alarm=out.alarm,
                          isolated=out.isolated, fault_size_indicator=out.fault_size_indicator,
                          status=status, score=out.score, estimates=estimates,
                          estimated_leak_lpm=np.full(data.n_trials, np.nan),
                          threshold=out.threshold)
