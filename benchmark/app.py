"""The Hydra task function: one job = one validated `Job`, dispatched on `task`."""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from benchmark.config import build_job
from datasets.errors import ConfigError


CONF_DIR = str(Path(__file__).resolve().parent.parent / "conf")


@hydra.main(config_path=CONF_DIR, config_name="config", version_base=None)
def hydra_entry(cfg: DictConfig):
    try:
        choices = OmegaConf.to_container(HydraConfig.get().runtime.choices)
        job = build_job(cfg, choices)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    if job.task == "evaluate":
        from benchmark.tasks.evaluate import run_evaluate

        return run_evaluate(job, choices, HydraConfig.get())
    # export, and issue 11's identify and monitor: `benchmark.tasks.<task>.run_<task>(job)`; a
    # configuration error found while running (a recording, a detector file) exits 2 as well
    runner = getattr(importlib.import_module(f"benchmark.tasks.{job.task}"), f"run_{job.task}")
    try:
        return runner(job)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
