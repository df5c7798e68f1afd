"""Trade-off curves: confirmation delay and P(detect within 5 s) against the false-alarm target.

    python -m benchmark.reports.tradeoff                      # every method x rule, 20 trials
    python -m benchmark.reports.tradeoff --trials 10 --hours 4 --variability rig

For every method x rule pair of the registry (`registry.valid_pairs()`, the reference baselines
`never` and `random` included) and each false-alarm target r in {0.1, 1, 10} per hour
(`decision.target_fa_per_h`; a method that decides on its own score reads the same key of the
decision group), the detector is fitted once per target (`operating_points.fit_at_targets`)
and run on the faulty evaluation trials (role 2) of each leak case: each kind at Table 2's low
level and at half of it. Per point:

- `median_delay_s`: the median confirmation delay (s) over the detected trials only (a miss has
  no delay; empty when no trial is detected);
- `p_within_5s`: the fraction of the case's trials detected with a delay <= 5 s (misses count
  as not detected);
- `mean_leak_lpm`: the mean over the case's trials of the true mean leak flow after the onset
  (L/min).

The same trials serve every target, and a higher target gives a lower threshold, so on fixed
trials the delay of a trial can only fall as the target rises, unless a lower threshold turns
a detection into an early alarm (a run that begins before the onset and is never a detection):
`early_alarm_rate` gives the fraction of the case's trials with one, and where it rises with
the target, the delay and P(within 5 s) may rise and fall with it.

Beside each target, its false-alarm rate verified on fresh healthy trials (role 6,
``--hours`` monitored hours, `benchmark.reports.calibration.verify`), with the clustered-runs
95 % interval, for the targets in ``VERIFIED`` (1 and 10 per hour). A rate of 0.1 per hour
would need about 100 h to verify; those points say "extrapolated (tail fit)" when the
threshold came from the fitted extreme-value tail (which it does with 500 calibration trials:
n p = 0.4 expected exceedances, below 5), else "not verified".

Writes results/tradeoff.md (commentary above `<!-- generated -->` is kept), tradeoff.csv and
tradeoff.png.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark import metrics as M
from benchmark.figures import pyplot
from benchmark.provenance import command_line, stamp, write_below_head
from benchmark.registry import valid_pairs
from benchmark.reports.operating_points import (KINDS, ONSET_RANGE_S, add_common_arguments, fit_at_targets, leak_cases, log,
                                                parse_common, rule_label, score_case,
                                                verification)
from datasets.cache import TrialCache

__all__ = ["COMMAND", "FACTORS", "TARGETS", "VERIFIED", "WITHIN_S", "label", "main", "markdown",
           "plot", "points", "run", "table"]

RESULTS = Path(__file__).resolve().parents[2] / "results"
COMMAND = "python -m benchmark.reports.tradeoff"
TARGETS = (0.1, 1.0, 10.0)  # false alarms per hour
VERIFIED = (1.0, 10.0)  # the targets verified on fresh healthy hours
FACTORS = (0.5, 1.0)  # leak sizes: factors of each kind's Table 2 low level
WITHIN_S = 5.0  # P(detect within WITHIN_S of the onset)
HEAD = """# Trade-off: detection delay against the false-alarm target

How much faster does a detector confirm a leak when it may raise more false alarms? Every
method x rule is calibrated at 0.1, 1 and 10 false alarms per hour and run on the same faulty
trials; beside each target, the false-alarm rate verified on fresh healthy hours.
"""


def label(method: str, rule: str) -> str:
    return f"{method}/{rule}"


def points(trial_rows: pd.DataFrame, within_s: float = WITHIN_S) -> pd.DataFrame:
    """One row per method x rule x kind x size x target from per-trial rows
    (`operating_points.score_case` with `method`, `rule`): n trials, detections, the median
    delay over the detected trials (s), P(delay <= within_s), the mean leak flow (L/min)."""
    keys = ["method", "rule", "kind", "factor", "coefficient_m3pspa", "target_fa_per_h"]
    out = []
    for key, g in trial_rows.groupby(keys, sort=False):
        delay = g["delay_s"].to_numpy(np.float64)
        det = np.isfinite(delay)
        out.append({**dict(zip(keys, key)), "n_trials": len(g), "n_detected": int(det.sum()),
                    "median_delay_s": float(np.median(delay[det])) if det.any() else np.nan,
                    "p_within_5s": float(M.detected_within(delay, within_s).mean()),
                    "early_alarm_rate": float(g["early_alarm"].mean()),
                    "mean_leak_lpm": float(g["mean_leak_lpm"].mean()),
                    "n_not_ok": int((g["status"] != "ok").sum())})
    return pd.DataFrame(out)


def _calibration_method(det) -> str:
    rule = getattr(det, "decision_", None)
    return str(getattr(rule, "calibration_method_", "none"))


def run(pairs, trials: int, hours: float, variability: str, cache=None, extra=(),
        targets=TARGETS, factors=FACTORS, kinds=KINDS) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per-trial rows of every pair x target x case, the verification rows)."""
    cache = cache if cache is not None else TrialCache()
    cases = leak_cases(factors, kinds)
    frames, calib = [], []
    t0 = time.perf_counter()
    for i, (method, rule) in enumerate(pairs):
        log(f"tradeoff: {method}/{rule} ({i + 1}/{len(pairs)}, {time.perf_counter() - t0:.0f} s)")
        fits = fit_at_targets(method, rule, targets, variability, cache, extra)
        calib += [{"method": method, "rule": rule, "target_fa_per_h": t,
                   "calibration_method": _calibration_method(d), "label_rule": rule_label(d, rule)}
                  for t, (_, d, _) in fits.items()]
        for kind, factor, coef in cases:
            r = score_case(fits, kind, coef, trials, cache)
            frames.append(r.assign(method=method, rule=rule, factor=factor))
    rows = pd.concat(frames, ignore_index=True)
    log(f"tradeoff: verifying at {', '.join(f'{t:g}' for t in targets if t in VERIFIED)}/h "
        f"on {hours:g} fresh healthy hours")
    ver = verification(pairs, variability, hours, cache, extra,
                       [t for t in targets if t in VERIFIED])
    ver = ver.rename(columns={"decision": "rule", "calibration_method": "verified_calibration"})
    cal = pd.DataFrame(calib).merge(ver, on=["method", "rule", "target_fa_per_h"], how="left")
    return rows, cal


def _fa_cell(r) -> str:
    if pd.notna(r.get("fa_per_h")):
        return (f"{r['fa_per_h']:.2f} [{r['ci_lo']:.2f}, {r['ci_hi']:.2f}]"
                + (" **above target**" if bool(r.get("failed", False)) else ""))
    return ("extrapolated (tail fit)" if r["calibration_method"] in ("gumbel", "gev")
            else "not verified")


def table(pts: pd.DataFrame, cal: pd.DataFrame) -> pd.DataFrame:
    """The csv: every point with its verified rate (or why not) beside it."""
    t = pts.merge(cal[[c for c in cal.columns if c in (
        "method", "rule", "target_fa_per_h", "calibration_method", "false_alarms",
        "monitored_h", "fa_per_h", "ci_lo", "ci_hi", "failed", "label_rule")]],
        on=["method", "rule", "target_fa_per_h"], how="left")
    # the registry's pair names the decision group; a method that decides on its own score
    # is shown as `own`, as the detection curve's tables show it
    t["rule"] = t.pop("label_rule").fillna(t["rule"])
    t["verification"] = [("verified" if pd.notna(r["fa_per_h"]) else _fa_cell(r))
                         for _, r in t.iterrows()]
    return t


def _f(v, fmt="{:.2f}") -> str:
    return "-" if v is None or not np.isfinite(v) else fmt.format(v)


def markdown(tab: pd.DataFrame, trials: int, hours: float, variability: str,
             within_s: float = WITHIN_S, series=()) -> str:
    """The generated part of tradeoff.md: one table per kind x size."""
    targets = sorted(tab["target_fa_per_h"].unique())
    heads = [f"{t:g}/h" for t in targets]
    lines = [f"variability={variability}; {trials} faulty evaluation trials (role 2) per case, "
             f"the same for every target, each with its leak's onset drawn from "
             f"{ONSET_RANGE_S[0]:g}-{ONSET_RANGE_S[1]:g} s; cells: median confirmation delay over the detected "
             f"trials (s) / P(detected within {within_s:g} s). FA: the rate verified on "
             f"{hours:g} fresh healthy hours (role 6), per hour, 95 % interval for clustered runs (benchmark.metrics.clustered_rate_interval); "
             "**above target**: above it at a family-wise 5 % level (Holm over the pairs of a "
             "target, `benchmark.reports.calibration`). 0.1/h is not verifiable in that time: "
             "its threshold is extrapolated from the fitted tail.", ""]
    for (kind, factor), g in tab.groupby(["kind", "factor"], sort=False):
        lpm = g["mean_leak_lpm"].mean()
        lines += [f"## {kind}, {factor:g} x Table 2 low ({g['coefficient_m3pspa'].iloc[0]:.3g} "
                  f"m^3/(s Pa), {lpm:.3f} L/min)", "",
                  "| method/rule | " + " | ".join(f"{h} | FA at {h}" for h in heads) + " |",
                  "|---|" + "---|---|" * len(heads)]
        for (m, r), gg in g.groupby(["method", "rule"], sort=False):
            cells = []
            for t in targets:
                row = gg[gg["target_fa_per_h"] == t]
                if row.empty:
                    cells += ["-", "-"]
                    continue
                row = row.iloc[0]
                cells += [f"{_f(row['median_delay_s'])} / {row['p_within_5s']:.2f}", _fa_cell(row)]
            lines.append(f"| {label(m, r)} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["![delay against target](tradeoff.png)", "",
              f"The figure: the smaller size of each kind, one line per method at its best rule "
              f"(highest mean P(within {within_s:g} s), then lowest delay): "
              + (", ".join(label(m, r) for m, r in series) or "none") + ".", ""]
    return "\n".join(lines)


def _series(tab: pd.DataFrame, max_series: int) -> list[tuple[str, str]]:
    """At most `max_series` (method, rule) series: each method at its best rule, the highest
    mean P(within 5 s) over the panels' points, ties to the lower mean of the median delays;
    methods in that order, so the cut drops the weakest."""
    s = tab.groupby(["method", "rule"], sort=False).agg(
        p=("p_within_5s", "mean"), d=("median_delay_s", "mean")).reset_index()
    s = s[s["d"].notna()]  # a series that never detects draws nothing (never, say)
    s = s.sort_values(["p", "d"], ascending=[False, True]).drop_duplicates("method")
    return list(s[["method", "rule"]].itertuples(index=False, name=None))[:max_series]


def plot(tab: pd.DataFrame, path: Path, max_series: int = 8) -> list[tuple[str, str]]:
    """One panel per kind: median delay against the target (log x), the smaller leak size;
    one line per method at its best rule (`_series`). Returns the series drawn."""
    plt = pyplot()
    from matplotlib.ticker import FuncFormatter

    small = tab[tab["factor"] == tab["factor"].min()]
    series = _series(small, max_series)
    kinds = [k for k in KINDS if (small["kind"] == k).any()]
    fig, axes = plt.subplots(1, len(kinds), figsize=(4.2 * len(kinds) + 2.2, 4.2), squeeze=False)
    colours = plt.get_cmap("tab10").colors
    for ax, kind in zip(axes[0], kinds):
        g = small[small["kind"] == kind]
        for j, (m, r) in enumerate(series):
            s = g[(g["method"] == m) & (g["rule"] == r)].sort_values("target_fa_per_h")
            ax.plot(s["target_fa_per_h"], s["median_delay_s"], marker="o", lw=1.5,
                    color=colours[j % len(colours)], label=label(m, r))
        ax.set_xscale("log")
        ax.set_yscale("log")
        # plain numbers on the log axis: "2.5" reads better than "2.5 x 10^0"
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.set_title(f"{kind}, {g['mean_leak_lpm'].mean():.2f} L/min")
        ax.set_xlabel("false-alarm target (per hour)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_ylabel("median confirmation delay (s)")
    axes[0, -1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return series


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_common_arguments(ap, "paper", "case", "per verification", RESULTS)
    ap.add_argument("--targets", nargs="+", type=float, default=list(TARGETS),
                    help="false-alarm targets per hour")
    ap.add_argument("--rules", nargs="+", help="only these rules (default: every valid one)")
    a = parse_common(ap, argv)
    if a is None:
        return 2
    t0 = time.perf_counter()
    pairs = [(m, r) for m, r in valid_pairs() if (a.methods is None or m in a.methods)
             and (a.rules is None or r in a.rules)]
    rows, cal = run(pairs, a.trials, a.hours, a.variability, extra=a.overrides,
                    targets=tuple(a.targets), kinds=tuple(a.kinds))
    tab = table(points(rows), cal)
    a.out.mkdir(parents=True, exist_ok=True)
    tab.to_csv(a.out / "tradeoff.csv", index=False, float_format="%.6g")
    series = plot(tab, a.out / "tradeoff.png")
    cmd = command_line(COMMAND, argv)
    write_below_head(a.out / "tradeoff.md", stamp(cmd) + "\n\n"
                     + markdown(tab, a.trials, a.hours, a.variability, series=series), HEAD)
    log(f"tradeoff: wrote {a.out}/tradeoff.md, .csv, .png in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
