"""Per-trial rows of `trials.csv` and the aggregates of `summary.json` (the output contract).

All metric definitions are in `benchmark.metrics`; this module only applies them to a batch.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from benchmark import metrics as M
from datasets.faults import ALL_KINDS, CONFOUNDER_KINDS, KINDS

__all__ = ["COLUMNS", "summarize", "trial_rows"]

COLUMNS = ("method", "plant", "variability", "decision", "conditions", "fault_kind", "level",
           "coefficient_m3pspa", "mean_leak_lpm", "seed", "split", "role", "index", "onset_s",
           "duration_s", "status", "detected", "first_alarm_s", "detection_delay_s",
           "isolated_kind", "time_to_isolate_s", "false_alarm", "early_alarm", "change_p1_pa",
           "change_p2_pa", "fault_size_indicator", "estimated_leak_lpm", "score", "end_stop_s")


def _finite_mean(values):
    """The mean of the finite values (a change is NaN where the window was cut at an end stop),
    or None when there is none (numpy would warn "Mean of empty slice")."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else None


def trial_rows(det, batch, labels: dict, metrics_cfg: dict, monitor_from_s: float,
               reference_start_s: float, nominal_onset_s: float | None) -> pd.DataFrame:
    """One row per trial of `batch` from its `Detections` `det`.

    monitor_from_s: the monitoring start, max(decision.warmup_s, decision.reference_s[1]) (s).
    ``false_alarm`` holds the number of counted runs on a healthy trial (its false alarms).

    labels: method, plant, variability, decision, conditions, level (for faulty trials), split
    (the seed namespace; empty for recordings). Every onset used is the trial's own (its row's
    `onset_s`, drawn per trial from a range). Healthy trials' change columns use
    `nominal_onset_s`, a time or (k,) times (s) of which the healthy rows' are read (the
    windows the job's faulty trials have), empty when the job has no fault.
    """
    t_s = batch.t_s
    tr = batch.trials
    k = batch.n_trials
    hold = metrics_cfg["hold_s"]
    duration = float(t_s[-1] + batch.dt_s)
    onset = tr["onset_s"].to_numpy(dtype=np.float64)
    healthy = np.isnan(onset)
    true_code = np.array([ALL_KINDS.index(x) for x in tr["fault_kind"]])
    first_any = M.first_alarm_time(det.alarm, t_s, hold, t_from=monitor_from_s)
    detection = M.detection_time(det.alarm, t_s, hold, monitor_from_s, onset)
    delay = M.detection_delay(detection, onset)
    detected = np.isfinite(delay)
    _, early = M.false_alarm(det.alarm, t_s, hold, monitor_from_s, onset)
    n_false = M.false_alarm_count(det.alarm, t_s, hold, monitor_from_s, onset)
    decided_from = np.where(healthy, first_any, detection)
    iso = M.majority_isolated_kind(det.isolated, t_s, decided_from)
    tti = M.time_to_isolate(det.isolated, t_s, true_code, onset, detection)
    win_onset = np.where(healthy, np.nan if nominal_onset_s is None else nominal_onset_s, onset)
    # the after-window ends at end-stop contact, as Table 2 computes it: from contact on the
    # residuals measure the stop, not the leak
    change = M.window_change(det.statistic[:, :, :2], t_s, win_onset, reference_start_s, duration,
                             metrics_cfg["settle_s"], metrics_cfg["before_s"],
                             until_s=tr["end_stop_s"].to_numpy(float))
    lvl = np.where(healthy, "none", labels["level"])
    rows = {
        "method": labels["method"], "plant": labels["plant"], "variability": labels["variability"],
        "decision": labels["decision"], "conditions": labels["conditions"],
        "fault_kind": tr["fault_kind"].to_numpy(), "level": lvl,
        "coefficient_m3pspa": np.where(healthy, np.nan, tr["coefficient_m3pspa"].to_numpy(float)),
        "mean_leak_lpm": np.where(healthy, np.nan, tr["mean_leak_lpm"].to_numpy(float)),
        "seed": tr["seed"].to_numpy(), "split": labels.get("split", ""), "role": tr["role"].to_numpy(), "index": tr["index"].to_numpy(),
        "onset_s": onset, "duration_s": duration, "status": det.status,
        "detected": np.where(healthy, None, detected).astype(object),
        "first_alarm_s": first_any, "detection_delay_s": delay,
        "isolated_kind": np.array([KINDS[c] if c >= 0 else "" for c in iso], dtype=object),
        "time_to_isolate_s": tti,
        "false_alarm": np.where(healthy, n_false, None).astype(object),
        "early_alarm": np.where(healthy, None, early).astype(object),
        "change_p1_pa": change[:, 0], "change_p2_pa": change[:, 1],
        "fault_size_indicator": det.fault_size_indicator,
        "estimated_leak_lpm": (det.estimated_leak_lpm if det.estimated_leak_lpm is not None
                               else np.full(k, np.nan)),
        "score": det.score if det.score is not None else np.full(k, np.nan),
        "end_stop_s": tr["end_stop_s"].to_numpy(float),
    }
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _flag(col) -> np.ndarray:
    return np.array([bool(v) if v is not None and v == v and v != "" else False for v in col])


def false_alarm_counts(col) -> np.ndarray:
    """A `false_alarm` column as counts (a bool True, from older files, counts once)."""
    return np.array([int(v) if v is not None and v == v and v != "" else 0 for v in col])


def summarize(rows: pd.DataFrame, monitored_h_per_trial: float) -> dict:
    """The aggregates of `summary.json` over one job's rows (faulty and healthy trials)."""
    healthy = rows["fault_kind"].to_numpy() == "none"
    # A confounder (a non-leak fault, codes >= 4) is neither healthy nor a leak: its alarms are
    # confounder alarms and a leak isolated on it is a false isolation, never a detection.
    confounded = np.isin(rows["fault_kind"].to_numpy(), CONFOUNDER_KINDS)
    faulty = ~healthy & ~confounded
    det = _flag(rows["detected"])
    fa = _flag(rows["false_alarm"])
    n_false = false_alarm_counts(rows["false_alarm"])
    early = _flag(rows["early_alarm"])
    true_code = np.array([ALL_KINDS.index(x) for x in rows["fault_kind"]])
    iso_code = np.array([KINDS.index(x) if x else -1 for x in rows["isolated_kind"].fillna("")])
    delays = rows["detection_delay_s"].to_numpy(float)[faulty & det]
    n_h = int(healthy.sum())
    out = {
        "n_trials": int(len(rows)),
        "n_faulty": int(faulty.sum()),
        "n_healthy": n_h,
        "n_not_ok": int((rows["status"] != "ok").sum()),
        "detection_rate": M.detection_rate(det, faulty) if faulty.any() else None,
        "false_alarm_rate": M.false_alarm_rate(fa, healthy) if n_h else None,
        "false_alarms_per_h": M.false_alarms_per_h(int(n_false[healthy].sum()), n_h * monitored_h_per_trial) if n_h else None,
        "early_alarm_rate": float(early[faulty].mean()) if faulty.any() else None,
        "median_detection_delay_s": float(np.median(delays)) if delays.size else None,
        "isolation_accuracy": M.isolation_accuracy(true_code[faulty], iso_code[faulty], det[faulty]) if faulty.any() else None,
        "mean_change_p1_pa": _finite_mean(rows["change_p1_pa"][faulty]),
        "mean_change_p2_pa": _finite_mean(rows["change_p2_pa"][faulty]),
    }
    if confounded.any():  # a non-leak fault: its alarms are never detections
        out["n_confounded"] = int(confounded.sum())
        out["confounder_alarm_rate"] = float(det[confounded].mean())
        out["false_isolation_rate"] = float((iso_code[confounded] >= 1).mean())
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in out.items()}
