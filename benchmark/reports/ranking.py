"""The ranking: minimum detectable leak per kind, delay at a small leak, and a CD diagram.

    python -m benchmark.reports.ranking                       # every method, rig variability
    python -m benchmark.reports.ranking --trials 10 --hours 4

Every registered method (the reference baselines `never` and `random` included) at its
**default rule**: the registry's default rule (`ma`); a method that decides on its own score
(`ekf_aug`, `mlp`; rule shown as `own`) calibrates that score with the default decision
group's keys. Each is fitted
at 1 false alarm per hour (`decision.target_fa_per_h=1`) under ``--variability`` (default
`rig`), the rate verified on ``--hours`` fresh healthy hours (role 6, 95 %
interval, `benchmark.reports.calibration.verify`), and run on the faulty evaluation trials
(role 2) of a geometric ladder of leak sizes per kind: factors ``LADDER`` (2^-4 ... 2) of the
kind's Table 2 low level, the same trials for every method.

- **Minimum detectable leak** (`mdl_lpm`, L/min): the smallest size of the ladder that is
  detected (a counted run that begins at or after the onset, confirmed before the trial ends)
  in at least ``MDL_RATE`` = 90 % of its trials, every larger size of the ladder too
  (`benchmark.metrics.minimum_detectable_leak`); quoted as the mean true leak flow of its
  trials. Empty when the largest size fails. Unlike docs/metrics.md's MDL (within 5 s, 95 %)
  this one allows the whole trial after the onset.
- **Delay at a small leak** (`delay_small_s`): the median confirmation delay (s) over the
  detected trials at ``SMALL`` = 0.5 x Table 2 low, with the fraction detected.
- **Critical-difference diagram**: each case (kind x size of the ladder) scores each method by
  its restricted mean detection time (s): the mean over the case's trials of the delay, a miss
  counting as the time left after the onset (the most a delay could be); lower is better.
  Friedman's test over the cases and Nemenyi's post-hoc test
  (`benchmark.reports.critical_difference`).

Robustness (operating conditions, non-leak faults) is not re-run here: the columns
`worst_condition_fa_rate` and `nonleak_alarm_rate` are read from results/ROBUSTNESS.csv when
it exists (its own sweep: variability=paper, the default rule), and so are
`held_out_detection_rate` and `held_out_fa_rate`, the rates under its held-out input signal
(`signal=chirp`, which no method was tuned, calibrated or trained on).

Writes results/ranking.md (commentary above `<!-- generated -->` is kept), ranking.csv and
critical_difference.png.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark import metrics as M
from benchmark.provenance import command_line, stamp, write_below_head
from benchmark.registry import valid_pairs
from benchmark.reports import critical_difference as CD
from benchmark.reports.operating_points import (KINDS, ONSET_RANGE_S, add_common_arguments, fit_at_targets, leak_cases, log,
                                                parse_common, rule_label, score_case,
                                                verification)
from datasets.cache import TrialCache

__all__ = ["COMMAND", "HELD_OUT", "LADDER", "MDL_RATE", "SMALL", "TARGET", "case_scores", "default_pairs",
           "main", "markdown", "mdl_table", "robustness_columns", "run", "summary"]

RESULTS = Path(__file__).resolve().parents[2] / "results"
COMMAND = "python -m benchmark.reports.ranking"
LADDER = tuple(2.0 ** np.arange(-4, 2))  # factors of each kind's Table 2 low level
SMALL = 0.5  # the size of the delay column, a factor of Table 2 low
MDL_RATE = 0.9
TARGET = 1.0  # false alarms per hour
HELD_OUT = "signal=chirp"  # the robustness table's condition that no method was tuned on
HEAD = """# Ranking of the methods

One row per method at its default rule, calibrated to 1 false alarm per hour (verified on fresh
healthy hours), ranked by its mean rank over the leak cases of the critical-difference diagram.
"""


def default_pairs(methods=None) -> list[tuple[str, str]]:
    """Each method's first valid pair: its default rule (`registry.valid_pairs` lists the
    default rule first)."""
    out = {}
    for m, r in valid_pairs():
        if methods is None or m in methods:
            out.setdefault(m, r)
    return list(out.items())


def run(pairs, trials: int, hours: float, variability: str, cache=None, extra=(),
        factors=LADDER, kinds=KINDS) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per-trial rows of every method x case at 1/h, the verification rows)."""
    cache = cache if cache is not None else TrialCache()
    cases = leak_cases(factors, kinds)
    frames = []
    t0 = time.perf_counter()
    for i, (method, rule) in enumerate(pairs):
        log(f"ranking: {method}/{rule} ({i + 1}/{len(pairs)}, {time.perf_counter() - t0:.0f} s)")
        fits = fit_at_targets(method, rule, (TARGET,), variability, cache, extra)
        label = rule_label(fits[TARGET][1], rule)
        for kind, factor, coef in cases:
            frames.append(score_case(fits, kind, coef, trials, cache)
                          .assign(method=method, rule=label, factor=factor))
    log(f"ranking: verifying at {TARGET:g}/h on {hours:g} fresh healthy hours")
    ver = verification(pairs, variability, hours, cache, extra, (TARGET,))
    return pd.concat(frames, ignore_index=True), ver.rename(columns={"decision": "rule"})


def mdl_table(rows: pd.DataFrame, rate: float = MDL_RATE) -> pd.DataFrame:
    """Per method x kind: the minimum detectable leak (coefficient m^3/(s Pa), mean flow L/min)
    of per-trial rows with `detected`, `coefficient_m3pspa`, `mean_leak_lpm`: detected in the
    trial in >= `rate` of the trials, every larger size too."""
    out = []
    for (m, kind), g in rows.groupby(["method", "kind"], sort=False):
        c, lpm = M.minimum_detectable_leak(g["coefficient_m3pspa"], g["mean_leak_lpm"],
                                           g["detected"].astype(bool), rate)
        out.append({"method": m, "kind": kind, "mdl_coefficient_m3pspa": c, "mdl_lpm": lpm})
    return pd.DataFrame(out)


def case_scores(rows: pd.DataFrame) -> pd.DataFrame:
    """Rows (kind, factor) x columns method: the restricted mean detection time (s), the mean
    delay with a miss counted as the time left after the onset (duration - onset)."""
    left = rows["duration_s"] - rows["onset_s"]
    r = rows.assign(rmt=rows["delay_s"].where(rows["detected"].astype(bool), left))
    return r.pivot_table(index=["kind", "factor"], columns="method", values="rmt",
                         aggfunc="mean", sort=False)


def robustness_columns(path: Path) -> pd.DataFrame:
    """Per method, from a robustness table (results/ROBUSTNESS.csv) if it exists: the largest
    false-alarm rate (healthy trials with an alarm) over its conditions, with the condition,
    the non-leak fault alarm rate under the default condition, and the detection and false-alarm
    rates under the held-out input signal (`HELD_OUT`) when the table has it. Empty when there
    is none."""
    if not Path(path).exists():
        return pd.DataFrame(columns=["method"])
    t = pd.read_csv(path)
    fa = t[t["metric"] == "false_alarm_rate"].sort_values("value", ascending=False, kind="stable")
    worst = fa.drop_duplicates("method")[["method", "value", "conditions"]].rename(
        columns={"value": "worst_condition_fa_rate", "conditions": "worst_condition"})
    # a table written before the non-leak faults replaced the confounders names the rate so
    nonleak = "nonleak_alarm_rate" if (t["metric"] == "nonleak_alarm_rate").any() else "confounder_alarm_rate"
    conf = t[(t["metric"] == nonleak) & (t["conditions"] == "default")]
    conf = conf[["method", "value"]].rename(columns={"value": "nonleak_alarm_rate"})
    out = worst.merge(conf, on="method", how="outer")
    held = t[(t["conditions"] == HELD_OUT) & t["metric"].isin(["detection_rate", "false_alarm_rate"])]
    if len(held):
        held = held.pivot_table(index="method", columns="metric", values="value").reset_index()
        held = held.rename(columns={"detection_rate": "held_out_detection_rate",
                                    "false_alarm_rate": "held_out_fa_rate"})
        out = out.merge(held, on="method", how="outer")
    return out


def summary(rows: pd.DataFrame, ver: pd.DataFrame, ranks: pd.Series,
            robustness: pd.DataFrame) -> pd.DataFrame:
    """The csv: one row per method, best mean rank first."""
    mdl = mdl_table(rows).pivot(index="method", columns="kind", values="mdl_lpm")
    small = rows[np.isclose(rows["factor"], SMALL)]
    per = {}
    for (m, kind), g in small.groupby(["method", "kind"], sort=False):
        d = g["delay_s"].to_numpy(float)
        det = np.isfinite(d)
        per.setdefault(m, {})[f"delay_small_s_{kind}"] = float(np.median(d[det])) if det.any() else np.nan
        per[m][f"p_detected_small_{kind}"] = float(det.mean())
    out = []
    for m in ranks.index:
        v = ver[ver["method"] == m].iloc[0]
        rule = rows.loc[rows["method"] == m, "rule"].iloc[0]
        out.append({"method": m, "rule": rule, "mean_rank": float(ranks[m]),
                    **{f"mdl_lpm_{k}": float(mdl.loc[m, k]) for k in KINDS if k in mdl.columns},
                    **per.get(m, {}), "fa_per_h": v["fa_per_h"], "fa_ci_lo": v["ci_lo"],
                    "fa_ci_hi": v["ci_hi"], "monitored_h": v["monitored_h"],
                    "fa_failed": bool(v["failed"])})
    out = pd.DataFrame(out)
    return out.merge(robustness, on="method", how="left") if len(robustness) else out


def _f(v, fmt="{:.3g}") -> str:
    return "-" if v is None or not np.isfinite(v) else fmt.format(v)


def markdown(tab: pd.DataFrame, result, trials: int, hours: float, variability: str,
             small_lpm: dict, ladder=LADDER) -> str:
    """The generated part of ranking.md."""
    kinds = [k for k in KINDS if f"mdl_lpm_{k}" in tab]
    held = "held_out_detection_rate" in tab
    lines = [f"variability={variability}; {trials} faulty evaluation trials per size, each with its "
             f"leak's onset drawn from {ONSET_RANGE_S[0]:g}-{ONSET_RANGE_S[1]:g} s; sizes "
             f"{', '.join(f'{f:g}' for f in ladder)} x each kind's Table 2 low level; "
             f"thresholds at {TARGET:g} false alarm per hour, the rate verified on {hours:g} "
             "fresh healthy hours (95 % interval for clustered runs, benchmark.metrics.clustered_rate_interval).", "",
             f"**MDL** (L/min): the smallest size of the ladder detected within the trial (a "
             f"counted run beginning at or after the onset) in >= {MDL_RATE:.0%} of its trials, "
             "every larger size too; '-' when the largest fails. **Delay** (s): median "
             f"confirmation delay over the detected trials at {SMALL:g} x Table 2 low ("
             + ", ".join(f"{k} {small_lpm[k]:.3f} L/min" for k in kinds if k in small_lpm)
             + "), with the fraction detected. **FA/h verified**: marked **above target** when "
             "the rate is above 1/h at a family-wise 5 % level (Holm, over this table; "
             "`benchmark.reports.calibration`). **Rank**: mean rank over the cases of the "
             "diagram below (1 = best).", "",
             "| rank | method | rule | " + " | ".join(f"MDL {k}" for k in kinds) + " | "
             + " | ".join(f"delay {k}" for k in kinds) + " | FA/h verified | "
             + ("worst-condition FA rate | non-leak fault alarm rate |" if "worst_condition" in tab else "")
             + (" held-out input: detection, FA rate |" if held else ""),
             "|---|---|---|" + "---|" * (2 * len(kinds) + 1)
             + ("---|---|" if "worst_condition" in tab else "") + ("---|" if held else "")]
    for r in tab.itertuples():
        r = r._asdict()
        cells = [_f(r["mean_rank"], "{:.2f}"), r["method"], r["rule"]]
        cells += [_f(r[f"mdl_lpm_{k}"]) for k in kinds]
        cells += [f"{_f(r.get(f'delay_small_s_{k}'), '{:.2f}')} ({r.get(f'p_detected_small_{k}', 0):.2f})"
                  for k in kinds]
        cells.append(f"{r['fa_per_h']:.2f} [{r['fa_ci_lo']:.2f}, {r['fa_ci_hi']:.2f}]"
                     + (" **above target**" if r["fa_failed"] else ""))
        if "worst_condition" in tab:
            cells += [f"{_f(r['worst_condition_fa_rate'], '{:.2f}')} ({r['worst_condition']})"
                      if isinstance(r["worst_condition"], str) else "-",
                      _f(r["nonleak_alarm_rate"], "{:.2f}")]
        if held:
            cells.append(f"{_f(r.get('held_out_detection_rate'), '{:.2f}')}, "
                         f"{_f(r.get('held_out_fa_rate'), '{:.2f}')}")
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    lines += ["", f"Friedman's test over the cases: p = {result.pvalue:.3g}; Nemenyi critical difference "
              f"{result.cd:.2f} ranks (5 %). Score per case: the restricted mean detection "
              "time (s), a miss counting as the time left after the onset.", ""]
    if "worst_condition" in tab:
        lines += [f"The last {'three' if held else 'two'} columns come from "
                  "results/ROBUSTNESS.csv (its own sweep, variability=paper, default rule, "
                  "leaks at Table 2's low level), not from this run"
                  + (f"; the held-out input is `{HELD_OUT}` (a 0.5-2 Hz chirp; every method "
                     "was tuned, calibrated and trained on the 0.5 Hz sine): detection rate over "
                     "its leak trials, false-alarm rate over its healthy trials." if held
                     else "; it holds no held-out input signal."), ""]
    lines += ["![critical-difference diagram](critical_difference.png)", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_common_arguments(ap, "rig", "size", "verified", RESULTS)
    ap.add_argument("--ladder", nargs="+", type=float, default=list(LADDER),
                    help="leak sizes, factors of each kind's Table 2 low level")
    ap.add_argument("--robustness", type=Path, default=RESULTS / "ROBUSTNESS.csv")
    a = parse_common(ap, argv)
    if a is None:
        return 2
    t0 = time.perf_counter()
    rows, ver = run(default_pairs(a.methods), a.trials, a.hours, a.variability, extra=a.overrides,
                    factors=tuple(a.ladder), kinds=tuple(a.kinds))
    result = CD.rank(case_scores(rows), lower_is_better=True)
    tab = summary(rows, ver, CD.mean_ranks(result), robustness_columns(a.robustness))
    small = rows[np.isclose(rows["factor"], SMALL)].groupby("kind")["mean_leak_lpm"].mean().to_dict()
    a.out.mkdir(parents=True, exist_ok=True)
    tab.to_csv(a.out / "ranking.csv", index=False, float_format="%.6g")
    CD.plot(result, a.out / "critical_difference.png",
            f"restricted mean detection time, {len(result.rankdf)} methods, "
            f"{a.variability} variability, {TARGET:g} FA/h")
    cmd = command_line(COMMAND, argv)
    write_below_head(a.out / "ranking.md", stamp(cmd) + "\n\n"
                     + markdown(tab, result, a.trials, a.hours, a.variability, small, a.ladder),
                     HEAD)
    log(f"ranking: wrote {a.out}/ranking.md, .csv, critical_difference.png in "
        f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
