"""A linear Kalman filter on the actuator linearised about one operating point (python-control).

The model is `methods.linear_kf.model` (its module doc: the linearisation, the force state fd,
the scaled units); the kernels are `methods.linear_kf.kernel`, the streaming form
`methods.linear_kf.stream`.

The filter
----------
A standard linear Kalman filter on the deviations from c, a-priori form per sample k
(P_0^- = P0, s_0^- = [0, 0, z_p1[0], z_p2[0], z_x[0], 0, 0] - c, i.e. the first measurements):
    e_k = z_k - H s_k^-;  S_k = H P_k^- H^T + R;  K_k = P_k^- H^T S_k^-1
    s_k^+ = s_k^- + K_k e_k;  P_k^+ = (I - K_k H) P_k^- (I - K_k H)^T + K_k R K_k^T  (Joseph)
    s_{k+1}^- = A_d s_k^+ + B_d u_k;  P_{k+1}^- = A_d P_k^+ A_d^T + Q
The covariances and gains do not depend on the data, so they are computed once per trial length
(`gain_sequence`, serial numba, in the scaled units) and shared by the batch; `lkf_batch` is a
numba kernel parallel over trials. Residuals: the a-priori innovations of p1 and p2 (Pa), no
leak model (a leak shows as a persistent innovation). `innovation_covariance` gives S_k (SI),
and a rule that needs the context ``nis`` (`methods.decision.Chi2`) gets e_k^T S_k^-1 e_k of the
full innovation [x, p1, p2], as from the EKF. Nothing is learned from data: `fit` only calibrates the decision rule.
"""
from __future__ import annotations

import numpy as np

from datasets.batch import Measurements
from methods.base import ResidualDetector
from methods.linear_kf.kernel import gain_sequence, lkf_batch
from methods.linear_kf.model import MEAS_SCALE, N_X, SCALE, linear_model, scaled_noise
from methods.linear_kf.stream import lkf_step, pack_state

__all__ = ["LinearKFDetector"]


class LinearKFDetector(ResidualDetector):
    """Linear Kalman filter residuals (model of the module doc) + a shared decision rule.

    Parameters (stored unchanged; SI variances; state order [xsp, xsp', p1, p2, x, v, fd])
    ----------
    q_diag : 7 floats   process noise per step (m^2, m^2/s^2, Pa^2, Pa^2, m^2, m^2/s^2, N^2)
    r_diag : 3 floats   measurement noise, [x, p1, p2] (m^2, Pa^2, Pa^2)
    p0_diag : 7 floats  initial covariance
    x_op_m : float      ram position of the operating point (m)
    u_op_v : float      input whose spool opening k_sp*u_op sets Kc (V)
    v_smooth_mps : float  velocity of the tanh smoothing of the friction sign (m/s)
    decision : rule     a `methods.decision` rule (the `decision=` config group)
    name : str          the name in tables
    """

    supervised = False
    context_provided = ("dp_sign", "nis")
    stream_step = staticmethod(lkf_step)
    predicts_missing = True  # a NaN measurement: no correction, the prior predicted through

    def __init__(self, q_diag, r_diag, p0_diag, x_op_m, u_op_v, v_smooth_mps, decision=None,
                 name="linear_kf"):
        self.q_diag = q_diag
        self.r_diag = r_diag
        self.p0_diag = p0_diag
        self.x_op_m = x_op_m
        self.u_op_v = u_op_v
        self.v_smooth_mps = v_smooth_mps
        self.decision = decision
        self.name = name

    # the model and the gains are functions of the plant, the parameters and (n, dt): derived,
    # not learned, so `state()` holds nothing of them and they are rebuilt on demand
    def model(self, dt_s: float) -> dict:
        """`methods.linear_kf.model.linear_model` of the fitted plant at period dt_s (s), with
        the scaled noise Q, R, P0 (cached per dt_s and plant)."""
        key = (float(dt_s), self.plant_)
        cached = getattr(self, "_model_cache", None)
        if cached is None or cached[0] != key:
            model = linear_model(self.plant_, dt_s, float(self.x_op_m), float(self.u_op_v),
                                 float(self.v_smooth_mps))
            Q, R, P0 = scaled_noise(self.q_diag, self.r_diag, self.p0_diag)
            model.update(Q=Q, R=R, P0=P0)
            self._model_cache = (key, model)
            self._gain_cache = None
        return self._model_cache[1]

    def gains(self, n: int, dt_s: float):
        """(K (n, 7, 3), S (n, 3, 3)): the gains and innovation covariances of the first n
        samples at period dt_s (s), scaled units, the same for every trial (cached)."""
        model = self.model(dt_s)
        cached = getattr(self, "_gain_cache", None)
        if cached is None or cached[0] < n:
            K, S = gain_sequence(model["Ad"], model["H"], model["Q"], model["R"], model["P0"], n)
            self._gain_cache = (n, K, S)
        _, K, S = self._gain_cache
        return K[:n], S[:n]

    def innovation_covariance(self, n_samples: int, dt_s: float) -> np.ndarray:
        """S_k (n, 3, 3) in SI ([x, p1, p2]: m^2, Pa^2), the same for every trial."""
        _, S = self.gains(n_samples, dt_s)
        return S * np.outer(MEAS_SCALE, MEAS_SCALE)

    def stream_state(self, dt_s: float, needs: tuple = ()) -> np.ndarray:
        """The state of `stream_step` for this fitted filter at period dt_s (s); the NIS is
        computed per sample only if ``needs`` holds 'nis'."""
        return pack_state(self.model(dt_s), "nis" in needs)

    def residuals(self, data: Measurements):
        return self.residuals_with_context(data)[:3]

    def residuals_with_context(self, data: Measurements, needs=()):
        """(residual (k, n, 2) Pa, estimates, status, context): context['nis'] (k, n) float32,
        the normalised innovation squared e_k^T S_k^-1 e_k of the full innovation [x, p1, p2]
        with the filter's own S_k, if ``needs`` holds 'nis' (as the EKF's)."""
        model = self.model(data.dt_s)
        k, n = data.n_trials, data.n_samples
        K, _ = self.gains(n, data.dt_s)
        c = model["centre"]
        zx = (np.asarray(data.x_m, dtype=np.float64) - c[4]) / SCALE[4]
        zp1 = (np.asarray(data.p1_pa, dtype=np.float64) - c[2]) / SCALE[2]
        zp2 = (np.asarray(data.p2_pa, dtype=np.float64) - c[3]) / SCALE[3]
        u = np.ascontiguousarray(data.u_v, dtype=np.float64)
        s0 = np.zeros((k, N_X))
        if n > 0:
            s0[:, 4], s0[:, 2], s0[:, 3] = zx[:, 0], zp1[:, 0], zp2[:, 0]
        res = np.empty((k, n, 3))
        est = np.empty((k, n, 2))
        lkf_batch(model["Ad"], model["Bd"], np.ascontiguousarray(K), zx, zp1, zp2, u, s0, res, est)
        residual = res[:, :, 1:3] * SCALE[2]
        finite = np.isfinite(residual).all(axis=(1, 2))
        if not finite.all():
            # a trial stays ok if its non-finite residuals are all at skipped samples
            # (`methods.bad_samples`); the per-sample test is needed on those trials only
            rows = np.flatnonzero(~finite)
            skipped = np.isnan(zx[rows]) | np.isnan(zp1[rows]) | np.isnan(zp2[rows])
            sample_ok = np.isfinite(residual[rows, :, 0]) & np.isfinite(residual[rows, :, 1])
            finite[rows] = (sample_ok | skipped).all(axis=1)
        status = np.where(finite, "ok", "diverged").astype(object)
        estimates = {"p1_hat_pa": (est[:, :, 0] * SCALE[2] + c[2]).astype(np.float32),
                     "p2_hat_pa": (est[:, :, 1] * SCALE[3] + c[3]).astype(np.float32)}
        context = {}
        if "nis" in needs:
            _, S = self.gains(n, data.dt_s)
            Sinv = np.linalg.inv(S)  # scaled units, like res
            context["nis"] = np.einsum("knc,ncd,knd->kn", res, Sinv, res).astype(np.float32)
        return residual, estimates, status, context
