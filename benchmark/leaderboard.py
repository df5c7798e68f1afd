"""The leaderboard of a sweep: every job's `trials.csv` and `summary.json` into tables.

`python -m benchmark.reports.leaderboard DIR` recomputes it from a sweep directory (the
multirun callback, `benchmark.callbacks.LeaderboardCallback`, calls the same `build` and
`write`). It writes, in DIR:

- `leaderboard.csv`: one row per method (and plant, variability, decision, conditions, when a
  sweep varies them): status, detection rate, false-alarm rate, median detection delay,
  isolation accuracy (each with a bootstrap 95% interval), AUROC of the trial score (healthy
  vs faulty), per leak kind the level monotonicity (Spearman rho of coefficient vs
  fault_size_indicator, with >= 4 levels) and the minimum detectable leak (coefficient and
  L/min, detected within `metrics.mdl_within_s` in >= `metrics.mdl_rate` of trials), and the
  cost in microseconds per sample per trial (median over the method's jobs' summary.json);
- `leaderboard_cases.csv`: one row per job, i.e. method x kind x level, with its status;
- `leaderboard_jobs.csv`: every job of the sweep, its directory, status and why;
- `leaderboard.md`: the same as Markdown tables.

Every job of the sweep is listed (`benchmark.sweep_dir`): a job that never wrote its
directory, raised, or left no `summary.json`/`trials.csv` is `status=error`; a job whose trials
include `diverged` or `error` rows carries the worst of them. Other directories in DIR (an
earlier grid's) are not part of the sweep and are ignored (counted).

Pooling: a method's headline figures pool every leak trial (external_1, external_2, internal)
of its jobs (a non-leak kind only gets its per-kind table); its healthy trials are the same N
trials in every job (shared by seed, role 5), counted once. Intervals are percentile
bootstraps over trials (`metrics.bootstrap_ci`, 1000 resamples, seed 0). Exit status of the
command: 1 if any job has status error, else 0.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from benchmark import metrics as M
from benchmark.protocol import decision_windows
from benchmark.rows import COLUMNS, false_alarm_counts
from benchmark.sweep_dir import GROUP, STATUS_ORDER, load_multirun_cfg, override_map, sweep_jobs
from datasets.faults import KINDS

__all__ = ["LEAK_KINDS", "Leaderboard", "build", "to_markdown", "write"]

LEAK_KINDS = ("external_1", "external_2", "internal")
N_BOOT = 1000
CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


# --------------------------------------------------------------------------------------------
# Aggregation (the metric definitions are benchmark.metrics')
# --------------------------------------------------------------------------------------------
def _flags(col) -> np.ndarray:
    def one(v):
        if isinstance(v, str):
            return v.strip().lower() == "true"
        return bool(v) if v is not None and v == v else False
    return np.array([one(v) for v in col], dtype=bool)


def _codes(kinds) -> np.ndarray:
    return np.array([KINDS.index(k) if isinstance(k, str) and k in KINDS else -1 for k in kinds])


def _nan(v):
    return float("nan") if v is None else float(v)


def _monitored_h(summary: dict | None, duration_s: float) -> float:
    """Healthy monitored hours per trial: after max(warm-up, reference end), as summary.json."""
    cfg = (summary or {}).get("config") or {}
    return (float(duration_s) - decision_windows(cfg.get("decision"))[3]) / 3600.0


def _metrics_cfg(jobs, mcfg) -> dict:
    for j in jobs:
        m = ((j.summary or {}).get("config") or {}).get("metrics")
        if m:
            return dict(m)
    m = OmegaConf.select(mcfg, "metrics") if mcfg is not None else None
    if m is not None:
        return OmegaConf.to_container(m, resolve=True)
    return dict(OmegaConf.load(CONF_DIR / "metrics" / "default.yaml"))


def _with_ci(out: dict, name: str, value: float, values, statistic=np.mean) -> None:
    out[name] = value
    lo, hi = M.bootstrap_ci(values, statistic, n_boot=N_BOOT) if np.size(values) else (np.nan, np.nan)
    out[name + "_lo"], out[name + "_hi"] = lo, hi


def _faulty_scores(f: pd.DataFrame) -> dict:
    """The per-trial quantities of faulty rows that the aggregates use."""
    det = _flags(f["detected"])
    delay = f["detection_delay_s"].to_numpy(float)
    true = _codes(f["fault_kind"])
    iso = _codes(f["isolated_kind"])
    return {"det": det, "delay": delay, "true": true, "iso": iso}


def _case_row(labels: dict, f: pd.DataFrame, healthy: pd.DataFrame, within_s: float) -> dict:
    s = _faulty_scores(f)
    row = dict(labels)
    row["n_faulty"] = int(len(f))
    row["mean_leak_lpm"] = float(np.nanmean(f["mean_leak_lpm"])) if len(f) else np.nan
    row["detection_rate"] = M.detection_rate(s["det"]) if len(f) else np.nan
    row["detected_within_rate"] = float(np.mean(s["det"] & (np.nan_to_num(s["delay"], nan=np.inf) <= within_s))) \
        if len(f) else np.nan
    d = s["delay"][s["det"]]
    row["median_detection_delay_s"] = float(np.median(d)) if d.size else np.nan
    row["isolation_accuracy"] = M.isolation_accuracy(s["true"], s["iso"], s["det"]) if len(f) else np.nan
    row["early_alarm_rate"] = float(_flags(f["early_alarm"]).mean()) if len(f) else np.nan
    row["auroc"] = M.auroc(healthy["score"].to_numpy(float), f["score"].to_numpy(float)) \
        if len(f) and len(healthy) else np.nan
    row["mean_change_p1_pa"] = float(np.nanmean(f["change_p1_pa"])) if len(f) and f["change_p1_pa"].notna().any() else np.nan
    row["mean_change_p2_pa"] = float(np.nanmean(f["change_p2_pa"])) if len(f) and f["change_p2_pa"].notna().any() else np.nan
    return row


@dataclass
class Leaderboard:
    sweep_dir: Path
    methods: pd.DataFrame
    cases: pd.DataFrame
    jobs: pd.DataFrame
    ignored_dirs: list
    metrics_cfg: dict
    varying: list  # GROUP columns besides method that take more than one value

    def failed_jobs(self) -> list[tuple[str, str]]:
        bad = self.jobs[self.jobs["status"] == "error"]
        return [(r["job"], r["detail"]) for _, r in bad.iterrows()]


def build(sweep_dir, multirun_cfg=None) -> Leaderboard | None:
    """The leaderboard of the sweep in `sweep_dir`; None for a sweep of non-evaluate jobs."""
    sweep_dir = Path(sweep_dir)
    mcfg = multirun_cfg if multirun_cfg is not None else load_multirun_cfg(sweep_dir)
    jobs, ignored = sweep_jobs(sweep_dir, mcfg)
    task = OmegaConf.select(mcfg, "task.name") if mcfg is not None else "evaluate"
    if jobs and all(override_map(j.overrides).get("task", task) == "export" for j in jobs):
        return None
    mcfg_metrics = _metrics_cfg(jobs, mcfg)
    within = float(mcfg_metrics.get("mdl_within_s", 5.0))
    mdl_rate = float(mcfg_metrics.get("mdl_rate", 0.95))

    # every job's rows, with its job name and monitored hours per healthy trial
    parts = []
    for j in jobs:
        if j.rows is not None and len(j.rows):
            r = j.rows.copy()
            r["job"] = j.name
            r["monitored_h"] = _monitored_h(j.summary, float(r["duration_s"].iloc[0]))
            parts.append(r)
    all_rows = pd.concat(parts, ignore_index=True) if parts else \
        pd.DataFrame(columns=list(COLUMNS) + ["job", "monitored_h"])
    for c in GROUP:
        all_rows[c] = all_rows[c].astype(str) if len(all_rows) else all_rows[c]

    def key_of(labels):
        return tuple(str(labels.get(c, "")) for c in GROUP)

    groups = {}
    for j in jobs:
        groups.setdefault(key_of(j.labels), []).append(j)

    def healthy_of(key):
        if not len(all_rows):
            return all_rows
        sel = np.array(all_rows["fault_kind"] == "none", dtype=bool)
        for c, v in zip(GROUP, key):
            sel &= np.array(all_rows[c] == v, dtype=bool)
        h = all_rows[sel]
        # the same healthy trial in every job of the method: count it once (a trial is named by
        # its split too, where the rows have one: dev and test trials of one index differ)
        subset = ["seed", "split", "role", "index", "duration_s"] if "split" in h else ["seed", "role", "index", "duration_s"]
        return h.drop_duplicates(subset=subset, keep="first")

    def faulty_of(key, job_names=None):
        if not len(all_rows):
            return all_rows
        sel = np.array(all_rows["fault_kind"] != "none", dtype=bool)
        for c, v in zip(GROUP, key):
            sel &= np.array(all_rows[c] == v, dtype=bool)
        if job_names is not None:
            sel &= np.array(all_rows["job"].isin(job_names), dtype=bool)
        return all_rows[sel]

    # ---- cases: one row per job (method x kind x level) ------------------------------------
    case_rows = []
    for j in jobs:
        key = key_of(j.labels)
        f = faulty_of(key, [j.name]) if j.rows is not None else all_rows.iloc[0:0]
        row = _case_row({c: v for c, v in zip(GROUP, key)} | {
            "fault_kind": j.labels.get("fault_kind"), "level": j.labels.get("level"),
            "coefficient_m3pspa": j.labels.get("coefficient_m3pspa")},
            f, healthy_of(key) if j.rows is not None else all_rows.iloc[0:0], within)
        row.update(status=j.status, detail=j.detail, job=j.name)
        if j.rows is not None and len(f) == 0:
            row["n_faulty"] = 0
        case_rows.append(row)
    cases = pd.DataFrame(case_rows)

    # ---- methods --------------------------------------------------------------------------
    method_rows = []
    for key, gjobs in sorted(groups.items()):
        f = faulty_of(key)
        # headline figures are over leak trials; a non-leak fault (a bias, a supply drop) has its own rates
        f = f[f["fault_kind"].isin(LEAK_KINDS)] if len(f) else f
        h = healthy_of(key)
        out = {c: v for c, v in zip(GROUP, key)}
        worst = max((j.status for j in gjobs), key=lambda s: STATUS_ORDER.get(s, 2))
        out["status"] = worst
        out["n_jobs"] = len(gjobs)
        out["n_jobs_error"] = sum(j.status == "error" for j in gjobs)
        out["n_faulty"] = int(len(f))
        out["n_healthy"] = int(len(h))
        out["n_not_ok"] = int((f["status"] != "ok").sum() + (h["status"] != "ok").sum()) if len(f) + len(h) else 0
        s = _faulty_scores(f) if len(f) else None
        if s is not None:
            _with_ci(out, "detection_rate", M.detection_rate(s["det"]), s["det"].astype(float))
        else:
            _with_ci(out, "detection_rate", np.nan, [])
        if len(h):
            fa = _flags(h["false_alarm"])
            _with_ci(out, "false_alarm_rate", M.false_alarm_rate(fa), fa.astype(float))
            out["false_alarms_per_h"] = M.false_alarms_per_h(int(false_alarm_counts(h["false_alarm"]).sum()),
                                                            float(h["monitored_h"].sum()))
        else:
            _with_ci(out, "false_alarm_rate", np.nan, [])
            out["false_alarms_per_h"] = np.nan
        if s is not None:
            d = s["delay"][s["det"]]
            _with_ci(out, "median_detection_delay_s", float(np.median(d)) if d.size else np.nan, d, np.median)
            leak = np.isin(s["true"], M.LEAK_CODES) & s["det"]
            _with_ci(out, "isolation_accuracy", M.isolation_accuracy(s["true"], s["iso"], s["det"]),
                     (s["iso"] == s["true"])[leak].astype(float))
        else:
            _with_ci(out, "median_detection_delay_s", np.nan, [])
            _with_ci(out, "isolation_accuracy", np.nan, [])
        out["auroc"] = M.auroc(h["score"].to_numpy(float), f["score"].to_numpy(float)) if len(f) and len(h) else np.nan
        us = [_nan(j.summary.get("us_per_sample_per_trial")) for j in gjobs if j.summary]
        out["us_per_sample_per_trial"] = float(np.nanmedian(us)) if us and np.isfinite(us).any() else np.nan
        for kind in LEAK_KINDS:
            fk = f[f["fault_kind"] == kind] if len(f) else f
            if len(fk):
                sk = _faulty_scores(fk)
                trend = M.level_monotonicity(fk["coefficient_m3pspa"].to_numpy(float),
                                             fk["fault_size_indicator"].to_numpy(float),
                                             np.where(sk["det"], sk["delay"], np.nan))
                within_flags = sk["det"] & (np.nan_to_num(sk["delay"], nan=np.inf) <= within)
                mdl_c, mdl_l = M.minimum_detectable_leak(fk["coefficient_m3pspa"].to_numpy(float),
                                                         fk["mean_leak_lpm"].to_numpy(float),
                                                         within_flags, mdl_rate)
                out[f"n_levels_{kind}"] = int(trend.levels.size)
                out[f"level_rho_{kind}"] = trend.spearman_rho
                out[f"delay_nonincreasing_{kind}"] = trend.delay_nonincreasing
                out[f"mdl_coefficient_m3pspa_{kind}"] = mdl_c
                out[f"mdl_lpm_{kind}"] = mdl_l
            else:
                out[f"n_levels_{kind}"] = 0
                out[f"level_rho_{kind}"] = np.nan
                out[f"delay_nonincreasing_{kind}"] = None
                out[f"mdl_coefficient_m3pspa_{kind}"] = np.nan
                out[f"mdl_lpm_{kind}"] = np.nan
        method_rows.append(out)
    methods = pd.DataFrame(method_rows)

    job_table = pd.DataFrame([{"num": j.num, "job": j.name, "status": j.status, "detail": j.detail,
                               "method": j.labels.get("method"), "fault_kind": j.labels.get("fault_kind"),
                               "level": j.labels.get("level"),
                               "overrides": " ".join(j.overrides)} for j in jobs],
                             columns=["num", "job", "status", "detail", "method", "fault_kind", "level", "overrides"])
    varying = [c for c in GROUP[1:] if len(methods) and methods[c].nunique() > 1]
    return Leaderboard(sweep_dir, methods, cases, job_table, ignored,
                       {"mdl_within_s": within, "mdl_rate": mdl_rate}, varying)


# --------------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------------
def write(board: Leaderboard, out_dir=None) -> None:
    out_dir = Path(out_dir if out_dir is not None else board.sweep_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    board.methods.to_csv(out_dir / "leaderboard.csv", index=False, float_format="%.6g")
    board.cases.to_csv(out_dir / "leaderboard_cases.csv", index=False, float_format="%.6g")
    board.jobs.to_csv(out_dir / "leaderboard_jobs.csv", index=False)
    (out_dir / "leaderboard.md").write_text(to_markdown(board))


def _f(v, digits=3, scale=1.0):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    return f"{float(v) / scale:.{digits}f}"


def _ci(r, name, digits=3):
    v = r.get(name)
    if v is None or not np.isfinite(v):
        return "-"
    lo, hi = r.get(name + "_lo"), r.get(name + "_hi")
    if lo is None or not np.isfinite(lo):
        return _f(v, digits)
    return f"{_f(v, digits)} [{_f(lo, digits)}, {_f(hi, digits)}]"


def _coef(v):
    return "-" if v is None or not np.isfinite(v) else f"{v:.3g}"


def _table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def to_markdown(board: Leaderboard, title: str | None = None, heading: str = "##") -> str:
    m, c = board.methods, board.cases
    sub = heading + "#"
    lines = []
    if title is not None:
        lines += [f"{heading} {title}", ""]
    n_err = int((board.jobs["status"] == "error").sum())
    lines.append(f"{len(board.jobs)} jobs ({n_err} error, "
                 f"{int((board.jobs['status'] == 'diverged').sum())} with diverged trials); "
                 f"headline figures pool all fault cases of the sweep; a method's healthy trials are "
                 f"shared by its jobs and counted once; [95% percentile-bootstrap intervals over "
                 f"trials: [p, p] when every trial agrees, e.g. no false alarm in n trials, which "
                 f"only bounds the rate below about 3/n].")
    lines.append("")
    extra = board.varying
    kinds = [k for k in LEAK_KINDS if (c["fault_kind"] == k).any()] if len(c) else []
    header = ["method"] + extra + ["status", "detection rate", "false-alarm rate", "FA/h",
                                   "median delay (s)", "isolation accuracy", "AUROC",
                                   "level rho (" + "/".join(_short(k) for k in kinds) + ")",
                                   "MDL L/min (" + "/".join(_short(k) for k in kinds) + ")",
                                   "us/sample", "trials (faulty/healthy)"]
    rows = []
    for _, r in m.iterrows():
        rows.append([r["method"]] + [r[e] for e in extra] + [
            r["status"] + (f" ({r['n_jobs_error']}/{r['n_jobs']} jobs)" if r["n_jobs_error"] else ""),
            _ci(r, "detection_rate"), _ci(r, "false_alarm_rate"), _f(r["false_alarms_per_h"], 2),
            _ci(r, "median_detection_delay_s", 2), _ci(r, "isolation_accuracy"), _f(r["auroc"]),
            " / ".join(_f(r.get(f"level_rho_{k}"), 2) for k in kinds),
            " / ".join(_f(r.get(f"mdl_lpm_{k}"), 3) for k in kinds),
            _f(r["us_per_sample_per_trial"], 2), f"{r['n_faulty']}/{r['n_healthy']}"])
    lines += [f"{sub} Methods", "", _table(header, rows), ""]
    lines.append(f"Level rho: Spearman rank correlation of coefficient vs fault_size_indicator "
                 f"(needs >= 4 levels of the kind, '-' otherwise). MDL: minimum detectable leak, the "
                 f"smallest coefficient of the sweep's grid (and every larger one) detected within "
                 f"{board.metrics_cfg['mdl_within_s']:g} s in >= {board.metrics_cfg['mdl_rate']:.0%} "
                 f"of its trials, as the mean leak flow; '-' if the largest fails.")
    lines.append("")
    # per method and kind: monotonicity and MDL with coefficients
    kk = []
    for _, r in m.iterrows():
        for k in kinds:
            kk.append([r["method"]] + [r[e] for e in extra] + [
                k, r.get(f"n_levels_{k}", 0), _f(r.get(f"level_rho_{k}"), 3),
                _f(r.get(f"delay_nonincreasing_{k}")) if r.get(f"delay_nonincreasing_{k}") is not None else "-",
                _coef(r.get(f"mdl_coefficient_m3pspa_{k}")), _f(r.get(f"mdl_lpm_{k}"), 3)])
    if kk:
        lines += [f"{sub} Levels and minimum detectable leak", "",
                  _table(["method"] + extra + ["kind", "levels", "Spearman rho", "delay non-increasing",
                                               "MDL coefficient (m^3/(s Pa))", "MDL (L/min)"], kk), ""]
    # per kind: method x level, one row per job
    for k in kinds + [k for k in sorted(c["fault_kind"].dropna().astype(str).unique()) if k not in kinds] \
            if len(c) else []:
        ck = c[c["fault_kind"] == k].sort_values(["method", "coefficient_m3pspa", "level"], na_position="last")
        rows = []
        for _, r in ck.iterrows():
            rows.append([r["method"]] + [r[e] for e in extra] + [
                r["level"], _coef(r["coefficient_m3pspa"]), _f(r["mean_leak_lpm"], 3), r["status"],
                r["n_faulty"], _f(r["detection_rate"]), _f(r["median_detection_delay_s"], 2),
                _f(r["isolation_accuracy"]), _f(r["auroc"]), _f(r["early_alarm_rate"]),
                _f(r["mean_change_p1_pa"], 3, 1e5), _f(r["mean_change_p2_pa"], 3, 1e5)])
        lines += [f"{sub} {k}", "",
                  _table(["method"] + extra + ["level", "coefficient", "leak (L/min)", "status", "faulty trials",
                                               "detection rate", "median delay (s)", "isolation accuracy",
                                               "AUROC", "early alarms", "change p1 (1e5 Pa)",
                                               "change p2 (1e5 Pa)"], rows), ""]
    bad = board.jobs[board.jobs["status"] != "ok"]
    lines += [f"{sub} Jobs", ""]
    if len(bad):
        lines += [_table(["job", "status", "detail"], [[r["job"], r["status"], r["detail"]] for _, r in bad.iterrows()]), ""]
    else:
        lines += [f"All {len(board.jobs)} jobs ok.", ""]
    if board.ignored_dirs:
        lines += [f"{len(board.ignored_dirs)} other directories in the sweep directory are not jobs of "
                  f"this sweep and were ignored.", ""]
    return "\n".join(lines).rstrip() + "\n"


def _short(kind: str) -> str:
    return {"external_1": "ext1", "external_2": "ext2", "internal": "int"}.get(kind, kind)
