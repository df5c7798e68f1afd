"""Two-sided CUSUMs on the signed residual channels (`Cusum`, ``decision=cusum``).

`cusum_sample` is the rule's one per-sample function: the batch kernel (`cusum_kernel`,
parallel over trials) loops over it, and the stream (`cusum_stream_step`) calls it on each
sample's reference-normalised channels (`methods.decision.signed`).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from methods.checks import check_number
from methods.decision.isolation import signed_code
from methods.decision.signed import (SG_IMON, SG_J, SG_SPEC, SIGNED_READY,
                                         SIGNED_REFERENCE_DONE, SignedRule, signed_stream_begin,
                                         signed_stream_end, signed_stream_state, signed_stream_z)

__all__ = ["Cusum", "cusum_kernel", "cusum_sample", "cusum_statistic", "cusum_stream_step"]


@njit(cache=True, inline="always")
def _lindley(s, v):
    """max(0, s + v) that keeps NaN (Python's max(0, nan) would drop it)."""
    a = s + v
    if a > 0.0:
        return a
    if a == a:
        return 0.0
    return np.nan


@njit(cache=True, inline="always")
def cusum_sample(sp, sm, z0, z1, z2, z3, drift, monitored, per):
    """One sample of the two-sided CUSUMs: (comb, signed code).

    From the first monitored sample on (``monitored``): S+ = max(0, S+ + z - drift),
    S- = max(0, S- - z - drift) per channel in place (sp, sm (4,), NaN kept); per (4,) =
    max(S+, S-); comb = the max over channels (NaN if any is NaN); code = the signed rule's code
    (`isolation.signed_code`) from the falls S-_e1, S-_e2, S-_s1 and the rise S+_s2. Before:
    comb = per = 0 and code 1."""
    if not monitored:
        for ch in range(4):
            per[ch] = 0.0
        return 0.0, 1
    best = 0.0
    for ch in range(4):
        v = z0 if ch == 0 else (z1 if ch == 1 else (z2 if ch == 2 else z3))
        sp[ch] = _lindley(sp[ch], v - drift)
        sm[ch] = _lindley(sm[ch], -v - drift)
        m = sp[ch] if sp[ch] > sm[ch] else sm[ch]
        if not (m == m):
            best = np.nan
        elif m > best:
            best = m
        per[ch] = m
    return best, signed_code(sm[0], sm[1], sm[2], sp[3])


@njit(parallel=True, cache=True)
def cusum_kernel(z, i_mon, drift, comb, per, iso):
    """Two-sided CUSUMs of z (k, n, 4) from sample i_mon on (zero before), one `cusum_sample`
    per sample: comb (k, n); if per has n columns also per (k, n, 4) and iso (k, n)."""
    k, n, c = z.shape
    want = per.shape[1] > 0
    for i in prange(k):
        sp = np.zeros(4)
        sm = np.zeros(4)
        pv = np.empty(4)
        for j in range(n):
            comb[i, j], code = cusum_sample(sp, sm, z[i, j, 0], z[i, j, 1], z[i, j, 2],
                                            z[i, j, 3], drift, j >= i_mon, pv)
            if want:
                for ch in range(4):
                    per[i, j, ch] = pv[ch]
                iso[i, j] = code


def cusum_statistic(z, drift: float, i_mon: int = 0):
    """(comb (k, n), per (k, n, 4) float32, iso (k, n) int8): the two-sided CUSUMs of
    ``z (k, n, 4)`` from sample ``i_mon`` on (`cusum_kernel`; `Cusum` for the definitions)."""
    z = np.ascontiguousarray(z, dtype=np.float64)
    k, n, _ = z.shape
    comb = np.empty((k, n))
    per = np.empty((k, n, 4), dtype=np.float32)
    iso = np.empty((k, n), dtype=np.int8)
    cusum_kernel(z, int(i_mon), float(drift), comb, per, iso)
    return comb, per, iso


# the rule's part of its stream state (offsets from o + buf[o + SG_SPEC]): drift, S+ (4), S- (4)
CU_DRIFT, CU_SP, CU_SM, CU_SIZE = 0, 1, 5, 9


@njit(cache=True)
def cusum_stream_step(buf, o, t, e1, e2, sgn, nis, so):
    """`Cusum.apply` at one sample: statistic (max(S+, S-) per channel, comb) into
    buf[so:so+5]; returns (alarm 0/1, isolated code). ``nis`` is not used."""
    phase, st1, st2 = signed_stream_begin(buf, o, t, e1, e2, sgn, so, 0.0)
    if phase != SIGNED_READY and phase != SIGNED_REFERENCE_DONE:
        return 0, phase
    z0, z1, z2, z3 = signed_stream_z(buf, o, e1, e2, sgn)
    p = o + int(buf[o + SG_SPEC])
    i_mon = int(buf[o + SG_IMON])
    comb, code = cusum_sample(buf[p + CU_SP:p + CU_SP + 4], buf[p + CU_SM:p + CU_SM + 4],
                              z0, z1, z2, z3, buf[p + CU_DRIFT],
                              i_mon >= 0 and int(buf[o + SG_J]) >= i_mon, buf[so:so + 4])
    return signed_stream_end(buf, o, t, comb, code, st1, st2, so)


class Cusum(SignedRule):
    """Two-sided CUSUM on the pressure residuals and on the sign-corrected residuals.

    Parameters (stored unchanged): drift (reference-std units per sample, >= 0) and the
    shared keywords of `SignedRule` (warmup_s, reference_s, target_fa_per_h, isolation,
    isolation_ratio, mean_window_s, hold_s, tail).

    Definitions (per trial; channels c of [e1, e2, s1, s2], s_i = e_i * sign(p1 - p2) with the
    sign of the measured pressures, context key ``dp_sign``)
    -----------
    z_c(t)     (x_c(t) - mean_c) / std_c: mean and std of x_c over the trial's reference window
               (`reference_normalise`)
    S+_c, S-_c S+_c(t) = max(0, S+_c(t-1) + z_c(t) - drift), S-_c(t) = max(0, S-_c(t-1) -
               z_c(t) - drift), from S = 0 at t_mon = max(warmup_s, reference end); 0 before
    z(t)       max_c max(S+_c(t), S-_c(t)), the alarm statistic (statistic channel 4; channels
               0-3 are max(S+_c, S-_c) per channel)

    Isolation 'signed' (`signed_evidence` with the directional CUSUMs as the falls and rises):
    argmax of [S-_e1 - S+_s2 (e1 fell: external_1), S-_e2 - S-_s1 (external_2),
    min(S-_s1, S+_s2) (s1 fell and s2 rose: internal)] at each alarmed sample.
    """

    _fitted = SignedRule._calibrated
    name = "cusum"
    stream_step = staticmethod(cusum_stream_step)

    def __init__(self, drift=0.02, warmup_s=4.0, reference_s=(4.0, 10.0), target_fa_per_h=1.0,
                 isolation="signed", isolation_ratio=3.0, mean_window_s=4.0, hold_s=0.5,
                 tail="gev"):
        self.drift = drift
        self._init_signed(warmup_s, reference_s, target_fa_per_h, isolation, isolation_ratio,
                          mean_window_s, hold_s, tail)
        self._validate()

    def _validate(self) -> None:
        check_number("drift", self.drift, "must be >= 0", lambda v: v >= 0)
        super()._validate()

    def _evaluate(self, blk, win, want):
        z = np.ascontiguousarray(blk["z"])
        kb, n, _ = z.shape
        comb = np.empty((kb, n))
        per = np.empty((kb, n if want else 0, 4), dtype=np.float32)
        iso = np.empty((kb, n if want else 0), dtype=np.int8)
        cusum_kernel(z, win.i_monitor, float(self.drift), comb, per, iso)
        return comb, per, iso

    def stream_state(self, dt_s: float, generator_output: int = -1):
        """(state, 5) of `cusum_stream_step` at period dt_s."""
        self.check_period(dt_s)
        spec = np.zeros(CU_SIZE)
        spec[CU_DRIFT] = float(self.drift)
        return signed_stream_state(self, dt_s, spec), 5
