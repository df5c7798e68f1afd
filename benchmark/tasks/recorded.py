"""task=evaluate data=PATH: a method on recordings from the user's rig.

Calibration: on the healthy recordings of `calibration_data=` when given (fitted state cached
by the files' contents, the method and decision config and the methods' code), else on the
job's simulated healthy calibration trials of `plant` (as without `data=`; this is said on
stderr). Rows follow the output contract; a trial without labels keeps its decisions
(`status, first_alarm_s, isolated_kind, score, fault_size_indicator, estimated_leak_lpm`) and
leaves every label-dependent column empty, and gets an alarm/isolation timeline instead.
"""
from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark.config import recording_mode
from benchmark.digests import config_hash, methods_digest
from benchmark.evaluation import Evaluation, timed_run
from benchmark.figures import DPI, pyplot, timeline_figure
from benchmark.fitted import (build_detector, decision_key, fitted_detector, load_state, save_state,
                              takes_decision)
from benchmark.metrics import us_per_sample_per_trial
from benchmark.protocol import BENCHMARK_VERSION, decision_windows
from benchmark.rows import summarize, trial_rows
from benchmark.training import training_specs
from datasets.faults import ALL_KINDS
from datasets.recordings import load_recordings, require_healthy
from datasets.scenario import SIMULATOR_VERSION

__all__ = ["LABEL_DEPENDENT", "evaluate_recordings", "fitted_on_recordings", "load_job_recordings",
           "min_duration_s", "timeline", "write_timelines"]

LABEL_DEPENDENT = ("fault_kind", "level", "coefficient_m3pspa", "mean_leak_lpm", "fault_size",
                   "fault_size_unit", "onset_s", "detected", "detection_delay_s",
                   "time_to_isolate_s", "false_alarm", "early_alarm", "change_p1_pa",
                   "change_p2_pa")


def min_duration_s(job) -> float:
    return decision_windows(job.decision)[3]


def load_job_recordings(job, paths, key="data"):
    """The recordings ``paths`` of config key ``key``: those task=evaluate monitors keep their
    bad samples for the detector to skip (`benchmark.config.recording_mode`)."""
    return load_recordings(list(paths), job.plant, job.scenario.sample_rate_hz, min_duration_s(job),
                           key=key, bad_samples=recording_mode(job.task, key))


def _files_digest(paths) -> str:
    h = hashlib.sha256()
    for p in paths:
        with open(p, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


def fitted_on_recordings(job, cache):
    """(detector, fit_s, from_cache, state_path) fitted on `job.calibration_data`."""
    detector = build_detector(job.method, job.decision)
    h = hashlib.sha256()
    h.update(b"recorded-1")
    h.update(methods_digest().encode())
    h.update(json.dumps({"method": job.method, "plant": job.plant.to_dict(),
                         "decision": decision_key(job, detector)},
                        sort_keys=True, default=repr).encode())
    h.update(_files_digest(job.calibration_data).encode())
    path = cache.root / "detectors" / f"recorded-{h.hexdigest()}.npz"
    if path.exists():
        try:
            return type(detector).from_state(detector.get_params(), load_state(path)), 0.0, True, path
        except Exception:  # noqa: BLE001 - a bad file is refitted, never used
            path.unlink(missing_ok=True)
    cal = load_job_recordings(job, job.calibration_data, "calibration_data")
    require_healthy(cal)  # checked at validation too (benchmark.config), before any warning
    training = validation = None
    if detector.supervised:
        training, validation = training_specs(job, cache)
    if job.progress:
        print(f"calibrating {detector.name} on {cal.n_trials} healthy recordings "
              f"({cal.n_trials * cal.n_samples * cal.dt_s / 3600:.2f} h)", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    detector.fit(cal.measurements(), job.plant, training=training, validation=validation)
    fit_s = time.perf_counter() - t0
    save_state(path, detector.state())
    return detector, fit_s, False, path


def evaluate_recordings(job, choices: dict, cache):
    """The `Evaluation` of job.method on the recordings `job.data` (see the module doc)."""
    batch = load_job_recordings(job, job.data)  # bad recordings fail before any calibration
    if job.calibration_data:
        detector, fit_s, from_cache, state_path = fitted_on_recordings(job, cache)
    else:
        print(f"note: no calibration_data given: calibrating on {job.calibration_trials} simulated "
              f"healthy trials of plant {job.plant_label or choices.get('plant', job.plant.name)}",
              file=sys.stderr, flush=True)
        detector, fit_s, from_cache, state_path = fitted_detector(job, cache)
    data = batch.measurements()
    det, run_s = timed_run(detector, data)

    warmup, ref_start, _, t_monitor = decision_windows(job.decision)
    tr = batch.trials
    labelled = tr["labelled"].to_numpy(bool)
    kinds = tr["fault_kind"].where(labelled, "none")
    faulty_onsets = tr["onset_s"][labelled & (kinds != "none").to_numpy()].dropna()
    nominal_onset = float(np.median(faulty_onsets)) if len(faulty_onsets) else None
    scored = batch.select(np.arange(batch.n_trials))
    scored.trials = tr.assign(fault_kind=kinds)
    labels = {"method": detector.name,
              "plant": job.plant_label or choices.get("plant", job.plant.name),
              "variability": "recorded",
              "decision": (choices.get("decision", "none")
                           if job.decision and takes_decision(detector) else "none"),
              "conditions": "recorded", "level": "custom"}
    rows = trial_rows(det, scored, labels, job.metrics, t_monitor, ref_start, nominal_onset)
    rows["index"] = tr["index"].to_numpy()
    monitored_h = (batch.n_samples * batch.dt_s - t_monitor) / 3600.0
    if labelled.all():
        agg = summarize(rows, monitored_h)
    else:
        agg = {k: None for k in summarize(rows, monitored_h)}  # the keys, from the unblanked rows
        agg.update(n_trials=0, n_faulty=0, n_healthy=0, n_not_ok=0)
    for col in LABEL_DEPENDENT:
        rows[col] = rows[col].astype(object)
        rows.loc[~labelled, col] = None
    if labelled.any() and not labelled.all():
        agg = summarize(rows[labelled].reset_index(drop=True), monitored_h)
    found = sorted(set(kinds[labelled]) - {"none"})
    fault_kind = ("unlabelled" if not labelled.any() else
                  (found[0] if len(found) == 1 else ("none" if not found else "mixed")))
    coefficient = rows["coefficient_m3pspa"][labelled].dropna()
    coefficient = coefficient[coefficient > 0]
    summary = {
        "method": detector.name, "fault_kind": fault_kind, "level": "custom",
        "coefficient_m3pspa": float(coefficient.iloc[0]) if len(coefficient.unique()) == 1 else None,
        **agg, "n_unlabelled": int((~labelled).sum()),
        "n_bad_samples": int(tr["n_bad_samples"].sum()),  # skipped (methods.bad_samples)
        "fit_s": fit_s, "fit_from_cache": from_cache, "run_s": run_s,
        "us_per_sample_per_trial": us_per_sample_per_trial(run_s, data.n_trials, data.n_samples),
        "calibrated_on": ("recordings: " + ",".join(map(str, job.calibration_data))
                          if job.calibration_data else f"simulated: {job.calibration_trials} healthy trials"),
        "data": [str(p) for p in job.data],
        "benchmark_version": BENCHMARK_VERSION, "simulator_version": SIMULATOR_VERSION,
        "config_hash": config_hash(job.raw), "config": job.raw,
    }
    return Evaluation(rows, summary, scored, det, state_path)


def timeline(det, t_s, i: int) -> pd.DataFrame:
    """The alarm and isolation changes of trial i: one row per change (and the first sample)."""
    alarm = det.alarm[i].astype(np.int8)
    iso = det.isolated[i].astype(np.int16)
    change = np.flatnonzero((np.diff(alarm) != 0) | (np.diff(iso) != 0)) + 1
    idx = np.concatenate([[0], change])
    stat = det.statistic[i]
    out = {"t_s": t_s[idx], "alarm": alarm[idx].astype(bool),
           "isolated_kind": [ALL_KINDS[c] if 0 <= c < len(ALL_KINDS) else ("" if c < 0 else str(c)) for c in iso[idx]]}
    for c in range(stat.shape[1]):
        out[f"statistic_{c}"] = stat[idx, c]
    return pd.DataFrame(out)


def write_timelines(ev, out_dir: Path, figures: bool = True) -> list:
    """timeline_<trial>.csv for every unlabelled trial, and figures/timeline_<trial>.png beside
    when `figures` (the job's `figures` key)."""
    tr = ev.batch.trials
    det = ev.detections
    t = ev.batch.t_s
    written = []
    cfg = ev.summary.get("config") or {}
    for i in np.flatnonzero(~tr["labelled"].to_numpy(bool)):
        name = str(tr["trial"].iloc[i]).replace("/", "_")
        csv = out_dir / f"timeline_{name}.csv"
        timeline(det, t, i).to_csv(csv, index=False, float_format="%.10g")
        written.append(csv)
        if not figures:
            continue
        plt = pyplot()
        method = ev.summary["method"]
        rule = str(ev.rows["decision"].iloc[i]) if "decision" in ev.rows else None
        who = method if rule in (None, "none") else f"{method} / {rule}"
        title = f"{who} on {tr['source'].iloc[i]}, trial {tr['trial'].iloc[i]} (unlabelled)"
        fig = timeline_figure(plt, np.asarray(t, np.float64), det, i, title, method, rule,
                              cfg.get("decision") or {}, cfg.get("metrics") or {})
        (out_dir / "figures").mkdir(parents=True, exist_ok=True)
        png = out_dir / "figures" / f"timeline_{name}.png"
        fig.savefig(png, dpi=DPI)
        plt.close(fig)
        written.append(png)
    return written
