"""The bank of eight hypothesis filters (`methods.mh_ekf.model`) and its likelihood score: one
sample (`bank_sample`, the step of the batch kernel and of the stream) and the batch over k
trials (`mh_ekf_batch`, numba, parallel over trials).

Per sample t and hypothesis h (e_h, S_h the filter's innovation [x, p1, p2] and its covariance,
`filter_sample`; a skipped sample leaves L_h unchanged):
    l_h(t)    the innovation's log-likelihood up to a constant shared by every hypothesis:
              Gaussian, -(1/2) (e^T S^-1 e + ln det S), for nu = 0; for nu > 0 a multivariate
              Student t with nu degrees of freedom and scale S,
              -((nu + 3) / 2) ln(1 + e^T S^-1 e / nu) - (1/2) ln det S, whose heavy tail keeps
              a few gross innovations (the model's misfit at a stick-slip reversal) from
              deciding between hypotheses
    L_h(t)    a L_h(t - 1) + l_h(t),  a = exp(-dt / forget_s), L_h(-1) = 0: the log-likelihood
              of h over an exponentially forgetting window of time constant forget_s (s)
    g_h(t)    L_h(t) - L_none(t), h = 1..7: the log-likelihood ratio of h against none
    g(t)      max_h g_h(t); kind(t) = argmax_h g_h(t) (ties to the lowest code)
    s(t)      asinh(g(t) / g0), the score thresholded (g0 = score_scale > 0): a monotone map
              of g (the same alarms at the mapped threshold), linear below g0 and logarithmic
              above, so that the per-trial healthy maxima, a cluster near 0 (trials whose fault
              filters never beat none) and a power-law tail, have a tail the calibration's
              Gumbel law can extrapolate
A fault filter that diverges (or whose S stops being positive definite) is dropped from the
bank for the rest of the trial (g_h = -inf); the trial diverges only with the `none` filter.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from datasets.errors import ConfigError
from datasets.plant import PlantParams
from methods.ekf.kernel import (I_PS, SCALE, STATUS_DIVERGED, STATUS_OK, check_inputs,
                                pack_plant, variances)
from methods.mh_ekf.model import (F_DIVERGED, F_OK, F_SINGULAR, JAC_NNZ, JAC_NZ, LOAD_SCALE,
                                  N_HYP, N_ST, THETA_SCALE, filter_sample)

__all__ = ["N_OUT", "O_E1", "O_E2", "O_SCORE", "O_KIND", "O_LLR", "O_THETA", "O_LOAD", "O_P",
           "B_OK", "B_SINGULAR", "B_DIVERGED", "scales", "scaled_variances", "bank_sample",
           "decay_factor", "initial_state", "mh_ekf_batch"]

# bank_sample's outputs: e1, e2 of `none` (Pa), score, kind, g_1..g_7, theta_0..theta_7 (SI,
# the posterior after the projection = the next prior: random walks), f_l of `none` (N), its prior
# p1, p2 of this sample (Pa)
O_E1, O_E2, O_SCORE, O_KIND, O_LLR, O_THETA, O_LOAD, O_P = 0, 1, 2, 3, 4, 11, 19, 20
N_OUT = 22
B_OK, B_SINGULAR, B_DIVERGED = F_OK, F_SINGULAR, F_DIVERGED


def scales() -> np.ndarray:
    """(N_HYP, N_ST) SI value of one scaled unit of each state of each hypothesis' filter."""
    sc = np.empty((N_HYP, N_ST))
    sc[:, :6] = SCALE
    sc[:, 6] = LOAD_SCALE
    sc[:, 7] = THETA_SCALE
    return sc


def scaled_variances(q_diag, p0_diag, load_q, load_p0, fault_q, fault_p0):
    """(qs, p0s), each (N_HYP, N_ST): the scaled process variances per step and initial
    variances of every filter (theta's 0 for none). fault_q, fault_p0: 7 variances each in the
    hypotheses' own units squared (`methods.mh_ekf.model.THETA_UNITS`)."""
    sc = scales()
    out = []
    for plant_v, load_v, fault_v, names in ((q_diag, load_q, fault_q, ("q_diag", "load_q", "fault_q")),
                                            (p0_diag, load_p0, fault_p0,
                                             ("p0_diag", "load_p0", "fault_p0"))):
        arr = np.zeros((N_HYP, N_ST))
        arr[:, :6] = variances(names[0], plant_v, 6)
        arr[:, 6] = variances(names[1], [load_v], 1)[0]
        arr[1:, 7] = variances(names[2], fault_v, N_HYP - 1)
        out.append(arr / sc ** 2)
    return out[0], out[1]


@njit(cache=True)
def bank_sample(prm, qs, rs, sc, dt, v0, dp_floor, end_stops, pmax, decay, nu, g0, nz, nnz, X, P,
                L,
                alive, xn, F, W, PH, K, fo, u, zx, zp1, zp2, out):
    """One sample of the bank, in place: every live filter's `filter_sample`, then the forgetting
    log-likelihoods L (N_HYP,), the score and the kind into out (N_OUT, the O_* layout).

    X (N_HYP, N_ST) SI priors, P (N_HYP, N_ST, N_ST) scaled covariances, alive (N_HYP,) 1/0;
    qs, sc (N_HYP, N_ST); xn, F, W, PH, K, fo (4,) scratch. Returns B_OK, B_SINGULAR (the none
    filter's S: nothing of this sample is valid) or B_DIVERGED (the none filter diverged; this
    sample's outputs valid).
    """
    skipped = math.isnan(zx) or math.isnan(zp1) or math.isnan(zp2)
    code = B_OK
    for h in range(N_HYP):
        if alive[h] == 0.0:
            continue
        if h == 0:
            out[O_P] = X[0, 1]
            out[O_P + 1] = X[0, 2]
        c = filter_sample(h, prm, qs[h], rs, sc[h], dt, v0, dp_floor, end_stops, pmax, nz, nnz,
                          X[h], P[h], xn, F, W, PH, K, u, zx, zp1, zp2, fo)
        if h == 0:
            if c == F_SINGULAR:
                return B_SINGULAR
            out[O_E1] = fo[0]
            out[O_E2] = fo[1]
            out[O_LOAD] = X[0, 6]
            code = c
        elif c == F_SINGULAR:
            alive[h] = 0.0
            L[h] = -np.inf
            continue
        if not skipped:
            if nu > 0.0:
                ll = -0.5 * (nu + 3.0) * math.log1p(fo[3] / nu) - 0.5 * fo[2]
            else:
                ll = -0.5 * (fo[3] + fo[2])
            L[h] = decay * L[h] + ll
        if h > 0 and c == F_DIVERGED:
            alive[h] = 0.0
            L[h] = -np.inf
    score = -np.inf
    kind = 1
    for h in range(1, N_HYP):
        out[O_THETA + h] = X[h, 7]
        g = L[h] - L[0]
        out[O_LLR + h - 1] = g
        if g > score:
            score = g
            kind = h
    out[O_SCORE] = math.asinh(score / g0)
    out[O_KIND] = kind
    out[O_THETA] = 0.0
    return code


@njit(parallel=True, cache=True)
def _bank_kernel(prm, u, zx, zp1, zp2, dt, qs, rs, p0s, sc, x0, v0, dp_floor, end_stops, decay,
                 nu, g0, nz, nnz, res, score, kind, llr, theta, load, p_hat, status):
    """The batch bank; arguments as `mh_ekf_batch`, covariances already scaled. Outputs NaN (kind
    -1) from the sample after the none filter diverged (from it if its S was singular)."""
    k, n = u.shape
    pmax = 1e3 * prm[I_PS]
    nan = np.nan
    for i in prange(k):
        X = np.empty((N_HYP, N_ST))
        P = np.zeros((N_HYP, N_ST, N_ST))
        L = np.zeros(N_HYP)
        alive = np.ones(N_HYP)
        xn = np.empty(N_ST)
        F = np.empty((N_ST, N_ST))
        W = np.empty((N_ST, N_ST))
        PH = np.empty((N_ST, 3))
        K = np.empty((N_ST, 3))
        fo = np.empty(4)
        out = np.empty(N_OUT)
        for h in range(N_HYP):
            for a in range(N_ST):
                X[h, a] = x0[i, a]
                P[h, a, a] = p0s[h, a]
        st = STATUS_OK
        last = n
        for j in range(n):
            c = bank_sample(prm, qs, rs, sc, dt, v0, dp_floor, end_stops, pmax, decay, nu, g0, nz,
                            nnz, X,
                            P, L, alive, xn, F, W, PH, K, fo, u[i, j], zx[i, j], zp1[i, j],
                            zp2[i, j], out)
            if c == B_SINGULAR:
                st = STATUS_DIVERGED
                last = j
                break
            res[i, j, 0] = out[0]
            res[i, j, 1] = out[1]
            score[i, j] = out[2]
            kind[i, j] = int(out[3])
            for h in range(7):
                llr[i, j, h] = out[4 + h]
            for h in range(N_HYP):
                theta[i, j, h] = out[11 + h]
            load[i, j] = out[19]
            p_hat[i, j, 0] = out[20]
            p_hat[i, j, 1] = out[21]
            if c == B_DIVERGED:
                st = STATUS_DIVERGED
                last = j + 1
                break
        for j in range(last, n):
            res[i, j, 0] = nan
            res[i, j, 1] = nan
            score[i, j] = nan
            kind[i, j] = -1
            for h in range(7):
                llr[i, j, h] = nan
            for h in range(N_HYP):
                theta[i, j, h] = nan
            load[i, j] = nan
            p_hat[i, j, 0] = nan
            p_hat[i, j, 1] = nan
        status[i] = st


def decay_factor(dt_s: float, forget_s: float) -> float:
    """a = exp(-dt / forget_s), the per-sample forgetting of the log-likelihoods."""
    return math.exp(-float(dt_s) / float(forget_s))


def initial_state(x0, k: int, zx, zp1, zp2) -> np.ndarray:
    """(k, N_ST) SI initial priors: x0 (6,) or (k, 6) (NaN entries for x, p1, p2 take the first
    measurement, as `ekf_batch`), load force and theta 0."""
    x0a = np.asarray(x0, dtype=np.float64)
    if x0a.shape == (6,):
        x0a = np.broadcast_to(x0a, (k, 6))
    if x0a.shape != (k, 6):
        raise ConfigError("method.x0", x0a.shape, f"must be (6,) or ({k}, 6)")
    full = np.zeros((k, N_ST))
    full[:, :6] = x0a
    if zx.shape[1] > 0:
        for col, z in ((3, zx), (1, zp1), (2, zp2)):
            bad = np.isnan(full[:, col])
            full[bad, col] = z[bad, 0]
    return full


def mh_ekf_batch(plant: PlantParams, u_v, x_m, p1_pa, p2_pa, dt_s, q_diag, r_diag, p0_diag, x0,
                 load_q, load_p0, fault_q, fault_p0, forget_s, nu=0.0, score_scale=1.0,
                 v0_mps=1e-3, dp_floor_pa=1e4, end_stops=True):
    """Run the bank on k trials at once (numba, parallel over trials).

    Parameters: plant, the (k, n) measurements, dt_s, q_diag, r_diag, p0_diag, x0, v0_mps,
    dp_floor_pa, end_stops as `methods.ekf.kernel.ekf_batch` (SI); load_q, load_p0 the load
    force's random-walk variance per step and initial variance (N^2); fault_q, fault_p0 those
    of the seven fault parameters (`scaled_variances`); forget_s the forgetting time constant
    of the log-likelihoods (s); nu the Student-t degrees of freedom of the innovations'
    likelihood (0: Gaussian); score_scale g0 of the score s = asinh(g / g0).

    Returns residual (k, n, 2) float32 (e1, e2 of none, Pa), score (k, n) float64 (s), kind (k, n)
    int8 (argmax hypothesis, -1 after divergence), llr (k, n, 7) float32 (g_1..g_7), theta (k,
    n, 8) float32 (each filter's fault parameter, SI; 0 for none), load (k, n) float32 (f_l of
    none, N), p_hat (k, n, 2) float32 (prior p1, p2 of none, Pa), status (k,) int8.
    """
    u, zx, zp1, zp2 = check_inputs(u_v, x_m, p1_pa, p2_pa, dt_s, v0_mps, dp_floor_pa)
    k, n = u.shape
    qs, p0s = scaled_variances(q_diag, p0_diag, load_q, load_p0, fault_q, fault_p0)
    sc = scales()
    rs = variances("r_diag", r_diag, 3) / np.array(SCALE)[[3, 1, 2]] ** 2
    x0full = initial_state(x0, k, zx, zp1, zp2)
    res = np.empty((k, n, 2), dtype=np.float32)
    score = np.empty((k, n))
    kind = np.empty((k, n), dtype=np.int8)
    llr = np.empty((k, n, 7), dtype=np.float32)
    theta = np.empty((k, n, N_HYP), dtype=np.float32)
    load = np.empty((k, n), dtype=np.float32)
    p_hat = np.empty((k, n, 2), dtype=np.float32)
    status = np.zeros(k, dtype=np.int8)
    _bank_kernel(pack_plant(plant), u, zx, zp1, zp2, float(dt_s), qs, rs, p0s, sc, x0full,
                 float(v0_mps), float(dp_floor_pa), bool(end_stops),
                 decay_factor(dt_s, forget_s), float(nu),
                 float(score_scale), JAC_NZ, JAC_NNZ, res, score, kind, llr, theta,
                 load, p_hat, status)
    return res, score, kind, llr, theta, load, p_hat, status
