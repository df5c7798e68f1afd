"""The Hydra task function: one job = one validated `Job`, dispatched on `task`.

The registry's resolvers (and the run directories' `leakbench.dirname`) are registered when
this module is imported, before Hydra composes: in the launching process and in every job
process a launcher starts (joblib, submitit), which imports this module to unpickle the task
function.

A configuration error met while a job runs (a recording, a detector file, a parameter a method
checks only when it fits) is the user's, not the job's: a single run prints one line
`error: KEY=VALUE: why`, removes what Hydra wrote for the job (its `.hydra/`, its log and the
job directory and parents it created, when empty) and exits with status 2. In a multirun it
fails that job, which the sweep reports.
"""
from __future__ import annotations

import importlib
import shutil
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from benchmark.compose import CONF_DIR
from benchmark.config import validate
from benchmark.progress import compile_notices
from benchmark.registry import register_resolvers
from benchmark.setup_checks import end_stop_warning
from datasets.errors import ConfigError

__all__ = ["hydra_entry", "remove_job_dir", "runner"]

register_resolvers()  # with the run directories' leakbench.dirname


def runner(task: str):
    """`benchmark.tasks.<task>.run_<task>`, imported when the job runs: each task imports only
    what it uses (identify scipy.optimize, structure faultdiagnosistoolbox), so a job pays for
    its own task alone. evaluate's runner also takes Hydra's choices and the job's Hydra config."""
    return getattr(importlib.import_module(f"benchmark.tasks.{task}"), f"run_{task}")


def remove_job_dir(hc, stop_at: Path | None = None) -> None:
    """Remove what Hydra wrote for a job that did not run: its output subdirectory (`.hydra/`),
    its log file, then the job directory and each parent up to `stop_at` (default: the working
    directory) while they are empty. Nothing else the directory holds is touched."""
    out_dir = Path(hc.runtime.output_dir)
    if hc.output_subdir:
        shutil.rmtree(out_dir / str(hc.output_subdir), ignore_errors=True)
    (out_dir / f"{hc.job.name}.log").unlink(missing_ok=True)
    stop = (stop_at or Path.cwd()).resolve()
    d = out_dir.resolve()
    while d != stop and stop in d.parents:
        try:
            d.rmdir()  # only when empty
        except OSError:
            break
        d = d.parent


def _warn(lines) -> None:
    for w in lines:
        if w:
            print(f"warning: {w}", file=sys.stderr, flush=True)


def _end_stops(hc) -> str | None:
    """The end-stop warning of the job's trials.csv (healthy trials that touched a stop)."""
    path = Path(hc.runtime.output_dir) / "trials.csv"
    if not path.is_file():
        return None
    import pandas as pd

    try:
        return end_stop_warning(pd.read_csv(path, usecols=["fault_kind", "end_stop_s"]))
    except (OSError, ValueError):
        return None


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
def hydra_entry(cfg: DictConfig):
    hc = HydraConfig.get()
    choices = OmegaConf.to_container(hc.runtime.choices)
    try:
        job = validate(cfg, choices)
        _warn(job.warnings)
        if job.plant_label:  # plant_file=PATH: the rows and summary name that plant
            choices["plant"] = job.plant_label
        with compile_notices(job.progress):  # a kernel numba's cache lacks says so
            if job.task == "evaluate":  # another failure is the job's (a multirun reports it and goes on)
                result = runner("evaluate")(job, choices, hc)
                _warn([_end_stops(hc)])
                return result
            return runner(job.task)(job)
    except ConfigError as e:
        if hc.mode == RunMode.MULTIRUN:
            raise  # the sweep's callback reports the job as failed
        remove_job_dir(hc)
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
