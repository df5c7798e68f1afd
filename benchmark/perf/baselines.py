"""Speed of the baseline residual generators (linear_kf, arx, observer) beside the EKF's.

`measure()` returns microseconds per sample per trial on one batch of `n_trials` healthy trials
of the default scenario (`n_steps` samples each; 64 x 40000 by default), each method built from
its `conf/method/<name>.yaml` exactly as the benchmark builds it:

- `<m>_us_per_sample_per_trial`: the residual generator (`residuals(data)`, what a sweep runs
  once per trial), best of `repeats` after a warm-up call (numba compilation or cache load and,
  for linear_kf, the gain sequence are outside the timing); target <= 5 us;
- `<m>_run_us_per_sample_per_trial`: the whole `run()` (generator + the shared moving-average
  decision layer), one timed call after the warm-up, on a second batch of as many healthy
  trials (role 5) that the fit never saw: on the fit's own batch the per-process residual memo
  would serve the fit's residuals and time only the rule;
- `arx_fit_s`: the ARX identification (`max_fit_trials` trials, order grid) on the batch;
- `filterpy_kf_us_per_step`: filterpy's `KalmanFilter` on linear_kf's model, one trial of
  `n_filterpy_steps` steps, and `ratio_filterpy_to_linear_kf`.
The batch is also the calibration set of the timing-only fits. `python -m benchmark.perf` prints
these; tests never time code.
"""
from __future__ import annotations

import time

import numpy as np

from benchmark.perf.timing import best_of

__all__ = ["METHODS", "measure"]

METHODS = ("linear_kf", "arx", "observer", "ekf")


def _filterpy_seconds(det, data, n_steps):
    from filterpy.kalman import KalmanFilter

    from methods.linear_kf import model as lk

    model = det.model(data.dt_s)
    c = model["centre"]
    kf = KalmanFilter(dim_x=lk.N_X, dim_z=3, dim_u=1)
    kf.F, kf.B, kf.H = model["Ad"], model["Bd"], model["H"]
    kf.Q, kf.R, kf.P = model["Q"], model["R"], model["P0"].copy()
    z = np.stack([(data.x_m[0, :n_steps] - c[4]) / lk.SCALE[4],
                  (data.p1_pa[0, :n_steps] - c[2]) / lk.SCALE[2],
                  (data.p2_pa[0, :n_steps] - c[3]) / lk.SCALE[3]], axis=1)
    x = np.zeros(lk.N_X)
    x[[4, 2, 3]] = z[0]
    kf.x = x
    u = data.u_v[0, :n_steps]
    t0 = time.perf_counter()
    for j in range(n_steps):
        kf.update(z[j])
        kf.predict(u=np.array([u[j]]))
    return time.perf_counter() - t0


def measure(n_trials: int = 64, n_steps: int = 40000, n_filterpy_steps: int = 2000,
            repeats: int = 3, methods=METHODS) -> dict:
    import numba

    from benchmark.compose import compose_job
    from benchmark.fitted import build_detector
    from datasets.batch import Measurements
    from datasets.simulator import simulate

    job, _ = compose_job(["method=ekf", "progress=false"])
    dt = job.healthy.dt_s
    scenario = job.healthy
    if n_steps != scenario.n_samples:
        import dataclasses

        scenario = dataclasses.replace(scenario, duration_s=n_steps * dt)
    def measurements(role):
        batch = simulate(scenario, job.seed, role, range(n_trials))
        return Measurements(batch.t_s[:n_steps], dt, batch.u_v[:, :n_steps],
                            batch.x_m[:, :n_steps], batch.p1_pa[:, :n_steps],
                            batch.p2_pa[:, :n_steps])

    data = measurements(1)
    fresh = measurements(5)
    k, n = data.n_trials, data.n_samples
    out = {}
    for name in methods:
        mjob, _ = compose_job([f"method={name}", "progress=false"])
        det = build_detector(mjob.method, mjob.decision)
        det.plant_ = mjob.plant
        t0 = time.perf_counter()
        det._fit_generator(data)
        if name == "arx":
            out["arx_fit_s"] = time.perf_counter() - t0
        det.residuals(data.select([0, 1]))  # compile / load the numba cache, build the gains
        det.residuals(data.select([0]))
        t = best_of(lambda: det.residuals(data), repeats)
        out[f"{name}_us_per_sample_per_trial"] = t / (k * n) * 1e6
        det.fit(data, mjob.plant)
        t0 = time.perf_counter()
        det.run(fresh)
        out[f"{name}_run_us_per_sample_per_trial"] = (time.perf_counter() - t0) / (k * n) * 1e6
        if name == "linear_kf":
            m = min(n_filterpy_steps, n)
            fp = _filterpy_seconds(det, data, m) / m * 1e6
            out["filterpy_kf_us_per_step"] = fp
            out["ratio_filterpy_to_linear_kf"] = fp / out["linear_kf_us_per_sample_per_trial"]
    out["target_us_per_sample_per_trial"] = 5.0
    out["n_trials"] = k
    out["n_steps"] = n
    out["n_threads"] = numba.get_num_threads()
    return out


if __name__ == "__main__":
    for key, value in measure().items():
        print(f"{key}: {value:.3g}" if isinstance(value, float) else f"{key}: {value}")
