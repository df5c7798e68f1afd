"""The MLP's inputs: the layout of its sliding windows over a trial and the window features
(block means and rates of u, x, p1, p2; their window means, standard deviations and pairwise
correlations; see the module doc of `methods.mlp.detector`)."""
from __future__ import annotations

import numpy as np
from scipy.special import logsumexp

from datasets.batch import Measurements
from datasets.errors import ConfigError
from methods.decision import held_samples, sample_period, samples_in

__all__ = ["SIGNALS", "SERIES", "FEATURE_SETS", "feature_names", "window_layout",
           "window_features", "log_moving_mean"]

SIGNALS = ("u_v", "x_m", "p1_pa", "p2_pa")
SERIES = ("u", "x", "p1", "p2", "du", "dx", "dp1", "dp2")  # block means, then their rates
_IU = np.triu_indices(len(SERIES))
_OFF = _IU[0] != _IU[1]  # off-diagonal pairs of the upper triangle (the 28 correlations)
_DIAG = np.flatnonzero(~_OFF)
FEATURE_SETS = ("relative", "absolute", "both")


def feature_names(features: str = "relative") -> list:
    """Names of the network's inputs, in order, for a ``features`` choice."""
    names = ([f"mean_{s}" for s in SERIES] + [f"std_{s}" for s in SERIES]
             + [f"corr_{SERIES[a]}_{SERIES[b]}" for a, b in zip(*_IU) if a != b])
    relative = [f"{n}-ref" for n in names]
    return {"relative": relative, "absolute": names, "both": names + relative}[features]


def window_layout(t_s, n_samples: int, window_s, hop_s, block_s, features, reference_s, warmup_s,
                  hold_s, smooth_s) -> dict:
    """Sample counts of blocks and windows for trials of n_samples sampled at t_s (s), for the
    `MLPDetector` parameters of the same names (s): dt, bn (samples per block), wb, hb (blocks
    per window and per hop), nb, nw (blocks and windows per trial), each window's first and
    one-past-last sample, the reference windows, t_mon and the monitored samples and hours, the
    window each sample reads and the smoothing length in windows. ConfigError (``method.<key>``)
    if the trials are too short or the block is not a whole number of samples."""
    dt = sample_period(t_s)
    bn = samples_in(block_s, dt)
    if abs(bn * dt - float(block_s)) > 1e-6 * float(block_s):
        raise ConfigError("method.block_s", block_s,
                          f"must be a whole number of samples (dt = {dt:g} s)")
    wb = int(round(float(window_s) / float(block_s)))
    hb = int(round(float(hop_s) / float(block_s)))
    nb = n_samples // bn
    if nb < wb:
        raise ConfigError("method.window_s", window_s,
                          f"is longer than the trial ({n_samples * dt:g} s)")
    nw = (nb - wb) // hb + 1
    starts = np.arange(nw) * hb * bn              # first sample of each window's data
    ends = (np.arange(nw) * hb + wb) * bn         # one past its last sample
    t_mon = max(float(warmup_s), float(window_s))
    reference = None
    if features != "absolute":
        r0, r1 = (float(v) for v in reference_s)
        t_mon = max(t_mon, r1)
        tol = 1e-9 + 1e-6 * dt
        reference = (starts * dt >= r0 - tol) & (ends * dt <= r1 + tol)
        if not reference.any():
            raise ConfigError("decision.reference_s", list(reference_s),
                              f"holds no complete window of method.window_s={window_s:g} s")
    t = np.arange(n_samples) * dt
    monitored = t >= t_mon - 1e-9
    reference_samples = (t >= float(reference_s[0])) & (t < float(reference_s[1]))
    if monitored.sum() < held_samples(hold_s, dt):
        raise ConfigError("scenario.duration_s", n_samples * dt,
                          f"must be at least t_monitor + hold = {t_mon:g} + {float(hold_s):g} s")
    # per sample: the latest window complete at it (the first window before that)
    sample_window = np.clip(((np.arange(n_samples) + 1) // bn - wb) // hb, 0, nw - 1)
    return {"dt": dt, "bn": bn, "wb": wb, "hb": hb, "nb": nb, "nw": nw, "starts": starts,
            "ends": ends, "reference": reference, "reference_samples": reference_samples,
            "t_mon": t_mon, "monitored": monitored,
            "monitored_h": float(monitored.sum()) * dt / 3600.0,
            "sample_window": sample_window,
            "window_monitored": (ends - 1) * dt >= t_mon - 1e-9,
            "smooth_n": max(1, int(round(float(smooth_s) / float(hop_s))))}


def window_features(data: Measurements, lay: dict, block_s, features) -> np.ndarray:
    """(k, nw, F) float64 window features of every trial of ``data`` on the windows of ``lay``
    (`window_layout`): block means and rates, their window means, standard deviations and
    correlations, as they are or relative to the reference windows (``features``; the module doc
    of `methods.mlp.detector`)."""
    k = data.n_trials
    bn, nb, wb, hb, nw = lay["bn"], lay["nb"], lay["wb"], lay["hb"], lay["nw"]
    blocks = np.stack([np.asarray(getattr(data, s))[:, :nb * bn].reshape(k, nb, bn)
                       .mean(axis=2, dtype=np.float64) for s in SIGNALS], axis=-1)
    rates = np.diff(blocks, axis=1) / float(block_s)
    z = np.concatenate([blocks[:, 1:], rates], axis=-1)  # (k, nb - 1, 8)
    offset = z[:, :1, :].copy()  # a per-trial constant keeps the cumulative sums small
    z -= offset
    L = wb - 1  # points per window of each series
    lo = np.arange(nw) * hb
    hi = lo + L

    def window_mean(y):
        c = np.zeros((k, y.shape[1] + 1, y.shape[2]))
        np.cumsum(y, axis=1, out=c[:, 1:])
        return (c[:, hi] - c[:, lo]) / L

    m1 = window_mean(z)
    m2 = window_mean(z[:, :, _IU[0]] * z[:, :, _IU[1]])
    cov = m2 - m1[:, :, _IU[0]] * m1[:, :, _IU[1]]
    var = np.maximum(cov[:, :, _DIAG], 0.0)
    std = np.sqrt(var)
    denom = std[:, :, _IU[0][_OFF]] * std[:, :, _IU[1][_OFF]]
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(denom > 0, cov[:, :, _OFF] / np.where(denom > 0, denom, 1.0), 0.0)
    corr = np.clip(corr, -1.0, 1.0)
    feats = np.concatenate([m1 + offset, std, corr], axis=-1)
    if features == "absolute":
        return feats
    rel = feats - feats[:, lay["reference"], :].mean(axis=1, keepdims=True)
    return rel if features == "relative" else np.concatenate([feats, rel], axis=-1)


def log_moving_mean(logx, n_window: int) -> np.ndarray:
    """log of the causal moving mean of exp(logx) along axis 1 of ``logx (k, m, c)`` over the
    last ``n_window`` entries (the first ones average over what is available), computed with
    logsumexp: exact for probabilities of any size (a cumulative sum would cancel a 1e-12
    probability that follows a 1)."""
    k, m, c = logx.shape
    n_window = max(1, min(int(n_window), m))
    padded = np.concatenate([np.full((k, n_window - 1, c), -np.inf), logx], axis=1)
    win = np.lib.stride_tricks.sliding_window_view(padded, n_window, axis=1)  # (k, m, c, n)
    count = np.minimum(np.arange(1, m + 1), n_window).astype(np.float64)
    return logsumexp(win, axis=-1) - np.log(count)[None, :, None]
