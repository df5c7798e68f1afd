"""Per-trial rows of `trials.csv` and the aggregates of `summary.json` (the output contract).

All metric definitions are in `benchmark.metrics`; this module only applies them to a batch.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from benchmark import metrics as M
from datasets.faults import ALL_KINDS, LEAK_KINDS, LEAK_SIZE_UNIT, NONLEAK_KINDS

__all__ = ["COLUMNS", "confusion", "summarize", "trial_rows"]

COLUMNS = ("method", "plant", "variability", "decision", "conditions", "fault_kind", "level",
           "coefficient_m3pspa", "mean_leak_lpm", "fault_size", "fault_size_unit",
           "estimated_fault_size", "seed", "split",
           "role", "index", "onset_s", "duration_s", "status", "detected", "first_alarm_s",
           "detection_delay_s", "isolated_kind", "time_to_isolate_s", "false_alarm", "early_alarm",
           "change_p1_pa", "change_p2_pa", "fault_size_indicator", "estimated_leak_lpm", "score",
           "end_stop_s")


def _finite_mean(values):
    """The mean of the finite values (a change is NaN where the window was cut at an end stop),
    or None when there is none (numpy would warn "Mean of empty slice")."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else None


def _fault_size(tr: pd.DataFrame, healthy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(fault_size, fault_size_unit) per trial: the size in the fault's own unit, a leak's mean
    flow after onset (its mean_leak_lpm, L/min), a non-leak fault's size as the simulator
    recorded it (Pa for a pressure bias, m for bias_x, "1" for a supply drop's fraction); NaN
    and "" on healthy trials."""
    leak = np.isin(tr["fault_kind"].to_numpy(), LEAK_KINDS)
    nonleak = np.isin(tr["fault_kind"].to_numpy(), NONLEAK_KINDS) & ~healthy
    size = np.where(leak, tr["mean_leak_lpm"].to_numpy(float), np.nan)
    unit = np.where(leak, LEAK_SIZE_UNIT, "").astype(object)
    if "fault_size" in tr:  # only a table with a non-leak trial has the columns
        size = np.where(nonleak, tr["fault_size"].to_numpy(float), size)
        unit = np.where(nonleak, tr["fault_size_unit"].fillna("").astype(str).to_numpy(object), unit)
    return np.where(healthy, np.nan, size), np.where(healthy, "", unit).astype(object)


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
    size, unit = _fault_size(tr, healthy)
    leakless = healthy | np.isin(tr["fault_kind"].to_numpy(), NONLEAK_KINDS)
    rows = {
        "method": labels["method"], "plant": labels["plant"], "variability": labels["variability"],
        "decision": labels["decision"], "conditions": labels["conditions"],
        "fault_kind": tr["fault_kind"].to_numpy(), "level": lvl,
        # a leak's own columns, not applicable (empty) without one
        "coefficient_m3pspa": np.where(leakless, np.nan, tr["coefficient_m3pspa"].to_numpy(float)),
        "mean_leak_lpm": np.where(leakless, np.nan, tr["mean_leak_lpm"].to_numpy(float)),
        "fault_size": size, "fault_size_unit": unit,
        # the method's estimate of the fault's size in the same unit (NaN if it gives none)
        "estimated_fault_size": (det.estimated_fault_size if det.estimated_fault_size is not None
                                 else np.full(k, np.nan)),
        "seed": tr["seed"].to_numpy(), "split": labels.get("split", ""), "role": tr["role"].to_numpy(), "index": tr["index"].to_numpy(),
        "onset_s": onset, "duration_s": duration, "status": det.status,
        "detected": np.where(healthy, None, detected).astype(object),
        "first_alarm_s": first_any, "detection_delay_s": delay,
        "isolated_kind": np.array([ALL_KINDS[c] if c >= 0 else "" for c in iso], dtype=object),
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


def _codes(kinds) -> np.ndarray:
    """Label codes of a column of kind names ("" or missing: -1)."""
    return np.array([ALL_KINDS.index(x) if isinstance(x, str) and x else -1 for x in kinds])


def confusion(rows: pd.DataFrame) -> dict:
    """The rows' 8 x 8 confusion matrix (`benchmark.metrics.confusion_matrix`) as summary.json
    holds it: {"labels": the kinds in code order, "counts": rows = true kind, columns =
    isolated kind}. A trial's alarm is its detection (faulty) or a false alarm (healthy)."""
    healthy = rows["fault_kind"].to_numpy() == "none"
    alarmed = np.where(healthy, false_alarm_counts(rows["false_alarm"]) > 0, _flag(rows["detected"]))
    counts = M.confusion_matrix(_codes(rows["fault_kind"]), _codes(rows["isolated_kind"].fillna("")),
                                alarmed)
    return {"labels": list(M.CONFUSION_LABELS), "counts": counts.tolist()}


def summarize(rows: pd.DataFrame, monitored_h_per_trial: float) -> dict:
    """The aggregates of `summary.json` over one job's rows (faulty and healthy trials)."""
    healthy = rows["fault_kind"].to_numpy() == "none"
    # A non-leak fault (codes >= 4) is neither healthy nor a leak: its alarms are never leak
    # detections, and a leak isolated on it is a false isolation.
    nonleak = np.isin(rows["fault_kind"].to_numpy(), NONLEAK_KINDS)
    faulty = ~healthy & ~nonleak
    det = _flag(rows["detected"])
    fa = _flag(rows["false_alarm"])
    n_false = false_alarm_counts(rows["false_alarm"])
    early = _flag(rows["early_alarm"])
    true_code = _codes(rows["fault_kind"])
    iso_code = _codes(rows["isolated_kind"].fillna(""))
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
    if nonleak.any():  # a non-leak fault: its alarms are never detections
        out["n_nonleak"] = int(nonleak.sum())
        out["nonleak_alarm_rate"] = float(det[nonleak].mean())
        out["false_isolation_rate"] = float(np.isin(iso_code[nonleak], M.LEAK_CODES).mean())
    out = {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in out.items()}
    out["confusion_matrix"] = confusion(rows)
    return out
