"""What one evaluation produced, and running a detector so that its failure is a row.

Shared by `task=evaluate` on simulated trials (`benchmark.tasks.evaluate`) and on the user's
recordings (`benchmark.tasks.recorded`).
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from datasets.batch import TrialBatch
from methods.base import Detections

__all__ = ["Evaluation", "error_detections", "timed_run"]


@dataclass
class Evaluation:
    """What one evaluation produced: the rows of trials.csv, the summary, and for figures the
    evaluated batch and the detections."""

    rows: pd.DataFrame
    summary: dict
    batch: TrialBatch
    detections: object
    state_path: Path


def error_detections(k: int, n: int) -> Detections:
    """The detections of k trials of n samples on which the method failed: every trial
    `error`, no alarm, NaN statistics."""
    return Detections(residual=np.full((k, n, 2), np.nan), statistic=np.full((k, n, 2), np.nan),
                      alarm=np.zeros((k, n), bool), isolated=np.full((k, n), -1, np.int8),
                      fault_size_indicator=np.full(k, np.nan),
                      status=np.array(["error"] * k, dtype=object), score=np.full(k, np.nan))


def timed_run(detector, data):
    """(Detections, run_s): run the detector and time it (s); a method that raises marks every
    trial `error` (never a crash)."""
    t0 = time.perf_counter()
    try:
        det = detector.run(data)
    except Exception as e:  # noqa: BLE001 - a failing method is a result, not a crash
        print(f"warning: {detector.name}.run failed: {type(e).__name__}: {e}", file=sys.stderr)
        det = error_detections(data.n_trials, data.n_samples)
    return det, time.perf_counter() - t0
