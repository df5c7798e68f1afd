"""Figures of the rig-facing tasks: on-line monitoring cost, loading a one-hour recording,
identification.

`measure()` returns
- ``stream_step_us``: `methods.streaming` EKF + moving average, one `step` per sample (goal <= 5)
- ``stream_us.<method>.<rule>``: the same for every registered method whose tags say it
  streams, with every rule it can use (us per sample of `stream.step` from Python, over one
  20 s trial, best of 5), and ``stream_bytes.<method>.<rule>`` the stream's state size; a
  method that decides on its own score (ekf_aug) has rule ``own``
- ``monitor_us_per_sample``: task=monitor's loop (CSV line parse + step + event JSON), per sample
- ``load_1h_csv_s``, ``load_1h_parquet_s``: `datasets.recordings.load_recording` of 3.6 M
  samples (goal < 5 s)
- ``identify_*``: task=identify on one 10 s healthy trial drawn with variability=rig: relative
  errors (%) of the bulk modulus and the break-away friction f_st against the drawn values,
  and the largest error of the friction force over the trial's velocities.
`python -m benchmark.perf.monitor` (or `python -m benchmark.perf --only perf_monitor`) prints them.
"""
from __future__ import annotations

import io
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["measure", "stream_pairs"]


def _fitted(cache_dir):
    from benchmark.compose import compose_job
    from benchmark.fitted import fitted_detector
    from datasets.cache import TrialCache

    job, _ = compose_job(["fault=internal", "fault.level=high", "scenario.duration_s=40",
                          "calibration_trials=8", "progress=false"])
    cache = TrialCache(cache_dir)
    det, *_ = fitted_detector(job, cache)
    return job, cache, det


def _stream_figures(job, cache, det) -> dict:
    from benchmark.tasks.monitor import Monitor
    from datasets.simulator import simulate
    from methods.streaming import start

    b = simulate(job.scenario, 0, 2, range(1), cache=cache)
    rows = _rows(b)
    step_us = _time_stream(det, rows)
    s = start(det)
    lines = [",".join(repr(v) for v in r) + "\n" for r in rows]
    mon = Monitor(start(det), io.StringIO())
    t0 = time.perf_counter()
    for line in lines:
        mon.feed(line)
    mon_s = time.perf_counter() - t0
    return {"stream_step_us": step_us,
            "monitor_us_per_sample": mon_s / len(rows) * 1e6,
            "stream_memory_bytes": s.memory_bytes, "monitor_events": mon.events}


def _rows(b, i=0):
    return list(zip(np.asarray(b.t_s, np.float64).tolist(),
                    *(np.asarray(getattr(b, c)[i], np.float64).tolist()
                      for c in ("u_v", "x_m", "p1_pa", "p2_pa"))))


def _time_stream(det, rows, repeats=5) -> float:
    """Best wall time per sample (us) of a fresh stream's `step` over `rows`."""
    from methods.streaming import start

    start(det).step(*rows[0])  # compile / load the cache
    best = np.inf
    for _ in range(repeats):
        step = start(det).step
        t0 = time.perf_counter()
        for r in rows:
            step(*r)
        best = min(best, time.perf_counter() - t0)
    return best / len(rows) * 1e6


def stream_pairs():
    """(method, rule) for every registered method that streams (its tags) with every rule it can
    use; a method that decides on its own score is paired with `own`."""
    from benchmark import registry

    entries = registry.methods()
    return [(m, r if entries[m].kind == "residual" else "own") for m, r in registry.valid_pairs()
            if entries[m].streams]


def _matrix_figures(cache_dir) -> dict:
    """us per sample of stream.step for every streaming method x rule (fitted on 4 short
    calibration trials: the cost does not depend on the fit)."""
    from benchmark.compose import compose_job
    from benchmark.fitted import fitted_detector
    from datasets.cache import TrialCache
    from datasets.simulator import simulate
    from methods.streaming import start

    cache = TrialCache(cache_dir)
    out = {}
    rows = None
    for method, rule in stream_pairs():
        decision = [f"decision={rule}"] if rule != "own" else []
        job, _ = compose_job([f"method={method}", *decision, "fault=internal",
                              "fault.level=high", "scenario.duration_s=20", "fault.onset_s=12",
                              "calibration_trials=4", "progress=false"])
        det, *_ = fitted_detector(job, cache)
        if rows is None:
            rows = _rows(simulate(job.scenario, 0, 2, range(1), cache=cache))
        out[f"stream_us.{method}.{rule}"] = _time_stream(det, rows)
        out[f"stream_bytes.{method}.{rule}"] = start(det).memory_bytes
    return out


def _load_figures(plant, d) -> dict:
    from datasets.recordings import load_recording

    n = 3_600_000
    t = np.arange(n) * 1e-3
    df = pd.DataFrame({"t_s": t, "u_v": 3 * np.sin(np.pi * t), "x_m": 0.21 + 0.01 * np.sin(t),
                       "p1_pa": 6.9e6 + 2e5 * np.sin(t), "p2_pa": 6.9e6 - 2e5 * np.sin(t)})
    out = {}
    for ext in ("csv", "parquet"):
        p = Path(d) / f"hour.{ext}"
        df.to_csv(p, index=False) if ext == "csv" else df.to_parquet(p, index=False)
        t0 = time.perf_counter()
        b = load_recording(p, plant, 1000.0, 10.0)
        out[f"load_1h_{ext}_s"] = time.perf_counter() - t0
        assert b.n_samples == n
    return out


def _identify_figures() -> dict:
    from benchmark.compose import compose_job
    from benchmark.tasks.identify import identify
    from datasets.simulator import simulate

    # a 10 s evaluate job is valid once its monitoring starts before the end (reference to 8 s)
    job, _ = compose_job(["variability=rig", "scenario.duration_s=10", "decision.reference_s=[4,8]"])
    b = simulate(job.healthy, 7, 1, range(1))
    t0 = time.perf_counter()
    r = identify(b, job.plant, job.scenario.substep_s)
    tr = b.trials.iloc[0]
    p, f = job.plant, float(tr.friction_factor)
    drawn = p.replace(f_stick_n=p.f_stick_n * f, f_slip_n=p.f_slip_n * f, viscous_nspm=p.viscous_nspm * f)

    def fr(q, v):
        return q.f_slip_n + (q.f_stick_n - q.f_slip_n) * np.exp(-v / q.stribeck_mps) + q.viscous_nspm * v

    v = np.linspace(0, np.percentile(np.abs(np.diff(b.x_m[0].astype(float))) / b.dt_s, 95), 20)
    return {"identify_s": time.perf_counter() - t0,
            "identify_beta_err_pct": 100 * (r.plant.beta_pa / tr.beta_pa - 1),
            "identify_f_stick_err_pct": 100 * (r.plant.f_stick_n / drawn.f_stick_n - 1),
            "identify_friction_force_max_err_pct": float(100 * np.max(np.abs(fr(r.plant, v) / fr(drawn, v) - 1))),
            "identify_rms_start_over_fit": r.rms_start / r.rms}


def measure() -> dict:
    with tempfile.TemporaryDirectory() as d:
        job, cache, det = _fitted(Path(d) / "cache")
        out = _stream_figures(job, cache, det)
        out.update(_matrix_figures(Path(d) / "cache"))
        out.update(_load_figures(job.plant, d))
    out.update(_identify_figures())
    return out


if __name__ == "__main__":
    for k, v in measure().items():
        print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
