"""The ARX models' one-step prediction: `arx_one_step`, the one per-sample step of the batch
`predict` and of the stream (`methods.arx.stream`)."""
from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["arx_one_step", "predict"]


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


@njit(parallel=True, cache=True)
def _predict_kernel(p, u, x, theta, na, nb, out):
    k, n = p.shape
    L = max(na, nb)
    for i in prange(k):
        for j in range(n):
            out[i, j] = arx_one_step(theta, na, nb, p[i], u[i], x[i], j) if j >= L else np.nan


def predict(p, u, x, theta, na: int, nb: int) -> np.ndarray:
    """One-step predictions (k, n) in the units of p; NaN for t < max(na, nb) (numba, parallel
    over trials; `arx_one_step` per sample). A skipped sample (NaN in p or x,
    `methods.bad_samples`) makes the predictions whose regressors hold it NaN: those of the
    max(na, nb) samples after it."""
    p, u, x = (np.ascontiguousarray(a, dtype=np.float64) for a in (p, u, x))
    out = np.empty(p.shape)
    _predict_kernel(p, u, x, np.ascontiguousarray(theta, dtype=np.float64), int(na), int(nb), out)
    return out
