"""The observer's streaming form: its state packed into a slice of one float64 array and its
per-sample step (`ObserverDetector.stream_step` and `ObserverDetector.stream_state`).

The step is `methods.observer.kernel.observer_sample`, the one per-sample function of the
batch kernel too. Layout of the state (the O_* offsets): the packed plant, the gain K (6 x 3,
SI), dt, v0, end_stops, the divergence bound, the prior state x (6, SI), scratch and the
residuals e1, e2.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from methods import stream_cache  # noqa: F401  (first: the cache locator of the stream modules)
from methods.ekf import kernel as EK
from methods.observer.kernel import observer_sample
from methods.stream_common import ST_DIVERGED, ST_OK, first_measurement

__all__ = ["O_SIZE", "pack_state", "observer_step"]

O_PRM, O_K, O_DT, O_V0, O_ES, O_PMAX, O_X, O_XN, O_F, O_OUT = 0, 17, 35, 36, 37, 38, 39, 45, 51, 52
O_SIZE = O_OUT + 2


def pack_state(plant, gain, v0_mps, end_stops, x0, dt_s) -> np.ndarray:
    """The stream state (O_SIZE float64) of the observer with gain (6, 3) (SI) and initial
    state x0 (6,) (NaN: x, p1, p2 from the first sample, any other 0) at period dt_s (s)."""
    s = np.zeros(O_SIZE)
    s[O_PRM:O_PRM + EK.N_PRM] = EK.pack_plant(plant)
    s[O_K:O_K + 18] = np.asarray(gain, np.float64).ravel()
    s[O_DT], s[O_V0] = dt_s, float(v0_mps)
    s[O_ES] = 1.0 if end_stops else 0.0
    s[O_PMAX] = 1e3 * plant.ps_pa
    s[O_X:O_X + 6] = x0
    return s


@njit(cache=True)
def observer_step(buf, o, j, u, zx, zp1, zp2):
    """One sample of the observer on its state at buf[o:o + O_SIZE]: sample index j (0 first),
    input u (V), measured x (m), p1, p2 (Pa) -> (status, e1, e2 (Pa), NaN)."""
    x = buf[o + O_X:o + O_X + 6]
    if j == 0:  # as the batch's initial states: x, p1, p2 from the first sample, other NaN -> 0
        first_measurement(x, zx, zp1, zp2)
        for a in range(6):
            if math.isnan(x[a]):
                x[a] = 0.0
    out = buf[o + O_OUT:o + O_OUT + 2]
    bad = observer_sample(buf[o + O_PRM:o + O_PRM + EK.N_PRM],
                          buf[o + O_K:o + O_K + 18].reshape((6, 3)), buf[o + O_DT],
                          buf[o + O_V0], buf[o + O_ES] != 0.0, buf[o + O_PMAX], x,
                          buf[o + O_XN:o + O_XN + 6], buf[o + O_F:o + O_F + 1].reshape((1, 1)),
                          u, zx, zp1, zp2, out)
    return (ST_DIVERGED if bad else ST_OK), out[0], out[1], np.float64(np.nan)
