"""The ARX models' streaming form: their state packed into a slice of one float64 array and
the per-sample step (`ARXDetector.stream_step` and `ARXDetector.stream_state`).

The step is `methods.arx.kernel.arx_one_step` per chamber, the one per-sample step of the
batch `predict` too, over rings of the last max(na, nb) + 1 samples. Layout of the state (the
A_* offsets): the orders na1, nb1, na2, nb2, the ring size R, len(theta1), theta1, theta2, then
the doubled rings of p1, p2 (MPa), u (V) and x (mm), 2 R each.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from methods.arx.identify import MM, MPA
from methods.arx.kernel import arx_fill, arx_one_step
from methods.stream_common import ST_ERROR, ST_OK

__all__ = ["pack_state", "arx_step"]

A_ORD, A_R, A_M1, A_TH = 0, 4, 5, 6  # orders na1, nb1, na2, nb2; ring size; len(theta1); thetas


def pack_state(orders, theta_p1, theta_p2) -> np.ndarray:
    """The stream state of the models with orders (2, 2) [[na1, nb1], [na2, nb2]] and
    coefficients theta_p1, theta_p2 (`methods.arx.identify.column_names` order)."""
    orders = np.asarray(orders, dtype=np.int64)
    th1 = np.asarray(theta_p1, np.float64)
    th2 = np.asarray(theta_p2, np.float64)
    ring = int(max(max(orders[0]), max(orders[1]))) + 1
    head = np.zeros(A_TH)
    head[A_ORD:A_ORD + 4] = orders.ravel()
    head[A_R], head[A_M1] = ring, th1.size
    return np.concatenate([head, th1, th2, np.zeros(8 * ring)])


@njit(cache=True)
def arx_step(buf, o, j, u, x, p1, p2):
    """`arx_one_step` per chamber on doubled rings of the last R = max(na, nb) + 1 samples
    of p1, p2 (MPa), u (V), x (mm): each sample at rows r and r + R, so that r + R - a never
    wraps. Returns (status, e1, e2, NaN): e = (p - p_hat) * 1e6 (Pa), 0 for j < max(na, nb)
    (as `ARXDetector.residuals`); status ST_ERROR from a non-finite residual on."""
    R = int(buf[o + A_R])
    m1 = int(buf[o + A_M1])
    na1, nb1, na2, nb2 = (int(buf[o + A_ORD]), int(buf[o + A_ORD + 1]), int(buf[o + A_ORD + 2]),
                          int(buf[o + A_ORD + 3]))
    th1 = o + A_TH
    th2 = th1 + m1
    rings = th2 + na2 + 2 * nb2 + 2
    rp1 = buf[rings:rings + 2 * R]
    rp2 = buf[rings + 2 * R:rings + 4 * R]
    ru = buf[rings + 4 * R:rings + 6 * R]
    rx = buf[rings + 6 * R:rings + 8 * R]
    slot = j % R
    now = slot + R
    vx = x / MM
    if math.isnan(vx):  # a skipped sample: the position is held (as the batch's residuals)
        vx = rx[now - 1]
    ru[slot] = ru[slot + R] = u
    rx[slot] = rx[slot + R] = vx
    e1 = _chamber(buf[th1:th2], na1, nb1, rp1, ru, rx, slot, R, j, p1 / MPA)
    e2 = _chamber(buf[th2:rings], na2, nb2, rp2, ru, rx, slot, R, j, p2 / MPA)
    skipped = math.isnan(p1) or math.isnan(p2) or math.isnan(x)
    st = ST_OK if (skipped or (math.isfinite(e1) and math.isfinite(e2))) else ST_ERROR
    return st, e1, e2, np.float64(np.nan)


@njit(cache=True, inline="always")
def _chamber(theta, na, nb, rp, ru, rx, slot, R, j, v):
    """One chamber's residual (Pa) at sample j with measured v (MPa): 0 for j < max(na, nb),
    NaN at a skipped sample (NaN v), whose ring slot then takes `arx_fill`'s value."""
    now = slot + R
    L = max(na, nb)
    pred = np.nan
    if j >= L:
        pred = arx_one_step(theta, na, nb, rp, ru, rx, now)
    if math.isnan(v):
        rp[slot] = rp[slot + R] = arx_fill(rp[now - 1], pred, j, L) if j > 0 else v
        return np.nan
    rp[slot] = rp[slot + R] = v
    return (v - pred) * MPA if j >= L else 0.0
