"""What every streaming residual or score generator shares: its status codes and the
first-measurement fill of its initial state.

A generator's per-sample step (the ``stream_step`` of a detector class, a numba function
``(buf, o, j, u, x, p1, p2) -> (status, e1, e2, nis)``) returns one of the status codes below:
ST_OK while its outputs are valid, ST_DIVERGED from the sample where the batch marks the trial
diverged, ST_ERROR from the sample where it gives a non-finite residual. ``STATUS[code]`` is the
name `methods.base.Detections.status` uses for the same condition.
"""
from __future__ import annotations

import math

from numba import njit

from methods import stream_cache  # noqa: F401  (first: the cache locator of the stream modules)

__all__ = ["ST_OK", "ST_DIVERGED", "ST_ERROR", "STATUS", "first_measurement"]

ST_OK, ST_DIVERGED, ST_ERROR = 0, 1, 2
STATUS = ("ok", "diverged", "error")


@njit(cache=True, inline="always")
def first_measurement(x, zx, zp1, zp2):
    """At a stream's first sample, the NaN entries of the initial state for x, p1, p2 (states
    3, 1, 2) take the measured values (m, Pa, Pa), as the batch kernels do."""
    if math.isnan(x[3]):
        x[3] = zx
    if math.isnan(x[1]):
        x[1] = zp1
    if math.isnan(x[2]):
        x[2] = zp2
