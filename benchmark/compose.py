"""Compose configs with Hydra's compose API, as `python -m benchmark` would, and validate them.

The registry's resolvers (`benchmark.registry.register_resolvers`) are registered before any
composition, so the named sweeps' `${leakbench.methods:...}` and `${leakbench.cases:...}`
resolve.
"""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, OmegaConf, open_dict

from benchmark.config import Job, validate
from benchmark.registry import register_resolvers

__all__ = ["CONF_DIR", "compose_config", "compose_job", "composer", "job_config"]

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


@contextmanager
def composer():
    """A function `overrides -> DictConfig` (with its `hydra` node) for the duration of the
    block: Hydra is initialised once for many compositions."""
    register_resolvers()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        yield lambda overrides: hydra_compose("config", overrides=list(overrides),
                                              return_hydra_config=True)


def compose_config(overrides=()) -> DictConfig:
    """The composed config of `python -m benchmark <overrides>`, with its `hydra` node."""
    with composer() as compose:
        return compose(overrides)


def job_config(cfg: DictConfig) -> tuple[DictConfig, dict]:
    """(the config without its `hydra` node, Hydra's runtime choices) of a composed config."""
    choices = OmegaConf.to_container(cfg.hydra.runtime.choices)
    c = cfg.copy()
    with open_dict(c):
        c.pop("hydra", None)
    return c, choices


def compose_job(overrides=()) -> tuple[Job, dict]:
    """(Job, choices) for `python -m benchmark <overrides>`, validated as the command line does."""
    cfg, choices = job_config(compose_config(overrides))
    return validate(cfg, choices), choices
