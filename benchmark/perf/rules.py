"""Cost and false-alarm calibration of the decision rules (`methods.decision`).

`measure()` returns, for each rule (ma, cusum, glr, chi2):

- ``<rule>_us_per_sample_per_trial``: `apply` on 64 trials x 40000 samples (40 s at 1 kHz, the
  default scenario's size), best of `repeats`, after a warm-up that compiles the numba kernels;
  ``<rule>_fit_s``: `fit` on the same batch (the GLR learns its covariances there);
- ``<rule>_fa_observed`` beside ``<rule>_fa_target``: on synthetic healthy residuals of known
  law (AR(1) Gaussian pressure residuals with a periodic sign of p1 - p2 and chi-square(3)
  NIS), the counted alarm runs per fresh trial, against the runs per trial the rule was
  calibrated to, with the 95% normal interval of the observed mean (``<rule>_fa_ci95``) and
  its two-sided p-value against the target (``<rule>_fa_pvalue``). Short trials (3 s at 100 Hz, reference [0.5, 1) s), so
  that thousands of calibration trials cost a second; the target is set high enough (p = 0.05
  per trial) that the empirical quantile is used, i.e. this checks the shared calibration
  machinery, not the extreme-value extrapolation (at 1 false alarm per hour an observed rate on a
  few hundred fresh simulated trials passes a correct calibration only about 95% of the time).

The EKF's NIS output (context ``nis`` for chi2) is timed too: ``ekf_nis_extra_us_per_step``
is the EKF kernel with ``return_nis=True`` minus without, per step per trial; and beside the
EKF (``ekf_us_per_step``, end stops on) the leak-augmented EKF of `methods.ekf_aug`
(``ekf_aug_us_per_step``), on the same 64 x 40000 batch (the data of `benchmark.perf.ekf`), and
each on one trial alone (``*_single``, one thread: less sensitive to a loaded machine).
`python -m benchmark.perf.rules` prints the figures. Tests never time code.
"""
from __future__ import annotations

import time

import numpy as np

from benchmark.perf.ekf import DT_S, ekf_data
from benchmark.perf.timing import best_of

__all__ = ["RULES", "false_alarms", "make_rule", "measure", "synthetic"]

RULES = ("ma", "cusum", "glr", "chi2")


def synthetic(k, n, dt_s, seed, rho=0.5, sigma_pa=1e5, sign_period_s=2.0):
    """(residual (k, n, 2) float32, context) of healthy synthetic trials: AR(1) residuals
    (coefficient rho, stationary std sigma_pa, the two channels correlated -0.5), dp_sign a
    square wave of period sign_period_s with a random phase per trial, NIS ~ chi-square(3)."""
    rng = np.random.default_rng(seed)
    w = rng.standard_normal((k, n, 2))
    w[:, :, 1] = -0.5 * w[:, :, 0] + np.sqrt(0.75) * w[:, :, 1]
    from scipy.signal import lfilter

    e = lfilter([np.sqrt(1 - rho ** 2)], [1.0, -rho], w, axis=1) * sigma_pa
    t = np.arange(n) * dt_s
    phase = rng.uniform(0, sign_period_s, (k, 1))
    sign = np.where(((t[None, :] + phase) % sign_period_s) < sign_period_s / 2, 1, -1)
    nis = rng.chisquare(3, (k, n))
    return e.astype(np.float32), {"dp_sign": sign.astype(np.int8), "nis": nis.astype(np.float32)}


def make_rule(name, **kw):
    from methods import decision as D

    return D.RULES[name](**kw)


def _fit(rule, residual, t_s, context):
    if rule.needs:
        return rule.fit(residual, t_s, context=context)
    return rule.fit(residual, t_s)


def _apply(rule, residual, t_s, context):
    if rule.needs:
        return rule.apply(residual, t_s, context=context)
    return rule.apply(residual, t_s)


def _cost(name, n_trials, n_samples, repeats):
    t_s = np.arange(n_samples) * 1e-3
    residual, context = synthetic(n_trials, n_samples, 1e-3, seed=1)
    rule = make_rule(name)
    small = (residual[:4, :12000], {k: v[:4, :12000] for k, v in context.items()})
    warm = _fit(make_rule(name), small[0], t_s[:12000], small[1])  # compile outside the timing
    _apply(warm, small[0], t_s[:12000], small[1])
    t0 = time.perf_counter()
    _fit(rule, residual, t_s, context)
    fit_s = time.perf_counter() - t0
    t_apply = best_of(lambda: _apply(rule, residual, t_s, context), repeats)
    return t_apply / (n_trials * n_samples) * 1e6, fit_s


SHORT = dict(warmup_s=0.5, reference_s=(0.5, 1.0), hold_s=0.05)
SHORT_RULE = {"ma": dict(window_s=0.2), "cusum": dict(drift=0.2, mean_window_s=0.4),
              "glr": dict(window_s=0.5, grid_s=0.05, mean_window_s=0.4),
              "chi2": dict(window_s=0.2, mean_window_s=0.4)}


def false_alarms(name, n_cal=10000, n_fresh=4000, p=0.05, seed=10):
    """(observed counted runs per trial, target mu, (lo, hi) its 95% normal interval, two-sided
    p-value, method) on short synthetic healthy trials (3 s at 100 Hz): calibrated on n_cal at
    mu = -log(1 - p) counted runs per trial (a probability p of any alarm if runs did not
    cluster), tested on n_fresh.

    The interval is the fresh sample's alone (the mean of the per-trial counts, with their own
    standard deviation, since runs within a trial cluster); the threshold's own sampling error
    adds about as much again over n_cal trials, hence the large n_cal."""
    from scipy import stats

    from benchmark import metrics as M

    dt, n = 0.01, 300
    t_s = np.arange(n) * dt
    monitored_h = (n * dt - SHORT["reference_s"][1]) / 3600.0
    rate = -np.log1p(-p) / monitored_h
    rule = make_rule(name, **SHORT, **SHORT_RULE[name], target_fa_per_h=rate)
    cal = synthetic(n_cal, n, dt, seed, sign_period_s=0.5)
    _fit(rule, cal[0], t_s, cal[1])
    fresh = synthetic(n_fresh, n, dt, seed + 1, sign_period_s=0.5)
    out = _apply(rule, fresh[0], t_s, fresh[1])
    runs = M.counted_runs(out.alarm, t_s, SHORT["hold_s"], SHORT["warmup_s"]).confirmed.sum(1)
    mu = -np.log1p(-p)
    mean, se = float(runs.mean()), float(runs.std(ddof=1)) / np.sqrt(n_fresh)
    pvalue = float(2 * stats.norm.sf(abs(mean - mu) / se)) if se > 0 else float(mean != mu)
    return mean, mu, (mean - 1.96 * se, mean + 1.96 * se), pvalue, rule.calibration_method_


def _filter_costs(n_trials, n_steps, repeats) -> dict:
    """us per step per trial of the EKF (with and without NIS) and of the augmented EKF."""
    from datasets.plant import load_plant
    from methods.ekf_aug import kernel as ak
    from methods.ekf import kernel as ek

    plant = load_plant("paper_stable")
    u, zx, zp1, zp2 = ekf_data(plant, ek.pack_plant(plant), n_trials, n_steps)
    tuning = (DT_S, ek.TUNING_B_Q, ek.WORKING_R, ek.WORKING_P0, ek.working_x0(plant))

    def ekf(sl, nis=False):
        return ek.ekf_batch(plant, u[sl], zx[sl], zp1[sl], zp2[sl], *tuning, end_stops=True,
                            return_nis=nis)

    def aug(sl):
        return ak.ekf_aug_batch(plant, u[sl], zx[sl], zp1[sl], zp2[sl], *tuning,
                                (1e-5,) * 3, (4.0,) * 3, end_stops=True)

    small = slice(0, 2)
    ekf(small, True), ekf(small), aug(small)  # compile (or load the cache) outside the timing
    every, one = slice(0, n_trials), slice(0, 1)
    per = 1e6 / (n_trials * n_steps)
    out = {"ekf_us_per_step": best_of(lambda: ekf(every), repeats) * per}
    out["ekf_nis_extra_us_per_step"] = (best_of(lambda: ekf(every, True), repeats) * per
                                        - out["ekf_us_per_step"])
    out["ekf_aug_us_per_step"] = best_of(lambda: aug(every), repeats) * per
    out["ekf_us_per_step_single"] = best_of(lambda: ekf(one), repeats) * 1e6 / n_steps
    out["ekf_aug_us_per_step_single"] = best_of(lambda: aug(one), repeats) * 1e6 / n_steps
    out["ratio_ekf_aug_to_ekf"] = out["ekf_aug_us_per_step"] / out["ekf_us_per_step"]
    return out


def measure(n_trials: int = 64, n_samples: int = 40000, repeats: int = 3,
            false_alarm_check: bool = True) -> dict:
    """The figures of the module doc, as a flat dict."""
    import numba

    out = {}
    for name in RULES:
        us, fit_s = _cost(name, n_trials, n_samples, repeats)
        out[f"{name}_us_per_sample_per_trial"] = us
        out[f"{name}_fit_s"] = fit_s
    out.update(_filter_costs(n_trials, n_samples, repeats))
    if false_alarm_check:
        for name in RULES:
            obs, p, ci, pval, method = false_alarms(name)
            out[f"{name}_fa_observed"] = obs
            out[f"{name}_fa_target"] = p
            out[f"{name}_fa_ci95"] = f"[{ci[0]:.4f}, {ci[1]:.4f}]"
            out[f"{name}_fa_pvalue"] = pval
            out[f"{name}_fa_calibration"] = method
    out["n_threads"] = numba.get_num_threads()
    out["n_trials"] = n_trials
    out["n_samples"] = n_samples
    return out


if __name__ == "__main__":
    for key, value in measure().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
