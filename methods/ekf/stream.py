"""Per-sample streaming steps of the residual generators (issue 11).

Each residual method's generator, one sample at a time, on a constant state held in a slice of
one float64 array (`methods.streaming` packs it with the decision rule's). A step gets the
sample index j (0 for the first sample of the stream) and the measured u (V), x (m), p1, p2
(Pa) and returns (status, e1, e2, nis): status 0 ok, 1 diverged, 2 error (non-finite
residual); e1, e2 the chamber residuals (Pa) exactly as the batch `residuals` gives them;
nis the normalised innovation squared with the filter's own innovation covariance (the
``nis`` context of `methods.decision.Chi2`; NaN from a generator without one or when not
needed).

How each equals its batch form:
- EKF (`methods.ekf.EKFDetector`, ekf and ekf_paper): `methods.ekf_kernel.ekf_sample`, the
  one per-sample function of the batch kernel too.
- observer (`methods.observer.ObserverDetector`): `methods.observer.observer_sample`, likewise.
- linear KF (`methods.linear_kf.LinearKFDetector`): `methods.linear_kf.lkf_sample`, likewise;
  the data-independent gains come from `linear_kf.gain_table` (the batch's gain sequence up
  to its first repeated covariance, after which the recursion cycles exactly), the NIS from
  numpy's own inverse of each S and `linear_kf.nis_scaled` (the batch einsum's order).
- leak-augmented EKF (`methods.ekf_aug.EKFAugDetector`, not a residual method: its own
  decision is `methods.stream_rules.zscore_step`): `methods.ekf_aug_kernel.ekf_aug_sample`, the
  one per-sample function of its batch kernel; it also leaves the leak coefficients and their
  standard deviations of the sample in its state for the rule.
- ARX (`methods.arx.ARXDetector`): `methods.arx.arx_one_step`, the one per-sample step of
  its batch `arx.predict` too, over rings of the last max(na, nb) + 1 samples.

Status: a generator reports 1 (diverged) or 2 (error) from the sample where the batch would
mark its trial so; `methods.streaming` then stops the generator and raises no more alarms.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from methods import stream_cache  # noqa: F401  (first: the cache locator)
from methods import ekf_aug_kernel as EA
from methods import ekf_kernel as EK
from methods import linear_kf as LK
from methods.arx import MM, MPA, arx_one_step
from methods.observer import observer_sample

G_EKF, G_LKF, G_ARX, G_OBSERVER, G_EKF_AUG = 0, 1, 2, 3, 4
ST_OK, ST_DIVERGED, ST_ERROR = 0, 1, 2
STATUS = ("ok", "diverged", "error")

# ---- EKF --------------------------------------------------------------------------------------
(E_PRM, E_QS, E_RS, E_DT, E_V0, E_DPF, E_ES, E_PMAX, E_NIS, E_X, E_P, E_XN, E_F, E_W, E_PH,
 E_K, E_OUT) = (0, 17, 23, 26, 27, 28, 29, 30, 31, 32, 38, 74, 80, 116, 152, 170, 188)
E_SIZE = E_OUT + 4


def _ekf_state(det, dt: float, want_nis: bool) -> np.ndarray:
    sc = np.array(EK.SCALE)
    s = np.zeros(E_SIZE)
    s[E_PRM:E_PRM + EK.N_PRM] = EK.pack_plant(det.plant_)
    s[E_QS:E_QS + 6] = EK._diag("q_diag", det.q_diag, 6) / sc ** 2
    s[E_RS:E_RS + 3] = EK._diag("r_diag", det.r_diag, 3) / sc[[3, 1, 2]] ** 2
    s[E_DT], s[E_V0], s[E_DPF] = dt, float(det.v0_mps), float(det.dp_floor_pa)
    s[E_ES] = 1.0 if det.end_stops else 0.0
    s[E_PMAX] = 1e3 * det.plant_.ps_pa
    s[E_NIS] = 1.0 if want_nis else 0.0
    s[E_X:E_X + 6] = det._x0_array()
    s[E_P:E_P + 36] = np.diag(EK._diag("p0_diag", det.p0_diag, 6) / sc ** 2).ravel()
    return s


@njit(cache=True, inline="always")
def first_measurement(x, zx, zp1, zp2):
    """At a stream's first sample, the NaN entries of the initial state for x, p1, p2 (states
    3, 1, 2) take the measured values (m, Pa, Pa), as the batch kernels do."""
    if math.isnan(x[3]):
        x[3] = zx
    if math.isnan(x[1]):
        x[1] = zp1
    if math.isnan(x[2]):
        x[2] = zp2


@njit(cache=True)
def ekf_gen(buf, o, j, u, zx, zp1, zp2):
    x = buf[o + E_X:o + E_X + 6]
    if j == 0:  # NaN x0 entries take the first measurement (ekf_batch)
        first_measurement(x, zx, zp1, zp2)
    out = buf[o + E_OUT:o + E_OUT + 4]
    want_nis = buf[o + E_NIS] != 0.0
    code = EK.ekf_sample(buf[o + E_PRM:o + E_PRM + EK.N_PRM], buf[o + E_QS:o + E_QS + 6],
                         buf[o + E_RS:o + E_RS + 3], buf[o + E_DT], buf[o + E_V0],
                         buf[o + E_DPF], buf[o + E_ES] != 0.0, buf[o + E_PMAX], x,
                         buf[o + E_P:o + E_P + 36].reshape((6, 6)), buf[o + E_XN:o + E_XN + 6],
                         buf[o + E_F:o + E_F + 36].reshape((6, 6)),
                         buf[o + E_W:o + E_W + 36].reshape((6, 6)),
                         buf[o + E_PH:o + E_PH + 18].reshape((6, 3)),
                         buf[o + E_K:o + E_K + 18].reshape((6, 3)), u, zx, zp1, zp2, want_nis, out)
    nis = np.float64(np.nan)
    if want_nis:
        nis = out[3]
    return (ST_OK if code == EK.SAMPLE_OK else ST_DIVERGED), out[1], out[2], nis


# ---- linear KF --------------------------------------------------------------------------------
(L_AD, L_BD, L_C, L_SC, L_NIS, L_T, L_START, L_PERIOD, L_S, L_SN, L_OUT, L_TAB) = (
    0, 49, 56, 59, 62, 63, 64, 65, 66, 73, 80, 83)


def _lkf_state(det, dt: float, want_nis: bool) -> np.ndarray:
    model = det._model(dt)
    K, S, start, period = LK.gain_table(model["Ad"], model["H"], model["Q"], model["R"],
                                        model["P0"])
    T = K.shape[0]
    Sinv = np.linalg.inv(S)  # numpy's, as the batch's NIS
    head = np.zeros(L_TAB)
    head[L_AD:L_AD + 49] = np.asarray(model["Ad"], np.float64).ravel()
    head[L_BD:L_BD + 7] = np.asarray(model["Bd"], np.float64).ravel()
    c = model["centre"]
    head[L_C:L_C + 3] = c[2], c[3], c[4]
    head[L_SC:L_SC + 3] = LK.SCALE[2], LK.SCALE[3], LK.SCALE[4]
    head[L_NIS] = 1.0 if want_nis else 0.0
    head[L_T], head[L_START], head[L_PERIOD] = T, start, period
    return np.concatenate([head, K.ravel(), Sinv.ravel()])


@njit(cache=True)
def lkf_gen(buf, o, j, u, x, p1, p2):
    zx = (x - buf[o + L_C + 2]) / buf[o + L_SC + 2]
    zp1 = (p1 - buf[o + L_C]) / buf[o + L_SC]
    zp2 = (p2 - buf[o + L_C + 1]) / buf[o + L_SC + 1]
    s = buf[o + L_S:o + L_S + 7]
    if j == 0:
        s[4] = zx
        s[2] = zp1
        s[3] = zp2
    T = int(buf[o + L_T])
    start = int(buf[o + L_START])
    jj = j if j < T else start + (j - start) % int(buf[o + L_PERIOD])
    k0 = o + L_TAB + 21 * jj
    out = buf[o + L_OUT:o + L_OUT + 3]
    LK.lkf_sample(buf[o + L_AD:o + L_AD + 49].reshape((7, 7)),
                  buf[o + L_BD:o + L_BD + 7].reshape((7, 1)), buf[k0:k0 + 21].reshape((7, 3)),
                  s, buf[o + L_SN:o + L_SN + 7], zx, zp1, zp2, u, out)
    e1 = out[1] * buf[o + L_SC]
    e2 = out[2] * buf[o + L_SC]  # both channels by SCALE[2], as the batch
    nis = np.float64(np.nan)
    if buf[o + L_NIS] != 0.0:
        s0 = o + L_TAB + 21 * T + 9 * jj
        nis = LK.nis_scaled(out, buf[s0:s0 + 9].reshape((3, 3)))
    st = ST_OK if (math.isfinite(e1) and math.isfinite(e2)) else ST_DIVERGED
    return st, e1, e2, nis


# ---- ARX --------------------------------------------------------------------------------------
A_ORD, A_R, A_M1, A_TH = 0, 4, 5, 6  # orders na1, nb1, na2, nb2; ring size; len(theta1); thetas


def _arx_state(det) -> np.ndarray:
    orders = np.asarray(det.orders_, dtype=np.int64)
    th1 = np.asarray(det.theta_p1_, np.float64)
    th2 = np.asarray(det.theta_p2_, np.float64)
    ring = int(max(max(orders[0]), max(orders[1]))) + 1
    head = np.zeros(A_TH)
    head[A_ORD:A_ORD + 4] = orders.ravel()
    head[A_R], head[A_M1] = ring, th1.size
    return np.concatenate([head, th1, th2, np.zeros(8 * ring)])


@njit(cache=True)
def arx_gen(buf, o, j, u, x, p1, p2):
    """`arx.arx_one_step` per chamber on doubled rings of the last R = max(na, nb) + 1 samples
    of p1, p2 (MPa), u (V), x (mm): each sample at rows r and r + R, so that r + R - a never
    wraps. e = (p - p_hat) * 1e6 (Pa), 0 for j < max(na, nb) (as `ARXDetector.residuals`)."""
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
    v1, v2, vx = p1 / MPA, p2 / MPA, x / MM
    rp1[slot] = rp1[slot + R] = v1
    rp2[slot] = rp2[slot + R] = v2
    ru[slot] = ru[slot + R] = u
    rx[slot] = rx[slot + R] = vx
    now = slot + R
    e1 = 0.0
    if j >= max(na1, nb1):
        e1 = (v1 - arx_one_step(buf[th1:th2], na1, nb1, rp1, ru, rx, now)) * MPA
    e2 = 0.0
    if j >= max(na2, nb2):
        e2 = (v2 - arx_one_step(buf[th2:rings], na2, nb2, rp2, ru, rx, now)) * MPA
    st = ST_OK if (math.isfinite(e1) and math.isfinite(e2)) else ST_ERROR
    return st, e1, e2, np.float64(np.nan)


# ---- observer ---------------------------------------------------------------------------------
O_PRM, O_K, O_DT, O_V0, O_ES, O_PMAX, O_X, O_XN, O_F, O_OUT = 0, 17, 35, 36, 37, 38, 39, 45, 51, 52
O_SIZE = O_OUT + 2


def _observer_state(det, dt: float) -> np.ndarray:
    x0 = np.array([np.nan if v is None else float(v) for v in det.x0])
    if x0.shape != (6,):
        raise ValueError("observer.x0 must have 6 entries")
    s = np.zeros(O_SIZE)
    s[O_PRM:O_PRM + EK.N_PRM] = EK.pack_plant(det.plant_)
    s[O_K:O_K + 18] = np.asarray(det.design(dt)["K"], np.float64).ravel()
    s[O_DT], s[O_V0] = dt, float(det.v0_mps)
    s[O_ES] = 1.0 if det.end_stops else 0.0
    s[O_PMAX] = 1e3 * det.plant_.ps_pa
    s[O_X:O_X + 6] = x0
    return s


@njit(cache=True)
def observer_gen(buf, o, j, u, zx, zp1, zp2):
    x = buf[o + O_X:o + O_X + 6]
    if j == 0:  # as ObserverDetector._x0_array: x, p1, p2 from the first sample, other NaN -> 0
        first_measurement(x, zx, zp1, zp2)
        for a in range(6):
            if math.isnan(x[a]):
                x[a] = 0.0
    out = buf[o + O_OUT:o + O_OUT + 2]
    bad = observer_sample(buf[o + O_PRM:o + O_PRM + EK.N_PRM],
                          buf[o + O_K:o + O_K + 18].reshape((6, 3)), buf[o + O_DT],
                          buf[o + O_V0], buf[o + O_ES] != 0.0, buf[o + O_PMAX], x,
                          buf[o + O_XN:o + O_XN + 6], buf[o + O_F:o + O_F + 1].reshape((1, 1)),
                          u, zx, zp1, zp2, out)
    return (ST_DIVERGED if bad else ST_OK), out[0], out[1], np.float64(np.nan)


# ---- leak-augmented EKF ----------------------------------------------------------------------
(X_PRM, X_QS, X_RS, X_DT, X_V0, X_DPF, X_ES, X_PMAX, X_X, X_P, X_XN, X_F6, X_F, X_W, X_PH,
 X_K, X_OUT) = (0, 17, 26, 29, 30, 31, 32, 33, 34, 43, 124, 133, 169, 250, 331, 358, 385)
X_SIZE = X_OUT + 8  # out: e1, e2, k_hat (3, K_UNIT), k_sd (3, K_UNIT)


def _ekf_aug_state(det, dt: float) -> np.ndarray:
    sc = np.array(EA.SCALE_AUG)
    s = np.zeros(X_SIZE)
    s[X_PRM:X_PRM + EK.N_PRM] = EK.pack_plant(det.plant_)
    qs = np.concatenate([EA._diag("q_diag", det.q_diag, 6),
                         EA._diag("leak_q", det.leak_q, 3) * EA.K_UNIT ** 2])
    p0s = np.concatenate([EA._diag("p0_diag", det.p0_diag, 6),
                          EA._diag("leak_p0", det.leak_p0, 3) * EA.K_UNIT ** 2])
    s[X_QS:X_QS + 9] = qs / sc ** 2
    s[X_RS:X_RS + 3] = EA._diag("r_diag", det.r_diag, 3) / sc[[3, 1, 2]] ** 2
    s[X_DT], s[X_V0], s[X_DPF] = dt, float(det.v0_mps), float(det.dp_floor_pa)
    s[X_ES] = 1.0 if det.end_stops else 0.0
    s[X_PMAX] = 1e3 * det.plant_.ps_pa
    x0 = np.empty(9)
    x0[:6] = det._x0_array()
    x0[6:] = np.asarray(det.leak_x0, np.float64).reshape(-1) * EA.K_UNIT
    s[X_X:X_X + 9] = x0
    s[X_P:X_P + 81] = np.diag(p0s / sc ** 2).ravel()
    return s


@njit(cache=True)
def ekf_aug_gen(buf, o, j, u, zx, zp1, zp2):
    x = buf[o + X_X:o + X_X + 9]
    if j == 0:  # NaN x0 entries take the first measurement (ekf_aug_batch)
        first_measurement(x, zx, zp1, zp2)
    out = buf[o + X_OUT:o + X_OUT + 8]
    code = EA.ekf_aug_sample(buf[o + X_PRM:o + X_PRM + EK.N_PRM], buf[o + X_QS:o + X_QS + 9],
                             buf[o + X_RS:o + X_RS + 3], buf[o + X_DT], buf[o + X_V0],
                             buf[o + X_DPF], buf[o + X_ES] != 0.0, buf[o + X_PMAX], EA._NZ,
                             EA._NNZ, x, buf[o + X_P:o + X_P + 81].reshape((9, 9)),
                             buf[o + X_XN:o + X_XN + 9],
                             buf[o + X_F6:o + X_F6 + 36].reshape((6, 6)),
                             buf[o + X_F:o + X_F + 81].reshape((9, 9)),
                             buf[o + X_W:o + X_W + 81].reshape((9, 9)),
                             buf[o + X_PH:o + X_PH + 27].reshape((9, 3)),
                             buf[o + X_K:o + X_K + 27].reshape((9, 3)), u, zx, zp1, zp2, out)
    if code == EA.AUG_SINGULAR:  # nothing of this sample is valid (the batch gives NaN)
        for c in range(8):
            out[c] = np.nan
        return ST_DIVERGED, np.nan, np.nan, np.float64(np.nan)
    return (ST_OK if code == EA.AUG_OK else ST_DIVERGED), out[0], out[1], np.float64(np.nan)


# ---- registry ---------------------------------------------------------------------------------
def generator_stream_state(detector, dt_s: float, needs=()):
    """(code, state (float64 array)) of a fitted residual detector's generator at period
    dt_s; ``needs`` the context keys the rule needs (``nis`` is computed only if asked).
    NotImplementedError for a detector class without a streaming generator."""
    from methods.arx import ARXDetector
    from methods.ekf import EKFDetector
    from methods.ekf_aug import EKFAugDetector
    from methods.linear_kf import LinearKFDetector
    from methods.observer import ObserverDetector

    want_nis = "nis" in needs
    if isinstance(detector, EKFDetector):
        return G_EKF, _ekf_state(detector, dt_s, want_nis)
    if isinstance(detector, LinearKFDetector):
        return G_LKF, _lkf_state(detector, dt_s, want_nis)
    if isinstance(detector, ARXDetector):
        return G_ARX, _arx_state(detector)
    if isinstance(detector, ObserverDetector):
        return G_OBSERVER, _observer_state(detector, dt_s)
    if isinstance(detector, EKFAugDetector):
        return G_EKF_AUG, _ekf_aug_state(detector, dt_s)
    raise NotImplementedError(f"no streaming residual generator for {type(detector).__name__}")
