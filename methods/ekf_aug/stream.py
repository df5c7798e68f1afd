"""The leak-augmented EKF's streaming form: its state packed into a slice of one float64 array
and its per-sample step (`EKFAugDetector.stream_step` and `EKFAugDetector.stream_state`).

The step is `methods.ekf_aug.kernel.ekf_aug_sample`, the one per-sample function of the batch
kernel too. Besides the residuals it leaves the sample's leak coefficients and their standard
deviations in its state for the detector's own z-score rule: at offset X_OUT of the state lie
e1, e2 (Pa), then (at `EKFAugDetector.stream_output_offset` = X_OUT + 2) k_hat (3) and k_sd (3)
of [k_el1, k_el2, k_i] in `methods.ekf_aug.kernel.K_UNIT`.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from methods.ekf import kernel as EK
from methods.ekf_aug import kernel as EA
from methods.stream_common import ST_DIVERGED, ST_OK, first_measurement

__all__ = ["X_OUT", "X_SIZE", "pack_state", "ekf_aug_step"]

(X_PRM, X_QS, X_RS, X_DT, X_V0, X_DPF, X_ES, X_PMAX, X_X, X_P, X_XN, X_F6, X_F, X_W, X_PH,
 X_K, X_OUT) = (0, 17, 26, 29, 30, 31, 32, 33, 34, 43, 124, 133, 169, 250, 331, 358, 385)
X_SIZE = X_OUT + 8  # out: e1, e2, k_hat (3, K_UNIT), k_sd (3, K_UNIT)


def pack_state(plant, q_diag, r_diag, p0_diag, x0, leak_q, leak_p0, leak_x0, v0_mps,
               dp_floor_pa, end_stops, dt_s) -> np.ndarray:
    """The stream state (X_SIZE float64) of the filter of `methods.ekf_aug.kernel.ekf_aug_batch`
    with these arguments (x0 (6,) SI with NaN for the entries the first measurement fills; the
    leak arguments in K_UNIT) at period dt_s (s)."""
    sc = np.array(EA.SCALE_AUG)
    s = np.zeros(X_SIZE)
    s[X_PRM:X_PRM + EK.N_PRM] = EK.pack_plant(plant)
    qs = np.concatenate([EK.variances("q_diag", q_diag, 6),
                         EK.variances("leak_q", leak_q, 3) * EA.K_UNIT ** 2])
    p0s = np.concatenate([EK.variances("p0_diag", p0_diag, 6),
                          EK.variances("leak_p0", leak_p0, 3) * EA.K_UNIT ** 2])
    s[X_QS:X_QS + 9] = qs / sc ** 2
    s[X_RS:X_RS + 3] = EK.variances("r_diag", r_diag, 3) / sc[[3, 1, 2]] ** 2
    s[X_DT], s[X_V0], s[X_DPF] = dt_s, float(v0_mps), float(dp_floor_pa)
    s[X_ES] = 1.0 if end_stops else 0.0
    s[X_PMAX] = 1e3 * plant.ps_pa
    x = np.empty(9)
    x[:6] = x0
    x[6:] = np.asarray(leak_x0, np.float64).reshape(-1) * EA.K_UNIT
    s[X_X:X_X + 9] = x
    s[X_P:X_P + 81] = np.diag(p0s / sc ** 2).ravel()
    return s


@njit(cache=True)
def ekf_aug_step(buf, o, j, u, zx, zp1, zp2):
    """One sample of the augmented filter on its state at buf[o:o + X_SIZE]: sample index j (0
    first), input u (V), measured x (m), p1, p2 (Pa) -> (status, e1, e2 (Pa), NaN); the leak
    coefficients and their standard deviations of the sample into buf[o + X_OUT + 2:o + X_OUT + 8]
    (NaN where the batch gives NaN)."""
    x = buf[o + X_X:o + X_X + 9]
    if j == 0:  # NaN x0 entries take the first measurement (ekf_aug_batch)
        first_measurement(x, zx, zp1, zp2)
    out = buf[o + X_OUT:o + X_OUT + 8]
    code = EA.ekf_aug_sample(buf[o + X_PRM:o + X_PRM + EK.N_PRM], buf[o + X_QS:o + X_QS + 9],
                             buf[o + X_RS:o + X_RS + 3], buf[o + X_DT], buf[o + X_V0],
                             buf[o + X_DPF], buf[o + X_ES] != 0.0, buf[o + X_PMAX], EA.JAC_NZ,
                             EA.JAC_NNZ, x, buf[o + X_P:o + X_P + 81].reshape((9, 9)),
                             buf[o + X_XN:o + X_XN + 9],
                             buf[o + X_F6:o + X_F6 + 36].reshape((6, 6)),
                             buf[o + X_F:o + X_F + 81].reshape((9, 9)),
                             buf[o + X_W:o + X_W + 81].reshape((9, 9)),
                             buf[o + X_PH:o + X_PH + 27].reshape((9, 3)),
                             buf[o + X_K:o + X_K + 27].reshape((9, 3)), u, zx, zp1, zp2, out)
    if code == EA.AUG_SINGULAR:  # nothing of this sample is valid (the batch gives NaN)
        for c in range(8):
            out[c] = np.nan
        return ST_DIVERGED, np.nan, np.nan, np.float64(np.nan)
    return (ST_OK if code == EA.AUG_OK else ST_DIVERGED), out[0], out[1], np.float64(np.nan)
