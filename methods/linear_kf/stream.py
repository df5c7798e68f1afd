"""The linear Kalman filter's streaming form: its state packed into a slice of one float64
array and its per-sample step (`LinearKFDetector.stream_step` and
`LinearKFDetector.stream_state`).

The step is `methods.linear_kf.kernel.lkf_sample`, the one per-sample function of the batch
kernel too. The data-independent gains come from `gain_table` (the batch's gain sequence up to
its first repeated covariance, after which the recursion cycles exactly), the NIS from numpy's
own inverse of each S and `nis_scaled` (the order of the batch's einsum). Layout of the state
(the L_* offsets): Ad (7 x 7), Bd (7), the centre of p1, p2, x and their scales, the nis flag,
the table's length, cycle start and period, the scaled state s (7), scratch (7), the innovation
(3), then the gain table K (T x 7 x 3) and the inverse innovation covariances (T x 3 x 3).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from methods.linear_kf import kernel as LK
from methods.linear_kf.model import SCALE
from methods.stream_common import ST_DIVERGED, ST_OK

__all__ = ["pack_state", "lkf_step"]

(L_AD, L_BD, L_C, L_SC, L_NIS, L_T, L_START, L_PERIOD, L_S, L_SN, L_OUT, L_TAB) = (
    0, 49, 56, 59, 62, 63, 64, 65, 66, 73, 80, 83)


def pack_state(model: dict, want_nis: bool) -> np.ndarray:
    """The stream state of the filter on ``model`` (`LinearKFDetector.model`: Ad, Bd, H, Q, R,
    P0 and centre); the NIS is computed per sample only if ``want_nis``."""
    K, S, start, period = LK.gain_table(model["Ad"], model["H"], model["Q"], model["R"],
                                        model["P0"])
    T = K.shape[0]
    Sinv = np.linalg.inv(S)  # numpy's, as the batch's NIS
    head = np.zeros(L_TAB)
    head[L_AD:L_AD + 49] = np.asarray(model["Ad"], np.float64).ravel()
    head[L_BD:L_BD + 7] = np.asarray(model["Bd"], np.float64).ravel()
    c = model["centre"]
    head[L_C:L_C + 3] = c[2], c[3], c[4]
    head[L_SC:L_SC + 3] = SCALE[2], SCALE[3], SCALE[4]
    head[L_NIS] = 1.0 if want_nis else 0.0
    head[L_T], head[L_START], head[L_PERIOD] = T, start, period
    return np.concatenate([head, K.ravel(), Sinv.ravel()])


@njit(cache=True)
def lkf_step(buf, o, j, u, x, p1, p2):
    """One sample of the filter on its state at buf[o:]: sample index j (0 first), input u (V),
    measured x (m), p1, p2 (Pa) -> (status, e1, e2 (Pa), nis (NaN unless asked for))."""
    zx = (x - buf[o + L_C + 2]) / buf[o + L_SC + 2]
    zp1 = (p1 - buf[o + L_C]) / buf[o + L_SC]
    zp2 = (p2 - buf[o + L_C + 1]) / buf[o + L_SC + 1]
    s = buf[o + L_S:o + L_S + 7]
    if j == 0:
        s[4] = zx
        s[2] = zp1
        s[3] = zp2
    T = int(buf[o + L_T])
    start = int(buf[o + L_START])
    jj = j if j < T else start + (j - start) % int(buf[o + L_PERIOD])
    k0 = o + L_TAB + 21 * jj
    out = buf[o + L_OUT:o + L_OUT + 3]
    LK.lkf_sample(buf[o + L_AD:o + L_AD + 49].reshape((7, 7)),
                  buf[o + L_BD:o + L_BD + 7].reshape((7, 1)), buf[k0:k0 + 21].reshape((7, 3)),
                  s, buf[o + L_SN:o + L_SN + 7], zx, zp1, zp2, u, out)
    e1 = out[1] * buf[o + L_SC]
    e2 = out[2] * buf[o + L_SC]  # both channels by SCALE[2], as the batch
    nis = np.float64(np.nan)
    if buf[o + L_NIS] != 0.0:
        s0 = o + L_TAB + 21 * T + 9 * jj
        nis = LK.nis_scaled(out, buf[s0:s0 + 9].reshape((3, 3)))
    skipped = math.isnan(zx) or math.isnan(zp1) or math.isnan(zp2)
    st = ST_OK if (skipped or (math.isfinite(e1) and math.isfinite(e2))) else ST_DIVERGED
    return st, e1, e2, nis
