"""Speed of the batch EKF kernel against filterpy's ExtendedKalmanFilter (the reference
implementation, whose residuals the kernel matches; it is some 60-75x slower per step).

`measure()` returns microseconds per step per trial; `python -m benchmark.perf.ekf` prints them.
The data are the filter's own model run open loop (`methods.ekf.kernel.simulate_euler`) plus
sensor noise, so the figures do not depend on the benchmark's simulator.
"""
from __future__ import annotations

import time
import warnings

import numpy as np

from benchmark.perf.timing import best_of

__all__ = ["DT_S", "ekf_data", "measure"]

DT_S = 1e-3


def ekf_data(plant, prm, n_trials, n_steps, seed=0):
    """(u_v, x_m, p1_pa, p2_pa) measurements, each (n_trials, n_steps): the filter's own model
    driven by the 3 V / 0.5 Hz sine from slightly different start positions, plus the sensors'
    noise (1e-5 m, 2e4 Pa), at DT_S."""
    from methods.ekf import kernel as ek

    t = np.arange(n_steps) * DT_S
    u = np.tile(3.0 * np.sin(np.pi * t), (n_trials, 1))
    rng = np.random.default_rng(seed)
    xi = np.tile([0.0, plant.ps_pa / 2, plant.ps_pa / 2, 0.21, 0.0, 0.0], (n_trials, 1))
    xi[:, 3] += rng.uniform(-0.01, 0.01, n_trials)  # trials differ, as in a real batch
    truth = ek.simulate_euler(u, xi, prm, DT_S, 10, 1e-3)
    zx = truth[:, :, 3] + 1e-5 * rng.standard_normal((n_trials, n_steps))
    zp1 = truth[:, :, 1] + 2e4 * rng.standard_normal((n_trials, n_steps))
    zp2 = truth[:, :, 2] + 2e4 * rng.standard_normal((n_trials, n_steps))
    return u, zx, zp1, zp2


def _filterpy_seconds(plant, prm, u, zx, zp1, zp2):
    from filterpy.kalman import ExtendedKalmanFilter

    from methods.ekf import kernel as ek

    class EKF(ExtendedKalmanFilter):
        def predict_x(self, uu=0):
            self.x = ek.f_model(self.x, uu, prm, DT_S, 1e-3)

    f = EKF(dim_x=6, dim_z=3)
    x0 = ek.working_x0(plant)
    x0[3] = zx[0]
    f.x = x0
    f.P = np.diag(ek.WORKING_P0)
    f.Q = np.diag(ek.TUNING_B_Q)
    f.R = np.diag(ek.WORKING_R)
    H = np.zeros((3, 6))
    H[0, 3] = H[1, 1] = H[2, 2] = 1.0
    hj = lambda s: H  # noqa: E731
    hx = lambda s: H @ s  # noqa: E731
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy's rcond warning on the SI innovation covariance
        t0 = time.perf_counter()
        for j in range(u.shape[0]):
            f.update(np.array([zx[j], zp1[j], zp2[j]]), HJacobian=hj, Hx=hx)
            f.F = ek.jacobian(f.x, u[j], prm, DT_S, 1e-3, 1e4)
            f.predict(u[j])
        return time.perf_counter() - t0


def measure(n_trials: int = 64, n_steps: int = 40000, n_filterpy_steps: int = 2000,
            repeats: int = 3) -> dict:
    """Time `ekf_batch` (after a warm-up compile) on a batch and on one trial, and filterpy.

    Returns a dict: us_per_step_per_trial_batch (n_trials trials of n_steps, best of `repeats`),
    us_per_step_single (one trial), us_per_step_filterpy (n_filterpy_steps steps),
    ratio_filterpy_to_batch, n_threads, n_trials, n_steps.
    """
    import numba

    from datasets.plant import load_plant
    from methods.ekf import kernel as ek

    plant = load_plant("paper_stable")
    prm = ek.pack_plant(plant)
    u, zx, zp1, zp2 = ekf_data(plant, prm, n_trials, n_steps)
    tuning = (DT_S, ek.TUNING_B_Q, ek.WORKING_R, ek.WORKING_P0, ek.working_x0(plant))

    def run(sl):
        return ek.ekf_batch(plant, u[sl], zx[sl], zp1[sl], zp2[sl], *tuning)

    run(slice(0, 2))  # compile (or load the cache) outside the timing
    t_batch = best_of(lambda: run(slice(0, n_trials)), repeats)
    t_single = best_of(lambda: run(slice(0, 1)), repeats)
    m = min(n_filterpy_steps, n_steps)
    t_fp = _filterpy_seconds(plant, prm, u[0, :m], zx[0, :m], zp1[0, :m], zp2[0, :m])

    batch = t_batch / (n_trials * n_steps) * 1e6
    single = t_single / n_steps * 1e6
    fp = t_fp / m * 1e6
    return {
        "us_per_step_per_trial_batch": batch,
        "us_per_step_single": single,
        "us_per_step_filterpy": fp,
        "ratio_filterpy_to_batch": fp / batch,
        "n_threads": numba.get_num_threads(),
        "n_trials": n_trials,
        "n_steps": n_steps,
    }


if __name__ == "__main__":
    for key, value in measure().items():
        print(f"{key}: {value:.3g}" if isinstance(value, float) else f"{key}: {value}")
