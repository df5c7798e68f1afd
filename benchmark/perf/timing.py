"""The one timing helper of the perf sections."""
from __future__ import annotations

import time

__all__ = ["best_of"]


def best_of(fn, repeats: int) -> float:
    """The least wall time (s) of `repeats` calls of `fn()`: the run least disturbed by other
    load on the machine."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best
