"""The prediction half of an augmented EKF's sample over a sparse Jacobian, shared by the
leak-augmented EKF (`methods.ekf_aug.kernel`) and the hypothesis filters of the bank
(`methods.mh_ekf.model`): both propagate a scaled covariance through a Jacobian whose rows
have a few structural non-zeros each, listed per row.
"""
from __future__ import annotations

import math

from numba import njit

__all__ = ["predict_sparse"]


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
    # W = F P over the structural non-zeros of F's rows
    for a in range(n):
        for b in range(n):
            acc = 0.0
            for t in range(nnz[a]):
                c = nz[a, t]
                acc += F[a, c] * P[c, b]
            W[a, b] = acc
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
