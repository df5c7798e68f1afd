"""The Hydra task function: one job = one validated `Job`, dispatched on `task`.

The registry's resolvers are registered when this module is imported, before Hydra composes:
in the launching process and in every job process a launcher starts (joblib, submitit), which
imports this module to unpickle the task function.
"""
from __future__ import annotations

import importlib
import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from benchmark.compose import CONF_DIR
from benchmark.config import validate
from benchmark.registry import register_resolvers
from datasets.errors import ConfigError

__all__ = ["hydra_entry", "runner"]

register_resolvers()


def runner(task: str):
    """`benchmark.tasks.<task>.run_<task>`, imported when the job runs: each task imports only
    what it uses (identify scipy.optimize, structure faultdiagnosistoolbox), so a job pays for
    its own task alone. evaluate's runner also takes Hydra's choices and the job's Hydra config."""
    return getattr(importlib.import_module(f"benchmark.tasks.{task}"), f"run_{task}")


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
def hydra_entry(cfg: DictConfig):
    choices = OmegaConf.to_container(HydraConfig.get().runtime.choices)
    try:
        job = validate(cfg, choices)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    if job.task == "evaluate":  # a failure is the job's (a multirun reports it and goes on)
        return runner("evaluate")(job, choices, HydraConfig.get())
    try:  # a configuration error found while running (a recording, a detector file) exits 2
        return runner(job.task)(job)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
