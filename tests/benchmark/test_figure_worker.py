"""The forked figure worker (benchmark/figure_worker.py): the same PNG bytes as drawing in the
job's own process, a failed figure reported in one line, and a worker that is never given
figures ends with nothing written."""
from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pytest

from benchmark import figures as F
from benchmark.figure_worker import FigureError, FigureWorker
from datasets.batch import TrialBatch
from methods.base import Detections

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the worker forks")

N = 2000  # 20 s at 100 Hz
DECISION = {"warmup_s": 4.0, "reference_s": [4.0, 10.0]}
METRICS = {"hold_s": 0.5}


def _batch():
    """Three trials: external_1 (index 3), internal (index 4), healthy (index 5); the worker
    draws the first faulty and the first healthy one, as paper_style does."""
    t = np.arange(N) * 0.01
    rng = np.random.default_rng(1)
    p = 6.9e6 + 1e6 * np.sin(np.pi * t)
    k = 3
    noise = lambda: 2e4 * rng.standard_normal((k, N))  # noqa: E731
    kinds = ["external_1", "internal", "none"]
    trials = pd.DataFrame({"fault_kind": kinds, "index": [3, 4, 5], "onset_s": [12.0, 12.0, np.nan],
                           "mean_leak_lpm": [0.42, 0.3, 0.0],
                           "coefficient_m3pspa": [1.6e-12, 1.2e-12, 0.0]})
    batch = TrialBatch(t, np.zeros((k, N)), np.zeros((k, N)), p + noise(), p[::-1] + noise(),
                       np.zeros((k, N), np.int8), trials)
    stat = np.full((k, N, 2), 4e4)
    stat[:2, t >= 13.0, 0] = 9e4
    alarm = np.zeros((k, N), bool)
    alarm[:2, t >= 13.0] = True
    det = Detections(residual=rng.standard_normal((k, N, 2)) * 2e4, statistic=stat, alarm=alarm,
                     isolated=np.where(alarm, 1, -1).astype(np.int8),
                     fault_size_indicator=np.zeros(k), status=np.array(["ok"] * k),
                     threshold=np.array([6e4, 6e4]))
    rows = trials.assign(method="ekf", decision="ma")
    return batch, det, rows


def test_the_worker_writes_the_same_pngs_as_the_jobs_own_process(tmp_path):
    batch, det, rows = _batch()
    own = F.paper_style(batch, det, tmp_path / "own", DECISION, METRICS, rows=rows)
    with FigureWorker() as worker:
        forked = worker.draw(batch, det, tmp_path / "forked", DECISION, METRICS, rows=rows)
    assert [p.name for p in forked] == [p.name for p in own] == ["trial_external_1_3.png",
                                                                  "trial_none_5.png"]
    for a, b in zip(own, forked):
        assert a.read_bytes() == b.read_bytes()


def test_a_disabled_worker_draws_in_the_jobs_process(tmp_path):
    batch, det, rows = _batch()
    with FigureWorker(enabled=False) as worker:
        paths = worker.draw(batch, det, tmp_path, DECISION, METRICS, rows=rows)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)


def test_a_failed_figure_is_one_line_naming_its_error(tmp_path):
    batch, det, rows = _batch()
    blocked = tmp_path / "figures"
    blocked.write_text("a file where the directory should be")
    with FigureWorker() as worker, pytest.raises(FigureError) as err:
        worker.draw(batch, det, blocked, DECISION, METRICS, rows=rows)
    assert "\n" not in str(err.value) and "figures" in str(err.value)


def test_a_worker_given_no_figures_ends_without_writing(tmp_path):
    before = set(tmp_path.iterdir())
    worker = FigureWorker()
    pid = worker._child.pid
    worker.close()
    with pytest.raises(ChildProcessError):  # reaped by close: no process left behind
        os.waitpid(pid, 0)
    assert set(tmp_path.iterdir()) == before
