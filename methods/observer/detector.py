"""A nonlinear Luenberger-type observer: the EKF's model of Eq. 1-8 with one constant gain.

The observer
------------
State x = [xsp, p1, p2, x, v, xsp'] (SI, the EKF's order), measurement z = [x, p1, p2].
The prediction f is the EKF's corrected Euler model of Eq. 7-8 (`methods.ekf_kernel`, with its
stick window v0 and, optionally, the inelastic end stops), so the observer differs from the EKF
only in its gain: constant instead of propagated with the Jacobian. Per sample k, a-priori form:

    e_k     = z_k - H x_k^-                 (residual: the p1 and p2 entries, Pa)
    x_k^+   = x_k^- + K e_k
    x_{k+1}^- = f(x_k^+, u_k)

i.e. x_{k+1}^- = f(x_k^- + K (z_k - H x_k^-), u_k): output injection on the nonlinear model.
x_0^- = `x0`, a null entry for x, p1 or p2 taking the trial's first measurement.

The gain design (`design_gain`)
---------------
K is the steady-state Kalman gain of the linearisation of `methods.linear_kf` (the plant's
six-state Jacobian from `control.linearize` at the operating point of steady motion at spool
opening k_sp*u_op, p1 = p2 = ps/2, x = x_op; no force state), discretised with
`control.c2d(..., dt, 'zoh')`. `control.dlqe(A_d, I, C, Q, R)` returns the predictor gain
L = A_d P C^T (C P C^T + R)^-1 and the a-priori Riccati solution P; the observer uses the
filter-form gain K = P C^T (C P C^T + R)^-1 (so L = A_d K), because its residual is the
a-priori innovation and its correction precedes the nonlinear prediction, as in the EKF. Q and
R are design weights with the EKF's meaning (`q_diag`, `r_diag`; SI variances per step), so
the EKF's tuning B gives the comparison "same model, same weights, frozen gain". The design is
computed in the scaled units of `methods.linear_kf` and K converted to SI.

Stability: the linear design's a-priori error dynamics A_d (I - K C) = A_d - L C have spectral
radius 0.64 (default tuning; tests check < 1). On the nonlinear model the Euler step alone is
unstable (PAPER_NOTES finding 4: eigenvalue 1.10 mid-stroke, 1.27 near an end); with the
constant gain the frozen-Jacobian error matrices F(x) (I - K H) stay below 0.72 over the stroke,
both spool signs, load pressures of +-3.5 MPa and every friction mode (tests check < 0.8).
Nothing is learned from data: `fit` only calibrates the decision rule. The batch kernel is
numba, parallel over trials (prange).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from datasets.batch import Measurements
from datasets.errors import ConfigError
from datasets.plant import PlantParams
from methods.base import ResidualDetector
from methods.ekf_kernel import STATUS_DIVERGED, STATUS_NAMES, STATUS_OK, _model, end_stop_project, pack_plant
from methods import linear_kf as lk

# EKF state i is linear_kf plant state PERM[i] ([xsp, p1, p2, x, v, xsp'] <- [xsp, xsp', p1, p2, x, v]).
PERM = np.array([0, 2, 3, 4, 5, 1])


def _diag(name, values, size):
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.shape != (size,):
        raise ConfigError(f"observer.{name}", list(np.atleast_1d(values)), f"must have {size} entries")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigError(f"observer.{name}", arr.tolist(), "variances must be finite and >= 0")
    return arr


def design_gain(plant: PlantParams, dt_s: float, q_diag, r_diag, x_op_m: float, u_op_v: float,
                v_smooth_mps: float) -> dict:
    """The constant gain of the module doc.

    q_diag (6, EKF order, SI per step), r_diag (3, [x, p1, p2], SI). Returns a dict:
    K (6, 3) SI in the EKF's state order; and, in linear_kf's scaled units and plant-state order,
    Ad, Bd (c2d zoh), C (3, 6), Ks (filter gain), L (dlqe's predictor gain), P (a-priori Riccati
    solution), poles (eigenvalues of Ad - L C).
    """
    import control

    q = _diag("q_diag", q_diag, 6)
    r = _diag("r_diag", r_diag, 3)
    if np.any(r <= 0):
        raise ConfigError("observer.r_diag", r.tolist(), "must be > 0")
    model = lk.linear_model(plant, dt_s, float(x_op_m), float(u_op_v), float(v_smooth_mps))
    C = model["H"][:, :6]
    disc = control.c2d(control.ss(model["A6"], model["B6"], C, np.zeros((3, 1))), dt_s, method="zoh")
    Ad, Bd = np.asarray(disc.A), np.asarray(disc.B)
    sc = lk.PLANT_SCALE
    q_lin = np.empty(6)
    q_lin[PERM] = q  # EKF order -> linear order
    Q = np.diag(q_lin / sc ** 2)
    R = np.diag(r / lk.MEAS_SCALE ** 2)
    L, P, poles = control.dlqe(Ad, np.eye(6), C, Q, R)
    L, P = np.asarray(L), np.asarray(P)
    Ks = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    K_si = (Ks * sc[:, None] / lk.MEAS_SCALE[None, :])[PERM]
    return {"K": np.ascontiguousarray(K_si), "Ad": Ad, "Bd": Bd, "C": C, "Ks": Ks, "L": L, "P": P,
            "poles": np.asarray(poles)}


@njit(cache=True, inline="always")
def observer_sample(prm, K, dt, v0, end_stops, pmax, x, xn, F, u, zx, zp1, zp2, out):
    """One sample of the observer, in place: out[0:2] = the a-priori pressure residuals
    e1, e2 = z - H x^- (Pa); x (6,) SI prior in, next prior out (x^+ = x^- + K e, then the
    model f with u (V), end stops if asked); xn (6,), F (1, 1) scratch. The one per-sample
    step of the batch kernel and of the stream. Returns True if the new prior diverged
    (non-finite or |p| > pmax)."""
    e0 = zx - x[3]
    e1 = zp1 - x[1]
    e2 = zp2 - x[2]
    out[0] = e1
    out[1] = e2
    for a in range(6):
        x[a] += K[a, 0] * e0 + K[a, 1] * e1 + K[a, 2] * e2
    _model(x, u, prm, dt, v0, 0.0, xn, F, False)
    if end_stops:
        end_stop_project(xn, prm)
    tot = 0.0
    for a in range(6):
        x[a] = xn[a]
        tot += xn[a]
    return (not math.isfinite(tot)) or abs(x[1]) > pmax or abs(x[2]) > pmax


@njit(parallel=True, cache=True)
def observer_batch_kernel(prm, u, zx, zp1, zp2, dt, K, x0, v0, end_stops, res, est, status):
    """The observer on k trials: res (k, n, 2) a-priori pressure innovations (Pa), est (k, n, 2)
    prior pressures (Pa), status (k,) 0 ok / 1 diverged (NaN from the sample after it).
    Each sample is one `observer_sample`."""
    k, n = u.shape
    pmax = 1e3 * prm[13]  # I_PS
    nan = np.nan
    for i in prange(k):
        x = np.empty(6)
        xn = np.empty(6)
        F = np.empty((1, 1))
        out = np.empty(2)
        for a in range(6):
            x[a] = x0[i, a]
        st = STATUS_OK
        last = n
        for j in range(n):
            est[i, j, 0] = x[1]
            est[i, j, 1] = x[2]
            bad = observer_sample(prm, K, dt, v0, end_stops, pmax, x, xn, F, u[i, j], zx[i, j],
                                  zp1[i, j], zp2[i, j], out)
            res[i, j, 0] = out[0]
            res[i, j, 1] = out[1]
            if bad:
                st = STATUS_DIVERGED
                last = j + 1
                break
        for j in range(last, n):
            for c in range(2):
                res[i, j, c] = nan
                est[i, j, c] = nan
        status[i] = st


class ObserverDetector(ResidualDetector):
    """Constant-gain nonlinear observer residuals (module doc) + a shared decision rule.

    Parameters (stored unchanged; SI)
    ----------
    q_diag : 6 floats   design process noise per step, states [xsp, p1, p2, x, v, xsp']
    r_diag : 3 floats   design measurement noise, [x, p1, p2] (m^2, Pa^2, Pa^2)
    x0 : 6 floats       initial state; null entries for x, p1, p2 take the first measurement
    x_op_m, u_op_v, v_smooth_mps : the design's operating point, as `methods.linear_kf`
    v0_mps : float      stick window of Eq. 8 in the model (m/s)
    end_stops : bool    project predictions onto the stroke (as the EKF's end_stops)
    decision : rule     a `methods.decision` rule (the `decision=` config group)
    name : str          the name in tables
    """

    supervised = False

    def __init__(self, q_diag, r_diag, x0, x_op_m, u_op_v, v_smooth_mps, v0_mps, end_stops,
                 decision=None, name="observer"):
        self.q_diag = q_diag
        self.r_diag = r_diag
        self.x0 = x0
        self.x_op_m = x_op_m
        self.u_op_v = u_op_v
        self.v_smooth_mps = v_smooth_mps
        self.v0_mps = v0_mps
        self.end_stops = end_stops
        self.decision = decision
        self.name = name

    def design(self, dt_s: float) -> dict:
        """`design_gain` for the fitted plant at sample period dt_s (cached)."""
        key = (float(dt_s), self.plant_)
        cached = getattr(self, "_design_cache", None)
        if cached is None or cached[0] != key:
            cached = (key, design_gain(self.plant_, dt_s, self.q_diag, self.r_diag, self.x_op_m,
                                       self.u_op_v, self.v_smooth_mps))
            self._design_cache = cached
        return cached[1]

    def _x0_array(self, data: Measurements) -> np.ndarray:
        x0 = np.array([np.nan if v is None else float(v) for v in self.x0])
        if x0.shape != (6,):
            raise ConfigError("observer.x0", list(self.x0), "must have 6 entries")
        out = np.tile(x0, (data.n_trials, 1))
        if data.n_samples > 0:
            for col, z in ((3, data.x_m), (1, data.p1_pa), (2, data.p2_pa)):
                bad = np.isnan(out[:, col])
                out[bad, col] = np.asarray(z, dtype=np.float64)[bad, 0]
        out[np.isnan(out)] = 0.0
        return out

    def residuals(self, data: Measurements):
        if not (isinstance(self.v0_mps, (int, float)) and math.isfinite(self.v0_mps) and self.v0_mps >= 0):
            raise ConfigError("observer.v0_mps", self.v0_mps, "must be >= 0")
        gain = self.design(data.dt_s)["K"]
        k, n = data.n_trials, data.n_samples
        arr = [np.ascontiguousarray(a, dtype=np.float64) for a in (data.u_v, data.x_m, data.p1_pa, data.p2_pa)]
        res = np.empty((k, n, 2))
        est = np.empty((k, n, 2))
        status = np.empty(k, dtype=np.int8)
        observer_batch_kernel(pack_plant(self.plant_), *arr, float(data.dt_s), gain,
                              self._x0_array(data), float(self.v0_mps), bool(self.end_stops),
                              res, est, status)
        estimates = {"p1_hat_pa": est[:, :, 0].astype(np.float32),
                     "p2_hat_pa": est[:, :, 1].astype(np.float32)}
        return res, estimates, np.array(STATUS_NAMES, dtype=object)[status]
