"""The bank's streaming form: its state packed into a slice of one float64 array and its
per-sample step (`MHEKFDetector.stream_step` and `MHEKFDetector.stream_state`).

The step is `methods.mh_ekf.kernel.bank_sample`, the one per-sample function of the batch
kernel too. Its outputs stay in the state at offset M_OUT (the `methods.mh_ekf.kernel` O_*
layout); the score, the kind and g_1..g_7 (at M_OUT + O_SCORE, `MHEKFDetector.
stream_output_offset`) are what the bank's rule (`methods.mh_ekf.rule.lr_stream_step`) reads.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from methods.ekf import kernel as EK
from methods.mh_ekf import kernel as MK
from methods.mh_ekf.model import JAC_NNZ, JAC_NZ, N_HYP, N_ST
from methods.stream_common import ST_DIVERGED, ST_OK

__all__ = ["M_OUT", "M_SIZE", "pack_state", "mh_ekf_step"]

_NN = N_HYP * N_ST
(M_PRM, M_QS, M_RS, M_SC, M_DT, M_V0, M_DPF, M_ES, M_PMAX, M_DECAY, M_NU, M_GS,
 M_X, M_P, M_L, M_ALIVE,
 M_XN, M_F, M_W, M_PH, M_K, M_FO, M_OUT) = np.cumsum(
    [0, EK.N_PRM, _NN, 3, _NN, 1, 1, 1, 1, 1, 1, 1, 1, _NN, _NN * N_ST, N_HYP, N_HYP, N_ST,
     N_ST * N_ST, N_ST * N_ST, N_ST * 3, N_ST * 3, 4]).tolist()
M_SIZE = M_OUT + MK.N_OUT


def pack_state(plant, q_diag, r_diag, p0_diag, x0, load_q, load_p0, fault_q, fault_p0,
               forget_s, nu, score_scale, v0_mps, dp_floor_pa, end_stops, dt_s) -> np.ndarray:
    """The stream state (M_SIZE float64) of the bank of `methods.mh_ekf.kernel.mh_ekf_batch`
    with these arguments (x0 (6,) SI, NaN for the entries the first measurement fills) at
    period dt_s (s)."""
    s = np.zeros(M_SIZE)
    s[M_PRM:M_PRM + EK.N_PRM] = EK.pack_plant(plant)
    qs, p0s = MK.scaled_variances(q_diag, p0_diag, load_q, load_p0, fault_q, fault_p0)
    s[M_QS:M_QS + _NN] = qs.ravel()
    s[M_RS:M_RS + 3] = EK.variances("r_diag", r_diag, 3) / np.array(EK.SCALE)[[3, 1, 2]] ** 2
    s[M_SC:M_SC + _NN] = MK.scales().ravel()
    s[M_DT], s[M_V0], s[M_DPF] = dt_s, float(v0_mps), float(dp_floor_pa)
    s[M_ES] = 1.0 if end_stops else 0.0
    s[M_PMAX] = 1e3 * plant.ps_pa
    s[M_DECAY] = MK.decay_factor(dt_s, forget_s)
    s[M_NU] = float(nu)
    s[M_GS] = float(score_scale)
    x = np.zeros(N_ST)
    x[:6] = x0
    s[M_X:M_X + _NN] = np.tile(x, N_HYP)
    P = np.zeros((N_HYP, N_ST, N_ST))
    for h in range(N_HYP):
        P[h] = np.diag(p0s[h])
    s[M_P:M_P + _NN * N_ST] = P.ravel()
    s[M_ALIVE:M_ALIVE + N_HYP] = 1.0
    return s


@njit(cache=True)
def mh_ekf_step(buf, o, j, u, zx, zp1, zp2):
    """One sample of the bank on its state at buf[o:o + M_SIZE]: sample index j (0 first),
    input u (V), measured x (m), p1, p2 (Pa) -> (status, e1, e2 (Pa) of none, NaN)."""
    X = buf[o + M_X:o + M_X + N_HYP * N_ST].reshape((N_HYP, N_ST))
    if j == 0:  # NaN x0 entries take the first measurement, in every filter (mh_ekf_batch)
        for h in range(N_HYP):
            if np.isnan(X[h, 3]):
                X[h, 3] = zx
            if np.isnan(X[h, 1]):
                X[h, 1] = zp1
            if np.isnan(X[h, 2]):
                X[h, 2] = zp2
    out = buf[o + M_OUT:o + M_OUT + MK.N_OUT]
    code = MK.bank_sample(buf[o + M_PRM:o + M_PRM + EK.N_PRM],
                          buf[o + M_QS:o + M_QS + N_HYP * N_ST].reshape((N_HYP, N_ST)),
                          buf[o + M_RS:o + M_RS + 3],
                          buf[o + M_SC:o + M_SC + N_HYP * N_ST].reshape((N_HYP, N_ST)),
                          buf[o + M_DT], buf[o + M_V0], buf[o + M_DPF], buf[o + M_ES] != 0.0,
                          buf[o + M_PMAX], buf[o + M_DECAY], buf[o + M_NU],
                          buf[o + M_GS], JAC_NZ, JAC_NNZ, X,
                          buf[o + M_P:o + M_P + N_HYP * N_ST * N_ST].reshape((N_HYP, N_ST, N_ST)),
                          buf[o + M_L:o + M_L + N_HYP], buf[o + M_ALIVE:o + M_ALIVE + N_HYP],
                          buf[o + M_XN:o + M_XN + N_ST],
                          buf[o + M_F:o + M_F + N_ST * N_ST].reshape((N_ST, N_ST)),
                          buf[o + M_W:o + M_W + N_ST * N_ST].reshape((N_ST, N_ST)),
                          buf[o + M_PH:o + M_PH + N_ST * 3].reshape((N_ST, 3)),
                          buf[o + M_K:o + M_K + N_ST * 3].reshape((N_ST, 3)),
                          buf[o + M_FO:o + M_FO + 4], u, zx, zp1, zp2, out)
    if code == MK.B_SINGULAR:  # nothing of this sample is valid (the batch gives NaN)
        for c in range(MK.N_OUT):
            out[c] = np.nan
        return ST_DIVERGED, np.nan, np.nan, np.float64(np.nan)
    return (ST_OK if code == MK.B_OK else ST_DIVERGED), out[0], out[1], np.float64(np.nan)
