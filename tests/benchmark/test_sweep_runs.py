"""Runs of the named sweeps: the smoke run is `sweep=ci` itself (32 s trials, 8 calibration
trials, two fault cases, over the methods it derives from the registry), with a private trial
cache: the sweep CI reports; then the same command again, which skips every job. The launcher
tests run two jobs on joblib and one on submitit_local, with one fault case and one trial.
(A file of its own, apart from the grids' checks in test_sweeps.py: the suite's workers take a
file each, and these runs are the suite's longest.)"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from benchmark import registry

METHODS = sorted(registry.methods())


def run(args, cwd, cache, timeout=600):
    env = dict(os.environ, LEAKBENCH_CACHE=str(cache), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "benchmark", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


# where the smoke sweep writes: CI (.ci/run) names a fresh directory and shows its leaderboard
# after the suite, so the sweep CI reports is the one the suite checked (run once, not twice)
CI_SWEEP_DIR = "LEAKBENCH_CI_SWEEP_DIR"


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """`python -m benchmark sweep=ci` as CI runs it (every method the registry lists, its two
    fault cases), then the same command again; into $LEAKBENCH_CI_SWEEP_DIR if set (it must
    not exist yet: the first run has to run every job), else a temporary directory."""
    base = tmp_path_factory.mktemp("smoke")
    cache = base / "cache"
    sweep_dir = Path(os.environ.get(CI_SWEEP_DIR) or base / "ci").resolve()
    assert not sweep_dir.exists(), f"{CI_SWEEP_DIR}={sweep_dir} exists already"
    args = ["sweep=ci", f"hydra.sweep.dir={sweep_dir}"]
    first = run(args, base, cache)
    again = run(args, base, cache)
    return sweep_dir, first, again


def test_smoke_sweep_over_every_registered_method(smoke):
    sweep_dir, r, _ = smoke
    assert r.returncode == 0, r.stderr[-3000:]
    board = pd.read_csv(sweep_dir / "leaderboard.csv")
    assert sorted(board["method"]) == METHODS
    assert (board["status"] != "error").all(), board[["method", "status"]]
    jobs = pd.read_csv(sweep_dir / "leaderboard_jobs.csv")
    assert len(jobs) == 2 * len(METHODS)  # conf/sweep/ci.yaml: two fault cases per method
    for name in jobs["job"]:
        assert (sweep_dir / name / "summary.json").exists()
        assert (sweep_dir / name / "trials.csv").exists()
    # the leaderboard's Markdown is printed at the end
    assert "### Methods" in r.stdout and r.stdout.rstrip().endswith((sweep_dir / "leaderboard.md").read_text().rstrip())


def test_rerun_into_the_same_dir_skips_every_job(smoke):
    sweep_dir, first, again = smoke
    assert again.returncode == 0, again.stderr[-3000:]
    skipped = [ln for ln in again.stderr.splitlines() if ln.startswith("skip:")]
    assert len(skipped) == 2 * len(METHODS), again.stderr[-3000:]
    assert "calibrating" not in again.stderr
    # same job directories as the first run (deterministic subdir), no new ones
    dirs = sorted(p.name for p in sweep_dir.iterdir() if p.is_dir())
    assert len(dirs) == 2 * len(METHODS)


def test_joblib_launcher_runs_two_jobs(tmp_path):
    sweep_dir = tmp_path / "jl"
    r = run(["sweep=ci", "method=ekf", "fault=external_1,internal", "trials=1",
             "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep_dir}"],
            tmp_path, tmp_path / "cache")
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Joblib" in r.stdout + r.stderr
    jobs = pd.read_csv(sweep_dir / "leaderboard_jobs.csv")
    assert len(jobs) == 2 and (jobs["status"] == "ok").all(), jobs


def test_submitit_local_launcher_runs_a_job(tmp_path):
    sweep_dir = tmp_path / "sl"
    r = run(["sweep=ci", "method=ekf", "fault=internal", "trials=1",
             "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10",
             f"hydra.sweep.dir={sweep_dir}"], tmp_path, tmp_path / "cache")
    assert r.returncode == 0, r.stderr[-3000:]
    jobs = pd.read_csv(sweep_dir / "leaderboard_jobs.csv")
    assert len(jobs) == 1 and (jobs["status"] == "ok").all(), jobs
    assert (sweep_dir / jobs["job"][0] / "summary.json").exists()
