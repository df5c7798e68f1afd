"""leakbench's benchmark package: configuration, protocol, metrics, tasks and the command line
(`python -m benchmark`); `benchmark.reports` and `benchmark.perf` hold the scripts."""
from datasets.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()  # before any kernel module imports numba
