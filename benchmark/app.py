"""The Hydra task function: one job = one validated `Job`, dispatched on `task`."""
from __future__ import annotations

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
    if job.task == "export":
        from benchmark.tasks.export import run_export

        return run_export(job)
    if job.task == "monitor":  # issue 11
        from benchmark.tasks.monitor import run_monitor

        try:
            return run_monitor(job)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)
    if job.task == "identify":  # issue 11
        from benchmark.tasks.identify import run_identify

        try:
            return run_identify(job)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)
    from benchmark.tasks.evaluate import run_evaluate

    return run_evaluate(job, choices, HydraConfig.get())
