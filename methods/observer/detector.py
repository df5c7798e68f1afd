"""A nonlinear Luenberger-type observer: the EKF's model of Eq. 1-8 with one constant gain.

The observer
------------
State x = [xsp, p1, p2, x, v, xsp'] (SI, the EKF's order), measurement z = [x, p1, p2].
The prediction f is the EKF's corrected Euler model of Eq. 7-8 (`methods.ekf.kernel`, with its
stick window v0 and, optionally, the inelastic end stops), so the observer differs from the EKF
only in its gain: constant instead of propagated with the Jacobian. Per sample k, a-priori form:

    e_k     = z_k - H x_k^-                 (residual: the p1 and p2 entries, Pa)
    x_k^+   = x_k^- + K e_k
    x_{k+1}^- = f(x_k^+, u_k)

i.e. x_{k+1}^- = f(x_k^- + K (z_k - H x_k^-), u_k): output injection on the nonlinear model.
x_0^- = `x0`, a null entry for x, p1 or p2 taking the trial's first measurement.

The gain design (`design_gain`)
---------------
K is the steady-state Kalman gain of the linearisation of `methods.linear_kf.model` (the plant's
six-state Jacobian from `control.linearize` at the operating point of steady motion at spool
opening k_sp*u_op, p1 = p2 = ps/2, x = x_op; no force state), discretised with
`control.c2d(..., dt, 'zoh')`. `control.dlqe(A_d, I, C, Q, R)` returns the predictor gain
L = A_d P C^T (C P C^T + R)^-1 and the a-priori Riccati solution P; the observer uses the
filter-form gain K = P C^T (C P C^T + R)^-1 (so L = A_d K), because its residual is the
a-priori innovation and its correction precedes the nonlinear prediction, as in the EKF. Q and
R are design weights with the EKF's meaning (`q_diag`, `r_diag`; SI variances per step), so
the EKF's tuning B gives the comparison "same model, same weights, frozen gain". The design is
computed in the scaled units of `methods.linear_kf.model` and K converted to SI
(`methods.observer.design`).

Stability: the linear design's a-priori error dynamics A_d (I - K C) = A_d - L C have spectral
radius 0.64 (default tuning; tests check < 1). On the nonlinear model the Euler step alone is
unstable (its largest eigenvalue is 1.10 mid-stroke, 1.27 near an end); with the
constant gain the frozen-Jacobian error matrices F(x) (I - K H) stay below 0.72 over the stroke,
both spool signs, load pressures of +-3.5 MPa and every friction mode (tests check < 0.8).
Nothing is learned from data: `fit` only calibrates the decision rule. The batch kernel is
numba, parallel over trials (prange): `methods.observer.kernel`; the streaming form
`methods.observer.stream`.
"""
from __future__ import annotations

import math

import numpy as np

from datasets.batch import Measurements
from datasets.errors import ConfigError
from methods.base import ResidualDetector
from methods.ekf.kernel import STATUS_NAMES, pack_plant
from methods.observer.design import design_gain
from methods.observer.kernel import observer_batch_kernel
from methods.observer.stream import observer_step, pack_state

__all__ = ["ObserverDetector"]


class ObserverDetector(ResidualDetector):
    """Constant-gain nonlinear observer residuals (module doc) + a shared decision rule.

    Parameters (stored unchanged; SI)
    ----------
    q_diag : 6 floats   design process noise per step, states [xsp, p1, p2, x, v, xsp']
    r_diag : 3 floats   design measurement noise, [x, p1, p2] (m^2, Pa^2, Pa^2)
    x0 : 6 floats       initial state; null entries for x, p1, p2 take the first measurement
    x_op_m, u_op_v, v_smooth_mps : the design's operating point, as `methods.linear_kf.model`
    v0_mps : float      stick window of Eq. 8 in the model (m/s)
    end_stops : bool    project predictions onto the stroke (as the EKF's end_stops)
    decision : rule     a `methods.decision` rule (the `decision=` config group)
    name : str          the name in tables
    """

    supervised = False
    stream_step = staticmethod(observer_step)
    predicts_missing = True  # a NaN measurement: no correction, the prior predicted through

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

    def x0_array(self) -> np.ndarray:
        """x0 (6,) float64, SI, NaN for a null entry (x, p1, p2: the first measurement; any
        other: 0)."""
        x0 = np.array([np.nan if v is None else float(v) for v in self.x0])
        if x0.shape != (6,):
            raise ConfigError("method.x0", list(self.x0), "must have 6 entries")
        return x0

    def initial_states(self, data: Measurements) -> np.ndarray:
        """x_0^- (k, 6) of each trial: `x0_array` with x, p1, p2 from the first sample, other
        NaN entries 0."""
        out = np.tile(self.x0_array(), (data.n_trials, 1))
        if data.n_samples > 0:
            for col, z in ((3, data.x_m), (1, data.p1_pa), (2, data.p2_pa)):
                bad = np.isnan(out[:, col])
                out[bad, col] = np.asarray(z, dtype=np.float64)[bad, 0]
        out[np.isnan(out)] = 0.0
        return out

    def stream_state(self, dt_s: float, needs: tuple = ()) -> np.ndarray:
        """The state of `stream_step` for this fitted observer at period dt_s (s) (it gives no
        context beyond dp_sign, so ``needs`` changes nothing)."""
        return pack_state(self.plant_, self.design(dt_s)["K"], self.v0_mps, self.end_stops,
                          self.x0_array(), dt_s)

    def residuals(self, data: Measurements):
        if not (isinstance(self.v0_mps, (int, float)) and math.isfinite(self.v0_mps) and self.v0_mps >= 0):
            raise ConfigError("method.v0_mps", self.v0_mps, "must be >= 0")
        gain = self.design(data.dt_s)["K"]
        k, n = data.n_trials, data.n_samples
        arr = [np.ascontiguousarray(a, dtype=np.float64) for a in (data.u_v, data.x_m, data.p1_pa, data.p2_pa)]
        res = np.empty((k, n, 2))
        est = np.empty((k, n, 2))
        status = np.empty(k, dtype=np.int8)
        observer_batch_kernel(pack_plant(self.plant_), *arr, float(data.dt_s), gain,
                              self.initial_states(data), float(self.v0_mps), bool(self.end_stops),
                              res, est, status)
        estimates = {"p1_hat_pa": est[:, :, 0].astype(np.float32),
                     "p2_hat_pa": est[:, :, 1].astype(np.float32)}
        return res, estimates, np.array(STATUS_NAMES, dtype=object)[status]
