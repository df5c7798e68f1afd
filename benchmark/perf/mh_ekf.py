"""Speed of the multiple-hypothesis EKF bank (`methods.mh_ekf`): its batch kernel per hypothesis
per sample per trial, and its stream's `step` per sample.

`measure()` returns the figures; `python -m benchmark.perf --only perf_mh_ekf` prints them. The
batch runs on the EKF section's data (`benchmark.perf.ekf.ekf_data`: the filter's own model run
open loop plus sensor noise), the stream on one such trial through a detector calibrated on a
few of them, so neither figure depends on the benchmark's simulator.
"""
from __future__ import annotations

import time

import numpy as np

from benchmark.perf.ekf import DT_S, ekf_data
from benchmark.perf.timing import best_of

__all__ = ["measure"]


def measure(n_trials: int = 32, n_steps: int = 20000, n_stream: int = 5000,
            repeats: int = 3) -> dict:
    """Time `mh_ekf_batch` on n_trials trials of n_steps (after a warm-up compile) and a stream
    on n_stream samples.

    Returns us_per_hypothesis_per_sample_per_trial_batch (batch time / (8 n_trials n_steps)),
    us_per_sample_per_trial_batch, us_per_stream_step (per `Stream.step` call, Python call
    included), n_threads, n_trials, n_steps.
    """
    import numba

    from datasets.batch import Measurements
    from datasets.plant import load_plant
    from methods.ekf import kernel as ek
    from methods.mh_ekf import MHEKFDetector
    from methods.mh_ekf.model import N_HYP
    from methods.streaming import start

    plant = load_plant("paper_stable")
    u, zx, zp1, zp2 = ekf_data(plant, ek.pack_plant(plant), n_trials, n_steps)
    det = MHEKFDetector(ek.TUNING_B_Q, ek.WORKING_R, ek.WORKING_P0,
                        [0.0, plant.ps_pa / 2, plant.ps_pa / 2, None, 0.0, 0.0])
    t_s = np.arange(n_steps) * DT_S
    data = Measurements(t_s, DT_S, u, zx, zp1, zp2)
    det.plant_ = plant
    det.filter(data.select(np.arange(2)))  # compile (or load the cache) outside the timing
    t_batch = best_of(lambda: det.filter(data), repeats)

    det.decision.reference_s = (1.0, 2.0)  # a short trial's windows, for a quick calibration
    det.decision.warmup_s = 1.0
    det.fit(data.select(np.arange(4)), plant)
    m = min(n_stream, n_steps)
    rows = [np.asarray(a[0, :m], np.float64).tolist() for a in (u, zx, zp1, zp2)]
    s = start(det)
    s.step(0.0, rows[0][0], rows[1][0], rows[2][0], rows[3][0])  # compiled on the first call
    s = start(det)
    t0 = time.perf_counter()
    for j in range(m):
        s.step(j * DT_S, rows[0][j], rows[1][j], rows[2][j], rows[3][j])
    t_stream = time.perf_counter() - t0

    per_sample = t_batch / (n_trials * n_steps) * 1e6
    return {
        "us_per_hypothesis_per_sample_per_trial_batch": per_sample / N_HYP,
        "us_per_sample_per_trial_batch": per_sample,
        "us_per_stream_step": t_stream / m * 1e6,
        "n_threads": numba.get_num_threads(),
        "n_trials": n_trials,
        "n_steps": n_steps,
    }


if __name__ == "__main__":
    for key, value in measure().items():
        print(f"{key}: {value:.3g}" if isinstance(value, float) else f"{key}: {value}")
