"""The simulator, its scenarios and the trial cache."""
from datasets.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()  # before any kernel module imports numba
