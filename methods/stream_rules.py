"""Per-sample streaming steps of the decision rules of `methods.decision` (issue 11).

A rule's stream state is a slice of one float64 array (`methods.streaming` packs the residual
generator's state and the rule's into one buffer, so that a sample is one numba call). Per
sample a rule gets the sample time t (s), the pressure residuals e1, e2 (Pa), the context
sgn = sign(p1 - p2) of the measured pressures and, for `Chi2`, the filter's normalised
innovation squared nis, and returns (alarm, isolated code) and writes its statistic.

Each step replicates the batch rule's arithmetic in its order, so alarms and isolated kinds are
bit-identical to `DecisionRule.apply` on the same trial (tests/methods/test_streaming.py):

- time windows: a sample is in the reference window iff r0 <= t < r1 and monitored iff
  t >= t_mon = max(warmup_s, r1), with the sample's own t, as `decision.monitor_windows`
  compares the trial's t_s;
- moving averages (`decision.moving_average`, float64 cumulative sums): a running total and a
  ring of the last n_w totals, so the window sum is the same difference total(j) - total(j-n_w)
  and the mean divides by min(j + 1, n_w);
- `MovingAverage`'s reference level (numpy's mean along the sample axis of a (k, n, c) array is
  a sequential sum): a running sum over the reference window, divided by its count;
- the signed rules' reference mean and std (`decision._signed_z_kernel`, two passes over the
  reference samples) need the reference window's samples: the stream keeps e1, e2, sgn of every
  sample up to the reference end (r1 / dt samples, a size fixed by the config, not by the
  stream's length) and, at the first sample with t >= r1, runs the same two passes and replays
  the normalised channels z of the buffered samples (for the non-finite flag of
  `_SignedRule._statistics` and the window means of `Chi2`), a one-off cost of a few
  operations per buffered sample;
- `Cusum`: the Lindley recursions of `_cusum_kernel` from the first monitored sample;
- `GLR`: the window sums d_L = C(j+1) - C(j+1-L) of `_glr_kernel` from a ring of the last
  W + 1 cumulative sums C (W the longest change window), added in the kernel's order;
- `Chi2`: its reference level ``c[:, reference].mean(axis=1)`` is a sequential sum on a block
  of two or more trials (numpy's boolean indexing lays the selection out trial-minor, so the
  reduction runs along the outer axis), i.e. a running sum here; on a block of ONE trial numpy
  sums the same values pairwise, so `run` on a single-trial batch may differ from the stream
  (and from a run on a larger batch) in the level's last bit. The window means of z of
  `_window_means_kernel` are a running add-then-subtract over a ring of n_mean samples from
  sample 0 (replayed at the reference end).

Memory is constant (rings of the window lengths and the buffer up to the reference end) and so
is the cost per sample, except the one-off pass at the reference end.

Statistic written per sample (`n_statistic` floats): `MovingAverage` the two chambers' moving
averages of |e| (Pa), as `Detections.statistic`; the signed rules the four per-channel
statistics and the combined alarm statistic (statistic channels 0-4 of their `apply`; the
per-channel ones are float32 in the batch). Where the stream cannot know a statistic yet
(`Chi2` before the reference end) it is NaN; `Cusum` and `GLR` are 0 there, as in the batch.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from methods import stream_cache  # noqa: F401  (first: the cache locator)
from methods.decision import (GLR, Chi2, Cusum, MovingAverage, _signed_code, cusum_sample,
                              glr_coefficients, glr_sample, reference_moments, samples_in,
                              signed_z, window_means_sample)

R_MA, R_CUSUM, R_GLR, R_CHI2, R_ZSCORE = 0, 1, 2, 3, 4
ERR_BUFFER = -3  # returned as the isolated code: the pre-reference buffer overflowed

# ---- the moving-average core (offsets from its start) --------------------------------------
MC_NW, MC_TOT, MC_REFSUM, MC_REFN, MC_REFDONE, MC_REF, MC_J, MC_RING = 0, 1, 3, 5, 6, 7, 9, 10


def _ma_core_state(n_w: int) -> np.ndarray:
    s = np.zeros(MC_RING + 2 * n_w)
    s[MC_NW] = n_w
    return s


@njit(cache=True)
def _ma_core(buf, o, t, r0, r1, a1, a2):
    """(st1, st2): the causal moving averages of a1, a2 over the last n_w samples, and the
    running reference sum of them over r0 <= t < r1 (the reference level is set at the first
    sample with t >= r1: sum / count, NaN if the window held no sample)."""
    nw = int(buf[o + MC_NW])
    j = int(buf[o + MC_J])
    slot = o + MC_RING + 2 * (j % nw)
    t1 = buf[o + MC_TOT] + a1
    t2 = buf[o + MC_TOT + 1] + a2
    if j >= nw:
        o1 = t1 - buf[slot]
        o2 = t2 - buf[slot + 1]
    else:
        o1 = t1
        o2 = t2
    buf[slot] = t1
    buf[slot + 1] = t2
    buf[o + MC_TOT] = t1
    buf[o + MC_TOT + 1] = t2
    cnt = float(min(j + 1, nw))
    st1 = o1 / cnt
    st2 = o2 / cnt
    if buf[o + MC_REFDONE] == 0.0:
        if t >= r0 and t < r1:
            buf[o + MC_REFSUM] += st1
            buf[o + MC_REFSUM + 1] += st2
            buf[o + MC_REFN] += 1.0
        elif t >= r1:
            n_ref = buf[o + MC_REFN]
            buf[o + MC_REF] = buf[o + MC_REFSUM] / n_ref if n_ref > 0 else np.nan
            buf[o + MC_REF + 1] = buf[o + MC_REFSUM + 1] / n_ref if n_ref > 0 else np.nan
            buf[o + MC_REFDONE] = 1.0
    buf[o + MC_J] = j + 1
    return st1, st2


@njit(cache=True)
def _isolate_ratio(d1, d2, ratio):
    """`decision.isolate_ratio` of one sample's changes d1, d2."""
    ext1 = (d1 > 0) and (d1 > ratio * max(d2, 0.0))
    ext2 = (d2 > 0) and (d2 > ratio * max(d1, 0.0))
    return 1 if ext1 else (2 if ext2 else 3)


# ---- MovingAverage ---------------------------------------------------------------------------
MA_LAM, MA_SCALE, MA_PCT, MA_RATIO, MA_PAPER, MA_TWO, MA_R0, MA_R1, MA_TMON, MA_CORE = (
    0, 1, 3, 5, 6, 7, 8, 9, 10, 11)


def _ma_state(rule: MovingAverage, dt: float) -> np.ndarray:
    head = np.zeros(MA_CORE)
    head[MA_LAM] = float(rule.threshold_)
    head[MA_SCALE:MA_SCALE + 2] = np.asarray(rule.scale_, np.float64)[:2]
    head[MA_PCT:MA_PCT + 2] = np.asarray(rule.per_channel_threshold_, np.float64)[:2]
    head[MA_RATIO] = float(rule.isolation_ratio)
    head[MA_PAPER] = 1.0 if rule.isolation == "paper" else 0.0
    head[MA_TWO] = 1.0 if rule.two_sided else 0.0
    r0, r1 = rule._reference
    head[MA_R0], head[MA_R1] = r0, r1
    head[MA_TMON] = max(float(rule.warmup_s), r1)
    return np.concatenate([head, _ma_core_state(samples_in(rule.window_s, dt))])


@njit(cache=True)
def ma_step(buf, o, t, e1, e2, so):
    """`MovingAverage.apply` at one sample: statistic (st1, st2) into buf[so:so+2]."""
    c = o + MA_CORE
    st1, st2 = _ma_core(buf, c, t, buf[o + MA_R0], buf[o + MA_R1], abs(e1), abs(e2))
    buf[so] = st1
    buf[so + 1] = st2
    alarm = False
    iso = -1
    if buf[c + MC_REFDONE] != 0.0 and t >= buf[o + MA_TMON]:
        d1 = st1 - buf[c + MC_REF]
        d2 = st2 - buf[c + MC_REF + 1]
        q1 = d1 / buf[o + MA_SCALE]
        q2 = d2 / buf[o + MA_SCALE + 1]
        if buf[o + MA_TWO] != 0.0:
            q1 = abs(q1)
            q2 = abs(q2)
        if not (math.isnan(q1) or math.isnan(q2)):
            alarm = (q1 if q1 >= q2 else q2) > buf[o + MA_LAM]
        if alarm:
            if buf[o + MA_PAPER] != 0.0:
                up1 = d1 > buf[o + MA_PCT]
                up2 = d2 > buf[o + MA_PCT + 1]
                iso = 1 if (up1 and not up2) else (2 if (up2 and not up1) else 3)
            else:
                iso = _isolate_ratio(d1, d2, buf[o + MA_RATIO])
    return alarm, iso


# ---- the signed-channel rules: common part ---------------------------------------------------
(SG_KIND, SG_LAM, SG_R0, SG_R1, SG_TMON, SG_RATIO_ISO, SG_RATIO, SG_BAD, SG_REFDONE, SG_J,
 SG_CAP, SG_I0, SG_I1, SG_IMON, SG_MEAN, SG_INV, SG_SPEC, SG_MAC, SG_BUF) = (
    0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 18, 22, 23, 24)
SG_HEAD = 25

# Cusum part (offsets from SG_SPEC): drift, S+ (4), S- (4)
CU_DRIFT, CU_SP, CU_SM, CU_SIZE = 0, 1, 5, 9
# GLR part: n lengths, ring size R = W + 1, bad, then lengths (nl), qc (nl x 10), marg (nl x 4)
# and the ring of the last R cumulative sums, doubled (2R x 4: each sum at rows r and r + R, so
# that the row L samples back, r + R - L, needs no wrap)
GL_NL, GL_R, GL_BAD, GL_LEN = 0, 1, 2, 3
# Chi2 part: window, running total, j, relative, ref, n_ref, reference sum, n_mean, j of the
# window means, means acc (4), c, then the NIS ring (nw) and the z ring (n_mean x 4)
(CH_NW, CH_TOT, CH_J, CH_REL, CH_REF, CH_NREF, CH_REFSUM, CH_NMEAN, CH_ZJ, CH_ACC,
 CH_C, CH_RING) = 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 13, 14


def _signed_state(rule, dt: float) -> np.ndarray:
    kind = {Cusum: R_CUSUM, GLR: R_GLR, Chi2: R_CHI2}[type(rule)]
    r0, r1 = rule._reference
    cap = int(math.ceil(r1 / dt)) + 2  # samples from t = 0 up to the reference end
    if kind == R_CUSUM:
        spec = np.zeros(CU_SIZE)
        spec[CU_DRIFT] = float(rule.drift)
    elif kind == R_GLR:
        lengths = np.asarray(rule.lengths_, dtype=np.int64)
        if not np.array_equal(lengths, rule.lengths(dt)):
            raise ValueError("GLR: change lengths differ from the calibration's")
        nl = lengths.size
        qc = glr_coefficients(np.ascontiguousarray(rule.glr_quad_, dtype=np.float64))
        ring = int(lengths.max()) + 1
        head = np.zeros(GL_LEN)
        head[GL_NL], head[GL_R] = nl, ring
        spec = np.concatenate([head, lengths.astype(np.float64), qc.ravel(),
                               np.asarray(rule.glr_marginal_, np.float64).ravel(),
                               np.zeros(8 * ring)])
    else:
        nw = samples_in(rule.window_s, dt)
        n_mean = samples_in(rule.mean_window_s, dt)
        head = np.zeros(CH_RING)
        head[CH_NW], head[CH_REL] = nw, 1.0 if rule.relative else 0.0
        head[CH_NMEAN] = n_mean
        spec = np.concatenate([head, np.zeros(nw + 4 * n_mean)])
    mac = (_ma_core_state(samples_in(rule.mean_window_s, dt)) if rule.isolation == "ratio"
           else np.zeros(0))
    head = np.zeros(SG_HEAD)
    head[SG_KIND] = kind
    head[SG_LAM] = float(rule.threshold_)
    head[SG_R0], head[SG_R1] = r0, r1
    head[SG_TMON] = max(float(rule.warmup_s), r1)
    head[SG_RATIO_ISO] = 1.0 if rule.isolation == "ratio" else 0.0
    head[SG_RATIO] = float(rule.isolation_ratio)
    head[SG_CAP] = cap
    head[SG_I0] = head[SG_I1] = head[SG_IMON] = -1.0
    head[SG_SPEC] = SG_HEAD
    head[SG_MAC] = SG_HEAD + spec.size if mac.size else -1.0
    head[SG_BUF] = SG_HEAD + spec.size + mac.size
    return np.concatenate([head, spec, mac, np.zeros(3 * cap)])


@njit(cache=True)
def _z(buf, o, e1, e2, g):
    """`decision.signed_z` of one sample with the stream's reference means and 1/std."""
    m = o + SG_MEAN
    d = o + SG_INV
    return signed_z(e1, e2, g, buf[m], buf[m + 1], buf[m + 2], buf[m + 3], buf[d], buf[d + 1],
                    buf[d + 2], buf[d + 3])


@njit(cache=True)
def _window_means(buf, p, z0, z1, z2, z3):
    """`decision.window_means_sample` (Chi2 part at p) over a ring of the last n_mean z rows:
    the row that leaves the window is read before the new one takes its slot."""
    nm = int(buf[p + CH_NMEAN])
    j = int(buf[p + CH_ZJ])
    ring = p + CH_RING + int(buf[p + CH_NW])
    slot = ring + 4 * (j % nm)
    cnt = j + 1 if j + 1 < nm else nm
    m0, m1, m2, m3 = window_means_sample(buf[p + CH_ACC:p + CH_ACC + 4], z0, z1, z2, z3,
                                         buf[slot:slot + 4], j >= nm, cnt)
    buf[slot] = z0
    buf[slot + 1] = z1
    buf[slot + 2] = z2
    buf[slot + 3] = z3
    buf[p + CH_ZJ] = j + 1
    return m0, m1, m2, m3


@njit(cache=True)
def _finish_reference(buf, o):
    """At the reference end: `decision.reference_moments` over the buffered reference samples
    [i0, i1), then z of every buffered sample (non-finite flag; Chi2's window means)."""
    b = o + int(buf[o + SG_BUF])
    cap = int(buf[o + SG_CAP])
    i0 = int(buf[o + SG_I0])
    i1 = int(buf[o + SG_I1])
    rows = buf[b:b + 3 * cap].reshape((cap, 3))  # e1, e2, sgn per buffered sample
    if i0 < 0 or i1 <= i0:  # no reference sample (the batch refuses such a config)
        for ch in range(4):
            buf[o + SG_MEAN + ch] = np.nan
            buf[o + SG_INV + ch] = np.nan
    else:
        std = np.empty(4)
        reference_moments(rows, rows[:, 2], i0, i1, buf[o + SG_MEAN:o + SG_MEAN + 4], std)
        for ch in range(4):
            buf[o + SG_INV + ch] = 1.0 / std[ch]
    chi2 = int(buf[o + SG_KIND]) == R_CHI2
    p = o + int(buf[o + SG_SPEC])
    for j in range(int(buf[o + SG_J])):
        z0, z1, z2, z3 = _z(buf, o, rows[j, 0], rows[j, 1], rows[j, 2])
        if not (math.isfinite(z0) and math.isfinite(z1) and math.isfinite(z2)
                and math.isfinite(z3)):
            buf[o + SG_BAD] = 1.0
        if chi2:
            _window_means(buf, p, z0, z1, z2, z3)
    if chi2:
        n_ref = int(buf[p + CH_NREF])
        if buf[p + CH_REL] == 0.0:
            buf[p + CH_REF] = 0.0
        elif n_ref > 0:
            buf[p + CH_REF] = buf[p + CH_REFSUM] / n_ref
        else:
            buf[p + CH_REF] = np.nan
    buf[o + SG_REFDONE] = 1.0


@njit(cache=True)
def _cusum(buf, o, p, j, z0, z1, z2, z3, so):
    """`decision.cusum_sample` from the first monitored sample on: (comb, signed code)."""
    if buf[o + SG_IMON] < 0 or j < int(buf[o + SG_IMON]):
        for ch in range(4):
            buf[so + ch] = 0.0
        return 0.0, 1
    sp = buf[p + CU_SP:p + CU_SP + 4]
    sm = buf[p + CU_SM:p + CU_SM + 4]
    comb = cusum_sample(sp, sm, z0, z1, z2, z3, buf[p + CU_DRIFT], buf[so:so + 4])
    return comb, _signed_code(sm[0], sm[1], sm[2], sp[3])


@njit(cache=True)
def _glr(buf, o, p, j, z0, z1, z2, z3, so):
    """`decision.glr_sample` at sample j: C(j+1) = C(j) + z (from the first monitored sample on)
    into a ring of the last W + 1 cumulative sums; (comb, signed code)."""
    i_mon = int(buf[o + SG_IMON])
    nl = int(buf[p + GL_NL])
    R = int(buf[p + GL_R])
    lens = p + GL_LEN
    qc = lens + nl
    marg = qc + 10 * nl
    ring = marg + 4 * nl
    C = buf[ring:ring + 8 * R].reshape((2 * R, 4))
    now = (j + 1) % R + R
    avail = 0
    bad = buf[p + GL_BAD] != 0.0
    if i_mon >= 0 and j >= i_mon:
        prev = j % R
        for ch in range(4):
            v = C[prev, ch] + (z0 if ch == 0 else (z1 if ch == 1 else (z2 if ch == 2 else z3)))
            C[now, ch] = v
            C[now - R, ch] = v
        if not bad:
            tot = C[now, 0] + C[now, 1] + C[now, 2] + C[now, 3]
            if not (tot == tot) or abs(tot) == np.inf:
                bad = True
                buf[p + GL_BAD] = 1.0
            avail = j - i_mon + 1
    return glr_sample(C, now, buf[lens:lens + nl], buf[qc:qc + 10 * nl].reshape((nl, 10)),
                      buf[marg:marg + 4 * nl].reshape((nl, 4)), avail, bad, buf[so:so + 4])


@njit(cache=True)
def _chi2_level(buf, p, t, r0, r1, nis):
    """The moving average c of NIS (float32, as the batch's context) over the last window_s,
    and the running sum of c over the reference window."""
    nw = int(buf[p + CH_NW])
    j = int(buf[p + CH_J])
    slot = p + CH_RING + (j % nw)
    tot = buf[p + CH_TOT] + np.float64(np.float32(nis))
    out = tot - buf[slot] if j >= nw else tot
    buf[slot] = tot
    buf[p + CH_TOT] = tot
    c = out / float(min(j + 1, nw))
    if t >= r0 and t < r1:
        buf[p + CH_REFSUM] += c
        buf[p + CH_NREF] += 1.0
    buf[p + CH_J] = j + 1
    buf[p + CH_C] = c
    return c


@njit(cache=True)
def signed_step(buf, o, t, e1, e2, sgn, nis, so):
    """`Cusum`, `GLR` or `Chi2` (`_SignedRule.apply`) at one sample: statistic (four channels
    and the combined one) into buf[so:so+5]; returns (alarm, isolated code), or (False,
    ERR_BUFFER) if the stream began so early that its buffer up to the reference end is full."""
    kind = int(buf[o + SG_KIND])
    j = int(buf[o + SG_J])
    r0 = buf[o + SG_R0]
    r1 = buf[o + SG_R1]
    tmon = buf[o + SG_TMON]
    p = o + int(buf[o + SG_SPEC])
    mac = int(buf[o + SG_MAC])
    st1 = st2 = 0.0
    if mac >= 0:  # the ratio isolation's moving averages of |e| over mean_window_s
        st1, st2 = _ma_core(buf, o + mac, t, r0, r1, abs(e1), abs(e2))
    c = 0.0
    if kind == R_CHI2:
        c = _chi2_level(buf, p, t, r0, r1, nis)
    if buf[o + SG_REFDONE] == 0.0:
        if t >= r1:
            _finish_reference(buf, o)
        else:
            if j >= int(buf[o + SG_CAP]):
                return False, ERR_BUFFER
            b = o + int(buf[o + SG_BUF]) + 3 * j
            buf[b] = e1
            buf[b + 1] = e2
            buf[b + 2] = sgn
            if t >= r0:
                if buf[o + SG_I0] < 0:
                    buf[o + SG_I0] = j
                buf[o + SG_I1] = j + 1
            buf[o + SG_J] = j + 1
            for ch in range(4):
                buf[so + ch] = np.nan if kind == R_CHI2 else 0.0
            buf[so + 4] = np.nan if kind == R_CHI2 else 0.0
            return False, -1
    if t >= tmon and buf[o + SG_IMON] < 0:
        buf[o + SG_IMON] = j
    z0, z1, z2, z3 = _z(buf, o, e1, e2, sgn)
    if not (math.isfinite(z0) and math.isfinite(z1) and math.isfinite(z2) and math.isfinite(z3)):
        buf[o + SG_BAD] = 1.0
    if kind == R_CUSUM:
        comb, code = _cusum(buf, o, p, j, z0, z1, z2, z3, so)
    elif kind == R_GLR:
        comb, code = _glr(buf, o, p, j, z0, z1, z2, z3, so)
    else:
        m0, m1, m2, m3 = _window_means(buf, p, z0, z1, z2, z3)
        buf[so] = m0
        buf[so + 1] = m1
        buf[so + 2] = m2
        buf[so + 3] = m3
        comb = c - buf[p + CH_REF]
        code = _signed_code(-m0, -m1, -m2, m3)
    if buf[o + SG_BAD] != 0.0:
        comb = np.nan
    buf[so + 4] = comb
    buf[o + SG_J] = j + 1
    alarm = t >= tmon and comb > buf[o + SG_LAM]
    iso = -1
    if alarm:
        if mac >= 0:
            m = o + mac
            iso = _isolate_ratio(st1 - buf[m + MC_REF], st2 - buf[m + MC_REF + 1],
                                 buf[o + SG_RATIO])
        else:
            iso = code
    return alarm, iso


# ---- the leak-augmented EKF's own rule (methods.ekf_aug.EKFAugDetector) ----------------------
ZS_LAM, ZS_TMON, ZS_GOUT, ZS_SIZE = 0, 1, 2, 3


def zscore_state(det, gen_out: int) -> np.ndarray:
    """State of `zscore_step` for a fitted EKFAugDetector whose generator leaves k_hat and
    k_sd at buf[gen_out + 2:gen_out + 8]."""
    s = np.zeros(ZS_SIZE)
    s[ZS_LAM] = float(det.threshold_)
    s[ZS_TMON] = max(float(det.warmup_s), float(det.reference_s[1]))
    s[ZS_GOUT] = gen_out
    return s


@njit(cache=True)
def _zscore(kh, sd):
    """`EKFAugDetector.z_scores` of one coefficient: kh / sd, 0 where both are 0 (numpy's
    division: +-inf for sd = 0, NaN from NaN)."""
    if kh == 0.0 and sd == 0.0:
        return 0.0
    if sd == 0.0:
        if kh > 0.0:
            return np.inf
        return -np.inf if kh < 0.0 else np.nan
    return kh / sd


@njit(cache=True)
def zscore_step(buf, o, t, so):
    """`EKFAugDetector.run`'s decision at one sample: z_j = k_hat_j / k_sd_j (both float32,
    as the batch's filter outputs), zmax = max_j z_j (NaN if any is NaN); alarm = zmax > lambda
    at t >= t_mon; isolated = 1 + argmax_j z_j (NaN as -inf, ties to the first). Statistic
    (z_el1, z_el2, z_i, zmax) into buf[so:so+4]."""
    g = int(buf[o + ZS_GOUT])
    zmax = -np.inf
    nan_seen = False
    kind = 1
    top = -np.inf
    for c in range(3):
        z = _zscore(np.float64(np.float32(buf[g + 2 + c])), np.float64(np.float32(buf[g + 5 + c])))
        buf[so + c] = z
        if z != z:
            nan_seen = True
        else:
            if z > zmax:
                zmax = z
            if z > top:
                top = z
                kind = c + 1
    if nan_seen:
        zmax = np.nan
    buf[so + 3] = zmax
    alarm = t >= buf[o + ZS_TMON] and zmax > buf[o + ZS_LAM]
    return alarm, (kind if alarm else -1)


# ---- the rules' stream states ----------------------------------------------------------------
RULE_CODES = {MovingAverage: R_MA, Cusum: R_CUSUM, GLR: R_GLR, Chi2: R_CHI2}


def rule_stream_state(rule, dt_s: float):
    """(code, state (float64 array), n_statistic) of a fitted rule's stream at period dt_s."""
    if not hasattr(rule, "threshold_"):
        raise RuntimeError(f"{type(rule).__name__}: a stream needs a fitted rule")
    if not math.isclose(float(dt_s), float(rule.dt_s_), rel_tol=1e-6):
        raise ValueError(f"sample period {dt_s:g} s differs from the calibration's "
                         f"{rule.dt_s_:g} s")
    code = RULE_CODES.get(type(rule))
    if code is None:
        raise NotImplementedError(f"no streaming form of decision rule {type(rule).__name__}")
    if code == R_MA:
        return code, _ma_state(rule, dt_s), 2
    return code, _signed_state(rule, dt_s), 5
