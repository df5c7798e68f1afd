"""The linear Kalman filter's numba kernels (model and notation: `methods.linear_kf.detector`).

The gains and innovation covariances do not depend on the data (`riccati_step`,
`gain_sequence`; `gain_table` holds the whole infinite sequence in constant size, for the
stream); `lkf_sample` is one sample of the filter on scaled deviations, the step of the batch
kernel `lkf_batch` and of the stream (`methods.linear_kf.stream`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["riccati_step", "gain_steps", "gain_sequence", "gain_table", "lkf_sample",
           "nis_scaled", "lkf_batch"]


@njit(cache=True)
def riccati_step(P, Ad, H, Q, R, eye):
    """(K, S, P_next): the gain K (6, 3) and innovation covariance S (3, 3) at the prior P, and
    the next prior covariance (Joseph-form update, then Ad P^+ Ad^T + Q, symmetrised); scaled
    units. The one step of `gain_sequence` and of `gain_table`."""
    PHt = P @ H.T
    Sj = H @ PHt + R
    Kj = PHt @ np.linalg.inv(Sj)
    IKH = eye - Kj @ H
    P = IKH @ P @ IKH.T + Kj @ R @ Kj.T
    P = Ad @ P @ Ad.T + Q
    P = 0.5 * (P + P.T)
    return Kj, Sj, P


@njit(cache=True)
def gain_steps(Ad, H, Q, R, P0, n, K, S, Ps):
    """`riccati_step` n times from P0 into K (n, 6, 3), S (n, 3, 3) and, if Ps has n rows,
    the priors Ps (n, 7, 7)."""
    nx = Ad.shape[0]
    P = P0.copy()
    eye = np.eye(nx)
    keep = Ps.shape[0] >= n
    for j in range(n):
        if keep:
            Ps[j] = P
        Kj, Sj, P = riccati_step(P, Ad, H, Q, R, eye)
        K[j] = Kj
        S[j] = Sj


def gain_sequence(Ad, H, Q, R, P0, n):
    """Kalman gains K (n, 6, 3) and innovation covariances S (n, 3, 3) of the a-priori filter.

    Joseph-form update, then P^- = Ad P^+ Ad^T + Q; scaled units. Identical for every trial.
    """
    nx, nz = Ad.shape[0], H.shape[0]
    K = np.empty((n, nx, nz))
    S = np.empty((n, nz, nz))
    gain_steps(Ad, H, Q, R, P0, n, K, S, np.empty((0, nx, nx)))
    return K, S


def gain_table(Ad, H, Q, R, P0, max_n: int = 1 << 20):
    """(K (m, 6, 3), S (m, 3, 3), start, period): the gain sequence of `gain_sequence` up to
    the first prior covariance that repeats one before it bit for bit, P_m == P_start. From
    there the recursion repeats itself exactly, so gain j >= m is K[start + (j - start) %
    period] with period = m - start (in floating point the Riccati recursion ends in a short
    cycle, e.g. P_79 == P_65 on the default tuning). A constant-size table of the whole
    infinite sequence, for the stream. RuntimeError if no repeat comes within max_n."""
    n = 256
    nx, nz = Ad.shape[0], H.shape[0]
    while n <= max_n:
        K = np.empty((n, nx, nz))
        S = np.empty((n, nz, nz))
        Ps = np.empty((n, nx, nx))
        gain_steps(Ad, H, Q, R, P0, n, K, S, Ps)
        seen = {}
        for j in range(n):
            key = Ps[j].tobytes()
            if key in seen:
                return K[:j].copy(), S[:j].copy(), seen[key], j - seen[key]
            seen[key] = j
        n *= 4
    raise RuntimeError(f"the Riccati recursion did not repeat within {max_n} steps")


@njit(cache=True, inline="always")
def lkf_sample(Ad, Bd, K, s, sn, zx, zp1, zp2, u, out):
    """One sample of the filter on scaled deviations, in place: out[0:3] = the a-priori
    innovation [x, p1, p2] (scaled), then s^+ = s^- + K e and s^- <- Ad s^+ + Bd u (sn scratch).
    The one per-sample step of `lkf_batch` and of the stream. A NaN in zx, zp1 or zp2 marks a
    skipped sample (`methods.bad_samples`): no correction, out NaN, s predicted through it. The
    data-independent gain schedule still advances: it assumes every sample is measured, so
    after a skip the filter keeps the schedule's gain instead of the slightly larger optimal
    one (suboptimal for a few samples, and as stable as the schedule)."""
    nx = Ad.shape[0]
    if math.isnan(zx) or math.isnan(zp1) or math.isnan(zp2):
        out[0] = np.nan
        out[1] = np.nan
        out[2] = np.nan
    else:
        e0 = zx - s[4]
        e1 = zp1 - s[2]
        e2 = zp2 - s[3]
        out[0] = e0
        out[1] = e1
        out[2] = e2
        for a in range(nx):
            s[a] += K[a, 0] * e0 + K[a, 1] * e1 + K[a, 2] * e2
    for a in range(nx):
        acc = Bd[a, 0] * u
        for b in range(nx):
            acc += Ad[a, b] * s[b]
        sn[a] = acc
    for a in range(nx):
        s[a] = sn[a]


@njit(cache=True)
def nis_scaled(e, Sinv):
    """e^T Sinv e summed as numpy's einsum('c,cd,d->') does: over c, then d, each term
    (e_c Sinv_cd) e_d (the order of `LinearKFDetector`'s batch NIS)."""
    acc = 0.0
    for c in range(3):
        for d in range(3):
            acc += e[c] * Sinv[c, d] * e[d]
    return acc


@njit(parallel=True, cache=True)
def lkf_batch(Ad, Bd, K, zx, zp1, zp2, u, s0, res, est):
    """The filter on k trials (scaled deviations): res (k, n, 3) a-priori innovations and est
    (k, n, 2) prior [p1, p2], both scaled; s0 (k, 6) the initial priors. Parallel over trials;
    each sample is one `lkf_sample`."""
    k, n = u.shape
    nx = Ad.shape[0]
    for i in prange(k):
        s = s0[i].copy()
        sn = np.empty(nx)
        out = np.empty(3)
        for j in range(n):
            est[i, j, 0] = s[2]
            est[i, j, 1] = s[3]
            lkf_sample(Ad, Bd, K[j], s, sn, zx[i, j], zp1[i, j], zp2[i, j], u[i, j], out)
            res[i, j, 0] = out[0]
            res[i, j, 1] = out[1]
            res[i, j, 2] = out[2]
