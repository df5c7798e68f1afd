"""The EKF's streaming form: its state packed into a slice of one float64 array and its
per-sample step (`EKFDetector.stream_step` and `EKFDetector.stream_state`).

The step is `methods.ekf.kernel.ekf_sample`, the one per-sample function of the batch kernel
too, so the stream's residuals are the batch's bit for bit. Layout of the state (offsets from
its start; the E_* constants): the packed plant, the scaled process and measurement
variances, dt, v0, dp_floor, end_stops, the divergence bound, the nis flag, the prior state x
(6, SI), its scaled covariance P (6 x 6), the kernel's scratch (xn, F, W, PH, K) and its
outputs (e_x, e1, e2, nis).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from methods import stream_cache  # noqa: F401  (first: the cache locator of the stream modules)
from methods.ekf import kernel as EK
from methods.stream_common import ST_DIVERGED, ST_OK, first_measurement

__all__ = ["E_SIZE", "pack_state", "ekf_step"]

(E_PRM, E_QS, E_RS, E_DT, E_V0, E_DPF, E_ES, E_PMAX, E_NIS, E_X, E_P, E_XN, E_F, E_W, E_PH,
 E_K, E_OUT) = (0, 17, 23, 26, 27, 28, 29, 30, 31, 32, 38, 74, 80, 116, 152, 170, 188)
E_SIZE = E_OUT + 4


def pack_state(plant, q_diag, r_diag, p0_diag, x0, v0_mps, dp_floor_pa, end_stops, dt_s,
               want_nis: bool) -> np.ndarray:
    """The stream state (E_SIZE float64) of the filter of `methods.ekf.kernel.ekf_batch` with
    these arguments (SI; x0 (6,) with NaN for the entries the first measurement fills) at
    period dt_s (s); the NIS is computed per sample only if ``want_nis``."""
    sc = np.array(EK.SCALE)
    s = np.zeros(E_SIZE)
    s[E_PRM:E_PRM + EK.N_PRM] = EK.pack_plant(plant)
    s[E_QS:E_QS + 6] = EK.variances("q_diag", q_diag, 6) / sc ** 2
    s[E_RS:E_RS + 3] = EK.variances("r_diag", r_diag, 3) / sc[[3, 1, 2]] ** 2
    s[E_DT], s[E_V0], s[E_DPF] = dt_s, float(v0_mps), float(dp_floor_pa)
    s[E_ES] = 1.0 if end_stops else 0.0
    s[E_PMAX] = 1e3 * plant.ps_pa
    s[E_NIS] = 1.0 if want_nis else 0.0
    s[E_X:E_X + 6] = x0
    s[E_P:E_P + 36] = np.diag(EK.variances("p0_diag", p0_diag, 6) / sc ** 2).ravel()
    return s


@njit(cache=True)
def ekf_step(buf, o, j, u, zx, zp1, zp2):
    """One sample of the EKF on its state at buf[o:o + E_SIZE]: sample index j (0 first), input
    u (V), measured x (m), p1, p2 (Pa) -> (status, e1, e2 (Pa), nis (NaN unless asked for))."""
    x = buf[o + E_X:o + E_X + 6]
    if j == 0:  # NaN x0 entries take the first measurement (ekf_batch)
        first_measurement(x, zx, zp1, zp2)
    out = buf[o + E_OUT:o + E_OUT + 4]
    want_nis = buf[o + E_NIS] != 0.0
    code = EK.ekf_sample(buf[o + E_PRM:o + E_PRM + EK.N_PRM], buf[o + E_QS:o + E_QS + 6],
                         buf[o + E_RS:o + E_RS + 3], buf[o + E_DT], buf[o + E_V0],
                         buf[o + E_DPF], buf[o + E_ES] != 0.0, buf[o + E_PMAX], x,
                         buf[o + E_P:o + E_P + 36].reshape((6, 6)), buf[o + E_XN:o + E_XN + 6],
                         buf[o + E_F:o + E_F + 36].reshape((6, 6)),
                         buf[o + E_W:o + E_W + 36].reshape((6, 6)),
                         buf[o + E_PH:o + E_PH + 18].reshape((6, 3)),
                         buf[o + E_K:o + E_K + 18].reshape((6, 3)), u, zx, zp1, zp2, want_nis, out)
    nis = np.float64(np.nan)
    if want_nis:
        nis = out[3]
    return (ST_OK if code == EK.SAMPLE_OK else ST_DIVERGED), out[1], out[2], nis
