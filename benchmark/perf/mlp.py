"""Speed of the supervised MLP (methods/mlp/): training of the default configuration, and
inference per sample per trial.

`measure()` returns a dict; `python -m benchmark.perf.mlp` prints it. The training figure is the
whole `fit` of the default configuration (`conf/method/mlp.yaml`: features of the training and
validation trials, the epochs with early stopping, and the threshold calibration on the default
`calibration_trials` healthy trials); simulating those trials is not counted (it is cached, and is
the simulator's figure). Goals: fit at most 60 s on 2 cores, inference at most 5 us per
sample per trial.
"""
from __future__ import annotations

import os
import time

from benchmark.perf.timing import best_of

__all__ = ["FIT_GOAL_S", "INFERENCE_GOAL_US", "measure"]

FIT_GOAL_S = 60.0
INFERENCE_GOAL_US = 5.0


def measure(n_trials: int = 64, repeats: int = 3, overrides=(), cache_dir=None) -> dict:
    """Fit the default MLP once and time it, then time `run` on n_trials healthy evaluation
    trials (best of `repeats`) and on one trial.

    Returns: fit_s (the whole fit), train_s (features of the training and validation windows
    and the epochs), calibrate_s (the threshold calibration), epochs_run, best_epoch, n_training_trials,
    n_calibration_trials, us_per_sample_per_trial (batch of n_trials), us_per_sample_single,
    fit_goal_s, inference_goal_us, fit_ok, inference_ok, torch_threads (of the training),
    cpu_count.
    """
    from benchmark.compose import compose_job
    from benchmark.fitted import build_detector
    from benchmark.protocol import ROLE_CALIBRATION, ROLE_EVAL_HEALTHY
    from benchmark.training import training_specs
    from datasets.cache import TrialCache
    from datasets.simulator import simulate

    ov = ["method=mlp", "fault=none", "progress=false", *overrides]
    if cache_dir is not None:
        ov.append(f"cache_dir={cache_dir}")
    job, _ = compose_job(ov)
    cache = TrialCache(job.cache_dir)
    training, validation = training_specs(job, cache)
    cal = simulate(job.healthy, job.seed, ROLE_CALIBRATION, range(job.calibration_trials),
                   cache=cache, split=job.split).measurements()
    det = build_detector(job.method, job.decision)
    det.verbose = False
    t0 = time.perf_counter()
    det.fit(cal, job.plant, training=training, validation=validation)
    fit_s = time.perf_counter() - t0

    data = simulate(job.healthy, job.seed, ROLE_EVAL_HEALTHY, range(n_trials), cache=cache,
                    split=job.split).measurements()
    det.run(data.select([0]))  # warm-up
    batch_s = best_of(lambda: det.run(data), repeats)
    single = data.select([0])
    single_s = best_of(lambda: det.run(single), repeats)
    n = data.n_samples
    us_batch = batch_s / (n_trials * n) * 1e6
    us_single = single_s / n * 1e6
    return {
        "fit_s": fit_s, "train_s": det.train_s_, "calibrate_s": det.calibrate_s_,
        "epochs_run": det.epochs_run_, "best_epoch": det.best_epoch_,
        "n_training_trials": training.n_trials + validation.n_trials,
        "n_calibration_trials": cal.n_trials,
        "us_per_sample_per_trial": us_batch, "us_per_sample_single": us_single,
        "fit_goal_s": FIT_GOAL_S, "inference_goal_us": INFERENCE_GOAL_US,
        "fit_ok": fit_s <= FIT_GOAL_S, "inference_ok": us_batch <= INFERENCE_GOAL_US,
        "torch_threads": int(det.n_threads), "cpu_count": os.cpu_count(),
    }


if __name__ == "__main__":
    for k, v in measure().items():
        print(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}")
