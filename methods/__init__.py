"""The detectors: one home per method, the decision rules, streaming."""
from datasets.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()  # before any kernel module imports numba
