"""Detectors fitted at several false-alarm targets, scored on the faulty evaluation trials.

Shared by the trade-off curves (`benchmark.reports.tradeoff`) and the ranking
(`benchmark.reports.ranking`). A detector is fitted exactly as a job fits it
(`benchmark.fitted.fitted_detector`: its YAML, the decision group, the calibration trials of
role 1), once per target: ``decision.target_fa_per_h`` is a key of the decision group, which a
method that calibrates its own score reads too, so the same override moves every threshold.
Refitting per target is cheap for a residual method: its generator's residuals on the
calibration trials are memoised per process (`methods.base`), so only the rule is calibrated
again; every fit is also kept in the fit cache.

A leak case is a kind and a coefficient (m^3/(s Pa)); its trials are the faulty evaluation
trials of role 2 (`ROLE_EVAL_FAULTY`), the same trials (common random numbers) for every
method, rule and target. Detection and delay are `benchmark.metrics`' (benchmark version 2):
the first counted run that begins at or after the onset, its confirmation time minus the
onset (s, the hold included); a miss has no delay.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark import metrics as M
from benchmark.compose import compose_job
from benchmark.evaluation import timed_run
from benchmark.fitted import fitted_detector, takes_decision
from benchmark.protocol import ROLE_EVAL_FAULTY, decision_windows
from benchmark.reports.calibration import verify
from benchmark.training import table2_low_levels
from datasets.simulator import simulate

__all__ = ["KINDS", "ONSET_RANGE_S", "OWN", "add_common_arguments", "parse_common", "case_overrides", "rule_label", "fit_at_targets", "leak_cases", "log", "pair_overrides",
           "score_case", "verification"]

KINDS = ("external_1", "external_2", "internal")
# the leak's onset range (s) each faulty trial draws from, as in every named sweep but the Table 2
# reproduction (conf/sweep/curve.yaml `fault.onset_s`; tests/benchmark/test_tradeoff.py keeps
# them equal): a fixed 18 s sits on a zero crossing of the 0.5 Hz input, where the raw alarm of
# some rules is already on in the leak-free twin, and would score their detections as early
ONSET_RANGE_S = (14.3, 21.7)
OWN = "own"  # the rule label of a method that decides on its own score (as the curve's tables)


def add_common_arguments(ap, variability: str, per: str, hours_per: str, out: Path) -> None:
    """The options both operating-point reports take (`tradeoff`, `ranking`): ``--trials``,
    ``--hours``, ``--variability``, ``--out`` (default ``out``), ``--methods``, ``--kinds``."""
    ap.add_argument("--trials", type=int, default=20, help=f"faulty evaluation trials per {per}")
    ap.add_argument("--hours", type=float, default=8.0, help=f"fresh healthy hours {hours_per}")
    ap.add_argument("--variability", choices=("paper", "rig"), default=variability)
    ap.add_argument("--out", type=Path, default=out)
    ap.add_argument("--methods", nargs="+", help="only these methods (default: every one)")
    ap.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))


def parse_common(ap, argv):
    """``argv`` parsed, the job overrides (positional) last; None after a one-line error when
    ``--trials`` or ``--hours`` is out of range."""
    ap.add_argument("overrides", nargs="*", help="extra job overrides (e.g. calibration_trials=100)")
    a = ap.parse_args(argv)
    if a.trials < 1 or a.hours <= 0:
        print(f"error: --trials={a.trials} --hours={a.hours}: --trials must be >= 1 and --hours > 0",
              file=sys.stderr)
        return None
    return a


def rule_label(det, rule: str) -> str:
    """`rule`, or `OWN` for a detector that takes no rule of the decision group (it calibrates
    its own score with the group's calibration keys, or never alarms by rule)."""
    return rule if takes_decision(det) else OWN


def log(msg: str) -> None:
    """A progress line on stderr."""
    print(msg, file=sys.stderr, flush=True)


def pair_overrides(method: str, rule: str, target: float, variability: str, extra=()) -> list[str]:
    """The job overrides of a method x rule at a false-alarm target (per hour)."""
    return [f"method={method}", f"decision={rule}", f"variability={variability}",
            f"decision.target_fa_per_h={target:g}", "progress=false", *extra]


def case_overrides(kind: str, coefficient: float) -> list[str]:
    """The fault overrides of a leak of `kind` with `coefficient` (m^3/(s Pa)), its onset drawn
    per trial from `ONSET_RANGE_S`."""
    lo, hi = ONSET_RANGE_S
    return [f"fault={kind}", f"fault.coefficient={coefficient:.6g}", f"fault.onset_s=[{lo:g},{hi:g}]"]


def leak_cases(factors, kinds=KINDS) -> list[tuple[str, float, float]]:
    """(kind, factor, coefficient m^3/(s Pa)): each factor times the kind's Table 2 low level."""
    low = table2_low_levels()
    return [(k, float(f), float(f) * low[k]) for k in kinds for f in factors]


def fit_at_targets(method: str, rule: str, targets, variability: str, cache, extra=()) -> dict:
    """{target: (job, detector, overrides)}: the method x rule fitted once per target (per h)."""
    out = {}
    for target in targets:
        ovs = pair_overrides(method, rule, target, variability, extra)
        job, _ = compose_job(ovs)
        t0 = time.perf_counter()
        det, *_ = fitted_detector(job, cache)
        out[float(target)] = (job, det, ovs)
        log(f"  fitted {method}/{rule} at {target:g}/h in {time.perf_counter() - t0:.1f} s")
    return out


def score_case(fits: dict, kind: str, coefficient: float, trials: int, cache) -> pd.DataFrame:
    """One row per (target, faulty trial) of the leak case: `detected`, `delay_s` (NaN on a
    miss), `early_alarm` (a counted run that began before the onset), `mean_leak_lpm` (the trial's true mean leak flow after the onset, L/min), `status`.

    The trials are simulated once and shared by every fitted target of `fits`
    (`fit_at_targets`), so the targets are compared on the very same trials."""
    # the scenario does not depend on the target: any fitted job's overrides give it
    base = next(iter(fits.values()))[2]
    job, _ = compose_job([*base, *case_overrides(kind, coefficient)])
    batch = simulate(job.scenario, job.seed, ROLE_EVAL_FAULTY, range(trials), cache=cache,
                     split=job.split)
    data = batch.measurements()
    onset = batch.trials["onset_s"].to_numpy(np.float64)
    frames = []
    for target, (fjob, det, _) in fits.items():
        out, _ = timed_run(det, data)
        t_mon = decision_windows(fjob.decision)[3]
        detection = M.detection_time(out.alarm, batch.t_s, fjob.metrics["hold_s"], t_mon, onset)
        delay = M.detection_delay(detection, onset)
        _, early = M.false_alarm(out.alarm, batch.t_s, fjob.metrics["hold_s"], t_mon, onset)
        frames.append(pd.DataFrame({
            "target_fa_per_h": target, "kind": kind, "coefficient_m3pspa": coefficient,
            "index": np.arange(batch.n_trials), "status": np.asarray(out.status, dtype=object),
            "detected": np.isfinite(delay), "delay_s": delay, "early_alarm": np.asarray(early, bool),
            "mean_leak_lpm": batch.trials["mean_leak_lpm"].to_numpy(np.float64),
            "duration_s": job.scenario.duration_s, "onset_s": onset}))
    return pd.concat(frames, ignore_index=True)


def verification(pairs, variability: str, hours: float, cache, extra=(), targets=(1.0,)) \
        -> pd.DataFrame:
    """`benchmark.reports.calibration.verify` at each target of `targets` (per hour): one row
    per method x rule x target, the rate on ``hours`` fresh healthy hours (role 6) with its
    95 % interval for clustered runs. The detectors are the fits of `fit_at_targets` (same
    overrides, so the fit cache gives them back)."""
    frames = [verify((variability,), hours, cache=cache, pairs=pairs,
                     extra=[f"decision.target_fa_per_h={t:g}", *extra]) for t in targets]
    return pd.concat(frames, ignore_index=True)
