"""Batch EKF with the three leak coefficients as states.

State (0-based): the six states of `methods.ekf.kernel` [xsp, p1, p2, x, v, xspd] (SI), then
    6 k_el1  external leak coefficient of chamber 1 (m^3/(s Pa))
    7 k_el2  external leak coefficient of chamber 2 (m^3/(s Pa))
    8 k_i    internal leak coefficient, flow from chamber 1 into chamber 2 (m^3/(s Pa))
The model is the working EKF's forward-Euler model (`methods.ekf.kernel.model_step`, the same
code) with the laminar leak flows of the paper's Eq. 15 in the pressure equations:
    p1+ = p1 + T beta/V1 (q1 - A v - q_el1 - q_i),  q_el1 = k_el1 (p1 - pe)
    p2+ = p2 + T beta/V2 (A v - q2 - q_el2 + q_i),  q_el2 = k_el2 (p2 - pe), q_i = k_i (p1 - p2)
    k+  = k  (random walks: process noise on the k's only)
Measurement z = [x, p1, p2], the a-priori residual e_k = z_k - H x_k^-, the Joseph-form update
and the end-stop projection are those of `methods.ekf.kernel`; after each update the k's are
clamped at >= 0 (a projection of the estimate; P is kept). The covariance is propagated in
scaled units: the six states as `methods.ekf.kernel.SCALE`, the k's in units of 1e-12
m^3/(s Pa), so their variances are given in (1e-12 m^3/(s Pa))^2. The prediction exploits the
sparsity of the Jacobian (at most 7 non-zeros per row), which keeps the 9-state filter at about
twice the 6-state one's cost.

Entry point: `ekf_aug_batch` (validating wrapper around the numba kernel, parallel over
trials); `ekf_aug_sample` (one sample, the step of the batch kernel and of the stream);
`f_aug` and `jacobian_aug` (single step, for tests).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from datasets.errors import ConfigError
from datasets.plant import PlantParams
from methods.ekf.covariance import predict_sparse, update_joseph
from methods.ekf.kernel import (I_A, I_BETA, I_PE, I_PS, I_V10, I_V20, I_XMAX, I_XMIN, SCALE,
                                STATUS_DIVERGED, STATUS_OK, check_inputs, end_stop_project,
                                innovation_inverse, model_step, pack_plant, variances)

__all__ = ["K_UNIT", "SCALE_AUG", "N_AUG", "LEAK_STATES", "JAC_NZ", "JAC_NNZ", "f_aug",
           "jacobian_aug", "AUG_OK", "AUG_SINGULAR", "AUG_DIVERGED", "ekf_aug_sample",
           "ekf_aug_batch"]

K_UNIT = 1e-12  # m^3/(s Pa): the unit of the leak states' covariance (and of `k_hat` outputs)
SCALE_AUG = tuple(SCALE) + (K_UNIT,) * 3
N_AUG = 9
LEAK_STATES = ("k_el1", "k_el2", "k_i")

# Structural non-zeros of the 9 x 9 Jacobian, per row (padded with -1).
JAC_NZ = np.array([
    [0, 5, -1, -1, -1, -1, -1],
    [0, 1, 2, 3, 4, 6, 8],
    [0, 1, 2, 3, 4, 7, 8],
    [3, 4, -1, -1, -1, -1, -1],
    [1, 2, 4, -1, -1, -1, -1],
    [0, 5, -1, -1, -1, -1, -1],
    [6, -1, -1, -1, -1, -1, -1],
    [7, -1, -1, -1, -1, -1, -1],
    [8, -1, -1, -1, -1, -1, -1],
], dtype=np.int64)
JAC_NNZ = (JAC_NZ >= 0).sum(axis=1).astype(np.int64)


@njit(cache=True)
def _model_aug(x, u, prm, dt, v0, dp_floor, xn, F6, F, want_jac):
    """One Euler step x -> xn (9 states, SI) and, if want_jac, its SI Jacobian into F (9, 9)."""
    model_step(x, u, prm, dt, v0, dp_floor, xn, F6, want_jac)
    A = prm[I_A]
    beta = prm[I_BETA]
    pe = prm[I_PE]
    p1 = x[1]
    p2 = x[2]
    pos = x[3]
    kel1 = x[6]
    kel2 = x[7]
    ki = x[8]
    V1 = prm[I_V10] + A * (pos - prm[I_XMIN])
    V2 = prm[I_V20] + A * (prm[I_XMAX] - pos)
    g1 = dt * beta / V1
    g2 = dt * beta / V2
    d1 = p1 - pe
    d2 = p2 - pe
    d12 = p1 - p2
    out1 = kel1 * d1 + ki * d12   # leak flow out of chamber 1
    out2 = kel2 * d2 - ki * d12   # net leak flow out of chamber 2
    xn[1] -= g1 * out1
    xn[2] -= g2 * out2
    xn[6] = kel1
    xn[7] = kel2
    xn[8] = ki
    if not want_jac:
        return
    for a in range(N_AUG):
        for b in range(N_AUG):
            F[a, b] = F6[a, b] if (a < 6 and b < 6) else 0.0
    F[1, 1] -= g1 * (kel1 + ki)
    F[1, 2] += g1 * ki
    F[1, 3] += g1 * A / V1 * out1      # d(g1)/dx = -g1 A / V1
    F[1, 6] = -g1 * d1
    F[1, 8] = -g1 * d12
    F[2, 1] += g2 * ki
    F[2, 2] -= g2 * (kel2 + ki)
    F[2, 3] -= g2 * A / V2 * out2      # d(g2)/dx = +g2 A / V2
    F[2, 7] = -g2 * d2
    F[2, 8] = g2 * d12
    F[6, 6] = 1.0
    F[7, 7] = 1.0
    F[8, 8] = 1.0


@njit(cache=True)
def f_aug(x, u, prm, dt_s, v0_mps):
    """Euler prediction of the 9-state model, SI state (9,), input u (V) -> new (9,)."""
    xn = np.empty(N_AUG)
    F6 = np.empty((1, 1))
    F = np.empty((1, 1))
    _model_aug(x, u, prm, dt_s, v0_mps, 0.0, xn, F6, F, False)
    return xn


@njit(cache=True)
def jacobian_aug(x, u, prm, dt_s, v0_mps, dp_floor_pa):
    """Analytic Jacobian of `f_aug` at (x, u), SI, (9, 9)."""
    xn = np.empty(N_AUG)
    F6 = np.empty((6, 6))
    F = np.empty((N_AUG, N_AUG))
    _model_aug(x, u, prm, dt_s, v0_mps, dp_floor_pa, xn, F6, F, True)
    return F


_SCA_ARRAY = np.array(SCALE_AUG)  # a global array: frozen by numba as a constant
AUG_OK, AUG_SINGULAR, AUG_DIVERGED = 0, 1, 2


@njit(cache=True, inline="always")
def ekf_aug_sample(prm, qs, rs, dt, v0, dp_floor, end_stops, pmax, nz, nnz, x, P, xn, F6, F,
                   W, PH, K, u, zx, zp1, zp2, out):
    """One sample of the augmented filter, in place (the one per-sample step of the batch
    kernel and of the stream, `methods.ekf_aug.stream.ekf_aug_step`).

    x (9,) SI prior in, next prior out; P (9, 9) scaled prior covariance likewise; xn, F6, F,
    W, PH, K scratch. out[0:2] = the a-priori pressure residuals e1, e2 (Pa); out[2:5] = the
    posterior leak coefficients (after the clamp at 0) in K_UNIT; out[5:8] = sqrt of their
    posterior variances (K_UNIT). Returns AUG_OK; AUG_SINGULAR (S exactly singular or
    non-finite: nothing of this sample is valid); AUG_DIVERGED (the new prior is non-finite or
    |p| > pmax; this sample's outputs are valid). A NaN in zx, zp1 or zp2 marks a skipped
    sample (`methods.bad_samples`): no update, e1 = e2 = NaN, the leak outputs those of the
    prior, and the prior is predicted through it with u.
    """
    if math.isnan(zx) or math.isnan(zp1) or math.isnan(zp2):
        # a skipped (bad) sample: no update; the leak outputs are the prior's
        out[0] = np.nan
        out[1] = np.nan
        for a in range(6, N_AUG):
            out[a - 4] = x[a] / K_UNIT
            out[a - 1] = math.sqrt(max(P[a, a], 0.0))
    else:
        e0 = zx - x[3]
        e1 = zp1 - x[1]
        e2 = zp2 - x[2]
        out[0] = e1
        out[1] = e2

        # ---- update (scaled units; H picks states 3, 1, 2) ----
        ok, i00, i01, i02, i11, i12, i22 = innovation_inverse(P, rs, PH)
        if not ok:
            return AUG_SINGULAR
        es0 = e0 / _SCA_ARRAY[3]
        es1 = e1 / _SCA_ARRAY[1]
        es2 = e2 / _SCA_ARRAY[2]
        update_joseph(x, P, PH, K, W, _SCA_ARRAY, rs, es0, es1, es2, i00, i01, i02, i11, i12,
                      i22)
        # the leak coefficients are >= 0: project the estimate (P is kept)
        for a in range(6, N_AUG):
            if x[a] < 0.0:
                x[a] = 0.0
            out[a - 4] = x[a] / K_UNIT
            out[a - 1] = math.sqrt(max(P[a, a], 0.0))

    # ---- predict with u_k ----
    _model_aug(x, u, prm, dt, v0, dp_floor, xn, F6, F, True)
    if end_stops:
        end_stop_project(xn, prm)
    if not predict_sparse(x, xn, P, F, W, qs, _SCA_ARRAY, nz, nnz, pmax):
        return AUG_DIVERGED
    return AUG_OK


@njit(parallel=True, cache=True)
def _ekf_aug_kernel(prm, u, zx, zp1, zp2, dt, qs, rs, p0s, x0, v0, dp_floor, end_stops,
                    nz, nnz, res, est, kh, ksd, status):
    """The batch filter; arguments as `ekf_aug_batch`, covariances already scaled.

    res (k, n, 2): a-priori pressure residuals (Pa); est (k, n, 2): prior p1, p2 (Pa);
    kh, ksd (k, n, 3): posterior leak coefficients (after the clamp) and sqrt of their
    posterior variances, in units of K_UNIT. One `ekf_aug_sample` per sample.
    """
    k, n = u.shape
    pmax = 1e3 * prm[I_PS]
    nan = np.nan
    for i in prange(k):
        x = np.empty(N_AUG)
        xn = np.empty(N_AUG)
        F6 = np.empty((6, 6))
        F = np.empty((N_AUG, N_AUG))
        P = np.empty((N_AUG, N_AUG))
        W = np.empty((N_AUG, N_AUG))
        PH = np.empty((N_AUG, 3))
        K = np.empty((N_AUG, 3))
        out = np.empty(8)
        for a in range(N_AUG):
            x[a] = x0[i, a]
            for b in range(N_AUG):
                P[a, b] = 0.0
            P[a, a] = p0s[a]
        st = STATUS_OK
        last = n
        for j in range(n):
            est[i, j, 0] = x[1]
            est[i, j, 1] = x[2]
            code = ekf_aug_sample(prm, qs, rs, dt, v0, dp_floor, end_stops, pmax, nz, nnz, x, P,
                                  xn, F6, F, W, PH, K, u[i, j], zx[i, j], zp1[i, j], zp2[i, j],
                                  out)
            if code == AUG_SINGULAR:
                st = STATUS_DIVERGED
                last = j
                break
            res[i, j, 0] = out[0]
            res[i, j, 1] = out[1]
            for c in range(3):
                kh[i, j, c] = out[2 + c]
                ksd[i, j, c] = out[5 + c]
            if code == AUG_DIVERGED:
                st = STATUS_DIVERGED
                last = j + 1
                break
        for j in range(last, n):
            res[i, j, 0] = nan
            res[i, j, 1] = nan
            est[i, j, 0] = nan
            est[i, j, 1] = nan
            for c in range(3):
                kh[i, j, c] = nan
                ksd[i, j, c] = nan
        status[i] = st


def ekf_aug_batch(plant: PlantParams, u_v, x_m, p1_pa, p2_pa, dt_s, q_diag, r_diag, p0_diag,
                  x0, leak_q, leak_p0, leak_x0=(0.0, 0.0, 0.0), v0_mps=1e-3, dp_floor_pa=1e4,
                  end_stops=True):
    """Run the leak-augmented EKF on k trials at once (numba, parallel over trials).

    Parameters
    ----------
    plant, u_v, x_m, p1_pa, p2_pa, dt_s, v0_mps, dp_floor_pa, end_stops
        As `methods.ekf.kernel.ekf_batch`.
    q_diag, p0_diag : 6 variances, x0 : (6,) or (k, 6)
        Process noise per step, initial covariance and initial prior of the six plant states
        (SI, as `ekf_batch`; a NaN entry of x0 for x, p1 or p2 takes the first measurement).
    r_diag : 3 variances
        Measurement noise [x, p1, p2] (m^2, Pa^2, Pa^2).
    leak_q, leak_p0 : 3 variances each
        Random-walk variance per step and initial variance of [k_el1, k_el2, k_i], in
        (1e-12 m^3/(s Pa))^2.
    leak_x0 : 3 floats
        Initial leak coefficients (1e-12 m^3/(s Pa)), >= 0.

    Returns
    -------
    residual : (k, n, 2) float32   a-priori pressure residuals [e1, e2] (Pa)
    p_hat : (k, n, 2) float32      prior pressure estimates [p1, p2] (Pa)
    k_hat : (k, n, 3) float32      posterior [k_el1, k_el2, k_i] after the clamp (1e-12 m^3/(s Pa))
    k_sd : (k, n, 3) float32       sqrt of their posterior variances (1e-12 m^3/(s Pa))
    status : (k,) int8             0 ok, 1 diverged (outputs NaN from then on), as `ekf_batch`
    """
    u, zx, zp1, zp2 = check_inputs(u_v, x_m, p1_pa, p2_pa, dt_s, v0_mps, dp_floor_pa)
    k, n = u.shape
    sc = np.array(SCALE_AUG)
    qs = np.concatenate([variances("q_diag", q_diag, 6), variances("leak_q", leak_q, 3) * K_UNIT ** 2])
    p0s = np.concatenate([variances("p0_diag", p0_diag, 6),
                          variances("leak_p0", leak_p0, 3) * K_UNIT ** 2])
    qs = qs / sc ** 2
    p0s = p0s / sc ** 2
    rs = variances("r_diag", r_diag, 3) / sc[[3, 1, 2]] ** 2
    kx0 = np.asarray(leak_x0, dtype=np.float64).reshape(-1)
    if kx0.shape != (3,) or not np.all(np.isfinite(kx0)) or np.any(kx0 < 0):
        raise ConfigError("method.leak_x0", list(np.atleast_1d(leak_x0)),
                          "must be 3 finite coefficients >= 0")
    x0a = np.asarray(x0, dtype=np.float64)
    if x0a.shape == (6,):
        x0a = np.broadcast_to(x0a, (k, 6))
    if x0a.shape != (k, 6):
        raise ConfigError("method.x0", x0a.shape, f"must be (6,) or ({k}, 6)")
    x0full = np.empty((k, N_AUG))
    x0full[:, :6] = x0a
    x0full[:, 6:] = kx0 * K_UNIT
    if n > 0:
        for col, z in ((3, zx), (1, zp1), (2, zp2)):
            bad = np.isnan(x0full[:, col])
            x0full[bad, col] = z[bad, 0]
    res = np.empty((k, n, 2), dtype=np.float32)
    est = np.empty((k, n, 2), dtype=np.float32)
    kh = np.empty((k, n, 3), dtype=np.float32)
    ksd = np.empty((k, n, 3), dtype=np.float32)
    status = np.zeros(k, dtype=np.int8)
    _ekf_aug_kernel(pack_plant(plant), u, zx, zp1, zp2, float(dt_s), qs, rs, p0s, x0full,
                    float(v0_mps), float(dp_floor_pa), bool(end_stops), JAC_NZ, JAC_NNZ,
                    res, est, kh, ksd, status)
    return res, est, kh, ksd, status
