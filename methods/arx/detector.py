"""ARX models of the two chamber pressures, identified by least squares on healthy trials.

The model (one per chamber i = 1, 2; signals in MPa, V and mm for conditioning)
---------
    p_i(t) = sum_{a=1..na} alpha_a p_i(t-a) + sum_{b=1..nb} beta_b u(t-b)
             + sum_{c=0..nb} gamma_c x(t-c) + delta + e_i(t)

p_i the measured chamber pressure, u the valve input, x the measured ram position. Why these
regressors: over one sample the chamber's pressure changes by beta/V_i dt (q_i - A v), i.e. by
the valve flow, which follows u through the servovalve's second-order lag (input lags u(t-b)),
minus the piston's displacement flow, which the position lags x(t), ..., x(t-nb) carry as
differences (velocity proxies x(t) - x(t-1), ...; x(t) itself is measured at t, so it may
explain p_i(t)) and whose level gives the linearised volume effect. The own-pressure lags hold
the chamber's capacitance and the valve's pressure sensitivity (Kc). The other chamber's
pressure is deliberately not a regressor: a leak in chamber j would then leak into e_i and
blur the isolation. The model holds no leak: a leak flow is an unexplained pressure change,
i.e. a shift of the one-step prediction error.

Identification (`fit`, healthy calibration trials only)
--------------
- At most `max_fit_trials` calibration trials are used (evenly spaced over the calibration set,
  so a 500-trial calibration costs what 64 do); the first `1 - validation_fraction` of them fit,
  the rest validate.
- Every grid model is nested in the largest one (na_max own lags, nb_max input lags, nb_max + 1
  position lags, constant), and every trial contributes rows from t = max(na_max, nb_max) on.
  The stacked regression [X y] of the fitting trials is reduced by a blocked QR (TSQR, a few
  trials per block, so memory stays at about 20 MB) to its triangular factor R_fit; likewise
  R_val for the validation trials. Because Q is orthonormal, the least-squares fit of any
  column subset C is the small problem min ||R_fit[:, C] theta - R_fit[:, y]|| and its
  validation sum of squares is ||R_val[:, C] theta - R_val[:, y]||^2: the whole grid is scored
  exactly without building a second regression matrix.
- Orders: for each chamber, the grid model with the smallest validation one-step RMSE
  (`validation_rmse_pa_`), except that a model with fewer parameters (na + 2 nb + 2) whose RMSE
  is within `rmse_tolerance` (relative) of the best is preferred (`choose_orders`): extra lags
  whose true coefficients are zero lower the validation RMSE by chance about half the time.
  The chosen model is then refitted on fitting + validation trials. The RMSE is dominated by
  the sensor noise (at least 2e4 Pa), so the orders differ by a few percent on the benchmark's
  data, where the largest orders win (see conf/method/arx.yaml).

Residual: the one-step-ahead prediction error e_i(t) = p_i(t) - p_hat_i(t) (Pa); 0 for the
first max(na, nb) samples of a trial, which have no complete regressor. Prediction is a numba
kernel parallel over trials, one `arx_one_step` per sample (the stream's step too):
`methods.arx.kernel`; identification: `methods.arx.identify`; stream: `methods.arx.stream`.

What it does not do (default scenario, 10 trials per case): it detects as the EKF does and the
internal leak far better (its one-step error shifts by the whole leak flow, beta/V dt q_leak,
while a filter absorbs part of it in its state), but it does not isolate external leaks: an
external_1 leak raises e_2 to 0.6x of e_1, under the ratio rule's 1/3. The black-box model
explains each chamber's pressure through the input and the ram's motion together (the
encoder's 0.03 mm step makes x(t) - x(t-1) a noisy velocity, so least squares leans on u),
and a leak that changes the motion for a given input disturbs both chambers' predictions.
More position lags trade the other way: 2 lags isolate (4.5e3 / 1.3e3 Pa) at a third of the
sensitivity; 16 lags detect a little better (margin 14 against 11) and isolate no better.
"""
from __future__ import annotations

import math

import numpy as np
from threadpoolctl import threadpool_limits

from datasets.batch import Measurements
from datasets.errors import ConfigError
from methods.arx.identify import (MPA, QR_BLOCK_TRIALS, check_orders, choose_orders, design,
                                  signals, solve_subset, sse_subset, subset, tsqr)
from methods.arx.kernel import predict
from methods.arx.stream import arx_step, pack_state
from methods.base import ResidualDetector

__all__ = ["ARXDetector"]


class ARXDetector(ResidualDetector):
    """ARX one-step prediction errors of p1 and p2 (model and identification: module doc).

    Parameters (stored unchanged)
    ----------
    na_grid : list of int      candidate numbers of own-pressure lags
    nb_grid : list of int      candidate numbers of input lags (position lags 0..nb)
    validation_fraction : float  share of the fitting trials held out to choose the orders
    max_fit_trials : int       at most this many calibration trials identify the models
    rmse_tolerance : float     relative validation-RMSE margin within which fewer lags win
    decision : rule            a `methods.decision` rule (the `decision=` config group)
    name : str                 the name in tables

    Learned (`fit`): orders_ (2, 2) [[na1, nb1], [na2, nb2]], theta_p1_, theta_p2_ (columns of
    `column_names`), validation_rmse_pa_ (2, len(na_grid), len(nb_grid)), n_fit_trials_.
    """

    supervised = False
    stream_step = staticmethod(arx_step)
    predicts_missing = True  # a NaN measurement: the position held, its own pressure prediction

    def __init__(self, na_grid, nb_grid, validation_fraction, max_fit_trials, rmse_tolerance,
                 decision=None, name="arx"):
        self.na_grid = na_grid
        self.nb_grid = nb_grid
        self.validation_fraction = validation_fraction
        self.max_fit_trials = max_fit_trials
        self.rmse_tolerance = rmse_tolerance
        self.decision = decision
        self.name = name
        self._validate()  # a bad order grid is a config error before any calibration work

    def _validate(self):
        na = check_orders(self.na_grid, "method.na_grid")
        nb = check_orders(self.nb_grid, "method.nb_grid")
        vf = self.validation_fraction
        if isinstance(vf, bool) or not isinstance(vf, (int, float)) or not (0 < vf < 1):
            raise ConfigError("method.validation_fraction", vf, "must be in (0, 1)")
        mf = self.max_fit_trials
        if isinstance(mf, bool) or not isinstance(mf, (int, np.integer)) or mf < 2:
            raise ConfigError("method.max_fit_trials", mf, "must be an integer >= 2")
        tol = self.rmse_tolerance
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (0 <= tol < 1):
            raise ConfigError("method.rmse_tolerance", tol, "must be in [0, 1)")
        return na, nb

    def _fit_generator(self, calibration: Measurements) -> None:
        # One BLAS thread: a threaded QR or least squares sums in an order that depends on the
        # thread count, which changes the fitted coefficients in their last bits; the fit must
        # be the same whatever the launcher (joblib, serial) or the machine's cores.
        with threadpool_limits(limits=1, user_api="blas"):
            self._fit_generator_serial(calibration)

    def _fit_generator_serial(self, calibration: Measurements) -> None:
        na_grid, nb_grid = self._validate()
        na_max, nb_max = max(na_grid), max(nb_grid)
        start = max(na_max, nb_max)
        k = calibration.n_trials
        if k < 2:
            raise ConfigError("calibration_trials", k, "arx needs >= 2 (fitting and validation trials)")
        if calibration.n_samples <= start + 1:
            raise ValueError("calibration trials are too short for the largest ARX order")
        m = min(k, int(self.max_fit_trials))
        use = np.unique(np.round(np.linspace(0, k - 1, m)).astype(int))
        n_val = min(len(use) - 1, max(1, int(math.ceil(self.validation_fraction * len(use)))))
        fit_idx, val_idx = use[:len(use) - n_val], use[len(use) - n_val:]

        def factor(idx, chamber):
            def blocks():
                for i in range(0, len(idx), QR_BLOCK_TRIALS):
                    u, x, ps = signals(calibration.select(idx[i:i + QR_BLOCK_TRIALS]))
                    yield design(ps[chamber], u, x, na_max, nb_max, start)
            return tsqr(blocks())

        rows_val = len(val_idx) * (calibration.n_samples - start)
        orders = np.zeros((2, 2), dtype=np.int64)
        rmse = np.full((2, len(na_grid), len(nb_grid)), np.nan)
        thetas = []
        for ch in range(2):
            R_fit, R_val = factor(fit_idx, ch), factor(val_idx, ch)
            for ia, na in enumerate(na_grid):
                for ib, nb in enumerate(nb_grid):
                    cols = subset(na, nb, na_max, nb_max)
                    theta = solve_subset(R_fit, cols)
                    rmse[ch, ia, ib] = math.sqrt(sse_subset(R_val, cols, theta) / rows_val) * MPA
            na, nb = choose_orders(rmse[ch], na_grid, nb_grid, float(self.rmse_tolerance))
            R_all = tsqr([R_fit, R_val])
            thetas.append(solve_subset(R_all, subset(na, nb, na_max, nb_max)))
            orders[ch] = (na, nb)
        self.orders_ = orders
        self.theta_p1_, self.theta_p2_ = thetas
        self.validation_rmse_pa_ = rmse
        self.n_fit_trials_ = int(len(use))

    def _generator_state(self) -> dict:
        return {"orders": self.orders_, "theta_p1": self.theta_p1_, "theta_p2": self.theta_p2_,
                "validation_rmse_pa": self.validation_rmse_pa_, "n_fit_trials": self.n_fit_trials_}

    def _set_generator_state(self, state: dict) -> None:
        self.orders_ = np.asarray(state["orders"]).astype(np.int64)
        self.theta_p1_ = np.asarray(state["theta_p1"], dtype=np.float64)
        self.theta_p2_ = np.asarray(state["theta_p2"], dtype=np.float64)
        self.validation_rmse_pa_ = np.asarray(state["validation_rmse_pa"], dtype=np.float64)
        self.n_fit_trials_ = int(state["n_fit_trials"])

    def stream_state(self, dt_s: float, needs: tuple = ()) -> np.ndarray:
        """The state of `stream_step` for the fitted models (the period dt_s and the rule's
        ``needs`` change nothing: the models are per sample and give no context)."""
        return pack_state(self.orders_, self.theta_p1_, self.theta_p2_)

    def residuals(self, data: Measurements):
        """(residual (k, n, 2) Pa, estimates, status). A skipped sample (NaN measurements,
        `methods.bad_samples`) leaves no residual (NaN) at itself and at the max(na, nb)
        samples whose regressors hold it; the trial's status is that of the other samples."""
        u, x, ps = signals(data)
        k, n = data.n_trials, data.n_samples
        residual = np.zeros((k, n, 2))
        estimates = {}
        for ch, theta in enumerate((self.theta_p1_, self.theta_p2_)):
            na, nb = (int(v) for v in self.orders_[ch])
            pred = predict(ps[ch], u, x, theta, na, nb)
            L = min(max(na, nb), n)
            residual[:, L:, ch] = (ps[ch][:, L:] - pred[:, L:]) * MPA
            hat = pred * MPA
            hat[:, :L] = ps[ch][:, :L] * MPA
            estimates[f"p{ch + 1}_hat_pa"] = hat.astype(np.float32)
        finite = np.isfinite(residual).all(axis=(1, 2))
        # a NaN anywhere in a trial makes its sum NaN: the per-sample masks (twice the cost of
        # the sums) only on the trials whose sum is not finite
        maybe = np.flatnonzero(~np.isfinite(ps[0].sum(axis=1) + ps[1].sum(axis=1)
                                            + x.sum(axis=1)))
        skipped = np.zeros((k, n), dtype=bool)
        skipped[maybe] = np.isnan(ps[0][maybe]) | np.isnan(ps[1][maybe]) | np.isnan(x[maybe])
        if maybe.size and skipped.any():
            # a trial stays ok if its non-finite residuals all lie where a skipped sample
            # reaches; only a trial with a non-finite residual needs the per-sample test
            rows = np.flatnonzero(~finite)
            sample_ok = np.isfinite(residual[rows, :, 0]) & np.isfinite(residual[rows, :, 1])
            residual[skipped] = np.nan
            reach = int(self.orders_.max())
            affected = skipped[rows]
            for d in range(1, min(reach, n - 1) + 1):
                affected[:, d:] |= skipped[rows, :-d]
            finite[rows] = (sample_ok | affected).all(axis=1)
        status = np.where(finite, "ok", "error").astype(object)
        return residual, estimates, status
