"""The paper's detector: the corrected EKF of An & Sepehri (2005) as a residual generator.

Residuals are the a-priori pressure innovations e_k = z_k - H x_k^- (Pa) of chambers 1 and 2;
the decision rule (`decision=`, default the paper's moving average of |e|) turns them into
alarms and an isolated kind. The filter holds no leak model: a leak shows only as a persistent
innovation. The numba kernel is `methods.ekf.kernel`, the streaming form `methods.ekf.stream`. Besides ``dp_sign`` (every residual
method's), the filter gives its rules the context ``nis`` (the normalised innovation squared
with its own innovation covariance, for `methods.decision.Chi2`), computed only when the rule
needs it.
"""
from __future__ import annotations

import math

import numpy as np

from datasets.batch import Measurements
from datasets.errors import ConfigError
from methods.base import ResidualDetector
from methods.checks import check_number
from methods.ekf.kernel import STATUS_NAMES, ekf_batch, variances
from methods.ekf.stream import ekf_step, pack_state

__all__ = ["EKFDetector", "check_filter_keywords"]


def check_filter_keywords(q_diag, r_diag, p0_diag, x0, v0_mps, dp_floor_pa, end_stops) -> None:
    """ConfigError naming the keyword for an invalid keyword of the six-state filter (`EKFDetector`,
    and `methods.ekf_aug` for the plant's states): variances of the right sizes, x0 as
    `_check_x0`, v0_mps > 0, dp_floor_pa >= 0, end_stops true or false."""
    for key, values, size in (("q_diag", q_diag, 6), ("r_diag", r_diag, 3), ("p0_diag", p0_diag, 6)):
        variances(key, values, size)
    _check_x0(x0)
    check_number("v0_mps", v0_mps, "must be > 0", lambda v: v > 0)
    check_number("dp_floor_pa", dp_floor_pa, "must be >= 0", lambda v: v >= 0)
    if not isinstance(end_stops, (bool, np.bool_)):
        raise ConfigError("end_stops", end_stops, "must be true or false")


def _check_x0(x0) -> None:
    """ConfigError unless x0 is 6 numbers or nulls (a null takes the first measurement)."""
    if isinstance(x0, (str, bytes)) or not hasattr(x0, "__len__") or len(x0) != 6:
        raise ConfigError("x0", x0, "must be 6 values [xsp, xsp', p1, p2, x, v] (null: the first "
                                    "measurement)")
    for v in x0:
        if v is None or (isinstance(v, (float, np.floating)) and math.isnan(v)):
            continue  # null (NaN in the Python API): the first measurement
        check_number("x0", v, "must hold finite numbers or nulls", lambda _: True)


class EKFDetector(ResidualDetector):
    """Extended Kalman filter residuals + a shared decision rule.

    Parameters (stored unchanged; SI variances)
    ----------
    q_diag : 6 floats   process noise per step, states [xsp, p1, p2, x, v, xsp'] (m^2, Pa^2, ...)
    r_diag : 3 floats   measurement noise, [x, p1, p2] (m^2, Pa^2, Pa^2)
    p0_diag : 6 floats  initial covariance
    x0 : 6 floats       initial state; null entries (NaN) for x, p1, p2 take the first measurement
    v0_mps : float      stick window of Eq. 8 (m/s)
    dp_floor_pa : float floor of the signed-sqrt derivative in the Jacobian (Pa)
    end_stops : bool    project predictions onto the stroke (the truth has inelastic stops)
    decision : rule     a `methods.decision` rule (the `decision=` config group)
    name : str          the name in tables
    """

    supervised = False
    context_provided = ("dp_sign", "nis")
    stream_step = staticmethod(ekf_step)
    predicts_missing = True  # a NaN measurement: no update, the prior predicted through

    def __init__(self, q_diag, r_diag, p0_diag, x0, v0_mps=1e-3, dp_floor_pa=1e4,
                 end_stops=False, decision=None, name="ekf"):
        # a bad tuning is a config error before any simulation
        check_filter_keywords(q_diag, r_diag, p0_diag, x0, v0_mps, dp_floor_pa, end_stops)
        self.q_diag = q_diag
        self.r_diag = r_diag
        self.p0_diag = p0_diag
        self.x0 = x0
        self.v0_mps = v0_mps
        self.dp_floor_pa = dp_floor_pa
        self.end_stops = end_stops
        self.decision = decision
        self.name = name

    def x0_array(self) -> np.ndarray:
        """x0 (6,) float64, SI, NaN for a null entry (filled by the first measurement)."""
        return np.array([np.nan if v is None else float(v) for v in self.x0])

    def stream_state(self, dt_s: float, needs: tuple = ()) -> np.ndarray:
        """The state of `stream_step` for this fitted filter at period dt_s (s); the NIS is
        computed per sample only if ``needs`` holds 'nis'."""
        return pack_state(self.plant_, self.q_diag, self.r_diag, self.p0_diag, self.x0_array(),
                          self.v0_mps, self.dp_floor_pa, self.end_stops, dt_s, "nis" in needs)

    def residuals(self, data: Measurements):
        return self.residuals_with_context(data)[:3]

    def residuals_with_context(self, data: Measurements, needs=()):
        """(residual (k, n, 2) Pa, estimates, status, context): context['nis'] (k, n) float32
        if ``needs`` holds 'nis'."""
        want_nis = "nis" in needs
        out = ekf_batch(self.plant_, data.u_v, data.x_m, data.p1_pa, data.p2_pa,
                        data.dt_s, self.q_diag, self.r_diag, self.p0_diag,
                        self.x0_array(), v0_mps=self.v0_mps,
                        dp_floor_pa=self.dp_floor_pa, end_stops=self.end_stops,
                        return_nis=want_nis)
        res, est, status = out[:3]
        estimates = {"p1_hat_pa": est[:, :, 0].astype(np.float32),
                     "p2_hat_pa": est[:, :, 1].astype(np.float32)}
        context = {"nis": out[3].astype(np.float32)} if want_nis else {}
        return (res[:, :, 1:3], estimates, np.array(STATUS_NAMES, dtype=object)[status],
                context)
