"""The Hydra task function: one job = one validated `Job`, dispatched on `task`.

The registry's resolvers are registered when this module is imported, before Hydra composes:
in the launching process and in every job process a launcher starts (joblib, submitit), which
imports this module to unpickle the task function.
"""
from __future__ import annotations

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from benchmark.compose import CONF_DIR
from benchmark.config import validate
from benchmark.registry import register_resolvers
from benchmark.tasks import export, identify, monitor
from benchmark.tasks.evaluate import run_evaluate
from datasets.errors import ConfigError

__all__ = ["RUNNERS", "hydra_entry"]

register_resolvers()

# task name -> runner(job); evaluate also takes Hydra's choices and the job's Hydra config
RUNNERS = {"export": export.run_export, "identify": identify.run_identify,
           "monitor": monitor.run_monitor}


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
def hydra_entry(cfg: DictConfig):
    choices = OmegaConf.to_container(HydraConfig.get().runtime.choices)
    try:
        job = validate(cfg, choices)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    if job.task == "evaluate":  # a failure is the job's (a multirun reports it and goes on)
        return run_evaluate(job, choices, HydraConfig.get())
    try:  # a configuration error found while running (a recording, a detector file) exits 2
        return RUNNERS[job.task](job)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
