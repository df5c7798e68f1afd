"""benchmark/compose.py: an in-process multirun composes each job once (the sweeper's check keeps
what it composed, the launcher gets a copy of the same config), a launcher in other processes
composes as Hydra does, and nothing is patched outside the block."""
from __future__ import annotations

from types import SimpleNamespace

import pytest
from hydra import initialize_config_dir
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra.core.global_hydra import GlobalHydra
from hydra.plugins.sweeper import Sweeper
from hydra.types import RunMode
from omegaconf import OmegaConf

from benchmark.compose import CONF_DIR, compose_sweep_jobs_once
from benchmark.registry import register_resolvers

JOBS = [["method=ekf", "fault=internal"], ["method=arx", "fault=internal"]]


@pytest.fixture
def loader_and_master(monkeypatch):
    """Hydra's config loader, the master config of `sweep=ci` (optionally on another launcher),
    and a counter of the compositions it makes of sweep jobs."""
    register_resolvers()
    GlobalHydra.instance().clear()
    calls = []
    original = ConfigLoaderImpl.load_sweep_config

    def counted(self, master_config, sweep_overrides):
        calls.append(tuple(sweep_overrides))
        return original(self, master_config, sweep_overrides)

    monkeypatch.setattr(ConfigLoaderImpl, "load_sweep_config", counted)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        loader = GlobalHydra.instance().config_loader()

        def master(*extra):
            return loader.load_configuration("config", ["sweep=ci", *extra], RunMode.MULTIRUN)

        yield loader, master, calls
    GlobalHydra.instance().clear()


def _check(loader, master):
    """What the sweeper does before launching: compose every job of the batch."""
    sweeper = SimpleNamespace(hydra_context=SimpleNamespace(config_loader=loader), config=master)
    Sweeper.validate_batch_is_legal(sweeper, JOBS)


def test_the_launcher_gets_the_config_the_check_composed_and_composes_nothing(loader_and_master):
    loader, master_of, calls = loader_and_master
    master = master_of()
    fresh = [OmegaConf.to_container(loader.load_sweep_config(master, j)) for j in JOBS]
    calls.clear()
    with compose_sweep_jobs_once():
        _check(loader, master)
        assert len(calls) == 2
        launched = [loader.load_sweep_config(master, j) for j in JOBS]
        assert len(calls) == 2  # the launcher's two configs were not composed again
        assert [OmegaConf.to_container(c) for c in launched] == fresh
        loader.load_sweep_config(master, JOBS[0])  # handed out once: a third asks compose
        assert len(calls) == 3


def test_a_launcher_in_other_processes_composes_as_hydra_does(loader_and_master):
    loader, master_of, calls = loader_and_master
    master = master_of("hydra/launcher=joblib")
    calls.clear()
    with compose_sweep_jobs_once():
        _check(loader, master)
        for j in JOBS:
            loader.load_sweep_config(master, j)
    assert len(calls) == 4


def test_nothing_is_patched_outside_the_block():
    load, check = ConfigLoaderImpl.load_sweep_config, Sweeper.validate_batch_is_legal
    with compose_sweep_jobs_once():
        assert ConfigLoaderImpl.load_sweep_config is not load
    assert ConfigLoaderImpl.load_sweep_config is load and Sweeper.validate_batch_is_legal is check
