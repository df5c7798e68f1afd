"""On-line monitoring: a fitted detector's streaming form (issue 11).

    stream = start(detector)                  # a fitted EKFDetector with decision=ma
    alarm, isolated, statistic = stream.step(t_s, u_v, x_m, p1_pa, p2_pa)

One `step` per sample: the EKF's update and prediction (the same operations, in the same
order, as `methods.ekf_kernel._ekf_kernel`) and the moving-average rule of
`methods.decision.MovingAverage` (a running float64 total of |e| and a ring buffer of the last
n_w totals, so the window mean is the batch's cumulative-sum difference exactly; the reference
level is the sequential mean of the statistic over the reference window, as numpy's reduction
along the sample axis computes it). Memory is constant (the ring of n_w samples and the
reference window's statistic, 2 x (n_w + n_ref) floats) and so is the cost per sample.
Alarms and isolated kinds are bit-identical to `detector.run` on the same trial while the
filter stays finite; `run` clears every alarm of a trial that later diverges, which a stream
cannot know in advance: a stream reports ``status == 'diverged'`` from the sample it happens on
and raises no alarm after it.

All state lives in one float64 array handed to one numba function per sample (a numba call's
cost grows with its number of arguments).

Returns of `step`: ``alarm`` (bool, the raw alarm: the metrics count one that holds
``hold_s``), ``isolated`` (int, -1 or a label code of `datasets.faults.KINDS`), ``statistic``
(a tuple of the two chambers' moving averages of |e|, Pa).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from methods import ekf_kernel as EK
from methods.decision import MovingAverage, samples_in

# Offsets into the state array (see `_ekf_ma_step`).
O_PRM = 0                     # 17 plant numbers (ekf_kernel.pack_plant)
O_QS = O_PRM + EK.N_PRM       # 6 scaled process variances
O_RS = O_QS + 6               # 3 scaled measurement variances
O_V0, O_DPF, O_ES, O_DT = O_RS + 3, O_RS + 4, O_RS + 5, O_RS + 6
O_X = O_DT + 1                # 6 prior state
O_P = O_X + 6                 # 36 prior covariance (scaled)
O_XN = O_P + 36
O_F = O_XN + 6
O_W = O_F + 36
O_PH = O_W + 36
O_K = O_PH + 18
O_J = O_K + 18                # samples seen
O_TOT = O_J + 1               # 2 running totals of |e|
O_NW = O_TOT + 2              # window length (samples)
O_SCALE = O_NW + 1            # 2
O_LAM = O_SCALE + 2
O_RATIO = O_LAM + 1
O_PAPER = O_RATIO + 1         # 1: isolation 'paper'
O_PCT = O_PAPER + 1           # 2 per-channel thresholds
O_R0 = O_PCT + 2
O_R1 = O_R0 + 1
O_TMON = O_R1 + 1
O_REF = O_TMON + 1            # 2 reference levels
O_REFN = O_REF + 2            # reference samples collected
O_REFDONE = O_REFN + 1
O_STATUS = O_REFDONE + 1      # 0 ok, 1 diverged
O_TWO = O_STATUS + 1          # two-sided
O_NREF = O_TWO + 1            # reference buffer capacity
O_PMAX = O_NREF + 1
O_OUT = O_PMAX + 1            # 5 outputs: alarm, isolated, stat1, stat2, e1
O_RING = O_OUT + 5            # 2 * n_w totals, then 2 * n_ref reference statistics


@njit(cache=True)
def _ekf_ma_step(buf, u, zx, zp1, zp2):
    """One sample of the EKF and the moving-average rule on the state array `buf`."""
    prm = buf[O_PRM:O_PRM + EK.N_PRM]
    qs = buf[O_QS:O_QS + 6]
    rs = buf[O_RS:O_RS + 3]
    v0 = buf[O_V0]
    dp_floor = buf[O_DPF]
    end_stops = buf[O_ES] != 0.0
    dt = buf[O_DT]
    x = buf[O_X:O_X + 6]
    P = buf[O_P:O_P + 36].reshape((6, 6))
    xn = buf[O_XN:O_XN + 6]
    F = buf[O_F:O_F + 36].reshape((6, 6))
    W = buf[O_W:O_W + 36].reshape((6, 6))
    PH = buf[O_PH:O_PH + 18].reshape((6, 3))
    K = buf[O_K:O_K + 18].reshape((6, 3))
    sc0, sc1, sc2, sc3, sc4, sc5 = EK.SCALE
    nan = np.nan
    j = int(buf[O_J])
    e1 = nan
    e2 = nan
    if buf[O_STATUS] == 0.0:
        if j == 0:  # NaN x0 entries take the first measurement (ekf_batch)
            if math.isnan(x[3]):
                x[3] = zx
            if math.isnan(x[1]):
                x[1] = zp1
            if math.isnan(x[2]):
                x[2] = zp2
        e0 = zx - x[3]
        e1 = zp1 - x[1]
        e2 = zp2 - x[2]
        for a in range(6):
            PH[a, 0] = P[a, 3]
            PH[a, 1] = P[a, 1]
            PH[a, 2] = P[a, 2]
        s00 = PH[3, 0] + rs[0]
        s01 = PH[1, 0]
        s02 = PH[2, 0]
        s11 = PH[1, 1] + rs[1]
        s12 = PH[2, 1]
        s22 = PH[2, 2] + rs[2]
        c00 = s11 * s22 - s12 * s12
        c01 = s02 * s12 - s01 * s22
        c02 = s01 * s12 - s02 * s11
        det = s00 * c00 + s01 * c01 + s02 * c02
        if det == 0.0 or not math.isfinite(det):
            buf[O_STATUS] = 1.0  # this sample's residual is still given (as the batch does)
        else:
            idet = 1.0 / det
            i00 = c00 * idet
            i01 = c01 * idet
            i02 = c02 * idet
            i11 = (s00 * s22 - s02 * s02) * idet
            i12 = (s01 * s02 - s00 * s12) * idet
            i22 = (s00 * s11 - s01 * s01) * idet
            es0 = e0 / sc3
            es1 = e1 / sc1
            es2 = e2 / sc2
            for a in range(6):
                k0 = PH[a, 0] * i00 + PH[a, 1] * i01 + PH[a, 2] * i02
                k1 = PH[a, 0] * i01 + PH[a, 1] * i11 + PH[a, 2] * i12
                k2 = PH[a, 0] * i02 + PH[a, 1] * i12 + PH[a, 2] * i22
                K[a, 0] = k0
                K[a, 1] = k1
                K[a, 2] = k2
                sa = sc0 if a == 0 else (sc1 if a == 1 else (sc2 if a == 2 else (sc3 if a == 3 else (sc4 if a == 4 else sc5))))
                x[a] += sa * (k0 * es0 + k1 * es1 + k2 * es2)
            for a in range(6):
                for b in range(6):
                    W[a, b] = P[a, b] - (K[a, 0] * PH[b, 0] + K[a, 1] * PH[b, 1]
                                         + K[a, 2] * PH[b, 2])
            for a in range(6):
                for b in range(a, 6):
                    val = (W[a, b] - (W[a, 3] * K[b, 0] + W[a, 1] * K[b, 1] + W[a, 2] * K[b, 2])
                           + K[a, 0] * rs[0] * K[b, 0] + K[a, 1] * rs[1] * K[b, 1]
                           + K[a, 2] * rs[2] * K[b, 2])
                    P[a, b] = val
                    P[b, a] = val
            EK._model(x, u, prm, dt, v0, dp_floor, xn, F, True)
            if end_stops:
                EK.end_stop_project(xn, prm)
            for a in range(6):
                x[a] = xn[a]
            sc = np.array(EK.SCALE)
            for a in range(6):
                for b in range(6):
                    F[a, b] *= sc[b] / sc[a]
            for a in range(6):
                for b in range(6):
                    acc = 0.0
                    for c in range(6):
                        acc += F[a, c] * P[c, b]
                    W[a, b] = acc
            tot = 0.0
            for a in range(6):
                for b in range(a, 6):
                    acc = 0.0
                    for c in range(6):
                        acc += W[a, c] * F[b, c]
                    if a == b:
                        acc += qs[a]
                    P[a, b] = acc
                    P[b, a] = acc
                    tot += acc
            for a in range(6):
                tot += x[a]
            pmax = buf[O_PMAX]
            if (not math.isfinite(tot)) or abs(x[1]) > pmax or abs(x[2]) > pmax:
                buf[O_STATUS] = 1.0

    # ---- the moving average of |e| (decision.moving_average) ----
    nw = int(buf[O_NW])
    slot = O_RING + 2 * (j % nw)
    t1 = buf[O_TOT] + abs(e1)
    t2 = buf[O_TOT + 1] + abs(e2)
    if j >= nw:
        o1 = t1 - buf[slot]
        o2 = t2 - buf[slot + 1]
    else:
        o1 = t1
        o2 = t2
    buf[slot] = t1
    buf[slot + 1] = t2
    buf[O_TOT] = t1
    buf[O_TOT + 1] = t2
    cnt = float(min(j + 1, nw))
    st1 = o1 / cnt
    st2 = o2 / cnt
    # ---- reference level: sequential mean over [r0, r1) ----
    t = j * dt
    if t >= buf[O_R0] and t < buf[O_R1]:
        n_ref = int(buf[O_REFN])
        if n_ref < int(buf[O_NREF]):
            rb = O_RING + 2 * nw + 2 * n_ref
            buf[rb] = st1
            buf[rb + 1] = st2
        buf[O_REFN] = n_ref + 1
    elif t >= buf[O_R1] and buf[O_REFDONE] == 0.0:
        n_ref = int(buf[O_REFN])
        a1 = 0.0
        a2 = 0.0
        base = O_RING + 2 * nw
        for r in range(n_ref):
            a1 += buf[base + 2 * r]
            a2 += buf[base + 2 * r + 1]
        buf[O_REF] = a1 / n_ref if n_ref > 0 else nan
        buf[O_REF + 1] = a2 / n_ref if n_ref > 0 else nan
        buf[O_REFDONE] = 1.0
    alarm = False
    iso = -1
    if buf[O_REFDONE] != 0.0 and t >= buf[O_TMON]:
        d1 = st1 - buf[O_REF]
        d2 = st2 - buf[O_REF + 1]
        r1 = d1 / buf[O_SCALE]
        r2 = d2 / buf[O_SCALE + 1]
        if buf[O_TWO] != 0.0:
            r1 = abs(r1)
            r2 = abs(r2)
        if not (math.isnan(r1) or math.isnan(r2)):
            z = r1 if r1 >= r2 else r2
            alarm = z > buf[O_LAM]
        if alarm:
            if buf[O_PAPER] != 0.0:
                up1 = d1 > buf[O_PCT]
                up2 = d2 > buf[O_PCT + 1]
                iso = 1 if (up1 and not up2) else (2 if (up2 and not up1) else 3)
            else:
                ratio = buf[O_RATIO]
                ext1 = (d1 > 0) and (d1 > ratio * max(d2, 0.0))
                ext2 = (d2 > 0) and (d2 > ratio * max(d1, 0.0))
                iso = 1 if ext1 else (2 if ext2 else 3)
    buf[O_J] = j + 1
    buf[O_OUT] = 1.0 if alarm else 0.0
    buf[O_OUT + 1] = iso
    buf[O_OUT + 2] = st1
    buf[O_OUT + 3] = st2
    return alarm, iso, st1, st2


class EKFStream:
    """The streaming form of a fitted `methods.ekf.EKFDetector` with `MovingAverage` (see module)."""

    def __init__(self, detector):
        rule = detector.decision_
        if not isinstance(rule, MovingAverage):
            raise NotImplementedError(f"streaming supports decision=ma, not {type(rule).__name__}")
        dt = float(rule.dt_s_)
        self.dt_s = dt
        nw = samples_in(rule.window_s, dt)
        r0, r1 = (float(v) for v in rule.reference_s)
        n_ref = int(math.ceil((r1 - r0) / dt)) + 2
        buf = np.zeros(O_RING + 2 * nw + 2 * n_ref)
        sc = np.array(EK.SCALE)
        buf[O_PRM:O_PRM + EK.N_PRM] = EK.pack_plant(detector.plant_)
        buf[O_QS:O_QS + 6] = EK._diag("q_diag", detector.q_diag, 6) / sc ** 2
        buf[O_RS:O_RS + 3] = EK._diag("r_diag", detector.r_diag, 3) / sc[[3, 1, 2]] ** 2
        buf[O_V0] = float(detector.v0_mps)
        buf[O_DPF] = float(detector.dp_floor_pa)
        buf[O_ES] = 1.0 if detector.end_stops else 0.0
        buf[O_DT] = dt
        buf[O_X:O_X + 6] = detector._x0_array()
        p0s = EK._diag("p0_diag", detector.p0_diag, 6) / sc ** 2
        buf[O_P:O_P + 36] = np.diag(p0s).ravel()
        buf[O_NW] = nw
        buf[O_SCALE:O_SCALE + 2] = np.asarray(rule.scale_, np.float64)[:2]
        buf[O_LAM] = float(rule.threshold_)
        buf[O_RATIO] = float(rule.isolation_ratio)
        buf[O_PAPER] = 1.0 if rule.isolation == "paper" else 0.0
        buf[O_PCT:O_PCT + 2] = np.asarray(rule.per_channel_threshold_, np.float64)[:2]
        buf[O_R0] = r0
        buf[O_R1] = r1
        buf[O_TMON] = max(float(rule.warmup_s), r1)
        buf[O_TWO] = 1.0 if rule.two_sided else 0.0
        buf[O_NREF] = n_ref
        buf[O_PMAX] = 1e3 * detector.plant_.ps_pa
        self.buf = buf
        self._t0 = None
        self._j = 0
        self._half_dt = 0.5 * dt

    @property
    def n_samples(self) -> int:
        return self._j

    @property
    def status(self) -> str:
        return "diverged" if self.buf[O_STATUS] else "ok"

    @property
    def memory_bytes(self) -> int:
        return self.buf.nbytes

    def step(self, t_s, u_v, x_m, p1_pa, p2_pa):
        """(alarm, isolated, (stat1, stat2)) after the sample at t_s (s); the samples must come
        at the calibration's period (a gap or a different rate raises ValueError)."""
        j = self._j
        if j == 0:
            self._t0 = float(t_s)
        elif abs((t_s - self._t0) - j * self.dt_s) > self._half_dt:
            raise ValueError(f"sample {j} at t = {t_s} s is off the {self.dt_s:g} s grid "
                             f"started at {self._t0} s (a gap or another sample rate)")
        self._j = j + 1
        alarm, iso, s1, s2 = _ekf_ma_step(self.buf, float(u_v), float(x_m), float(p1_pa), float(p2_pa))
        return alarm, iso, (s1, s2)


def start(detector):
    """The streaming form of a fitted detector (the EKF with the moving average for now)."""
    from methods.ekf import EKFDetector

    if not hasattr(detector, "decision_"):
        raise RuntimeError("start() needs a fitted detector")
    if isinstance(detector, EKFDetector):
        return EKFStream(detector)
    raise NotImplementedError(f"no streaming form for {type(detector).__name__} yet")
