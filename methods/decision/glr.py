"""Generalised likelihood ratio test for a mean change on the signed channels (`GLR`,
``decision=glr``).

`glr_sample` is the rule's one per-sample function: it adds the sample's z to the cumulative
sums C and maximises the GLR over the change lengths from the window sums C(now) - C(now - L).
The batch kernel (`glr_kernel`, parallel over trials) keeps all n + 1 sums of a trial, the
stream (`glr_stream_step`) a doubled ring of the last W + 1 (so that the row L samples back
needs no wrap); both add the same numbers in the same order.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from datasets.errors import ConfigError
from methods.checks import check_number
from methods.decision.isolation import signed_code
from methods.decision.signed import (SG_IMON, SG_J, SG_SPEC, SIGNED_READY,
                                         SIGNED_REFERENCE_DONE, SignedRule, signed_stream_begin,
                                         signed_stream_end, signed_stream_state, signed_stream_z)
from methods.decision.windows import samples_in

__all__ = ["GLR", "glr_coefficients", "glr_kernel", "glr_matrices", "glr_moments", "glr_sample",
           "glr_statistic", "glr_stream_step"]


@njit(parallel=True, cache=True)
def glr_moments(z, i_mon, lengths, stride, sums, counts):
    """Second moments of the L-sample window means of z (k, n, 4) for each L in lengths.

    For trial i and length index l: sums[i, l] += m m^T, counts[i, l] += 1 over the window ends
    t = i_mon + L - 1, ... (every `stride` samples), m = mean of z over [t - L + 1, t].
    """
    k, n, c = z.shape
    nl = lengths.shape[0]
    for i in prange(k):
        C = np.zeros((n + 1, 4))
        for j in range(n):
            for ch in range(4):
                C[j + 1, ch] = C[j, ch] + (z[i, j, ch] if j >= i_mon else 0.0)
        for l in range(nl):
            L = lengths[l]
            for a in range(4):
                for b in range(4):
                    sums[i, l, a, b] = 0.0
            counts[i, l] = 0.0
            for j in range(i_mon + L - 1, n, stride):
                m0 = (C[j + 1, 0] - C[j + 1 - L, 0]) / L
                m1 = (C[j + 1, 1] - C[j + 1 - L, 1]) / L
                m2 = (C[j + 1, 2] - C[j + 1 - L, 2]) / L
                m3 = (C[j + 1, 3] - C[j + 1 - L, 3]) / L
                sums[i, l, 0, 0] += m0 * m0
                sums[i, l, 0, 1] += m0 * m1
                sums[i, l, 0, 2] += m0 * m2
                sums[i, l, 0, 3] += m0 * m3
                sums[i, l, 1, 1] += m1 * m1
                sums[i, l, 1, 2] += m1 * m2
                sums[i, l, 1, 3] += m1 * m3
                sums[i, l, 2, 2] += m2 * m2
                sums[i, l, 2, 3] += m2 * m3
                sums[i, l, 3, 3] += m3 * m3
                counts[i, l] += 1.0
            for a in range(4):
                for b in range(a):
                    sums[i, l, a, b] = sums[i, l, b, a]


@njit(cache=True, inline="always")
def glr_sample(C, prev, now, mirror, z0, z1, z2, z3, monitored, avail, bad, lengths, qc, marg,
               per):
    """One sample of the GLR: (comb, code, bad).

    From the first monitored sample on (``monitored``) C[now] = C[prev] + z (also into row
    ``mirror`` if >= 0: a stream's doubled ring), and a non-finite sum sets ``bad`` for good.
    Then at this window end: lengths (nl,) ascending, only L <= ``avail`` (monitored samples so
    far) tried; qc (nl, 10) the distinct coefficients of each quad[l] (off-diagonals doubled,
    `glr_coefficients`), marg (nl, 4). comb = 0.5 max_L d^T quad[l] d with d = C[now] -
    C[now - L] (0 if no L fits, NaN if bad); per (4,) = the marginal GLRs 0.5 d_c^2 marg[l, c]
    at the maximising L (0 where none, NaN if bad); code = the signed rule's code on
    m = d / L (1 where none)."""
    if monitored:
        for ch in range(4):
            v = C[prev, ch] + (z0 if ch == 0 else (z1 if ch == 1 else (z2 if ch == 2 else z3)))
            C[now, ch] = v
            if mirror >= 0:
                C[mirror, ch] = v
        if not bad:
            tot = C[now, 0] + C[now, 1] + C[now, 2] + C[now, 3]
            if not (tot == tot) or abs(tot) == np.inf:
                bad = True
    else:
        avail = 0
    if bad:
        avail = 0
    nl = lengths.shape[0]
    c0 = C[now, 0]
    c1 = C[now, 1]
    c2 = C[now, 2]
    c3 = C[now, 3]
    best = 0.0
    lb = -1
    if not bad:
        for l in range(nl):
            L = int(lengths[l])
            if L > avail:
                break
            past = now - L
            d0 = c0 - C[past, 0]
            d1 = c1 - C[past, 1]
            d2 = c2 - C[past, 2]
            d3 = c3 - C[past, 3]
            g = (d0 * (qc[l, 0] * d0 + qc[l, 4] * d1 + qc[l, 5] * d2 + qc[l, 6] * d3)
                 + d1 * (qc[l, 1] * d1 + qc[l, 7] * d2 + qc[l, 8] * d3)
                 + d2 * (qc[l, 2] * d2 + qc[l, 9] * d3) + qc[l, 3] * d3 * d3)
            if g > best:
                best = g
                lb = l
    comb = np.nan if bad else 0.5 * best
    if lb < 0 or bad:
        for ch in range(4):
            per[ch] = 0.0 if not bad else np.nan
        return comb, 1, bad
    L = int(lengths[lb])
    past = now - L
    for ch in range(4):
        d = C[now, ch] - C[past, ch]
        per[ch] = 0.5 * d * d * marg[lb, ch]
    m0 = (C[now, 0] - C[past, 0]) / L
    m1 = (C[now, 1] - C[past, 1]) / L
    m2 = (C[now, 2] - C[past, 2]) / L
    m3 = (C[now, 3] - C[past, 3]) / L
    return comb, signed_code(-m0, -m1, -m2, m3), bad


@njit(cache=True)
def glr_coefficients(quad):
    """qc (nl, 10) of `glr_sample` from quad (nl, 4, 4): the diagonal, then the doubled
    off-diagonals 01, 02, 03, 12, 13, 23."""
    nl = quad.shape[0]
    qc = np.empty((nl, 10))
    for l in range(nl):
        q = quad[l]
        qc[l, 0] = q[0, 0]
        qc[l, 1] = q[1, 1]
        qc[l, 2] = q[2, 2]
        qc[l, 3] = q[3, 3]
        qc[l, 4] = 2.0 * q[0, 1]
        qc[l, 5] = 2.0 * q[0, 2]
        qc[l, 6] = 2.0 * q[0, 3]
        qc[l, 7] = 2.0 * q[1, 2]
        qc[l, 8] = 2.0 * q[1, 3]
        qc[l, 9] = 2.0 * q[2, 3]
    return qc


@njit(parallel=True, cache=True)
def glr_kernel(z, i_mon, lengths, quad, marg, comb, per, iso):
    """GLR of a mean change over the last L samples, maximised over L in lengths (ascending).

    With d = sum of z over [t - L + 1, t] (from cumulative sums; only samples >= i_mon count,
    and only L <= t - i_mon + 1 are tried): g_L = 0.5 d^T quad[l] d, quad[l] = Sigma_L^+ / L^2
    (Sigma_L the healthy covariance of an L-sample mean); comb (k, n) = max_L g_L (0 where no L
    fits; NaN from the first NaN of z on). If per has n columns also, at the maximising L:
    per (k, n, 4) = 0.5 d_c^2 marg[l, c] (marginal GLR of channel c, marg = 1 / (L^2 Sigma_cc))
    and iso (k, n) = the signed rule's code on the mean m = d / L. One `glr_sample` per
    sample.
    """
    k, n, c = z.shape
    want = per.shape[1] > 0
    qc = glr_coefficients(quad)
    for i in prange(k):
        C = np.zeros((n + 1, 4))
        bad = False
        pv = np.empty(4)
        for j in range(n):
            comb[i, j], code, bad = glr_sample(C, j, j + 1, -1, z[i, j, 0], z[i, j, 1],
                                               z[i, j, 2], z[i, j, 3], j >= i_mon, j - i_mon + 1,
                                               bad, lengths, qc, marg, pv)
            if want:
                for ch in range(4):
                    per[i, j, ch] = pv[ch]
                iso[i, j] = code


def glr_matrices(sigma, lengths, cutoff: float = 1e-9):
    """(quad (L, 4, 4), marg (L, 4)) of `glr_kernel` from the covariances ``sigma (L, 4, 4)``
    of the window means of each length: quad = Sigma^+ / L^2 (eigenvalues below ``cutoff``
    times the largest dropped), marg = 1 / (L^2 Sigma_cc) (0 where Sigma_cc = 0)."""
    sigma = np.asarray(sigma, dtype=np.float64)
    lengths = np.asarray(lengths)
    quad = np.empty((lengths.size, 4, 4))
    marg = np.empty((lengths.size, 4))
    for l, L in enumerate(lengths):
        w, v = np.linalg.eigh(sigma[l])
        keep = w > cutoff * max(w.max(), 0.0)
        quad[l] = ((v[:, keep] / w[keep]) @ v[:, keep].T) / float(L) ** 2
        dg = np.diag(sigma[l])
        marg[l] = np.where(dg > 0, 1.0 / (float(L) ** 2 * np.where(dg > 0, dg, 1.0)), 0.0)
    return quad, marg


def glr_statistic(z, lengths, sigma, i_mon: int = 0):
    """(comb (k, n), per (k, n, 4) float32, iso (k, n) int8): the GLR of ``z (k, n, 4)`` over
    change lengths ``lengths`` (samples, ascending) with window-mean covariances ``sigma
    (L, 4, 4)``, from sample ``i_mon`` on (`glr_kernel`; `GLR` for the definitions)."""
    z = np.ascontiguousarray(z, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.int64)
    quad, marg = glr_matrices(sigma, lengths)
    k, n, _ = z.shape
    comb = np.empty((k, n))
    per = np.empty((k, n, 4), dtype=np.float32)
    iso = np.empty((k, n), dtype=np.int8)
    glr_kernel(z, int(i_mon), lengths, quad, marg, comb, per, iso)
    return comb, per, iso


# the rule's part of its stream state (offsets from o + buf[o + SG_SPEC]): n lengths, ring size
# R = W + 1, bad, then lengths (nl), qc (nl x 10), marg (nl x 4) and the ring of the last R
# cumulative sums, doubled (2R x 4: each sum at rows r and r + R, so that the row L samples
# back, r + R - L, needs no wrap)
GL_NL, GL_R, GL_BAD, GL_LEN = 0, 1, 2, 3


@njit(cache=True)
def glr_stream_step(buf, o, t, e1, e2, sgn, nis, so):
    """`GLR.apply` at one sample: statistic (the marginal GLRs, comb) into buf[so:so+5];
    returns (alarm 0/1, isolated code). ``nis`` is not used."""
    phase, st1, st2 = signed_stream_begin(buf, o, t, e1, e2, sgn, so, 0.0)
    if phase != SIGNED_READY and phase != SIGNED_REFERENCE_DONE:
        return 0, phase
    z0, z1, z2, z3 = signed_stream_z(buf, o, e1, e2, sgn)
    p = o + int(buf[o + SG_SPEC])
    j = int(buf[o + SG_J])
    i_mon = int(buf[o + SG_IMON])
    nl = int(buf[p + GL_NL])
    R = int(buf[p + GL_R])
    lens = p + GL_LEN
    qc = lens + nl
    marg = qc + 10 * nl
    ring = marg + 4 * nl
    C = buf[ring:ring + 8 * R].reshape((2 * R, 4))
    now = (j + 1) % R + R
    comb, code, bad = glr_sample(C, j % R, now, now - R, z0, z1, z2, z3,
                                 i_mon >= 0 and j >= i_mon, j - i_mon + 1,
                                 buf[p + GL_BAD] != 0.0, buf[lens:lens + nl],
                                 buf[qc:qc + 10 * nl].reshape((nl, 10)),
                                 buf[marg:marg + 4 * nl].reshape((nl, 4)), buf[so:so + 4])
    if bad:
        buf[p + GL_BAD] = 1.0
    return signed_stream_end(buf, o, t, comb, code, st1, st2, so)


class GLR(SignedRule):
    """Generalised likelihood ratio test for a mean change of unknown size and start.

    Parameters (stored unchanged): window_s (s), the longest change window; grid_s (s), the
    step of the change-start grid; covariance 'per_length' (default) or 'per_sample'; and
    the shared keywords of `SignedRule`.

    Definitions (per trial; z (n, 4) the reference-normalised channels [e1, e2, s1, s2] as in
    `Cusum`, context key ``dp_sign``)
    -----------
    L          a change that began L samples ago: L in {g, 2g, ..., W} (and W itself), with
               g = round(grid_s / dt) and W = round(window_s / dt), i.e. change times tau on a
               grid every grid_s back from t; only changes that start at or after t_mon count
    m_L(t)     mean of z over the last L samples (from cumulative sums, float64)
    Sigma_L    the healthy covariance of m_L (4 x 4), learned by `fit` on the calibration
               trials: the second moment of m_L over all of their monitored window ends
               (every 10th). With covariance='per_sample', Sigma_L = Sigma_1 / L, the textbook
               GLR for white noise: g_L = (L/2) m^T Sigma^-1 m. The filter's innovations are not
               white (the default scenario's residual repeats with the 2 s input period, so a
               half-period mean has ~40x the white-noise variance and a full-period mean ~1/6
               of it); per_length gives every L its own null and is much more powerful.
    g_L(t)     (1/2) m_L^T Sigma_L^+ m_L (pseudo-inverse: eigenvalues below 1e-9 of the largest
               are dropped, so identical channels, e.g. dp_sign == 1 throughout, do no harm)
    z(t)       max over L of g_L(t) (statistic channel 4); channels 0-3 are the marginal
               GLRs (1/2) m_c^2 / Sigma_L[c, c] at the maximising L

    Isolation 'signed': `isolate_signed` on m at the maximising L (e1 fell: external_1; e2 fell:
    external_2; s1 fell and s2 rose: internal).
    Cost: about 25 flops per sample per grid length (W / g = 20 lengths by default).
    """

    _fitted = SignedRule._calibrated + ("lengths_", "glr_quad_", "glr_marginal_")
    name = "glr"
    stream_step = staticmethod(glr_stream_step)
    COVARIANCES = ("per_length", "per_sample")
    MOMENT_STRIDE = 10  # window ends between samples of the covariance estimate
    EIG_CUTOFF = 1e-9   # relative eigenvalue below which a direction is dropped

    def __init__(self, window_s=2.0, grid_s=0.1, covariance="per_length", warmup_s=4.0,
                 reference_s=(4.0, 10.0), target_fa_per_h=1.0, isolation="signed",
                 isolation_ratio=3.0, mean_window_s=4.0, hold_s=0.5, tail="gev"):
        self.window_s = window_s
        self.grid_s = grid_s
        self.covariance = covariance
        self._init_signed(warmup_s, reference_s, target_fa_per_h, isolation, isolation_ratio,
                          mean_window_s, hold_s, tail)
        self._validate()

    def _validate(self) -> None:
        w = check_number("window_s", self.window_s, "must be > 0", lambda v: v > 0)
        check_number("grid_s", self.grid_s, "must be > 0 and <= window_s", lambda v: 0 < v <= w)
        if self.covariance not in self.COVARIANCES:
            raise ConfigError("covariance", self.covariance,
                              f"must be one of {', '.join(self.COVARIANCES)}")
        super()._validate()

    def lengths(self, dt_s: float) -> np.ndarray:
        """The change lengths L (samples, ascending) at sample period dt_s."""
        g = samples_in(self.grid_s, dt_s)
        w = max(samples_in(self.window_s, dt_s), g)
        out = list(range(g, w + 1, g))
        if out[-1] != w:
            out.append(w)
        return np.array(out, dtype=np.int64)

    def _learn(self, residual, context, blocks, win):
        lengths = self.lengths(win.dt_s)
        if self.covariance == "per_sample":
            lengths_m = np.array([1], dtype=np.int64)
        else:
            lengths_m = lengths
        nl = lengths_m.size
        sums = np.zeros((nl, 4, 4))
        counts = np.zeros(nl)
        i_mon = win.i_monitor
        for b in blocks:
            blk = self._block(residual, context, b, win)
            z = np.ascontiguousarray(blk["z"])
            # a trial whose whole sum is finite holds no NaN or inf: the per-sample test (and a
            # copy of the finite trials) only where some trial's sum is not finite
            ok = np.isfinite(z.sum(axis=(1, 2)))
            if not ok.all():
                ok = np.isfinite(z[:, win.reference | win.monitored]).all(axis=(1, 2))
                if not ok.any():
                    continue
                z = np.ascontiguousarray(z[ok])
            s = np.empty((z.shape[0], nl, 4, 4))
            c = np.empty((z.shape[0], nl))
            stride = 1 if self.covariance == "per_sample" else self.MOMENT_STRIDE
            glr_moments(z, i_mon, lengths_m, stride, s, c)
            sums += s.sum(axis=0)
            counts += c.sum(axis=0)
        if not (counts > 0).all():
            raise ValueError("GLR: no finite calibration trial long enough for window_s")
        sigma = sums / counts[:, None, None]
        if self.covariance == "per_sample":
            sigma = sigma[0][None] / lengths[:, None, None]
        quad, marg = glr_matrices(sigma, lengths, self.EIG_CUTOFF)
        self.lengths_ = lengths
        self.glr_quad_ = quad
        self.glr_marginal_ = marg

    def _check_lengths(self, dt_s: float) -> None:
        if not np.array_equal(self.lengths_, self.lengths(dt_s)):
            raise ValueError("GLR: change lengths differ from the calibration's")

    def _evaluate(self, blk, win, want):
        self._check_lengths(win.dt_s)
        z = np.ascontiguousarray(blk["z"])
        kb, n, _ = z.shape
        comb = np.empty((kb, n))
        per = np.empty((kb, n if want else 0, 4), dtype=np.float32)
        iso = np.empty((kb, n if want else 0), dtype=np.int8)
        glr_kernel(z, win.i_monitor, np.asarray(self.lengths_, dtype=np.int64),
                   np.ascontiguousarray(self.glr_quad_), np.ascontiguousarray(self.glr_marginal_),
                   comb, per, iso)
        return comb, per, iso

    def stream_state(self, dt_s: float, generator_output: int = -1):
        """(state, 5) of `glr_stream_step` at period dt_s."""
        self.check_period(dt_s)
        self._check_lengths(dt_s)
        lengths = np.asarray(self.lengths_, dtype=np.int64)
        nl = lengths.size
        qc = glr_coefficients(np.ascontiguousarray(self.glr_quad_, dtype=np.float64))
        ring = int(lengths.max()) + 1
        head = np.zeros(GL_LEN)
        head[GL_NL], head[GL_R] = nl, ring
        spec = np.concatenate([head, lengths.astype(np.float64), qc.ravel(),
                               np.asarray(self.glr_marginal_, np.float64).ravel(),
                               np.zeros(8 * ring)])
        return signed_stream_state(self, dt_s, spec), 5
