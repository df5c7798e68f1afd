"""Named sweeps (conf/sweep/): their grids, their validation, and short runs of them.

The smoke runs use the `ci` sweep's settings (32 s trials, 8 calibration trials) with one fault
case and one trial, over every method that exists in conf/method/ when the test runs, and a
private trial cache. The launcher tests run two jobs on joblib and one on submitit_local.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from omegaconf import OmegaConf

from benchmark.cli import validate

ROOT = Path(__file__).resolve().parents[2]
CONF = ROOT / "conf"
SWEEPS = sorted(p.stem for p in (CONF / "sweep").glob("*.yaml"))
METHODS = sorted(p.stem for p in (CONF / "method").glob("*.yaml"))
KINDS = ("external_1", "external_2", "internal")


def params(name):
    """The swept keys of a named sweep: the basic sweeper's `params`, or the list sweeper's
    crossed `grid_params` and zipped `list_params` together."""
    sw = OmegaConf.to_container(OmegaConf.load(CONF / "sweep" / f"{name}.yaml").hydra.sweeper)
    return sw.get("params") or {**sw.get("grid_params", {}), **sw.get("list_params", {})}


def values(name, key):
    return [v.strip() for v in str(params(name)[key]).split(",")]


def run(args, cwd, cache, timeout=600):
    env = dict(os.environ, LEAKBENCH_CACHE=str(cache), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "benchmark", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_the_named_sweeps_exist():
    assert {"paper", "levels", "rig", "ci"} <= set(SWEEPS)


def residual_methods():
    """The methods whose class takes a `decision` rule (the residual methods)."""
    import inspect

    from hydra.utils import get_class

    out = []
    for m in METHODS:
        cls = get_class(OmegaConf.load(CONF / "method" / f"{m}.yaml")["_target_"])
        if "decision" in inspect.signature(cls.__init__).parameters:
            out.append(m)
    return out


@pytest.mark.parametrize("name", SWEEPS)
def test_sweep_lists_every_method_of_conf_method(name):
    # a new conf/method/<name>.yaml must be added to every named sweep; a sweep over the
    # sequential rules only lists every residual method (the others take no rule)
    rules_only = "decision" in params(name) and "ma" not in values(name, "decision")
    expected = residual_methods() if rules_only else METHODS
    got = sorted(set(values(name, "method")))
    assert got == expected, f"conf/sweep/{name}.yaml lists {got}, expected {expected}"


@pytest.mark.parametrize("name", SWEEPS)
def test_sweep_is_a_global_multirun_into_its_own_dir(name):
    text = (CONF / "sweep" / f"{name}.yaml").read_text()
    assert text.startswith("# @package _global_")
    cfg = OmegaConf.load(CONF / "sweep" / f"{name}.yaml")
    assert cfg.hydra.mode == "MULTIRUN"
    assert cfg.hydra.sweep.dir == f"multirun/{name}"
    # no job number in the job directory: it stays the same when the grid grows
    assert "hydra.job.num" not in OmegaConf.to_container(cfg)["hydra"]["sweep"]["subdir"]


@pytest.mark.parametrize("name", SWEEPS)
def test_every_value_of_every_sweep_validates(name):
    validate([f"sweep={name}"])  # composes and validates each value of each axis


def compose(overrides):
    from hydra import compose as hcompose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        return hcompose("config", overrides=overrides, return_hydra_config=True)


def test_paper_grid():
    assert sorted(values("paper", "fault")) == sorted(KINDS)
    assert sorted(values("paper", "fault.level")) == ["high", "low"]
    cfg = compose(["sweep=paper", "method=ekf", "fault=internal", "fault.level=high"])
    assert cfg.trials == 20  # the sweep's value wins over the root config's
    assert cfg.hydra.sweep.dir == "multirun/paper"


def test_rig_is_the_paper_grid_under_rig_variability():
    for key in ("method", "fault", "fault.level"):
        assert values("rig", key) == values("paper", key)
    assert values("rig", "variability") == ["rig"]
    assert compose(["sweep=rig"]).trials == compose(["sweep=paper"]).trials


def test_levels_grid_spans_every_kind():
    coefficients = sorted(float(v) for v in values("levels", "fault.coefficient"))
    assert sorted(values("levels", "fault")) == sorted(KINDS)
    for kind in KINDS:
        low = OmegaConf.load(CONF / "fault" / f"{kind}.yaml").levels.low
        inside = [c for c in coefficients if 0.1 * low <= c <= 3.0 * low]
        assert len(inside) >= 6, (kind, inside)


def test_ci_sweep_is_short():
    cfg = compose(["sweep=ci"])
    assert cfg.trials == 2 and cfg.calibration_trials <= 10
    assert cfg.scenario.duration_s <= 32


# --------------------------------------------------------------------------------------------
# Runs
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """sweep=ci over every method in conf/method/ (read now), one fault case, one trial."""
    base = tmp_path_factory.mktemp("smoke")
    cache = base / "cache"
    sweep_dir = base / "ci"
    args = ["sweep=ci", f"method={','.join(METHODS)}", "fault=internal", "trials=1",
            f"hydra.sweep.dir={sweep_dir}"]
    first = run(args, base, cache)
    again = run(args, base, cache)
    return sweep_dir, first, again


def test_smoke_sweep_over_every_method(smoke):
    sweep_dir, r, _ = smoke
    assert r.returncode == 0, r.stderr[-3000:]
    board = pd.read_csv(sweep_dir / "leaderboard.csv")
    assert sorted(board["method"]) == METHODS
    assert (board["status"] != "error").all(), board[["method", "status"]]
    jobs = pd.read_csv(sweep_dir / "leaderboard_jobs.csv")
    assert len(jobs) == len(METHODS)
    for name in jobs["job"]:
        assert (sweep_dir / name / "summary.json").exists()
        assert (sweep_dir / name / "trials.csv").exists()
    # the leaderboard's Markdown is printed at the end
    assert "### Methods" in r.stdout and r.stdout.rstrip().endswith((sweep_dir / "leaderboard.md").read_text().rstrip())


def test_rerun_into_the_same_dir_skips_every_job(smoke):
    sweep_dir, first, again = smoke
    assert again.returncode == 0, again.stderr[-3000:]
    skipped = [ln for ln in again.stderr.splitlines() if ln.startswith("skip:")]
    assert len(skipped) == len(METHODS), again.stderr[-3000:]
    assert "calibrating" not in again.stderr
    # same job directories as the first run (deterministic subdir), no new ones
    dirs = sorted(p.name for p in sweep_dir.iterdir() if p.is_dir())
    assert len(dirs) == len(METHODS)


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
