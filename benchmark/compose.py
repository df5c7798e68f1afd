"""Compose configs with Hydra's compose API, as `python -m benchmark` would, and validate them.

The registry's resolvers (`benchmark.registry.register_resolvers`) are registered before any
composition, so the named sweeps' `${leakbench.methods:...}` and `${leakbench.cases:...}`
resolve. `reuse_composition` lets a single run's Hydra reuse the config the command line
already composed and validated, instead of composing it twice more; `compose_sweep_jobs_once`
lets an in-process multirun compose each job once instead of twice.
"""
from __future__ import annotations

import copy
import os
from collections import OrderedDict
from contextlib import contextmanager
from pathlib import Path

from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, OmegaConf, open_dict

from benchmark.config import Job, validate
from benchmark.registry import register_resolvers

__all__ = ["COMPOSED_ENTRIES", "CONF_DIR", "RUN_MODE_OVERRIDE", "compose_config", "compose_job", "composer",
           "compose_sweep_jobs_once", "job_config", "reuse_composition"]

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


# Compositions kept per process, by their overrides and working directory (the only inputs a
# composition of the root config reads besides the config files): validating a named sweep
# composes each alternative of each axis, and the tests and tables compose the same sweeps again
# and again; a composition costs about 0.15-0.5 s of CPU, a copy of one a few milliseconds.
# Interpolations (the registry's resolvers, `now`) are resolved later, on each copy.
COMPOSED_ENTRIES = 256
_COMPOSED: "OrderedDict[tuple, DictConfig]" = OrderedDict()


def _compose(overrides) -> DictConfig:
    key = (tuple(overrides), os.getcwd())
    hit = _COMPOSED.get(key)
    if hit is None:
        hit = hydra_compose("config", overrides=list(overrides), return_hydra_config=True)
        _COMPOSED[key] = copy.deepcopy(hit)
        while len(_COMPOSED) > COMPOSED_ENTRIES:
            _COMPOSED.popitem(last=False)
        return hit
    _COMPOSED.move_to_end(key)
    return copy.deepcopy(hit)


@contextmanager
def composer():
    """A function `overrides -> DictConfig` (with its `hydra` node) for the duration of the
    block: Hydra is initialised once for many compositions, and a composition made before in
    this process is copied, not made again (`COMPOSED_ENTRIES`)."""
    register_resolvers()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        yield _compose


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


RUN_MODE_OVERRIDE = "hydra.mode=RUN"  # what Hydra appends to a run whose config sets no mode


@contextmanager
def reuse_composition(cfg: DictConfig | None, overrides):
    """For the block, Hydra's config loader answers a composition of the root config with
    exactly ``overrides`` (or ``overrides`` + `RUN_MODE_OVERRIDE`) with a copy of ``cfg``,
    which the command line composed from them (with its `hydra` node, in run mode).

    Why: `hydra.main` composes a single run's config twice (once to read `hydra.mode`, once to
    run it), after the command line composed it once to validate it before any file is
    written; each composition costs more than the whole evaluation of a warm job. The copy is
    what Hydra would compose: the same loader, config and overrides; for the second form, the
    mode override applied and recorded as Hydra records it. Any other composition (a sweep's
    jobs, another config) goes through unchanged, and so does everything when ``cfg`` is None
    or Hydra's loader is not where this Hydra version keeps it.
    """
    try:
        from hydra._internal.config_loader_impl import ConfigLoaderImpl
    except ImportError:  # another Hydra layout: compose as Hydra does
        cfg = None
    if cfg is None:
        yield
        return
    original = ConfigLoaderImpl.load_configuration
    key = list(overrides)

    def load_configuration(self, config_name, overrides, run_mode, *args, **kwargs):
        given = list(overrides)
        if config_name == "config" and given in (key, key + [RUN_MODE_OVERRIDE]):
            out = copy.deepcopy(cfg)
            # as composed: the command line's validation (HydraConfig) made the node read-only
            OmegaConf.set_readonly(out.hydra, False)
            if len(given) > len(key):
                out.hydra.mode = "RUN"
                out.hydra.overrides.hydra.append(RUN_MODE_OVERRIDE)
            return out
        return original(self, config_name, overrides, run_mode, *args, **kwargs)

    ConfigLoaderImpl.load_configuration = load_configuration
    try:
        yield
    finally:
        ConfigLoaderImpl.load_configuration = original


# the launcher that runs a multirun's jobs in this process (Hydra's default)
BASIC_LAUNCHER = "hydra._internal.core_plugins.basic_launcher.BasicLauncher"


@contextmanager
def compose_sweep_jobs_once():
    """For the block, each job of a multirun run in this process is composed once, not twice.

    Why: Hydra's sweeper composes every job's config before launching any
    (`Sweeper.validate_batch_is_legal`, to fail before the first job runs), and its basic
    launcher then composes each job again to run it: each composition costs about 0.3 s, a
    third of a warm `sweep=paper`. Here the configs the check composes are kept, and the
    launcher is handed a copy of the one composed from the same master config and overrides,
    which is what it would compose: the same loader, inputs and resolver cache. A launcher in
    other processes (joblib, submitit) composes as Hydra does, and so does every composition
    when Hydra's loader or sweeper is not where this Hydra version keeps them.
    """
    try:
        from hydra._internal.config_loader_impl import ConfigLoaderImpl
        from hydra.plugins.sweeper import Sweeper
    except ImportError:
        yield
        return
    load, check = ConfigLoaderImpl.load_sweep_config, Sweeper.validate_batch_is_legal
    kept: dict = {}
    checking = [False]

    def key_of(master, overrides):
        return (tuple(OmegaConf.to_container(master.hydra.overrides.hydra)), tuple(overrides))

    def load_sweep_config(self, master_config, sweep_overrides):
        key = key_of(master_config, sweep_overrides)
        if not checking[0] and key in kept:
            return kept.pop(key)
        cfg = load(self, master_config, sweep_overrides)
        if checking[0] and OmegaConf.select(master_config, "hydra.launcher._target_") == BASIC_LAUNCHER:
            kept[key] = copy.deepcopy(cfg)
        return cfg

    def validate_batch_is_legal(self, batch):
        checking[0] = True
        try:
            return check(self, batch)
        finally:
            checking[0] = False

    ConfigLoaderImpl.load_sweep_config = load_sweep_config
    Sweeper.validate_batch_is_legal = validate_batch_is_legal
    try:
        yield
    finally:
        ConfigLoaderImpl.load_sweep_config = load
        Sweeper.validate_batch_is_legal = check
