"""task=evaluate: calibrate a method on healthy trials, run it on N faulty and N healthy
evaluation trials, and write `trials.csv`, `summary.json`, `detector.npz` and `figures/`."""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np

from benchmark.chunked_trials import simulate_with_progress
from benchmark.digests import config_hash
from benchmark.evaluation import Evaluation, timed_run
from benchmark.figure_worker import FigureWorker
from benchmark.fitted import fitted_detector, takes_decision
from benchmark.metrics import us_per_sample_per_trial
from benchmark.protocol import BENCHMARK_VERSION, ROLE_EVAL_FAULTY, ROLE_EVAL_HEALTHY, decision_windows
from benchmark.reports.paper import TABLE2
from benchmark.rows import summarize, trial_rows
from benchmark.tasks.recorded import evaluate_recordings, write_timelines
from datasets.batch import TrialBatch
from datasets.cache import TrialCache
from datasets.scenario import SIMULATOR_VERSION
from datasets.simulator import trial_faults

__all__ = ["PAPER_METHODS", "evaluate", "healthy_onsets", "print_summary", "run_evaluate", "write_detector_json"]

# the methods whose statistic is the paper's (its EKF, working or as printed): only these are
# printed beside Table 2's pressures
PAPER_METHODS = ("ekf", "ekf_paper")


def healthy_onsets(job, k: int) -> np.ndarray:
    """(k,) onsets (s) at which the change windows of the batch's healthy trials (its last
    `job.trials` rows) are placed: the onset each would have drawn had it the job's fault (the
    fault's onset, or its draw from the range from the healthy trial's own draw stream), so a
    healthy trial's windows are distributed as the faulty trials' are. NaN on the other rows."""
    out = np.full(k, np.nan)
    for j, i in enumerate(range(job.trials)):
        leaks, nonleak = trial_faults(job.scenario, job.seed, ROLE_EVAL_HEALTHY, i, job.split)
        out[k - job.trials + j] = min(f.onset_s for f in leaks + nonleak)
    return out


def evaluate(job, choices: dict, cache=None) -> Evaluation:
    """Calibrate (or load) the job's detector, run it on N faulty (role 2) and N healthy (role 5)
    evaluation trials, and score every trial."""
    cache = cache if cache is not None else TrialCache(job.cache_dir)
    if getattr(job, "data", ()):  # the user's recordings
        return evaluate_recordings(job, choices, cache)
    detector, fit_s, from_cache, state_path = fitted_detector(job, cache)
    fault_kind = job.fault.get("kind", "none")
    parts = []
    if fault_kind != "none":
        parts.append(simulate_with_progress(job.scenario, job.seed, ROLE_EVAL_FAULTY, job.trials,
                                            cache, job.progress, "faulty trials", split=job.split))
    parts.append(simulate_with_progress(job.healthy, job.seed, ROLE_EVAL_HEALTHY, job.trials,
                                        cache, job.progress, "healthy trials", split=job.split))
    batch = TrialBatch.concat(parts) if len(parts) > 1 else parts[0]
    data = batch.measurements()
    det, run_s = timed_run(detector, data)

    warmup, ref_start, _, t_monitor = decision_windows(job.decision)
    nominal_onset = None  # no fault: the healthy trials' change columns stay empty
    if job.scenario.leaks or job.scenario.nonleak_faults:
        nominal_onset = healthy_onsets(job, batch.n_trials)
    labels = {"split": job.split, "method": detector.name, "plant": choices.get("plant", job.plant.name),
              "variability": choices.get("variability", "custom"),
              "decision": (choices.get("decision", "none")
                           if job.decision and takes_decision(detector) else "none"),
              "conditions": job.scenario.conditions.label, "level": job.level}
    rows = trial_rows(det, batch, labels, job.metrics, t_monitor, ref_start, nominal_onset)
    agg = summarize(rows, (job.scenario.duration_s - t_monitor) / 3600.0)
    coefficient = rows["coefficient_m3pspa"].dropna()
    summary = {
        "method": detector.name, "fault_kind": fault_kind, "level": job.level, "split": job.split,
        "coefficient_m3pspa": float(coefficient.iloc[0]) if len(coefficient) else None,
        **agg,
        "fit_s": fit_s, "fit_from_cache": from_cache, "run_s": run_s,
        "us_per_sample_per_trial": us_per_sample_per_trial(run_s, data.n_trials, data.n_samples),
        "benchmark_version": BENCHMARK_VERSION, "simulator_version": SIMULATOR_VERSION,
        "config_hash": config_hash(job.raw), "config": job.raw,
    }
    return Evaluation(rows, summary, batch, det, state_path)


def run_evaluate(job, choices: dict, hydra_cfg):
    out_dir = Path(hydra_cfg.runtime.output_dir)
    summary_path = out_dir / "summary.json"
    if summary_path.exists():
        try:
            done = json.loads(summary_path.read_text())
            if done.get("config_hash") == config_hash(job.raw):
                print(f"skip: {out_dir} already has this job's summary.json", file=sys.stderr)
                return done
        except (OSError, ValueError):
            pass
    draw = job.raw.get("figures", True)
    # forked before the evaluation: matplotlib's import runs beside it on the other core
    with FigureWorker(enabled=draw) as worker:
        ev = evaluate(job, choices)
        out_dir.mkdir(parents=True, exist_ok=True)
        ev.rows.to_csv(out_dir / "trials.csv", index=False, float_format="%.10g")
        shutil.copyfile(ev.state_path, out_dir / "detector.npz")
        write_detector_json(job, out_dir / "detector.json")
        if "labelled" in ev.batch.trials and not ev.batch.trials["labelled"].all():
            write_timelines(ev, out_dir, figures=draw)
        if draw:
            worker.draw(ev.batch, ev.detections, out_dir / "figures", job.decision or {},
                        job.metrics, rows=ev.rows)
    tmp = summary_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(ev.summary, indent=2, default=str))
    tmp.replace(summary_path)  # written last: its presence marks a finished job
    print_summary(ev.summary, ev.rows)
    wrote = "trials.csv, summary.json, detector.npz" + (", figures/" if job.raw.get("figures", True) else "")
    print(f"wrote {out_dir}/{wrote}", file=sys.stderr)
    return ev.summary


def write_detector_json(job, path: Path) -> None:
    """What rebuilds `detector.npz` into a detector (task=monitor): the method and decision
    config, the plant and the sample rate."""
    path.write_text(json.dumps({"method": job.method, "decision": job.decision,
                                "plant": job.plant.to_dict(),
                                "sample_rate_hz": job.scenario.sample_rate_hz}, indent=2, default=str))


def _fmt(v, scale=1.0, digits=3):
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v / scale:.{digits}f}"


def print_summary(s: dict, rows) -> None:
    print(f"\n{s['method']} on {s['fault_kind']} ({s['level']}): {s['n_faulty']} faulty, "
          f"{s['n_healthy']} healthy trials; fit {s['fit_s']:.1f} s"
          f"{' (cached)' if s['fit_from_cache'] else ''}, run {s['run_s']:.2f} s "
          f"({s['us_per_sample_per_trial']:.2f} us/sample/trial)")
    print(f"  detection rate {_fmt(s['detection_rate'])}, median delay {_fmt(s['median_detection_delay_s'])} s, "
          f"isolation accuracy {_fmt(s['isolation_accuracy'])}, false-alarm rate {_fmt(s['false_alarm_rate'])} "
          f"({_fmt(s['false_alarms_per_h'], digits=2)} per h), early alarms {_fmt(s['early_alarm_rate'])}")
    if s.get("n_nonleak"):  # not a leak: its alarms are not detections
        print(f"  {s['fault_kind']} (not a leak): alarm rate {_fmt(s['nonleak_alarm_rate'])}, "
              f"false isolation (a leak isolated) rate {_fmt(s['false_isolation_rate'])}")
    if s["n_faulty"]:
        decision = str(rows["decision"].iloc[0]) if len(rows) else "none"
        if decision == "ma":
            # the paper's quantity: the 4 s moving average of |e| per chamber, in 1e5 Pa
            line = (f"  change of the moving average of |e| (1e5 Pa; after-window cut at end-stop "
                    f"contact), p1 / p2: {_fmt(s['mean_change_p1_pa'], 1e5)} / "
                    f"{_fmt(s['mean_change_p2_pa'], 1e5)}")
            paper = TABLE2.get((s["fault_kind"], s["level"]))
            if paper and s["method"] in PAPER_METHODS:
                line += f"   paper: p1 {paper[2] / 1e5:.3f}, p2 {paper[3] / 1e5:.3f}"
        else:
            line = (f"  change of the decision statistic ({decision}: channels 0 / 1, its own "
                    f"unit; after-window cut at end-stop contact): "
                    f"{_fmt(s['mean_change_p1_pa'], digits=3)} / "
                    f"{_fmt(s['mean_change_p2_pa'], digits=3)}")
        print(line)
        faulty = rows[rows.fault_kind != "none"]
        est = faulty["estimated_leak_lpm"].to_numpy(dtype=float)
        if np.isfinite(est).any():
            print(f"  estimated leak {np.nanmean(est):.4f} L/min (mean over faulty trials), "
                  f"injected {np.nanmean(faulty['mean_leak_lpm'].to_numpy(dtype=float)):.4f} L/min")
        f = faulty
        scale = 1e5 if decision == "ma" else 1.0
        # each trial's own onset: drawn per trial when fault.onset_s is a range
        print("  trial  onset_s  detected  delay_s  isolated     change_0   change_1   end_stop_s  status")
        for _, r in f.iterrows():
            print(f"  {r['index']:5d}  {_fmt(r['onset_s'], digits=2):>7s}  {str(r['detected']):8s}  "
                  f"{_fmt(r['detection_delay_s']):>7s}  "
                  f"{r['isolated_kind'] or '-':11s}  {_fmt(r['change_p1_pa'], scale):>9s}  "
                  f"{_fmt(r['change_p2_pa'], scale):>9s}  {_fmt(r['end_stop_s'], digits=1):>10s}  {r['status']}")
