"""What a job's sizes and windows allow, checked before any work, and the warnings of setups
that run but say little.

Errors (`ConfigError`, at validation):

- `check_windows`: a trial must be longer than the decision's warm-up, its reference window
  and its moving window, and leave `metrics.hold_s` after t_monitor = max(warm-up, reference
  end) for an alarm to count; `metrics.hold_s` must be shorter than the trial.
- `check_memory`: the job's largest arrays, estimated from its sizes before anything is
  allocated (`memory_estimate`), must fit in the machine's memory.

Warnings (lines `warning: ...` on stderr when the job starts; never a refusal, since CI and
quick runs calibrate on a few trials):

- `calibration_warning`: the threshold of a rate of `target_fa_per_h` false alarms per hour is
  the (1 - p) quantile of the calibration trials' peaks (`methods.decision.calibration`). With
  fewer than `MIN_EXPECTED_ALARMS` (1) false alarms expected in the calibration hours
  (target_fa_per_h x monitored calibration hours), that quantile lies beyond the calibration
  sample's largest peak: the threshold is then extrapolated from the fitted tail, not measured.
- `end_stop_warning`: healthy evaluation trials whose ram reached an end stop (the statistic
  there measures the contact, not the plant's healthy operation).
"""
from __future__ import annotations

import os

import numpy as np

from benchmark.protocol import decision_windows
from datasets.errors import ConfigError

__all__ = ["MIN_EXPECTED_ALARMS", "calibration_hours", "calibration_warning", "check_memory",
           "check_windows", "end_stop_warning", "memory_bytes", "memory_estimate"]

MIN_EXPECTED_ALARMS = 1.0
# bytes per trial and sample (measured arrays, from the simulator's and the detectors' dtypes)
KEPT_BYTES = 4 * 4 + 1          # u, x, p1, p2 as float32 and the int8 label (a cached batch)
FIT_BYTES = 48                  # a residual generator's float64 outputs over a calibration batch
RUN_BYTES = 100                 # residuals, statistics, alarms and isolations of an evaluation
SIM_BYTES = 8 * (1 + 5 + 3)     # the integrator's float64 input, states and leak flows per chunk
EXPORT_BYTES = 8 * 8 + 2 * 19 * 8  # truth arrays, then the long table and its Arrow copy
SIM_CHUNK = 64                  # trials per integrator call (datasets.simulator.CHUNK)


def check_windows(decision: dict | None, metrics: dict, duration_s: float) -> None:
    """ConfigError when the decision's windows or the hold do not fit in a trial of
    `duration_s` (see the module doc)."""
    hold = float(metrics.get("hold_s", 0.0) or 0.0)
    if hold >= duration_s:
        raise ConfigError("metrics.hold_s", metrics.get("hold_s"),
                          f"must be shorter than the trial (scenario.duration_s={duration_s:g})")
    if not decision:
        return
    for key in ("window_s", "warmup_s"):
        v = decision.get(key)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and v >= duration_s:
            raise ConfigError(f"decision.{key}", v,
                              f"must be shorter than the trial (scenario.duration_s={duration_s:g})")
    ref = decision.get("reference_s")
    if isinstance(ref, (list, tuple)) and len(ref) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in ref):
        if ref[1] >= duration_s:
            raise ConfigError("scenario.duration_s", duration_s,
                              f"must be longer than the end of decision.reference_s={list(ref)}")
    try:
        _, _, _, t_mon = decision_windows(decision)
    except (TypeError, ValueError, IndexError):
        return  # a malformed window: the rule names it when it is built
    if t_mon + hold > duration_s:
        raise ConfigError("scenario.duration_s", duration_s,
                          f"must be at least t_monitor + hold = {t_mon:g} + {hold:g} s "
                          f"(max(decision.warmup_s, decision.reference_s end) + metrics.hold_s)")


def memory_bytes() -> int | None:
    """The machine's physical memory (bytes), or None where the OS does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def memory_estimate(task: str, n_samples: int, trials: int, calibration_trials: int) -> dict:
    """The largest allocations of a job (bytes) by the key that sizes them: `scenario` (one
    integrator chunk), `calibration_trials` (the calibration batch and its residuals), `trials`
    (the evaluation or export batch). Their sum bounds the job's peak."""
    n = int(n_samples)
    if task == "export":
        return {"scenario": min(SIM_CHUNK, trials) * n * SIM_BYTES,
                "trials": trials * n * EXPORT_BYTES}
    if task != "evaluate":
        return {}
    return {"scenario": min(SIM_CHUNK, max(trials, calibration_trials)) * n * SIM_BYTES,
            "calibration_trials": calibration_trials * n * (KEPT_BYTES + FIT_BYTES),
            "trials": 2 * trials * n * (KEPT_BYTES + RUN_BYTES)}


def check_memory(job, limit: int | None = None) -> None:
    """ConfigError when the job's estimated peak (`memory_estimate`) exceeds the machine's
    memory (`limit` bytes, default `memory_bytes()`); names the key whose part is largest."""
    limit = memory_bytes() if limit is None else limit
    if not limit or job.data:
        return
    sc = job.scenario
    parts = memory_estimate(job.task, sc.n_samples, job.trials, job.calibration_trials)
    total = sum(parts.values())
    if total <= limit:
        return
    key = max(parts, key=parts.get)
    if sum(memory_estimate(job.task, sc.n_samples, 1, 1).values()) > limit:
        key = "scenario"  # one trial of each kind is already too long: the trial's length is it
    value = {"scenario": sc.duration_s, "trials": job.trials,
             "calibration_trials": job.calibration_trials}[key]
    key = "scenario.duration_s" if key == "scenario" else key
    raise ConfigError(key, value,
                      f"needs about {total / 2**30:.3g} GiB of memory ({job.trials} trials, "
                      f"{job.calibration_trials} calibration trials of {sc.n_samples} samples); "
                      f"this machine has {limit / 2**30:.3g} GiB")


def calibration_hours(job) -> float:
    """Monitored healthy hours the job calibrates on: per calibration trial (simulated, or a
    recording of `calibration_data`), its length after t_monitor."""
    _, _, _, t_mon = decision_windows(job.decision)
    if job.calibration_data:
        from datasets.recordings import load_recordings  # served from the validation's memo

        batch = load_recordings(list(job.calibration_data), job.plant, job.healthy.sample_rate_hz,
                                t_mon, key="calibration_data")
        length = batch.n_samples * batch.dt_s
        return batch.n_trials * max(0.0, length - t_mon) / 3600.0
    return job.calibration_trials * max(0.0, job.calibration.duration_s - t_mon) / 3600.0


def calibration_warning(job) -> str | None:
    """The warning of a calibration too short for its target rate (rule: module doc), or None."""
    if job.task != "evaluate" or not job.decision or job.method is None:
        return None
    rate = job.decision.get("target_fa_per_h")
    if not isinstance(rate, (int, float)) or isinstance(rate, bool) or rate <= 0:
        return None
    hours = calibration_hours(job)
    expected = rate * hours
    if expected >= MIN_EXPECTED_ALARMS:
        return None
    source = "calibration_data" if job.calibration_data else f"calibration_trials={job.calibration_trials}"
    return (f"{source}: {hours:.3g} monitored healthy hours expect {expected:.2g} false alarms at "
            f"decision.target_fa_per_h={rate:g} (fewer than {MIN_EXPECTED_ALARMS:g}): the "
            f"threshold is extrapolated beyond the calibration trials' peaks, not measured")


def end_stop_warning(rows) -> str | None:
    """The warning of healthy evaluation trials whose ram reached an end stop, or None."""
    if rows is None or "end_stop_s" not in rows or "fault_kind" not in rows:
        return None
    healthy = rows[rows["fault_kind"] == "none"]
    hit = healthy[np.isfinite(healthy["end_stop_s"].to_numpy(dtype=float))]
    if hit.empty:
        return None
    first = float(hit["end_stop_s"].min())
    return (f"{len(hit)} of {len(healthy)} healthy trials reach an end stop (first at "
            f"{first:.3g} s): their statistic measures the contact; choose a signal or "
            f"scenario.x0_m that keeps the ram inside the stroke")
