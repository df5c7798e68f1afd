"""Transitional adapter: the old integer-coded interface of `methods.streaming` over the
rules' own stream steps (`methods.decision`, each rule's ``stream_step``). Removed with the
generic composition of `methods.streaming`."""
from __future__ import annotations

import numpy as np
from numba import njit

from methods import stream_cache  # noqa: F401  (first: the cache locator)
from methods.decision import GLR, Chi2, Cusum, MovingAverage, ZScore
from methods.decision.base import STREAM_BUFFER_FULL
from methods.decision.chi2 import chi2_stream_step
from methods.decision.cusum import cusum_stream_step
from methods.decision.glr import glr_stream_step
from methods.decision.ma import ma_stream_step
from methods.decision.score import zscore_stream_step

__all__ = ["ERR_BUFFER", "RULE_CODES", "R_CHI2", "R_CUSUM", "R_GLR", "R_MA", "R_ZSCORE",
           "ma_step", "rule_stream_state", "signed_step", "zscore_state", "zscore_step"]

R_MA, R_CUSUM, R_GLR, R_CHI2, R_ZSCORE = 0, 1, 2, 3, 4
ERR_BUFFER = STREAM_BUFFER_FULL
RULE_CODES = {MovingAverage: R_MA, Cusum: R_CUSUM, GLR: R_GLR, Chi2: R_CHI2}


@njit(cache=True)
def ma_step(buf, o, t, e1, e2, so):
    alarm, iso = ma_stream_step(buf, o, t, e1, e2, 0.0, 0.0, so)
    return alarm == 1, iso


@njit(cache=True)
def signed_step(buf, o, t, e1, e2, sgn, nis, so):
    kind = int(buf[o])
    if kind == R_CUSUM:
        alarm, iso = cusum_stream_step(buf, o + 1, t, e1, e2, sgn, nis, so)
    elif kind == R_GLR:
        alarm, iso = glr_stream_step(buf, o + 1, t, e1, e2, sgn, nis, so)
    else:
        alarm, iso = chi2_stream_step(buf, o + 1, t, e1, e2, sgn, nis, so)
    return alarm == 1, iso


def zscore_state(det, gen_out: int) -> np.ndarray:
    rule = ZScore(warmup_s=det.warmup_s, reference_s=det.reference_s,
                  target_fa_per_h=det.target_fa_per_h, hold_s=det.hold_s, tail=det.tail)
    rule.threshold_, rule.dt_s_ = det.threshold_, det.dt_s_
    return rule.stream_state(det.dt_s_, gen_out + 2)[0]


@njit(cache=True)
def zscore_step(buf, o, t, so):
    alarm, iso = zscore_stream_step(buf, o, t, 0.0, 0.0, 0.0, 0.0, so)
    return alarm == 1, iso


def rule_stream_state(rule, dt_s: float):
    code = RULE_CODES.get(type(rule))
    if code is None:
        raise NotImplementedError(f"no streaming form of decision rule {type(rule).__name__}")
    state, n_stat = rule.stream_state(dt_s)
    if code == R_MA:
        return code, state, n_stat
    return code, np.concatenate([[float(code)], state]), n_stat
