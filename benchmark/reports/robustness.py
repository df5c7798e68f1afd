"""The robustness table: every registered method under each operating condition.

    python -m benchmark.reports.robustness                 # run sweep=robustness, then write the table
    python -m benchmark.reports.robustness --table-only    # rebuild the table from multirun/robustness

runs `python -m benchmark sweep=robustness` (conf/sweep/robustness.yaml: every method x every
leak at the low level, each non-leak fault (bias_p1, bias_p2, bias_x, supply_drop) and the
simultaneous leaks external_1 + internal, under the default scenario and each condition in
turn, detectors calibrated under the default conditions) into multirun/robustness/, then reads
every job's trials.csv and writes results/ROBUSTNESS.csv, results/ROBUSTNESS.md, the same rates
as heatmaps, results/ROBUSTNESS.png (`--figure-only` redraws it from the CSV), and the confusion
counts, results/ROBUSTNESS_CONFUSION.csv (`confusion_table`).

Metrics per method and condition, each with a 95 % percentile bootstrap interval
(`benchmark.metrics.bootstrap_ci`, over trials) and its change from the `default` condition
(bootstrap interval of the difference, the two sets of trials resampled independently):

- detection_rate: leak trials with a counted alarm after the onset;
- false_alarm_rate: healthy trials with a counted alarm after the warm-up;
- isolation_accuracy: detected leak trials whose majority isolated kind is the true kind;
- nonleak_alarm_rate: non-leak fault trials (bias_p1, bias_p2, bias_x, supply_drop) with a
  counted alarm after its onset; never a detection;
- false_isolation_rate: non-leak fault trials on which a leak kind was isolated (never correct);
- simultaneous_detection_rate: trials of the simultaneous case (external_1 with an internal
  leak from the same onset) with a counted alarm after the onset;
- simultaneous_isolation_accuracy: its detected trials whose majority isolated kind is one of
  the two leaks present (`SIMULTANEOUS_KINDS`). Its label (and so its summary.json's
  isolation_accuracy) names external_1 alone, the first listed of two leaks with one onset,
  though the internal leak carries most of the flow (Table 2's low internal coefficient is
  5.6 times external_1's): naming either leak is counted correct here, and the confusion counts
  show which one was named. Its trials are left out of the single-leak rates.

The confusion counts (`confusion_table`) are `benchmark.metrics.confusion_matrix` per method and
condition over the single-fault trials (8 x 8: true kind x isolated kind, "none" = no counted
alarm), plus a row of true kind `external_1+internal` for the simultaneous case.

Healthy trials are the same in every job of a method and condition (same seeds, same
calibration), so they are counted once.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark import metrics as M
from benchmark.provenance import command_line, stamp, updated_stamp, write_below_head
from benchmark.reports import update as table_update
from benchmark.sweep_grid import run_named_sweep
from benchmark.rows import false_alarm_counts
from datasets.faults import ALL_KINDS, NONLEAK_KINDS
from benchmark.protocol import decision_windows

__all__ = ["collect", "CONDITIONS", "CONFUSION", "CONFUSION_FIGURE", "confusion_figure",
           "confusion_table", "CONFUSION_DIR", "delta_ci", "method_confusion_figure",
           "write_method_confusion_figures", "FIGURE", "heatmap_figure", "HIGHER_IS_BETTER",
           "LEAK_KINDS", "main", "markdown", "METRICS", "N_BOOT", "PER_HOUR", "false_alarms_per_hour", "RESULTS", "ROOT", "SIMULTANEOUS", "SIMULTANEOUS_KINDS",
           "SWEEP_DIR", "table", "trial_values", "write", "write_confusion_figure",
           "replace_methods", "write_heatmaps", "write_sweep_tables"]

ROOT = Path(__file__).resolve().parents[2]
SWEEP_DIR = ROOT / "multirun" / "robustness"
RESULTS = ROOT / "results"
# the conditions of conf/sweep/robustness.yaml, as the trials' `conditions` column names them
# (the table's column order)
CONDITIONS = ("default", "load=spring", "load=mass", "load=force", "control=position", "drift=thermal",
              "signal=chirp")
LEAK_KINDS = ("external_1", "external_2", "internal")
METRICS = ("detection_rate", "false_alarm_rate", "isolation_accuracy", "nonleak_alarm_rate",
           "false_isolation_rate", "simultaneous_detection_rate", "simultaneous_isolation_accuracy")
PER_HOUR = "false_alarms_per_h"  # counted false alarms per monitored healthy hour (not a rate in [0, 1])
SIMULTANEOUS = "external_1+internal"  # the `case` of a job with fault.with_internal set
SIMULTANEOUS_KINDS = ("external_1", "internal")  # the leaks its trials hold
CONFUSION = "ROBUSTNESS_CONFUSION.csv"
CONFUSION_FIGURE = "ROBUSTNESS_CONFUSION.png"
CONFUSION_DIR = "confusion"  # one PNG per method, its conditions as panels
N_BOOT = 2000


def _condition(trials_csv: Path, rows: pd.DataFrame) -> pd.DataFrame:
    """The job's rows with the input signal in their condition when it is not the default
    sine (the held-out condition), and with their `case`: SIMULTANEOUS for the faulty trials of
    a job with a second, internal leak (`fault.with_internal`), else "". A trial's `conditions`
    names the operating-condition axes (load, control, drift) only, and its `fault_kind` the
    earliest leak, so the signal and the second leak are read from the job's summary.json."""
    rows = rows.assign(case="", monitored_h=np.nan)
    summary = trials_csv.parent / "summary.json"
    if not summary.exists():
        return rows
    config = json.loads(summary.read_text()).get("config", {})
    # a healthy trial's monitored hours: after max(warm-up, reference end), as summary.json counts
    t_mon = decision_windows(config.get("decision"))[3]
    if "duration_s" in rows:
        rows = rows.assign(monitored_h=(rows["duration_s"].astype(float) - t_mon) / 3600.0)
    if (config.get("fault") or {}).get("with_internal") is not None:
        rows = rows.assign(case=np.where(rows["fault_kind"] == "none", "", SIMULTANEOUS))
    kind = (config.get("signal") or {}).get("kind")
    if kind in (None, "sine"):
        return rows
    label = f"signal={kind}"
    return rows.assign(conditions=[label if c == "default" else f"{c},{label}"
                                   for c in rows["conditions"]])


def collect(sweep_dir: Path) -> pd.DataFrame:
    """Every job's trials.csv under sweep_dir (its condition with the job's input signal when it
    is not the default, `_condition`), healthy trials once per (method, condition)."""
    parts = [_condition(p, pd.read_csv(p, keep_default_na=False, na_values=[""]))
             for p in sorted(Path(sweep_dir).glob("**/trials.csv"))]
    if not parts:
        raise FileNotFoundError(f"no trials.csv under {sweep_dir}")
    rows = pd.concat(parts, ignore_index=True)
    healthy = rows["fault_kind"] == "none"
    h = rows[healthy].drop_duplicates(subset=["method", "conditions", "seed", "role", "index"])
    return pd.concat([rows[~healthy], h], ignore_index=True)


def _flag(col) -> np.ndarray:
    def one(v):
        if isinstance(v, str):
            return v.strip().lower() == "true"
        return bool(v) if v is not None and v == v else False
    return np.array([one(v) for v in col], dtype=bool)


def trial_values(rows: pd.DataFrame) -> dict:
    """metric -> 0/1 per-trial values (the trials each metric is a rate over)."""
    kind = rows["fault_kind"].to_numpy()
    iso = rows["isolated_kind"].fillna("").astype(str).to_numpy()
    det = _flag(rows["detected"])
    both = _simultaneous(rows)
    leak = np.isin(kind, LEAK_KINDS) & ~both
    nonleak = np.isin(kind, NONLEAK_KINDS)
    healthy = kind == "none"
    return {
        "detection_rate": det[leak].astype(float),
        "false_alarm_rate": _flag(rows["false_alarm"])[healthy].astype(float),
        "isolation_accuracy": (iso[leak & det] == kind[leak & det]).astype(float),
        "nonleak_alarm_rate": det[nonleak].astype(float),
        "false_isolation_rate": np.isin(iso[nonleak], LEAK_KINDS).astype(float),
        "simultaneous_detection_rate": det[both].astype(float),
        "simultaneous_isolation_accuracy": np.isin(iso[both & det], SIMULTANEOUS_KINDS).astype(float),
    }


def _simultaneous(rows: pd.DataFrame) -> np.ndarray:
    """(k,) bool: the trials of the simultaneous case (`_condition`)."""
    if "case" not in rows:
        return np.zeros(len(rows), dtype=bool)
    return rows["case"].fillna("").astype(str).to_numpy() == SIMULTANEOUS


def _alarmed(rows: pd.DataFrame) -> np.ndarray:
    """(k,) bool: a counted alarm: a detection on a faulty trial, a false alarm on a healthy one."""
    healthy = rows["fault_kind"].to_numpy() == "none"
    return np.where(healthy, _flag(rows["false_alarm"]), _flag(rows["detected"]))


def _codes(kinds) -> np.ndarray:
    return np.array([ALL_KINDS.index(k) if isinstance(k, str) and k else -1 for k in kinds])


def confusion_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Confusion counts per (method, conditions), long form: method, conditions, true_kind,
    isolated_kind, count. Each (method, conditions) has the 64 cells of
    `benchmark.metrics.confusion_matrix` over its single-fault trials (healthy ones counted
    once, as in `table`), then the 8 cells of the simultaneous case's row, true_kind
    SIMULTANEOUS, where it has trials."""
    out = []
    for (method, cond), g in rows.groupby(["method", "conditions"], sort=True):
        both = _simultaneous(g)
        iso, alarmed = _codes(g["isolated_kind"].fillna("").astype(str)), _alarmed(g)
        cm = M.confusion_matrix(_codes(g["fault_kind"])[~both], iso[~both], alarmed[~both])
        cells = [(ALL_KINDS[i], ALL_KINDS[j], int(cm[i, j]))
                 for i in range(len(ALL_KINDS)) for j in range(len(ALL_KINDS))]
        if both.any():
            # one row: the true-kind index is irrelevant here, every trial is counted in row 0
            row = M.confusion_matrix(np.zeros(int(both.sum()), int), iso[both], alarmed[both])[0]
            cells += [(SIMULTANEOUS, ALL_KINDS[j], int(row[j])) for j in range(len(ALL_KINDS))]
        out += [{"method": method, "conditions": cond, "true_kind": t, "isolated_kind": i,
                 "count": c} for t, i, c in cells]
    return pd.DataFrame(out, columns=["method", "conditions", "true_kind", "isolated_kind", "count"])


def delta_ci(a, b, n_boot: int = N_BOOT, alpha: float = 0.05, seed: int = 0):
    """(lo, hi) percentile bootstrap interval of mean(a) - mean(b), each resampled on its own."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.size == 0 or b.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    da = a[rng.integers(0, a.size, (n_boot, a.size))].mean(axis=1)
    db = b[rng.integers(0, b.size, (n_boot, b.size))].mean(axis=1)
    lo, hi = np.quantile(da - db, [alpha / 2, 1 - alpha / 2])
    return float(lo), float(hi)


def false_alarms_per_hour(rows: pd.DataFrame) -> dict:
    """The healthy trials' counted false alarms per monitored hour: {"n": healthy trials,
    "value": sum of runs / sum of monitored hours, "lo", "hi": `benchmark.metrics.
    clustered_rate_interval` (95 %, runs clustered within trials)}; NaN without healthy trials
    or their monitored hours."""
    h = rows[rows["fault_kind"] == "none"]
    runs = false_alarm_counts(h["false_alarm"])
    hours = float(h["monitored_h"].astype(float).sum()) if "monitored_h" in h else float("nan")
    if not len(h) or not hours > 0:
        return {"n": int(len(h)), "value": np.nan, "lo": np.nan, "hi": np.nan}
    lo, hi = M.clustered_rate_interval(int(runs.sum()), int((runs ** 2).sum()), hours)
    return {"n": int(len(h)), "value": float(runs.sum()) / hours, "lo": lo, "hi": hi}


def table(rows: pd.DataFrame, baseline: str = "default") -> pd.DataFrame:
    """One row per (method, conditions, metric): n, value, lo, hi, delta, delta_lo, delta_hi.

    The `METRICS` rates (bootstrap intervals, changes from `baseline`), then PER_HOUR, the
    false alarms per monitored hour (`false_alarms_per_hour`: its clustered Poisson interval,
    no change column)."""
    out = []
    by_key = dict(list(rows.groupby(["method", "conditions"], sort=True)))
    groups = {key: trial_values(g) for key, g in by_key.items()}
    for (method, cond), vals in groups.items():
        base = groups.get((method, baseline))
        for m in METRICS:
            v = vals[m]
            lo, hi = M.bootstrap_ci(v, n_boot=N_BOOT) if v.size else (np.nan, np.nan)
            rec = {"method": method, "conditions": cond, "metric": m, "n": int(v.size),
                   "value": float(v.mean()) if v.size else np.nan, "lo": lo, "hi": hi,
                   "delta": np.nan, "delta_lo": np.nan, "delta_hi": np.nan}
            if base is not None and cond != baseline and v.size and base[m].size:
                rec["delta"] = float(v.mean() - base[m].mean())
                rec["delta_lo"], rec["delta_hi"] = delta_ci(v, base[m])
            out.append(rec)
        out.append({"method": method, "conditions": cond, "metric": PER_HOUR,
                    **false_alarms_per_hour(by_key[(method, cond)]),
                    "delta": np.nan, "delta_lo": np.nan, "delta_hi": np.nan})
    return pd.DataFrame(out)


def _cell(r) -> str:
    if not np.isfinite(r["value"]):
        return "-"
    if r["metric"] == PER_HOUR:
        return f"{r['value']:.1f} [{r['lo']:.1f}, {r['hi']:.1f}]"
    s = f"{r['value']:.2f} [{r['lo']:.2f}, {r['hi']:.2f}]"
    if np.isfinite(r["delta"]):
        s += f" ({r['delta']:+.2f} [{r['delta_lo']:+.2f}, {r['delta_hi']:+.2f}])"
    return s


def markdown(t: pd.DataFrame, command: str, head: str | None = None) -> str:
    """The generated part of ROBUSTNESS.md, stamped with ``command`` (or ``head``, a stamp
    already made)."""
    conds = [c for c in CONDITIONS if c in set(t["conditions"])] + sorted(set(t["conditions"]) - set(CONDITIONS))
    lines = [head or stamp(command), "",
             "Each cell: rate [95 % bootstrap interval] (change from the "
             "`default` condition [its interval]); n = trials the rate is over. Leaks at Table 2's "
             "low level; the non-leak faults (`bias_p1`, `bias_p2`, `bias_x`, `supply_drop`, at "
             "their conf/fault sizes) count as alarms and false isolations, never as detections; "
             "the simultaneous case is external_1 with an internal leak from the same onset "
             "(its isolation is correct when it names either leak). "
             f"Confusion counts per method and condition: `{CONFUSION}` (under `default`: "
             f"`{CONFUSION_FIGURE}`; each method under every condition: `{CONFUSION_DIR}/METHOD.png`). "
             "Detectors are "
             "calibrated (and the MLP trained) under the default conditions only "
             "(`calibration_conditions: nominal`): they meet the load, the loop and the drift for the "
             "first time on the evaluation trials, and no model knows them.", "",
             f"![the rates as heatmaps]({FIGURE})", ""]
    for m in METRICS + (PER_HOUR,):
        sub = t[t["metric"] == m]
        if m == PER_HOUR:
            lines += [f"## {m}", "", "Counted false alarms per monitored hour of the healthy trials "
                      "(after the warm-up and reference window), with the 95 % interval that allows "
                      "for runs clustered within a trial (`benchmark.metrics.clustered_rate_interval`). "
                      "n = healthy trials; 20 trials of 40 s are 0.17 h monitored, so a cell without a "
                      "false alarm bounds the rate only below 22 per hour: the calibration report "
                      "(`results/calibration.md`) verifies 1 per hour on hours of fresh healthy "
                      "trials under the default conditions.", ""]
        else:
            lines += [f"## {m}", ""]
        lines += ["| method | " + " | ".join(conds) + " |", "|---|" + "---|" * len(conds)]
        for method, g in sub.groupby("method", sort=True):
            by = {r["conditions"]: r for _, r in g.iterrows()}
            cells = [(_cell(by[c]) + f" n={by[c]['n']}") if c in by else "-" for c in conds]
            lines.append(f"| {method} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


# a rate where more is better is drawn in greens, one where more is worse in reds, one that is
# neither in blues: an alarm on a sensor or supply fault is right for a method that isolates it
# and wrong for one that takes it for a leak (false_isolation_rate tells the two apart)
HIGHER_IS_BETTER = {"detection_rate": True, "false_alarm_rate": False, "isolation_accuracy": True,
                    "nonleak_alarm_rate": None, "false_isolation_rate": False,
                    "simultaneous_detection_rate": True, "simultaneous_isolation_accuracy": True}
FIGURE = "ROBUSTNESS.png"


def heatmap_figure(t: pd.DataFrame):
    """One heatmap per metric of the table `t` (`table`): a row per method, a column per
    condition (`CONDITIONS` order), the colour the rate (0 to 1), each cell written as the rate
    and, where its change from the `default` condition is significant (its bootstrap 95 %
    interval excludes 0), that change. Returns the Figure."""
    from benchmark.figures import pyplot

    plt = pyplot()
    conds = [c for c in CONDITIONS if c in set(t["conditions"])] + \
        sorted(set(t["conditions"]) - set(CONDITIONS))
    methods = sorted(set(t["method"]))
    metrics = [m for m in METRICS if (t["metric"] == m).any()]
    ncol = min(2, len(metrics))
    nrow = -(-len(metrics) // ncol)
    cell_w, cell_h = 0.85, 0.4  # inches per cell
    w = ncol * (len(conds) * cell_w + 2.4)
    h = nrow * (len(methods) * cell_h + 1.9) + 0.5
    fig = plt.figure(figsize=(w, h))
    grid = fig.add_gridspec(nrow, ncol, left=1.0 / w, right=1 - 0.2 / w, bottom=0.95 / h,
                            top=1 - 0.7 / h, hspace=1.55 / (len(methods) * cell_h),
                            wspace=2.1 / (len(conds) * cell_w))
    for k, metric in enumerate(metrics):
        ax = fig.add_subplot(grid[k // ncol, k % ncol])
        sub = t[t["metric"] == metric].set_index(["method", "conditions"])
        value = np.full((len(methods), len(conds)), np.nan)
        for i, m in enumerate(methods):
            for j, c in enumerate(conds):
                if (m, c) in sub.index:
                    value[i, j] = sub.loc[(m, c), "value"]
        better = HIGHER_IS_BETTER.get(metric, True)
        cmap = "Blues" if better is None else ("Greens" if better else "Reds")
        im = ax.imshow(np.ma.masked_invalid(value), cmap=cmap, vmin=0.0, vmax=1.0, aspect="auto")
        for i, m in enumerate(methods):
            for j, c in enumerate(conds):
                v = value[i, j]
                if not np.isfinite(v):
                    ax.text(j, i, "-", ha="center", va="center", color="0.5")
                    continue
                r = sub.loc[(m, c)]
                text = f"{v:.2f}"
                lo, hi = r["delta_lo"], r["delta_hi"]
                if np.isfinite(r["delta"]) and np.isfinite(lo) and (lo > 0 or hi < 0):
                    text += f"\n({r['delta']:+.2f})"
                ax.text(j, i, text, ha="center", va="center", fontsize=8,
                        color="white" if v > 0.6 else "black")
        ax.set_xticks(range(len(conds)), conds, rotation=30, ha="right")
        ax.set_yticks(range(len(methods)), methods)
        ax.set_title(metric.replace("_", " "))
        ax.grid(False)
        fig.colorbar(im, ax=ax, fraction=0.05, pad=0.03)
    fig.suptitle("Robustness: each method's rates under each condition (in brackets: the change "
                 "from default where its 95 % interval excludes 0)", y=1 - 0.15 / h, va="top")
    return fig


def write_heatmaps(t: pd.DataFrame, path: Path) -> Path:
    """`heatmap_figure` of `t` written to ``path`` (a 256-colour PNG at 100 dpi)."""
    from benchmark.figures import pyplot, save_small_png

    fig = heatmap_figure(t)
    save_small_png(fig, path)
    pyplot().close(fig)
    return Path(path)


def _confusion_panel(ax, part: pd.DataFrame, rows: list, title: str) -> None:
    """One confusion heatmap on `ax`: the counts of `part` (`confusion_table` rows of one method
    and condition), rows the true kinds `rows`, columns the isolated kind, each cell its count
    (written on rows that have trials), coloured by its share of the row."""
    m = part.pivot_table(index="true_kind", columns="isolated_kind", values="count", aggfunc="sum")
    counts = m.reindex(index=rows, columns=list(ALL_KINDS)).fillna(0).to_numpy(int)
    n = counts.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(n > 0, counts / np.maximum(n, 1), np.nan)
    ax.imshow(np.ma.masked_invalid(share), cmap="Blues", vmin=0.0, vmax=1.0, aspect="auto")
    for i in range(len(rows)):
        for j in range(len(ALL_KINDS)):
            if n[i, 0]:
                ax.text(j, i, str(counts[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if share[i, j] > 0.6 else "black")
    ax.set_xticks(range(len(ALL_KINDS)), ALL_KINDS, rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(len(rows)), rows, fontsize=7)
    ax.set_title(title, fontsize=9)
    ax.grid(False)


def _confusion_grid(c: pd.DataFrame, by: str, keys: list, suptitle: str):
    """A grid of `_confusion_panel`s, one per value of column `by` in `keys` (3 across)."""
    from benchmark.figures import pyplot

    plt = pyplot()
    rows = list(ALL_KINDS) + ([SIMULTANEOUS] if (c["true_kind"] == SIMULTANEOUS).any() else [])
    ncol = min(3, max(1, len(keys)))
    nrow = max(1, -(-len(keys) // ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 4.3 * nrow + 0.6), squeeze=False)
    for ax in axes.ravel()[len(keys):]:
        ax.set_axis_off()
    for ax, key in zip(axes.ravel(), keys):
        _confusion_panel(ax, c[c[by] == key], rows, key)
    fig.supxlabel("isolated kind (none: no counted alarm)", fontsize=9)
    fig.supylabel("true kind", fontsize=9)
    fig.suptitle(suptitle, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.97))  # the title above the panels' own titles
    return fig


def confusion_figure(c: pd.DataFrame, condition: str = "default"):
    """One heatmap per method of the confusion counts `c` (`confusion_table`) under
    `condition` (`_confusion_panel`). Returns the Figure."""
    sub = c[c["conditions"] == condition]
    return _confusion_grid(sub, "method", sorted(set(sub["method"])),
                           f"Confusion counts under {condition} (colour: share of the row)")


def method_confusion_figure(c: pd.DataFrame, method: str):
    """The confusion counts of one method, one heatmap per condition (`CONDITIONS` order, the
    conditions `c` has). Returns the Figure."""
    sub = c[c["method"] == method]
    present = set(sub["conditions"])
    keys = [k for k in CONDITIONS if k in present] + sorted(present - set(CONDITIONS))
    return _confusion_grid(sub, "conditions", keys,
                           f"{method}: confusion counts under each condition (colour: share of the row)")


def write_method_confusion_figures(c: pd.DataFrame, out_dir: Path) -> list:
    """`method_confusion_figure` of every method in `c`, as `out_dir`/`CONFUSION_DIR`/METHOD.png;
    a PNG of a method no longer in `c` is removed, so the directory matches the table."""
    from benchmark.figures import pyplot, save_small_png

    d = Path(out_dir) / CONFUSION_DIR
    d.mkdir(parents=True, exist_ok=True)
    methods = sorted(set(c["method"]))
    for old in d.glob("*.png"):
        if old.stem not in methods:
            old.unlink()
    paths = []
    for method in methods:
        fig = method_confusion_figure(c, method)
        save_small_png(fig, d / f"{method}.png")
        pyplot().close(fig)
        paths.append(d / f"{method}.png")
    return paths


def write_confusion_figure(c: pd.DataFrame, path: Path) -> Path:
    """`confusion_figure` of `c` written to ``path`` (a 256-colour PNG at 100 dpi)."""
    from benchmark.figures import pyplot, save_small_png

    fig = confusion_figure(c)
    save_small_png(fig, path)
    pyplot().close(fig)
    return Path(path)


def replace_methods(previous: pd.DataFrame, new: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """``previous`` (a robustness or confusion table) with the rows of ``new``'s methods
    replaced by ``new``'s (`benchmark.reports.update.replace_rows`, by ``keys``), methods in
    name order as `table` gives them. Every row of these tables is computed from its own
    method's trials alone, so the result is the table a sweep of every method would give,
    where the other methods are as they were."""
    return table_update.replace_rows(previous, new, keys).sort_values(
        "method", kind="stable").reset_index(drop=True)


def write(sweep_dir: Path = SWEEP_DIR, out_dir: Path = RESULTS,
          command: str = "python -m benchmark.reports.robustness", update: bool = False) -> pd.DataFrame:
    """The tables and figures of the sweep in ``sweep_dir`` written into ``out_dir``; with
    ``update``, the sweep's methods replace theirs in the tables already there
    (`replace_methods`)."""
    rows = collect(sweep_dir)
    t = table(rows)
    confusion = confusion_table(rows)
    out_dir = Path(out_dir)
    if update:
        t = replace_methods(pd.read_csv(out_dir / "ROBUSTNESS.csv"), t,
                            ["method", "conditions", "metric"])
        confusion = replace_methods(pd.read_csv(out_dir / CONFUSION, keep_default_na=False),
                                    confusion, ["method", "conditions", "true_kind", "isolated_kind"])
    out_dir.mkdir(parents=True, exist_ok=True)
    t.to_csv(out_dir / "ROBUSTNESS.csv", index=False, float_format="%.6g")
    confusion.to_csv(out_dir / CONFUSION, index=False)
    write_confusion_figure(confusion, out_dir / CONFUSION_FIGURE)
    write_method_confusion_figures(confusion, out_dir)
    write_heatmaps(t, out_dir / FIGURE)
    head = updated_stamp(out_dir / "ROBUSTNESS.md", command) if update else None
    write_below_head(out_dir / "ROBUSTNESS.md", markdown(t, command, head) + "\n",
                     "# Robustness: every method under each operating condition\n\n")
    print(f"wrote {out_dir}/ROBUSTNESS.csv, ROBUSTNESS.md, {FIGURE}, {CONFUSION}, {CONFUSION_FIGURE}, "
          f"{CONFUSION_DIR}/METHOD.png", file=sys.stderr)
    return t


def write_sweep_tables(sweep_dir) -> None:
    """ROBUSTNESS.md/.csv of a finished `sweep=robustness` in its own directory (its Hydra callback)."""
    write(Path(sweep_dir), Path(sweep_dir), command=f"python -m benchmark.reports.robustness --table-only --sweep-dir {sweep_dir}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table-only", action="store_true", help="only rebuild the table")
    ap.add_argument("--figure-only", action="store_true",
                    help=f"only redraw {FIGURE} from the committed ROBUSTNESS.csv in --out-dir")
    ap.add_argument("--sweep-dir", default=str(SWEEP_DIR))
    ap.add_argument("--out-dir", default=str(RESULTS))
    ap.add_argument("--update", action="store_true",
                    help="replace only the methods the sweep holds in the tables already in "
                         "--out-dir (e.g. with hydra.sweeper.grid_params.method=NAME)")
    ap.add_argument("overrides", nargs="*", help="extra overrides for the sweep (e.g. trials=5)")
    a = ap.parse_args(argv)
    try:
        if a.update:
            table_update.require_tables(*(Path(a.out_dir) / f for f in ("ROBUSTNESS.csv", CONFUSION)))
    except ValueError as e:
        print(f"error: --update: {e}", file=sys.stderr)
        sys.exit(2)
    if a.figure_only:
        out = write_heatmaps(pd.read_csv(Path(a.out_dir) / "ROBUSTNESS.csv"),
                             Path(a.out_dir) / FIGURE)
        print(f"wrote {out}", file=sys.stderr)
        if (Path(a.out_dir) / CONFUSION).exists():  # a table from before the confusion counts has none
            confusion = pd.read_csv(Path(a.out_dir) / CONFUSION, keep_default_na=False)
            out = write_confusion_figure(confusion, Path(a.out_dir) / CONFUSION_FIGURE)
            print(f"wrote {out}", file=sys.stderr)
            for out in write_method_confusion_figures(confusion, Path(a.out_dir)):
                print(f"wrote {out}", file=sys.stderr)
        return
    if not a.table_only:
        run_named_sweep("robustness", a.overrides, a.sweep_dir)
    # the stamp names the command as given (a variant's overrides and directories included)
    command = command_line("python -m benchmark.reports.robustness", argv)
    write(Path(a.sweep_dir), Path(a.out_dir), command=command, update=a.update)


if __name__ == "__main__":
    main()
