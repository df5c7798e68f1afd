"""Each chamber pressure minus its causal moving mean: e_i(t_j) = p_i(t_j) - mean(p_i over the
last n samples), n = round(window_s / dt), over the samples there are while j < n - 1 (Pa).

`stream_step` is the one per-sample step: the batch (`residuals`) loops over it, and a stream
calls it once per sample on the state `stream_state` makes, so both give the same numbers.
State (float64): [n, sum_1, sum_2, ring_1 (n), ring_2 (n)].
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange, types

from methods.base import ResidualDetector
from methods.stream_common import ST_OK

__all__ = ["MovingMeanDetector", "moving_mean_step"]


@njit(types.Tuple((types.int64, types.float64, types.float64, types.float64))(
    types.float64[::1], types.int64, types.int64, types.float64, types.float64, types.float64,
    types.float64), cache=True)
def moving_mean_step(buf, o, j, u, x, p1, p2):
    """Sample j of the generator whose state starts at buf[o]: (status, e1, e2, nis) with
    e_i = p_i - its causal moving mean (Pa); nis is NaN (this method gives none)."""
    n = int(buf[o])
    k = j % n
    if j >= n:  # the ring is full: the oldest sample leaves the sums
        buf[o + 1] -= buf[o + 3 + k]
        buf[o + 2] -= buf[o + 3 + n + k]
    buf[o + 3 + k] = p1
    buf[o + 3 + n + k] = p2
    buf[o + 1] += p1
    buf[o + 2] += p2
    count = min(j + 1, n)
    return ST_OK, p1 - buf[o + 1] / count, p2 - buf[o + 2] / count, np.nan


@njit(parallel=True, cache=True)
def _residuals(state, p1, p2):
    k, n = p1.shape
    out = np.empty((k, n, 2))
    for i in prange(k):
        buf = state.copy()
        for j in range(n):
            _, out[i, j, 0], out[i, j, 1], _ = moving_mean_step(buf, 0, j, 0.0, 0.0,
                                                                float(p1[i, j]), float(p2[i, j]))
    return out


class MovingMeanDetector(ResidualDetector):
    """Residuals e1, e2: each chamber pressure minus its causal moving mean (module doc).

    Parameters (stored unchanged)
    ----------
    window_s : float   the moving mean's window (s), > 0
    decision : rule    a `methods.decision` rule (the `decision=` config group)
    name : str         the name in tables
    """

    supervised = False
    stream_step = staticmethod(moving_mean_step)

    def __init__(self, window_s, decision=None, name="example_plugin"):
        if isinstance(window_s, bool) or not isinstance(window_s, (int, float)) or not window_s > 0:
            raise ValueError(f"window_s={window_s!r}: must be a number > 0")
        self.window_s = window_s
        self.decision = decision
        self.name = name

    def stream_state(self, dt_s, needs=()):
        """The generator's initial state at sample period dt_s (s)."""
        n = max(1, int(round(self.window_s / dt_s)))
        state = np.zeros(3 + 2 * n)
        state[0] = n
        return state

    def residuals(self, data):
        res = _residuals(self.stream_state(data.dt_s), np.asarray(data.p1_pa), np.asarray(data.p2_pa))
        return res, {}, np.array(["ok"] * data.n_trials, dtype=object)
