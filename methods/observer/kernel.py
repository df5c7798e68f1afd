"""The observer's numba kernels: `observer_sample`, one sample of the observer, the step of the
batch kernel `observer_batch_kernel` and of the stream (`methods.observer.stream`)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from methods.ekf.kernel import (I_PS, STATUS_DIVERGED, STATUS_OK, end_stop_project, model_step)

__all__ = ["observer_sample", "observer_batch_kernel"]


@njit(cache=True, inline="always")
def observer_sample(prm, K, dt, v0, end_stops, pmax, x, xn, F, u, zx, zp1, zp2, out):
    """One sample of the observer, in place: out[0:2] = the a-priori pressure residuals
    e1, e2 = z - H x^- (Pa); x (6,) SI prior in, next prior out (x^+ = x^- + K e, then the
    model f with u (V), end stops if asked); xn (6,), F (1, 1) scratch. The one per-sample
    step of the batch kernel and of the stream. A NaN in zx, zp1 or zp2 marks a skipped sample
    (`methods.bad_samples`): no correction, e1 = e2 = NaN, the prior predicted through it.
    Returns True if the new prior diverged (non-finite or |p| > pmax)."""
    if math.isnan(zx) or math.isnan(zp1) or math.isnan(zp2):
        out[0] = np.nan
        out[1] = np.nan
    else:
        e0 = zx - x[3]
        e1 = zp1 - x[1]
        e2 = zp2 - x[2]
        out[0] = e1
        out[1] = e2
        for a in range(6):
            x[a] += K[a, 0] * e0 + K[a, 1] * e1 + K[a, 2] * e2
    model_step(x, u, prm, dt, v0, 0.0, xn, F, False)
    if end_stops:
        end_stop_project(xn, prm)
    tot = 0.0
    for a in range(6):
        x[a] = xn[a]
        tot += xn[a]
    return (not math.isfinite(tot)) or abs(x[1]) > pmax or abs(x[2]) > pmax


@njit(parallel=True, cache=True)
def observer_batch_kernel(prm, u, zx, zp1, zp2, dt, K, x0, v0, end_stops, res, est, status):
    """The observer on k trials: res (k, n, 2) a-priori pressure innovations (Pa), est (k, n, 2)
    prior pressures (Pa), status (k,) 0 ok / 1 diverged (NaN from the sample after it).
    Each sample is one `observer_sample`."""
    k, n = u.shape
    pmax = 1e3 * prm[I_PS]
    nan = np.nan
    for i in prange(k):
        x = np.empty(6)
        xn = np.empty(6)
        F = np.empty((1, 1))
        out = np.empty(2)
        for a in range(6):
            x[a] = x0[i, a]
        st = STATUS_OK
        last = n
        for j in range(n):
            est[i, j, 0] = x[1]
            est[i, j, 1] = x[2]
            bad = observer_sample(prm, K, dt, v0, end_stops, pmax, x, xn, F, u[i, j], zx[i, j],
                                  zp1[i, j], zp2[i, j], out)
            res[i, j, 0] = out[0]
            res[i, j, 1] = out[1]
            if bad:
                st = STATUS_DIVERGED
                last = j + 1
                break
        for j in range(last, n):
            for c in range(2):
                res[i, j, c] = nan
                est[i, j, c] = nan
        status[i] = st
