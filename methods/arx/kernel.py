"""The ARX models' one-step prediction: `arx_one_step`, the one per-sample step of the batch
`predict` and of the stream (`methods.arx.stream`)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["arx_fill", "arx_one_step", "predict"]


@njit(cache=True, inline="always")
def arx_one_step(theta, na, nb, p, u, x, j):
    """The one-step prediction p_hat(j) of one chamber (units of p): theta[-1] (the constant),
    then + theta * p(j - a) for a = 1..na, + theta * u(j - b) for b = 1..nb and + theta *
    x(j - c) for c = 0..nb, added in this order (each product rounded, then added). The one
    per-sample step of `predict` and of the stream (`methods.arx.stream`)."""
    acc = theta[na + 2 * nb + 1]
    k = 0
    for a in range(1, na + 1):
        acc += theta[k] * p[j - a]
        k += 1
    for b in range(1, nb + 1):
        acc += theta[k] * u[j - b]
        k += 1
    for c in range(0, nb + 1):
        acc += theta[k] * x[j - c]
        k += 1
    return acc


@njit(cache=True, inline="always")
def arx_fill(previous, pred, j, L):
    """The value a skipped (NaN) sample j (> 0) of a pressure takes as a regressor of the later
    samples: the model's own prediction ``pred`` once it exists (j >= L = max(na, nb)), else
    the sample before, ``previous`` (the one rule of `predict` and of the stream)."""
    if j >= L:
        return pred
    return previous


@njit(parallel=True, cache=True)
def _predict_kernel(p, u, x, theta, na, nb, out):
    k, n = p.shape
    L = max(na, nb)
    for i in prange(k):
        for j in range(n):
            out[i, j] = arx_one_step(theta, na, nb, p[i], u[i], x[i], j) if j >= L else np.nan
            if math.isnan(p[i, j]) and j > 0:
                p[i, j] = arx_fill(p[i, j - 1], out[i, j], j, L)


def predict(p, u, x, theta, na: int, nb: int) -> np.ndarray:
    """One-step predictions (k, n) in the units of p; NaN for t < max(na, nb) (numba, parallel
    over trials; `arx_one_step` per sample). A NaN sample of p (a skipped sample,
    `methods.bad_samples`) enters the later predictions as `arx_fill` says; u and x must
    already be finite there (held by the caller)."""
    p, u, x = (np.ascontiguousarray(a, dtype=np.float64) for a in (p, u, x))
    if np.isnan(p).any():
        p = p.copy()  # the kernel fills the skipped samples in place
    out = np.empty(p.shape)
    _predict_kernel(p, u, x, np.ascontiguousarray(theta, dtype=np.float64), int(na), int(nb), out)
    return out
