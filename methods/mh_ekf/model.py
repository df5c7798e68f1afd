"""One filter of the multiple-hypothesis bank: the working EKF's model with an unknown load
force and one fault parameter, and its per-sample step.

State (0-based, SI): the six states of `methods.ekf.kernel` [xsp, p1, p2, x, v, xspd], then
    6 f_l    unknown load force on the ram (N), a random walk
    7 theta  the hypothesis' fault parameter, a random walk starting at 0 (unused, fixed at 0,
             for h = none)
Hypotheses h (the label codes of `datasets.faults.CODES`) and how theta enters, matching how
the simulator injects each fault (`datasets.simulator`, `datasets.kernel`):
    0 none         -
    1 external_1   k_el1 (m^3/(s Pa)):  q = theta (p1 - pe) out of chamber 1
    2 external_2   k_el2 (m^3/(s Pa)):  q = theta (p2 - pe) out of chamber 2
    3 internal     k_i (m^3/(s Pa)):    q = theta (p1 - p2) from chamber 1 into chamber 2
    4 bias_p1      b_p1 (Pa):           measured p1 = p1 + theta
    5 bias_p2      b_p2 (Pa):           measured p2 = p2 + theta
    6 bias_x       b_x (m):             measured x = x + theta
    7 supply_drop  d_s (1):             the valve sees the supply (1 - theta) ps
Every fault of `datasets.faults` has a fixed direction (a leak flows out, a transducer reads
high, the supply falls), so theta is projected onto theta >= 0 after each update (P is kept),
as the leak-augmented EKF clamps its coefficients.

Model (forward Euler, T = dt): the working EKF's (`methods.ekf.kernel.model_step`, the same
valve, friction and end-stop laws) with f_a = A (p1 - p2) + f_l in the friction and
acceleration equations (the simulator's drive force), the leak flow of h in the pressure
equations and the supply of h in the valve flows. Measurement z = [x, p1, p2] with the bias of
h added to its channel.

The covariance is propagated in scaled units (the six states as `methods.ekf.kernel.SCALE`,
f_l in 100 N, theta in `THETA_SCALE[h]`); a Kalman filter is invariant under a diagonal change
of units, so this only keeps the rounding small. The Jacobian has at most 6 structural
non-zeros per row (`JAC_NZ`), the same for every h.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from methods.ekf.covariance import gain_and_state, minus_gain, predict_sparse
from methods.ekf.kernel import (I_A, I_BETA, I_D, I_DM, I_FSL, I_FST, I_KSP, I_M, I_PE, I_PS,
                                I_STRIB, I_V10, I_V20, I_VC, I_WN, I_XMAX, I_XMIN, SCALE,
                                end_stop_project)

__all__ = ["HYPOTHESES", "N_HYP", "N_ST", "LOAD_SCALE", "THETA_SCALE", "THETA_UNITS", "JAC_NZ",
           "JAC_NNZ", "F_OK", "F_SINGULAR", "F_DIVERGED", "H_NONE", "H_EL1", "H_EL2", "H_INT",
           "H_BP1", "H_BP2", "H_BX", "H_SUPPLY", "model_mh", "filter_sample"]

HYPOTHESES = ("none", "external_1", "external_2", "internal", "bias_p1", "bias_p2", "bias_x",
              "supply_drop")  # index = label code (datasets.faults.CODES)
H_NONE, H_EL1, H_EL2, H_INT, H_BP1, H_BP2, H_BX, H_SUPPLY = range(8)
N_HYP = 8
N_ST = 8
LOAD_SCALE = 1e2  # N: one scaled unit of f_l
# one scaled unit of theta per hypothesis; a bias's is its channel's measurement unit, so the
# measurement matrix holds 1 in scaled units too
THETA_SCALE = (1.0, 1e-12, 1e-12, 1e-12, SCALE[1], SCALE[2], SCALE[3], 1e-2)
THETA_UNITS = ("", "m^3/(s Pa)", "m^3/(s Pa)", "m^3/(s Pa)", "Pa", "Pa", "m", "1")

JAC_NZ = np.array([
    [0, 5, -1, -1, -1, -1],
    [0, 1, 2, 3, 4, 7],
    [0, 1, 2, 3, 4, 7],
    [3, 4, -1, -1, -1, -1],
    [1, 2, 4, 6, -1, -1],
    [0, 5, -1, -1, -1, -1],
    [6, -1, -1, -1, -1, -1],
    [7, -1, -1, -1, -1, -1],
], dtype=np.int64)
JAC_NNZ = (JAC_NZ >= 0).sum(axis=1).astype(np.int64)

F_OK, F_SINGULAR, F_DIVERGED = 0, 1, 2


@njit(cache=True, inline="always")
def _ssqrt(y):
    return math.copysign(math.sqrt(abs(y)), y)


@njit(cache=True)
def model_mh(h, x, u, prm, dt, v0, dp_floor, xn, F, want_jac):
    """One Euler step x -> xn (8 states, SI) under hypothesis h and, if want_jac, its SI
    Jacobian into F (8, 8). The valve, friction and chamber laws are `model_step`'s."""
    xsp, p1, p2, pos, v, xspd, fl, th = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    A = prm[I_A]
    m = prm[I_M]
    beta = prm[I_BETA]
    ps = prm[I_PS]
    pe = prm[I_PE]
    vc = prm[I_VC]
    wn = prm[I_WN]
    dm = prm[I_DM]
    fst = prm[I_FST]
    fsl = prm[I_FSL]
    a = prm[I_STRIB]
    d = prm[I_D]
    ps_eff = ps * (1.0 - th) if h == H_SUPPLY else ps

    if xsp >= 0.0:
        dp1 = ps_eff - p1
        dp2 = p2 - pe
        sg1 = -1.0
        sg2 = 1.0
        dd1 = -ps  # d(dp1)/d(theta) under supply_drop
        dd2 = 0.0
    else:
        dp1 = p1 - pe
        dp2 = ps_eff - p2
        sg1 = 1.0
        sg2 = -1.0
        dd1 = 0.0
        dd2 = -ps
    r1 = _ssqrt(dp1)
    r2 = _ssqrt(dp2)
    q1 = vc * xsp * r1
    q2 = vc * xsp * r2
    V1 = prm[I_V10] + A * (pos - prm[I_XMIN])
    V2 = prm[I_V20] + A * (prm[I_XMAX] - pos)
    g1 = dt * beta / V1
    g2 = dt * beta / V2
    # leak flow out of chamber 1 and 2, and their derivatives by p1, p2, theta
    out1 = 0.0
    out2 = 0.0
    o1p1 = o1p2 = o1t = o2p1 = o2p2 = o2t = 0.0
    if h == H_EL1:
        out1 = th * (p1 - pe)
        o1p1 = th
        o1t = p1 - pe
    elif h == H_EL2:
        out2 = th * (p2 - pe)
        o2p2 = th
        o2t = p2 - pe
    elif h == H_INT:
        out1 = th * (p1 - p2)
        out2 = -out1
        o1p1 = th
        o1p2 = -th
        o1t = p1 - p2
        o2p1 = -th
        o2p2 = th
        o2t = -(p1 - p2)
    b1 = q1 - A * v - out1
    b2 = A * v - q2 - out2

    fa = A * (p1 - p2) + fl  # the drive force with the load, as the simulator's
    av = abs(v)
    if av > v0:
        mode = 0
        ex = math.exp(-av / a)
        fc = (fsl + (fst - fsl) * ex) * math.copysign(1.0, v) + d * v
    elif abs(fa) < fst:
        mode = 1
        ex = 0.0
        fc = fa
    else:
        mode = 2
        ex = 0.0
        fc = fst * math.copysign(1.0, fa)
    wn2 = wn * wn

    xn[0] = xsp + dt * xspd
    xn[1] = p1 + g1 * b1
    xn[2] = p2 + g2 * b2
    xn[3] = pos + dt * v
    xn[4] = v + dt / m * (fa - fc)
    xn[5] = xspd + dt * (-2.0 * dm * wn * xspd - wn2 * xsp + prm[I_KSP] * wn2 * u)
    xn[6] = fl
    xn[7] = th

    if not want_jac:
        return
    for i in range(N_ST):
        for j in range(N_ST):
            F[i, j] = 0.0
    h1 = 0.5 / math.sqrt(max(abs(dp1), dp_floor))
    h2 = 0.5 / math.sqrt(max(abs(dp2), dp_floor))
    F[0, 0] = 1.0
    F[0, 5] = dt
    F[1, 0] = g1 * vc * r1
    F[1, 1] = 1.0 + g1 * vc * xsp * sg1 * h1 - g1 * o1p1
    F[1, 2] = -g1 * o1p2
    F[1, 3] = -g1 * A / V1 * b1
    F[1, 4] = -g1 * A
    F[1, 7] = g1 * (vc * xsp * h1 * dd1 - o1t) if h == H_SUPPLY else -g1 * o1t
    F[2, 0] = -g2 * vc * r2
    F[2, 1] = -g2 * o2p1
    F[2, 2] = 1.0 - g2 * vc * xsp * sg2 * h2 - g2 * o2p2
    F[2, 3] = g2 * A / V2 * b2
    F[2, 4] = g2 * A
    F[2, 7] = -g2 * (vc * xsp * h2 * dd2 + o2t) if h == H_SUPPLY else -g2 * o2t
    F[3, 3] = 1.0
    F[3, 4] = dt
    F[4, 4] = 1.0
    if mode == 0:
        F[4, 1] = dt * A / m
        F[4, 2] = -dt * A / m
        F[4, 6] = dt / m
        F[4, 4] = 1.0 - dt / m * (d - (fst - fsl) / a * ex)
    elif mode == 2:
        F[4, 1] = dt * A / m
        F[4, 2] = -dt * A / m
        F[4, 6] = dt / m
    F[5, 0] = -dt * wn2
    F[5, 5] = 1.0 - 2.0 * dt * dm * wn
    F[6, 6] = 1.0
    F[7, 7] = 1.0


@njit(cache=True)
def filter_sample(h, prm, qs, rs, sc, dt, v0, dp_floor, end_stops, pmax, nz, nnz, x, P, xn, F,
                  W, PH, K, u, zx, zp1, zp2, out):
    """One sample of hypothesis h's filter, in place: the update with z = [zx, zp1, zp2]
    (m, Pa, Pa) and the prediction with u (V).

    x (8,) SI prior in, next prior out; P (8, 8) scaled prior covariance likewise; qs (8,) the
    scaled process variances, rs (3,) the scaled measurement variances, sc (8,) the scale of
    each state (SI per scaled unit); xn, F, W (8, 8), PH, K (8, 3) scratch.
    out[0:2] = the a-priori pressure innovations e1, e2 (Pa, the bias of h removed);
    out[2] = ln det S (S in scaled units: the change of units adds the same constant to every
    filter's); out[3] = e^T S^-1 e.
    A NaN in zx, zp1 or zp2 marks a skipped sample: no update, out NaN, the prior predicted.
    Returns F_OK; F_SINGULAR (S not positive definite or not finite: nothing of this sample is
    valid); F_DIVERGED (the new prior is non-finite or |p| > pmax; this sample's outputs valid).
    """
    c0 = 1.0 if h == H_BX else 0.0
    c1 = 1.0 if h == H_BP1 else 0.0
    c2 = 1.0 if h == H_BP2 else 0.0
    if math.isnan(zx) or math.isnan(zp1) or math.isnan(zp2):
        for c in range(4):
            out[c] = np.nan
    else:
        th = x[7]
        e0 = zx - x[3] - c0 * th
        e1 = zp1 - x[1] - c1 * th
        e2 = zp2 - x[2] - c2 * th
        out[0] = e1
        out[1] = e2
        for a in range(N_ST):
            PH[a, 0] = P[a, 3] + c0 * P[a, 7]
            PH[a, 1] = P[a, 1] + c1 * P[a, 7]
            PH[a, 2] = P[a, 2] + c2 * P[a, 7]
        s00 = PH[3, 0] + c0 * PH[7, 0] + rs[0]
        s01 = PH[1, 0] + c1 * PH[7, 0]
        s02 = PH[2, 0] + c2 * PH[7, 0]
        s11 = PH[1, 1] + c1 * PH[7, 1] + rs[1]
        s12 = PH[2, 1] + c2 * PH[7, 1]
        s22 = PH[2, 2] + c2 * PH[7, 2] + rs[2]
        k00 = s11 * s22 - s12 * s12
        k01 = s02 * s12 - s01 * s22
        k02 = s01 * s12 - s02 * s11
        det = s00 * k00 + s01 * k01 + s02 * k02
        if not (det > 0.0) or not math.isfinite(det):
            return F_SINGULAR
        idet = 1.0 / det
        i00 = k00 * idet
        i01 = k01 * idet
        i02 = k02 * idet
        i11 = (s00 * s22 - s02 * s02) * idet
        i12 = (s01 * s02 - s00 * s12) * idet
        i22 = (s00 * s11 - s01 * s01) * idet
        es0 = e0 / SCALE[3]
        es1 = e1 / SCALE[1]
        es2 = e2 / SCALE[2]
        nis = (es0 * (i00 * es0 + i01 * es1 + i02 * es2)
               + es1 * (i01 * es0 + i11 * es1 + i12 * es2)
               + es2 * (i02 * es0 + i12 * es1 + i22 * es2))
        out[2] = math.log(det)
        out[3] = nis
        gain_and_state(x, PH, K, sc, es0, es1, es2, i00, i01, i02, i11, i12, i22)
        # Joseph form with the hypothesis' H: W = (I - K H) P, then W (I - K H)^T + K R K^T
        minus_gain(W, P, K, PH)
        for a in range(N_ST):
            w0 = W[a, 3] + c0 * W[a, 7]
            w1 = W[a, 1] + c1 * W[a, 7]
            w2 = W[a, 2] + c2 * W[a, 7]
            for b in range(a, N_ST):
                val = (W[a, b] - (w0 * K[b, 0] + w1 * K[b, 1] + w2 * K[b, 2])
                       + K[a, 0] * rs[0] * K[b, 0] + K[a, 1] * rs[1] * K[b, 1]
                       + K[a, 2] * rs[2] * K[b, 2])
                P[a, b] = val
                P[b, a] = val
        if h != H_NONE and x[7] < 0.0:  # a fault of fixed direction: project onto theta >= 0
            x[7] = 0.0

    # ---- predict with u ----
    model_mh(h, x, u, prm, dt, v0, dp_floor, xn, F, True)
    if end_stops:
        end_stop_project(xn, prm)
    if not predict_sparse(x, xn, P, F, W, qs, sc, nz, nnz, pmax):
        return F_DIVERGED
    return F_OK
