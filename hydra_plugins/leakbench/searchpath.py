"""Hydra search path: the config directories of methods that installed packages register.

A package registers a method through the entry-point group `leakbench.methods`
(`benchmark.registry`); this plugin appends each such package's config directory to Hydra's
search path, after leakbench's own `conf/`, so `method=<name>` composes the package's
`method/<name>.yaml` as if it were in `conf/method/`.
"""
from __future__ import annotations

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin

__all__ = ["LeakbenchMethodsSearchPath"]


class LeakbenchMethodsSearchPath(SearchPathPlugin):
    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        # imported here, not at the top: Hydra imports every plugin module of the environment
        # when any Hydra application starts, and most of them never compose a leakbench config
        from benchmark.registry import plugin_config_dirs

        for d in plugin_config_dirs():
            search_path.append(provider="leakbench-plugin", path=f"file://{d}")
