"""The two covariance halves of an EKF sample in scaled units, shared by the filters.

`update_joseph`: the measurement update for z = [x, p1, p2] (H picks states 3, 1, 2), by the
paper's EKF (`methods.ekf.kernel`) and the leak-augmented EKF (`methods.ekf_aug.kernel`); its
gain and first Joseph half (`gain_and_state`, `minus_gain`) by the bank's filters too.
`predict_sparse`: the prediction through a Jacobian whose rows have a few structural non-zeros
each, listed per row, by those two and the hypothesis filters of the bank
(`methods.mh_ekf.model`, whose H has bias columns).
"""
from __future__ import annotations

import math

from numba import njit

__all__ = ["gain_and_state", "minus_gain", "predict_sparse", "update_joseph"]


@njit(cache=True, inline="always")
def predict_sparse(x, xn, P, F, W, qs, sc, nz, nnz, pmax):
    """The prior of the next sample, in place; True if it is finite and |p1|, |p2| <= pmax.

    x (n,) <- xn (n,), the predicted state (SI); F (n, n) the SI Jacobian of the step, rescaled
    here to the covariance's units (F[a, b] sc[b] / sc[a], sc (n,) the SI value of one scaled
    unit of each state); P (n, n) <- F P F^T + diag(qs), the scaled covariance, over the
    structural non-zeros of F's rows (row a's are nz[a, :nnz[a]]); W (n, n) scratch (F P).
    pmax (Pa) bounds the chamber pressures, states 1 and 2.
    """
    n = x.shape[0]
    for a in range(n):
        x[a] = xn[a]
    for a in range(n):
        for t in range(nnz[a]):
            b = nz[a, t]
            F[a, b] *= sc[b] / sc[a]
    # W = F P over the structural non-zeros of F's rows: row a of W is the sum of P's rows c
    # times F[a, c], added in the order of nz (each entry's sum in the same order as a dot
    # product over nz would take, so the same to the bit), over contiguous rows
    for a in range(n):
        for b in range(n):
            W[a, b] = 0.0
        for t in range(nnz[a]):
            c = nz[a, t]
            f = F[a, c]
            for b in range(n):
                W[a, b] += f * P[c, b]
    tot = 0.0
    for a in range(n):
        for b in range(a, n):
            acc = 0.0
            for t in range(nnz[b]):
                c = nz[b, t]
                acc += W[a, c] * F[b, c]
            if a == b:
                acc += qs[a]
            P[a, b] = acc
            P[b, a] = acc
            tot += acc
    for a in range(n):
        tot += x[a]
    return math.isfinite(tot) and abs(x[1]) <= pmax and abs(x[2]) <= pmax


@njit(cache=True, inline="always")
def gain_and_state(x, PH, K, sc, es0, es1, es2, i00, i01, i02, i11, i12, i22):
    """K (n, 3) <- P H^T S^-1 and x (n,) SI += sc K e_s, for z = [x, p1, p2]: es0, es1, es2 the
    innovation in scaled units (e / sc of its state); i00 ... i22 the upper triangle of S^-1
    (S = H P H^T + R, scaled; `methods.ekf.kernel.innovation_inverse`); PH (n, 3) = P H^T;
    sc (n,) the SI value of one scaled unit of each state."""
    for a in range(x.shape[0]):
        k0 = PH[a, 0] * i00 + PH[a, 1] * i01 + PH[a, 2] * i02
        k1 = PH[a, 0] * i01 + PH[a, 1] * i11 + PH[a, 2] * i12
        k2 = PH[a, 0] * i02 + PH[a, 1] * i12 + PH[a, 2] * i22
        K[a, 0] = k0
        K[a, 1] = k1
        K[a, 2] = k2
        x[a] += sc[a] * (k0 * es0 + k1 * es1 + k2 * es2)


@njit(cache=True, inline="always")
def minus_gain(W, P, K, PH):
    """W (n, n) <- (I - K H) P = P - K (P H^T)^T, the first half of the Joseph form."""
    n = P.shape[0]
    for a in range(n):
        for b in range(n):
            W[a, b] = P[a, b] - (K[a, 0] * PH[b, 0] + K[a, 1] * PH[b, 1]
                                 + K[a, 2] * PH[b, 2])


@njit(cache=True, inline="always")
def update_joseph(x, P, PH, K, W, sc, rs, es0, es1, es2, i00, i01, i02, i11, i12, i22):
    """The measurement update of z = [x, p1, p2] (H picks states 3, 1, 2), in place:
    `gain_and_state`, then P <- (I - K H) P (I - K H)^T + K R K^T (Joseph form, kept
    symmetric; rs (3,) the scaled measurement variances; W (n, n) scratch, `minus_gain`).
    A filter whose H has more columns (the bank's biases, `methods.mh_ekf.model`) uses the two
    halves and its own last step."""
    gain_and_state(x, PH, K, sc, es0, es1, es2, i00, i01, i02, i11, i12, i22)
    minus_gain(W, P, K, PH)
    n = x.shape[0]
    for a in range(n):
        for b in range(a, n):
            val = (W[a, b] - (W[a, 3] * K[b, 0] + W[a, 1] * K[b, 1] + W[a, 2] * K[b, 2])
                   + K[a, 0] * rs[0] * K[b, 0] + K[a, 1] * rs[1] * K[b, 1]
                   + K[a, 2] * rs[2] * K[b, 2])
            P[a, b] = val
            P[b, a] = val
