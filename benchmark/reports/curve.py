"""The detection curve: probability of detection, delay and isolation against leak size in L/min.

    python -m benchmark.reports.curve                 # runs sweep=curve, writes results/detection_curve.*
    python -m benchmark.reports.curve --table-only    # the tables again from multirun/curve
    python -m benchmark.reports.curve --figures-only  # the PNGs again from results/detection_curve.csv

`python -m benchmark sweep=curve` (conf/sweep/curve.yaml) is the run: for each leak kind nine
coefficients on one log grid (eight of each kind's nominal mean flows in 0.01-2 L/min; the
x-axis is each trial's measured `mean_leak_lpm`), every registered method with each decision
rule that applies to it, under `variability=paper` and `variability=rig`, and each method that
estimates the leak itself (tag `estimates_leak`: ekf_aug, mh_ekf) also under `fault.law=orifice` and
`fault.profile=ramp`. Thresholds are calibrated on the healthy
calibration trials only, at `decision.target_fa_per_h` (1 per hour), so every rule and method
is compared at an equal false-alarm rate. At its end the sweep's callback
(`write_sweep_tables`) writes the tables into the sweep directory; this module runs the sweep
and writes the same tables into results/. The lag of such a method's estimate behind a ramp
leak needs its per-sample estimates (`k_el1_hat`, `k_el2_hat`, `k_i_hat`), which a job does not write: the ramp jobs are evaluated once
more in-process (trials and fits come from the caches) and the lags kept in the sweep
directory's `ramp_lags.csv`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf
from scipy import stats

from benchmark import metrics as M
from benchmark import registry
from benchmark.compose import compose_job
from benchmark.figures import pyplot, save_small_png
from benchmark.provenance import stamp, write_below_head
from benchmark.protocol import decision_windows
from benchmark.sweep_grid import run_named_sweep, sweep_jobs
from benchmark.tasks.evaluate import evaluate
from methods.decision import trial_alarm_probability

__all__ = ["COMMAND", "condition_label", "CONDITION_ORDER", "curve_figure", "curve_rows",
           "curve_table", "fa_table", "from_sweep", "job_overrides", "jobs", "KINDS",
           "LITERATURE", "main", "markdown", "MAX_SERIES", "mdl_table", "ordered", "plot",
           "ramp_lag", "ramp_lags", "ROOT", "RULE_ORDER", "run_jobs", "SWEEP_DIR",
           "target_per_trial", "write_figures", "write_sweep_tables", "write_tables"]

ROOT = Path(__file__).resolve().parents[2]
COMMAND = "python -m benchmark.reports.curve"
SWEEP_DIR = ROOT / "multirun" / "curve"
LITERATURE = ("internal about 0.12 L/min offline and 0.2-0.25 L/min online, external 0.3 L/min "
              "(wavelet and Hilbert-Huang methods; no false-alarm rate or delay stated)")


# an operating condition of sweep=robustness, set on a curve's jobs (the group and its default)
OPERATING_GROUPS = (("load", "none"), ("control", "open"), ("drift", "none"), ("signal", "sine"))


def condition_label(overrides) -> str:
    """The curve a job belongs to: an operating condition other than the default (`load=force`,
    `control=position`, `drift=thermal`, `signal=chirp`), `law=orifice`, `profile=ramp`, else
    `variability=NAME`."""
    d = dict(o.split("=", 1) for o in overrides)
    for group, default in OPERATING_GROUPS:
        if d.get(group, default) != default:
            return f"{group}={d[group]}"
    if d.get("fault.law", "laminar") != "laminar":
        return f"law={d['fault.law']}"
    if d.get("fault.profile", "step") != "step":
        return f"profile={d['fault.profile']}"
    return f"variability={d.get('variability', 'paper')}"


def jobs(extra=()) -> list[list[str]]:
    """The override lists of every job of sweep=curve, `extra` appended to each."""
    return [["sweep=curve", *j, *extra] for j in sweep_jobs("curve")]


def run_jobs(job_list) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(rows of every evaluated trial, lags behind the ramp leaks of the methods that give a
    per-sample leak estimate) of `job_list`, in this process."""
    frames, lags = [], []
    for ovs in job_list:
        job, choices = compose_job(ovs)
        ev = evaluate(job, choices)
        r = ev.rows.copy()
        r["rule"] = r["decision"].where(r["decision"] != "none", "own")
        r["condition"] = condition_label(ovs)
        frames.append(r)
        if job.fault.get("profile") == "ramp" and hasattr(ev.detections, "estimates") \
                and ev.detections.estimates:
            lags.append(ramp_lag(job, ev, job.fault["kind"]))
    return (pd.concat(frames, ignore_index=True),
            pd.concat(lags, ignore_index=True) if lags else pd.DataFrame())


def job_overrides(job_dir: Path) -> list[str]:
    """A finished Hydra job's command-line overrides (its .hydra/overrides.yaml)."""
    return [str(o) for o in OmegaConf.load(Path(job_dir) / ".hydra" / "overrides.yaml")]


def from_sweep(sweep_dir: Path) -> pd.DataFrame:
    """The rows of a finished `sweep=curve` (each job's trials.csv, labelled from its overrides)."""
    frames = []
    for p in sorted(Path(sweep_dir).glob("*/trials.csv")):
        ovs = job_overrides(p.parent)
        r = pd.read_csv(p, keep_default_na=False, na_values=[""])
        r["rule"] = r["decision"].where(r["decision"] != "none", "own")
        r["condition"] = condition_label(ovs)
        frames.append(r)
    if not frames:
        raise FileNotFoundError(f"no */trials.csv under {sweep_dir}")
    return pd.concat(frames, ignore_index=True)


def ramp_lags(sweep_dir: Path) -> pd.DataFrame:
    """The lags behind the ramp leaks of a finished sweep=curve of each method that estimates
    the leak: its ramp jobs evaluated again in this process (`run_jobs`), kept in
    `sweep_dir/ramp_lags.csv`; read from there when it is newer than every job."""
    sweep_dir = Path(sweep_dir)
    path = sweep_dir / "ramp_lags.csv"
    dirs = [p.parent for p in sorted(sweep_dir.glob("*/trials.csv"))]
    newest = max((p.stat().st_mtime for d in dirs for p in [d / "trials.csv"]), default=0.0)
    if path.exists() and path.stat().st_mtime >= newest:
        lags = pd.read_csv(path)
        if "method" in lags:  # else written before lags named their method: made again
            return lags
    estimators = {f"method={m}" for m, e in registry.methods(include_plugins=True).items()
                  if e.estimates_leak}
    ramp = [o for o in (job_overrides(d) for d in dirs)
            if "fault.profile=ramp" in o and estimators & set(o)]
    lags = run_jobs(ramp)[1] if ramp else pd.DataFrame(columns=["method", "kind", "coefficient_m3pspa", "lag_s"])
    lags.to_csv(path, index=False)
    return lags


def ramp_lag(job, ev, kind) -> pd.DataFrame:
    """Lag (s) of a method's coefficient estimate behind a ramp leak: the time its estimate first
    reaches half the final coefficient minus the time the true coefficient does (onset + ramp/2)."""
    name = {"external_1": "k_el1_hat", "external_2": "k_el2_hat", "internal": "k_i_hat"}[kind]
    est = ev.detections.estimates.get(name)
    if est is None:  # a bank of hypotheses (mh_ekf) names each fault's parameter theta_<kind> (SI)
        est = ev.detections.estimates.get(f"theta_{kind}")
    faulty = (ev.rows["fault_kind"] != "none").to_numpy()
    t = ev.batch.t_s
    coef = float(job.fault.get("coefficient"))
    onsets = ev.rows["onset_s"].to_numpy(float)  # each trial's own (drawn from a range per trial)
    out = []
    for i in np.flatnonzero(faulty):
        onset = onsets[i]
        half_true = onset + float(job.fault["ramp_s"]) / 2
        reach = np.flatnonzero((t >= onset) & (est[i] >= coef / 2)) if est is not None else []
        out.append({"method": ev.summary["method"], "kind": kind, "coefficient_m3pspa": coef,
                    "lag_s": (t[reach[0]] - half_true) if len(reach) else np.nan})
    return pd.DataFrame(out)


def _ci(x, fn):
    lo, hi = M.bootstrap_ci(np.asarray(x, float), statistic=fn, n_boot=500, seed=0)
    return lo, hi


def curve_table(rows: pd.DataFrame, within_s: float) -> pd.DataFrame:
    f = rows[rows.fault_kind != "none"].copy()
    f["hit"] = M.detected_within(f["detection_delay_s"].to_numpy(float), within_s)
    out = []
    for key, g in f.groupby(["condition", "method", "rule", "fault_kind", "coefficient_m3pspa"], sort=False):
        hit = g["hit"].to_numpy(float)
        det = g["detected"].astype(bool).to_numpy()
        delay = g["detection_delay_s"].to_numpy(float)[det]
        iso = (g["isolated_kind"] == g["fault_kind"]).to_numpy(float)[det]
        right = g["fault_size_indicator"].to_numpy(float)[(g["isolated_kind"] == g["fault_kind"]).to_numpy()]
        lo, hi = _ci(hit, np.mean)
        dlo, dhi = _ci(delay, np.median) if delay.size else (np.nan, np.nan)
        out.append({"condition": key[0], "method": key[1], "rule": key[2], "kind": key[3],
                    "coefficient_m3pspa": key[4], "n": len(g),
                    "mean_leak_lpm": float(g["mean_leak_lpm"].mean()),
                    "p_detect_within": float(hit.mean()), "p_lo": lo, "p_hi": hi,
                    "median_delay_s": float(np.median(delay)) if delay.size else np.nan,
                    "delay_lo": dlo, "delay_hi": dhi,
                    "isolation_accuracy": float(iso.mean()) if iso.size else np.nan,
                    "estimated_leak_lpm": float(g["estimated_leak_lpm"].mean()),
                    # the indicator is the coefficient of the kind a trial is isolated as (a
                    # bank's may be a bias in Pa): its accuracy over the trials isolated right
                    "fault_size_indicator": float(right.mean()) if right.size else np.nan,
                    "fsi_rms_rel": (float(np.sqrt(np.mean((right / key[4] - 1) ** 2)))
                                    if right.size else np.nan),
                    "n_isolated_right": int(right.size),
                    "n_not_ok": int((g["status"] != "ok").sum())})
    return pd.DataFrame(out)


def mdl_table(rows: pd.DataFrame, within_s: float, rate: float) -> pd.DataFrame:
    f = rows[rows.fault_kind != "none"]
    out = []
    for key, g in f.groupby(["condition", "method", "rule", "fault_kind"], sort=False):
        hit = M.detected_within(g["detection_delay_s"].to_numpy(float), within_s)
        c, lpm = M.minimum_detectable_leak(g["coefficient_m3pspa"], g["mean_leak_lpm"], hit, rate)
        out.append({"condition": key[0], "method": key[1], "rule": key[2], "kind": key[3],
                    "mdl_coefficient_m3pspa": c, "mdl_lpm": lpm})
    return pd.DataFrame(out)


def target_per_trial(rule: str, duration_s: float) -> float:
    """The calibration target as a probability per healthy trial: 1 - exp(-target_fa_per_h *
    monitored hours), monitored from max(warm-up, reference end) to the end (an upper bound
    since benchmark version 3, whose thresholds hold the counted runs: a rule that re-alarms
    alarms in fewer trials, more often in each), for `rule` as
    sweep=curve configures it (`own`: the default decision group, which ekf_aug and mlp
    calibrate their own statistics to)."""
    job, _ = compose_job(["sweep=curve"] + ([f"decision={rule}"] if rule != "own" else []))
    t_mon = decision_windows(job.decision)[3]
    return trial_alarm_probability(float(job.decision["target_fa_per_h"]), (duration_s - t_mon) / 3600.0)


def fa_table(rows: pd.DataFrame) -> pd.DataFrame:
    """False alarms on the healthy evaluation trials (fresh seeds, role 5) per method and rule,
    with a Clopper-Pearson 95% interval beside the calibration target per trial; each job
    re-evaluates the same shared healthy trials, so each (condition, method, rule) counts its
    healthy trials once."""
    h = rows[rows.fault_kind == "none"].drop_duplicates(["condition", "method", "rule", "index"])
    targets: dict = {}
    out = []
    for key, g in h.groupby(["condition", "method", "rule"], sort=False):
        n, k = len(g), int(g["false_alarm"].astype(bool).sum())
        ci = stats.binomtest(k, n).proportion_ci(0.95) if n else None
        tk = (key[2], float(g["duration_s"].iloc[0]))
        if tk not in targets:
            targets[tk] = target_per_trial(*tk)
        out.append({"condition": key[0], "method": key[1], "rule": key[2], "n_healthy": n,
                    "false_alarms": k, "target_per_trial": targets[tk],
                    "fa_lo": ci.low if ci else np.nan, "fa_hi": ci.high if ci else np.nan})
    return pd.DataFrame(out)


KINDS = ("external_1", "external_2", "internal")
MAX_SERIES = 8  # series per panel: more are not told apart


def _method_styles(methods) -> dict:
    """method -> (colour, marker), distinct for up to 20 methods, the same in every panel."""
    from matplotlib import colormaps

    names = sorted(set(methods))
    cmap = colormaps["tab10" if len(names) <= 10 else "tab20"]
    markers = "osD^v<>phX*"
    return {m: (cmap(i % cmap.N), markers[i % len(markers)]) for i, m in enumerate(names)}


def curve_rows(c: pd.DataFrame) -> list:
    """The figure's rows: (rule, [methods]) for each rule in `RULE_ORDER` (then any other),
    each with at most MAX_SERIES methods (a rule with more takes several rows)."""
    rules = [r for r in RULE_ORDER if (c.rule == r).any()] + sorted(set(c.rule) - set(RULE_ORDER))
    out = []
    for r in rules:
        methods = sorted(set(c.loc[c.rule == r, "method"]))
        for i in range(0, len(methods), MAX_SERIES):
            out.append((r, methods[i:i + MAX_SERIES]))
    return out


def curve_figure(curve: pd.DataFrame, condition: str):
    """The detection curve of one condition: a row per rule (`curve_rows`), in it one panel per
    leak kind of P(detected within 5 s) and one of the median delay against the measured mean
    leak flow (L/min, log), each method in its own colour and marker with its bootstrap 95 %
    band, the row's legend outside the panels on the right. Returns the Figure."""
    plt = pyplot()
    c = curve[curve.condition == condition]
    rows = curve_rows(c)
    styles = _method_styles(c.method)
    n_rows = max(1, len(rows))
    height = 2.55 * n_rows + 1.0
    fig = plt.figure(figsize=(17.0, height))
    # a narrow empty column parts the P(detect) panels from the delay panels
    grid = fig.add_gridspec(n_rows, 7, left=0.05, right=0.865, bottom=0.55 / height,
                            top=1.0 - 0.85 / height, hspace=0.32, wspace=0.3,
                            width_ratios=[1, 1, 1, 0.12, 1, 1, 1])
    first = {}
    for i, (rule, methods) in enumerate(rows):
        axes = []
        for j in range(6):
            share = first.get(j % 3)
            ax = fig.add_subplot(grid[i, j if j < 3 else j + 1], sharex=share)
            first.setdefault(j % 3, ax)
            axes.append(ax)
        for m in methods:
            color, marker = styles[m]
            lab = m if rule == "own" else f"{m} / {rule}"
            for j, kind in enumerate(KINDS):
                g = c[(c.kind == kind) & (c.method == m) & (c.rule == rule)].sort_values("mean_leak_lpm")
                if g.empty:
                    continue
                x = g["mean_leak_lpm"].to_numpy(float)
                axes[j].plot(x, g["p_detect_within"], marker=marker, ms=4, lw=1.2, color=color,
                             label=lab if j == 0 else None)
                axes[j].fill_between(x, g["p_lo"], g["p_hi"], color=color, alpha=0.12, lw=0)
                d = g["median_delay_s"].to_numpy(float)
                axes[3 + j].plot(x, d, marker=marker, ms=4, lw=1.2, color=color)
                axes[3 + j].fill_between(x, g["delay_lo"], g["delay_hi"], color=color, alpha=0.12,
                                         lw=0)
        for j, kind in enumerate(KINDS):
            ax, ad = axes[j], axes[3 + j]
            ax.set_ylim(-0.03, 1.03)
            for a in (ax, ad):
                a.set_xscale("log")
                if i == 0:
                    a.set_title(kind)
                if i == n_rows - 1:
                    a.set_xlabel("mean leak flow (L/min)")
            ad.set_yscale("log")
        name = "own score" if rule == "own" else f"rule {rule}"
        axes[0].set_ylabel(f"{name}\nP(detected within 5 s)")
        axes[3].set_ylabel("median delay (s)")
        handles, labels = axes[0].get_legend_handles_labels()
        axes[5].legend(handles, labels, loc="center left", bbox_to_anchor=(1.04, 0.5),
                       frameon=False, title=name)
    fig.suptitle(f"Detection curve, {condition}: P(detected within 5 s) and median delay; "
                 "thresholds at 1 false alarm per hour; bands: bootstrap 95 %",
                 y=1.0 - 0.2 / height, va="top")
    return fig


def plot(curve: pd.DataFrame, path: Path, condition: str) -> None:
    """`curve_figure` of ``condition`` written to ``path`` (a 256-colour PNG at 100 dpi)."""
    plt = pyplot()
    fig = curve_figure(curve, condition)
    save_small_png(fig, path)
    plt.close(fig)


def write_figures(curve: pd.DataFrame, out: Path) -> None:
    """`out`_paper.png and `out`_rig.png: `plot` of the curve table's two variability curves."""
    out = Path(out)
    for cond, name in (("variability=paper", "paper"), ("variability=rig", "rig")):
        plot(curve, out.parent / f"{out.name}_{name}.png", cond)


def _f(v, spec: str = ".3g") -> str:
    """v formatted by spec, "-" where it is missing or not finite."""
    return "-" if v is None or not np.isfinite(v) else format(v, spec)


def markdown(curve, mdl, fa, lags, trials, command: str = COMMAND) -> str:
    lines = [stamp(command), "",
             f"{trials} faulty trials per point (each its own seed) and {trials} shared healthy "
             "trials per method and rule; detection means a counted alarm within 5 s of onset; "
             "thresholds at 1 false alarm per hour from 500 healthy calibration trials.", "",
             "## Minimum detectable leak (L/min), detected within 5 s in >= 95% of trials", "",
             f"Literature, for comparison: {LITERATURE}.", ""]
    piv = mdl.assign(label=mdl.method + "/" + mdl.rule.str.replace("own", "-", regex=False))
    for cond, g in piv.groupby("condition", sort=False):
        lines += [f"### {cond}", "", "| method/rule | external_1 | external_2 | internal |", "|---|---|---|---|"]
        for lab, gg in g.groupby("label", sort=False):
            vals = {r.kind: r.mdl_lpm for r in gg.itertuples()}
            lines.append(f"| {lab} | " + " | ".join(_f(vals.get(k)) for k in ("external_1", "external_2", "internal")) + " |")
        lines.append("")
    lines += ["## False alarms on the fresh healthy trials", "",
              "| condition | method/rule | healthy trials | false alarms | target per trial (1/h) | 95% interval of the rate per trial |",
              "|---|---|---|---|---|---|"]
    for r in fa.itertuples():
        lines.append(f"| {r.condition} | {r.method}/{r.rule} | {r.n_healthy} | {r.false_alarms} | "
                     f"{r.target_per_trial:.4f} | [{r.fa_lo:.3f}, {r.fa_hi:.3f}] |")
    estimators = [m for m, e in registry.methods(include_plugins=True).items()
                  if e.estimates_leak and (curve.method == m).any()]
    for m in estimators:
        est = curve[curve.method == m]
        lines += ["", f"## {m}: estimation accuracy of the leak coefficient", "",
                  "Bias = mean estimated / injected - 1, rms = rms of (estimated / injected - 1), over the "
                  "trials of each level isolated as the injected kind (n: how many of the level's "
                  "trials; the estimate is that kind's coefficient at the end of the trial), and the "
                  "mean estimated flow over the detected trials.", "",
                  "| condition | kind | injected (m^3/(s Pa)) | flow (L/min) | n | bias | rms | est. flow (L/min) |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in est.itertuples():
            bias = r.fault_size_indicator / r.coefficient_m3pspa - 1
            lines.append(f"| {r.condition} | {r.kind} | {r.coefficient_m3pspa:.3g} | {r.mean_leak_lpm:.3g} | "
                         f"{r.n_isolated_right} | {_f(bias, '+.3f')} | {_f(r.fsi_rms_rel, '.3f')} | "
                         f"{_f(r.estimated_leak_lpm)} |")
    for m, ml in (lags.groupby("method", sort=True) if len(lags) else []):
        lines += ["", f"## {m}: lag behind a ramp leak (10 s ramp)", "",
                  "Time the estimate first reaches half the final coefficient minus the time the true "
                  "coefficient does (onset + 5 s), median over trials. A negative lag means the estimate's "
                  "own noise crossed half of a small coefficient before the leak had grown (below "
                  "about 0.05 L/min): there the lag is not defined by the leak.", "",
                  "| kind | injected | median lag (s) |", "|---|---|---|"]
        for (kind, c), g in ml.groupby(["kind", "coefficient_m3pspa"], sort=True):
            lines.append(f"| {kind} | {c:.3g} | {_f(float(np.nanmedian(g['lag_s'])))} |")
    lines += ["", "## The curves", "", "![variability=paper](detection_curve_paper.png)", "",
              "![variability=rig](detection_curve_rig.png)", "",
              "Per-point figures with bootstrap 95% intervals are in `detection_curve.csv`."]
    return "\n".join(lines) + "\n"


CONDITION_ORDER = ("variability=paper", "variability=rig", "law=orifice", "profile=ramp")
RULE_ORDER = ("ma", "cusum", "glr", "chi2", "own")


def ordered(rows: pd.DataFrame) -> pd.DataFrame:
    """Rows sorted for the tables: condition, method, rule (the paper's ma first), kind, size."""
    key = {"condition": lambda c: c.map({v: i for i, v in enumerate(CONDITION_ORDER)}).fillna(99),
           "rule": lambda c: c.map({v: i for i, v in enumerate(RULE_ORDER)}).fillna(99)}
    cols = ["condition", "method", "rule", "fault_kind", "coefficient_m3pspa", "index"]
    return rows.sort_values(cols, key=lambda c: key[c.name](c) if c.name in key else c,
                            kind="stable").reset_index(drop=True)


def write_tables(rows: pd.DataFrame, lags: pd.DataFrame, out: Path, command: str = COMMAND) -> None:
    """`out`.md (the tables under a hand-written head kept above `<!-- generated -->`), `out`.csv
    (one row per curve point) and `out`_paper.png, `out`_rig.png."""
    within, rate = 5.0, 0.95
    rows = ordered(rows)
    curve = curve_table(rows, within)
    mdl = mdl_table(rows, within, rate)
    fa = fa_table(rows)
    faulty = rows[rows.fault_kind != "none"]
    trials = int(faulty.groupby(["condition", "method", "rule", "fault_kind", "coefficient_m3pspa"]).size().max()) \
        if len(faulty) else 0
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    curve.to_csv(out.with_suffix(".csv"), index=False, float_format="%.6g")
    write_figures(curve, out)
    write_below_head(out.with_suffix(".md"), markdown(curve, mdl, fa, lags, trials, command),
                     "# Detection curve against leak size\n\n")


def write_sweep_tables(sweep_dir, out: Path | None = None, command: str | None = None) -> None:
    """The tables of a finished `sweep=curve`: into `out` (default: the sweep directory's
    `detection_curve.*`; this is the sweep's Hydra callback)."""
    sweep_dir = Path(sweep_dir)
    write_tables(from_sweep(sweep_dir), ramp_lags(sweep_dir), Path(out or sweep_dir / "detection_curve"),
                 command or f"python -m benchmark.reports.curve --table-only --sweep-dir {sweep_dir}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--table-only", action="store_true", help="only rebuild the tables from the sweep dir")
    ap.add_argument("--sweep-dir", default=str(SWEEP_DIR))
    ap.add_argument("--out", default=str(ROOT / "results" / "detection_curve"))
    ap.add_argument("--figures-only", action="store_true",
                    help="only redraw the PNGs from the committed OUT.csv (one row per curve point)")
    ap.add_argument("overrides", nargs="*", help="extra arguments for the sweep (e.g. hydra/launcher=joblib)")
    args = ap.parse_args(argv)
    if args.figures_only:
        out = Path(args.out)
        write_figures(pd.read_csv(out.with_suffix(".csv")), out)
        print(f"wrote {out}_paper.png, {out}_rig.png", file=sys.stderr)
        return
    if not args.table_only:
        run_named_sweep("curve", args.overrides, args.sweep_dir)
    write_sweep_tables(Path(args.sweep_dir), Path(args.out), COMMAND)
    print(f"wrote {args.out}.md, .csv and PNGs", file=sys.stderr)


if __name__ == "__main__":
    main()
