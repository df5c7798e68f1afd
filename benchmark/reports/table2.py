"""Our reproduction of the paper's Table 2, cell by cell beside the paper's.

    python -m benchmark.reports.table2            # writes results/paper_table2.md and .csv

For each method (`ekf`, `ekf_paper`), plant (`paper_stable`, `paper`) and variability (`paper`,
`rig`): both levels of all three kinds on `trials` evaluation trials (each its own seed),
thresholds calibrated on the default number of healthy calibration trials. The change of a
chamber's moving average is the mean over [onset + 4 s, end] minus the mean over
[onset - 10 s, onset) (22-40 s and 8-18 s), as in the paper; where the open-loop ram reaches an
end stop (the high external leaks) the after-window stops at the contact, and the number of
such trials is given.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark import metrics as M
from benchmark.compose import compose_job
from benchmark.reports.paper import FLOW_LPM, TABLE2
from benchmark.provenance import stamp
from benchmark.tasks.evaluate import evaluate

__all__ = ["CASES", "COMMAND", "main", "markdown", "one_case", "ROOT", "SETTINGS"]

ROOT = Path(__file__).resolve().parents[2]
CASES = list(TABLE2)
SETTINGS = [("ekf", "paper_stable", "paper"), ("ekf_paper", "paper_stable", "paper"),
            ("ekf", "paper", "paper"), ("ekf_paper", "paper", "paper"),
            ("ekf", "paper_stable", "rig"), ("ekf", "paper", "rig")]
COMMAND = "python -m benchmark.reports.table2"


def one_case(method, plant, variability, kind, level, trials, extra=()):
    job, choices = compose_job([f"method={method}", f"plant={plant}", f"variability={variability}",
                                f"fault={kind}", f"fault.level={level}", f"trials={trials}",
                                *extra])
    ev = evaluate(job, choices)
    faulty = (ev.rows["fault_kind"] != "none").to_numpy()
    tr = ev.batch.trials[faulty]
    change = M.window_change(ev.detections.statistic[faulty], ev.batch.t_s, tr["onset_s"],
                             job.decision["reference_s"][0], job.scenario.duration_s,
                             until_s=tr["end_stop_s"].to_numpy())
    ok = ev.rows["status"][faulty].to_numpy() == "ok"
    f = ev.rows[faulty]
    healthy = ev.rows[~faulty]
    paper = TABLE2[kind, level]
    row = {
        "method": method, "plant": plant, "variability": variability, "kind": kind, "level": level,
        "coefficient_m3pspa": paper[0], "n": int(faulty.sum()), "n_ok": int(ok.sum()),
        "paper_change_p1_pa": paper[2], "paper_change_p2_pa": paper[3],
        "change_p1_pa": float(np.nanmean(change[ok, 0])) if ok.any() else np.nan,
        "change_p1_std_pa": float(np.nanstd(change[ok, 0])) if ok.any() else np.nan,
        "change_p2_pa": float(np.nanmean(change[ok, 1])) if ok.any() else np.nan,
        "change_p2_std_pa": float(np.nanstd(change[ok, 1])) if ok.any() else np.nan,
        "mean_leak_lpm": float(f["mean_leak_lpm"].mean()),
        "paper_leak_lpm": FLOW_LPM.get((kind, level), np.nan),
        "n_end_stop": int(np.isfinite(tr["end_stop_s"]).sum()),
        "detection_rate": ev.summary["detection_rate"],
        "isolation_accuracy": ev.summary["isolation_accuracy"],
        "false_alarm_rate": ev.summary["false_alarm_rate"],
        "healthy_level_p1_pa": float(np.nanmean(ev.detections.statistic[~faulty][:, 8000:18000, 0])),
    }
    row["ratio_p1"] = row["change_p1_pa"] / paper[2]
    row["ratio_p2"] = row["change_p2_pa"] / paper[3]
    return row


def _f(v, scale=1e5, d=3):
    return "-" if v is None or not np.isfinite(v) else f"{v / scale:.{d}f}"


def markdown(df: pd.DataFrame) -> str:
    out = []
    for (method, plant, var), g in df.groupby(["method", "plant", "variability"], sort=False):
        out.append(f"\n### `{method}`, plant `{plant}`, variability `{var}`\n")
        out.append("| case | k (m^3/(s Pa)) | paper p1 / p2 (1e5 Pa) | ours p1 (mean ± std) | ours p2 (mean ± std) "
                   "| ratio p1 / p2 | leak ours / paper (L/min) | end stop | detected | isolated | healthy level p1 (1e5 Pa) |")
        out.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for _, r in g.iterrows():
            iso = "-" if r["isolation_accuracy"] is None or not np.isfinite(r["isolation_accuracy"]) else f"{r['isolation_accuracy']:.2f}"
            out.append(
                f"| {r['kind']} {r['level']} | {r['coefficient_m3pspa']:.4g} | {_f(r['paper_change_p1_pa'])} / {_f(r['paper_change_p2_pa'])} "
                f"| {_f(r['change_p1_pa'])} ± {_f(r['change_p1_std_pa'])} | {_f(r['change_p2_pa'])} ± {_f(r['change_p2_std_pa'])} "
                f"| {_f(r['ratio_p1'], 1, 2)} / {_f(r['ratio_p2'], 1, 2)} "
                f"| {r['mean_leak_lpm']:.3f} / {_f(r['paper_leak_lpm'], 1, 3)} | {r['n_end_stop']}/{r['n']} "
                f"| {r['detection_rate']:.2f} | {iso} | {_f(r['healthy_level_p1_pa'])} |"
                + ("" if r["n_ok"] == r["n"] else f" ({r['n'] - r['n_ok']} diverged)"))
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=10, help="evaluation trials (seeds) per case")
    ap.add_argument("--out", default=str(ROOT / "results" / "paper_table2"), help="output stem (.md, .csv)")
    ap.add_argument("overrides", nargs="*", help="extra config overrides for every case")
    args = ap.parse_args(argv)
    rows = []
    for method, plant, var in SETTINGS:
        for kind, level in CASES:
            print(f"table2: {method} {plant} {var} {kind} {level}", file=sys.stderr, flush=True)
            rows.append(one_case(method, plant, var, kind, level, args.trials,
                                 [*args.overrides, "progress=false"]))
    df = pd.DataFrame(rows)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out.with_suffix(".csv"), index=False, float_format="%.6g")
    text = (out.with_suffix(".md").read_text() if out.with_suffix(".md").exists() else "")
    head = text.split("<!-- generated -->")[0] if "<!-- generated -->" in text else "# Table 2: ours beside the paper's\n\n"
    body = stamp(COMMAND) + markdown(df) + "\n"
    out.with_suffix(".md").write_text(head + "<!-- generated -->\n" + body)
    print(f"wrote {out.with_suffix('.md')} and .csv", file=sys.stderr)


if __name__ == "__main__":
    main()
