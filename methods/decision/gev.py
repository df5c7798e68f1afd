"""The maximum-likelihood fit of a generalised extreme-value law, as `scipy.stats.genextreme.fit`
computes it, at a fraction of its cost.

`genextreme_fit(x)` returns the same (shape c, loc, scale) as ``scipy.stats.genextreme.fit(x)``,
to the last bit: the same starting point (scipy's own), the same optimiser
(`scipy.optimize.fmin`, Nelder-Mead, with scipy's defaults) and an objective that computes the
same numbers as scipy's penalised negative log-likelihood, in the same order and on arrays of
the same length. Only scipy's per-call machinery (argument broadcasting, masked evaluation,
special cases) is left out where the data cannot reach it; wherever it could (c = 0, a
non-finite loc or scale) the objective is scipy's own. Nelder-Mead takes some 500
evaluations on a few hundred maxima, so that machinery was most of a threshold calibration's
time.

Definitions (scipy's; c > 0 bounds the law above, c < 0 below)
-----------
y          (x - loc) / scale, the standardised sample
log f(y)   -(1 - c y)^(1/c) + log1p(-c y) / c - log1p(-c y), the GEV log-density, on its
           support 1 - c y > 0 (c != 0)
objective  -sum of log f over the sample points inside the support + n log(scale) + 100
           log(max float) per point outside it (and per non-finite log-density); +inf for a
           non-finite c or scale <= 0
"""
from __future__ import annotations

import numpy as np
import scipy.special as sc
from scipy import optimize, stats
from scipy.stats import FitError

__all__ = ["genextreme_fit", "genextreme_nnlf"]

_XMIN = np.finfo(float).tiny
_LOGXMAX = np.log(np.finfo(float).max)  # scipy's penalty: 100 of it per point outside


def _log_density(y, c):
    """log f(y) of `genextreme_nnlf` at standardised points y (finite, c != 0), as scipy's
    genextreme._logpdf computes it on such points."""
    cy = c * y
    log_base = sc.log1p(-cy)
    # scipy's log(-log F) is log1p(-c y) / c, with -c y the same number as -(c y)
    log_minus_log_cdf = log_base / c
    neg_log_cdf = np.exp(log_minus_log_cdf)
    # scipy fills -inf where c y is 1 or -inf, i.e. only where log_base is infinite
    if not np.isfinite(log_base).all() and ((cy == 1) | (cy == -np.inf)).any():
        edge = (cy == 1) | (cy == -np.inf)
        out = np.full_like(y, -np.inf)
        keep = ~edge
        out[keep] = -neg_log_cdf[keep] + log_minus_log_cdf[keep] - log_base[keep]
    else:
        out = -neg_log_cdf + log_minus_log_cdf - log_base
    if c == 1:
        np.putmask(out, y == 1, 0.0)
    return out


def genextreme_nnlf(theta, x) -> float:
    """The objective of the module doc at theta = (c, loc, scale) on the sample ``x (n,)``
    float64: scipy's ``genextreme._penalized_nnlf(theta, x)``, the same number."""
    c, loc, scale = theta[0], theta[-2], theta[-1]
    if not np.isfinite(c) or scale <= 0:
        return np.inf
    if c == 0 or not (np.isfinite(loc) and np.isfinite(scale)):
        return stats.genextreme._penalized_nnlf(theta, x)
    # finite x, loc and scale > 0: y may overflow to +-inf but holds no NaN
    y = (x - loc) / scale
    n_log_scale = len(y) * np.log(scale)
    # the support [lower, upper] (scipy's bounds: 1 / c on the bounded side)
    if c > 0:
        inside = y <= 1.0 / max(c, _XMIN)
    else:
        inside = 1.0 / min(c, -_XMIN) <= y
    n_bad = y.size - np.count_nonzero(inside)
    if n_bad > 0 and y.size != 1:  # scipy keeps a one-point sample whole
        y = np.extract(inside, y)
    logf = _log_density(y, c)
    finite = np.isfinite(logf)
    n_finite = np.count_nonzero(finite)
    n_bad += finite.size - n_finite
    # the same sum as over logf[finite] when every point is finite: the same length, contiguous
    total = 0 + np.sum(logf if n_finite == finite.size else logf[finite])  # scipy's sum(terms)
    return -total + n_bad * _LOGXMAX * 100 + n_log_scale


def genextreme_fit(x) -> tuple:
    """(c, loc, scale): the maximum-likelihood GEV fit of the finite sample ``x``, the same
    numbers as ``scipy.stats.genextreme.fit(x)``; scipy's FitError (a RuntimeError) where it
    would raise one, ValueError for a non-finite sample."""
    data = np.asarray(x, dtype=np.float64).ravel()
    if not np.isfinite(data).all():
        raise ValueError("The data contains non-finite values.")
    start = stats.genextreme._fitstart(data)
    vals = optimize.fmin(genextreme_nnlf, list(start), args=(data,), disp=0)
    c, loc, scale = (vals[0], vals[-2], vals[-1])
    if not (np.isfinite(c) and scale > 0):
        raise FitError("Optimization converged to parameters that are outside the range "
                       "allowed by the distribution.")
    return tuple(vals)
