"""Speed of the residual bank (`methods.residual_bank`): its batch run and its stream.

`measure()` returns microseconds per sample: ``us_per_sample_per_trial_batch`` (the fitted
detector's `run` on a batch of trials: generator, test and isolation, parallel over trials;
goal <= 3), ``us_per_sample_single`` (one trial), ``stream_step_us`` (`stream.step` from
Python, one sample at a time; goal <= 10) and ``stream_bytes`` (the stream's state), each
at the default (its envelope on) and with the envelope off (the same keys ending
``_no_envelope``). The data
are the EKF's own model run open loop plus sensor noise (`benchmark.perf.ekf.ekf_data`), so
the figures do not depend on the benchmark's simulator; the detector is fitted on a few of
those trials (its thresholds do not change the cost).
`python -m benchmark.perf --only perf_residual_bank` prints them.
"""
from __future__ import annotations

import time

import numpy as np

from benchmark.perf.ekf import DT_S, ekf_data
from benchmark.perf.timing import best_of

__all__ = ["measure"]


def measure(n_trials: int = 64, n_steps: int = 40000, n_stream_steps: int = 20000,
            repeats: int = 3) -> dict:
    import numba

    from datasets.batch import Measurements
    from datasets.plant import load_plant
    from methods.ekf import kernel as ek
    from methods.residual_bank import ResidualBankDetector
    from methods.residual_bank.rule import SignatureTest
    from methods.streaming import start

    plant = load_plant("paper_stable")
    u, zx, zp1, zp2 = ekf_data(plant, ek.pack_plant(plant), n_trials, n_steps)
    data = Measurements(np.arange(n_steps) * DT_S, DT_S, u, zx.astype(np.float32),
                        zp1.astype(np.float32), zp2.astype(np.float32))
    m = min(n_stream_steps, n_steps)
    rows = list(zip((np.arange(m) * DT_S).tolist(), u[0, :m].tolist(),
                    data.x_m[0, :m].astype(np.float64).tolist(),
                    data.p1_pa[0, :m].astype(np.float64).tolist(),
                    data.p2_pa[0, :m].astype(np.float64).tolist()))

    def timed(**keywords) -> tuple:
        det = ResidualBankDetector(decision=SignatureTest(), **keywords).fit(
            data.select(np.arange(8)), plant)
        det.run(data.select([0]))  # compile (or load the cache) outside the timing
        t_batch = best_of(lambda: det.run(data), repeats)
        t_single = best_of(lambda: det.run(data.select([0])), repeats)
        start(det).step(*rows[0])  # compile / load the composed step
        best = float("inf")
        for _ in range(repeats):
            s = start(det)
            step = s.step
            t0 = time.perf_counter()
            for r in rows:
                step(*r)
            best = min(best, time.perf_counter() - t0)
        return t_batch, t_single, best, start(det).memory_bytes

    out = {}
    # the default (the envelope's sixteen more moving means), then without it, in one run
    for suffix, keywords in (("", {}), ("_no_envelope", {"envelope_supply_rel": 0.0,
                                                          "envelope_beta_rel": 0.0})):
        t_batch, t_single, t_stream, nbytes = timed(**keywords)
        out.update({f"us_per_sample_per_trial_batch{suffix}": t_batch / (n_trials * n_steps) * 1e6,
                    f"us_per_sample_single{suffix}": t_single / n_steps * 1e6,
                    f"stream_step_us{suffix}": t_stream / m * 1e6,
                    f"stream_bytes{suffix}": nbytes})
    out.update({"n_threads": numba.get_num_threads(), "n_trials": n_trials, "n_steps": n_steps})
    return out


if __name__ == "__main__":
    for key, value in measure().items():
        print(f"{key}: {value:.3g}" if isinstance(value, float) else f"{key}: {value}")
