"""Identification of the ARX models of `methods.arx.detector` (model and method: its module doc):
the regression, a blocked QR of it, the least-squares fit of any nested model and the choice
of orders.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.linalg.lapack

from datasets.errors import ConfigError

__all__ = ["MPA", "MM", "QR_BLOCK_TRIALS", "check_orders", "column_names", "design", "regressors",
           "subset", "tsqr", "solve_subset", "sse_subset", "choose_orders", "signals"]

MPA = 1e6   # Pa per MPa
MM = 1e-3   # m per mm
QR_BLOCK_TRIALS = 4  # trials per QR block


def check_orders(values, key):
    """The sorted distinct orders of ``values`` (a non-empty list of integers >= 1); ConfigError
    naming ``key`` otherwise."""
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__") or len(values) == 0:
        raise ConfigError(key, values, "must be a non-empty list of integers >= 1")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ConfigError(key, list(values), "must be a non-empty list of integers >= 1")
        out.append(int(v))
    return sorted(set(out))


def column_names(na: int, nb: int) -> list[str]:
    """Names of the regressor columns of an (na, nb) model, in the order of `regressors`."""
    return ([f"p(t-{a})" for a in range(1, na + 1)] + [f"u(t-{b})" for b in range(1, nb + 1)]
            + [f"x(t-{c})" for c in range(0, nb + 1)] + ["1"])


def design(p, u, x, na: int, nb: int, start: int) -> np.ndarray:
    """[X y] (k*(n-start), m+1), Fortran order: the regression of one chamber, rows t >= start.

    p, u, x are (k, n) arrays in MPa, V, mm; columns as `column_names(na, nb)`, then y = p(t).
    """
    k, n = p.shape
    if start < max(na, nb):
        raise ValueError("start must be >= max(na, nb)")
    rows = n - start
    cols = [p[:, start - a:n - a] for a in range(1, na + 1)]
    cols += [u[:, start - b:n - b] for b in range(1, nb + 1)]
    cols += [x[:, start - c:n - c] for c in range(0, nb + 1)]
    Xy = np.empty((k * rows, len(cols) + 2), order="F")
    for j, c in enumerate(cols):
        Xy[:, j].reshape(k, rows)[:] = c
    Xy[:, -2] = 1.0
    Xy[:, -1].reshape(k, rows)[:] = p[:, start:]
    return Xy


def regressors(p, u, x, na: int, nb: int, start: int) -> tuple[np.ndarray, np.ndarray]:
    """(X, y) of `design`."""
    Xy = design(p, u, x, na, nb, start)
    return Xy[:, :-1], Xy[:, -1]


def subset(na: int, nb: int, na_max: int, nb_max: int) -> np.ndarray:
    """Columns of the (na, nb) model inside the (na_max, nb_max) regression."""
    idx = list(range(na))
    idx += [na_max + b for b in range(nb)]
    idx += [na_max + nb_max + c for c in range(nb + 1)]
    idx.append(na_max + nb_max + nb_max + 1)
    return np.array(idx)


def tsqr(blocks) -> np.ndarray:
    """R of the QR factorisation of the row-stacked [X y] blocks (an iterable of 2-D arrays).

    Each block is factorised together with the R so far (LAPACK dgeqrf in place); only R is
    kept, so memory is one block. [R; B] is assembled in Fortran order at once: a C-order
    vstack transposed by asfortranarray cost more than the QR itself.
    """
    R = None
    for B in blocks:
        if B.shape[0] == 0:
            continue
        if R is None:
            stack = np.asfortranarray(B)
        else:
            stack = np.empty((R.shape[0] + B.shape[0], B.shape[1]), order="F",
                             dtype=np.result_type(R, B))
            stack[:R.shape[0]] = R
            stack[R.shape[0]:] = B
        qr, _, _, info = scipy.linalg.lapack.dgeqrf(stack, overwrite_a=True)
        if info != 0:
            raise np.linalg.LinAlgError(f"dgeqrf failed (info={info})")
        m = min(qr.shape)
        R = np.triu(qr[:m])
    return R


def solve_subset(R: np.ndarray, cols: np.ndarray):
    """Least squares of y on the columns `cols` from the triangular factor R of [X y]."""
    theta = np.linalg.lstsq(R[:, cols], R[:, -1], rcond=None)[0]
    return theta


def sse_subset(R: np.ndarray, cols: np.ndarray, theta: np.ndarray) -> float:
    """Sum of squared residuals of theta on the rows that R factorises."""
    r = R[:, cols] @ theta - R[:, -1]
    return float(r @ r)


def choose_orders(rmse, na_grid, nb_grid, tolerance: float) -> tuple[int, int]:
    """The (na, nb) with the fewest parameters (then the smallest RMSE) among the grid models
    whose validation RMSE is within `tolerance` (relative) of the best; rmse (len(na), len(nb))."""
    best = np.nanmin(rmse)
    candidates = []
    for ia, na in enumerate(na_grid):
        for ib, nb in enumerate(nb_grid):
            if rmse[ia, ib] <= best * (1.0 + tolerance):
                candidates.append((na + 2 * nb, rmse[ia, ib], na, nb))
    _, _, na, nb = min(candidates)
    return int(na), int(nb)


def signals(data):
    """(u (V), x (mm), (p1, p2) (MPa)) of a `Measurements`, float64: the regression's units."""
    u = np.asarray(data.u_v, dtype=np.float64)
    x = np.asarray(data.x_m, dtype=np.float64) / MM
    p1 = np.asarray(data.p1_pa, dtype=np.float64) / MPA
    p2 = np.asarray(data.p2_pa, dtype=np.float64) / MPA
    return u, x, (p1, p2)
