"""Does each threshold give the false-alarm rate it claims? Verified on fresh healthy hours.

    python -m benchmark.reports.calibration                  # every method x rule x variability
    python -m benchmark.reports.calibration --hours 8 --variability paper rig
    python -m benchmark.reports.calibration --variability paper --conditions default load=spring

For every registered method x rule pair (the registry's valid pairs, the reference baselines
included) and each variability, the detector is fitted exactly as a job fits it (its YAML, the
decision group, `calibration_trials` role-1 healthy trials of seed 0) and then run on fresh
healthy trials of role 6 (`ROLE_VERIFICATION`: seeds that no calibration, training or
evaluation draws), at least ``--hours`` of monitored operation. The observed rate is the number
of counted alarm runs (`benchmark.metrics.false_alarm_count`, monitored from max(warm-up,
reference end)) per monitored hour. Runs come in clusters (a trial that alarms often alarms
again), so they are not independent: the 95 % interval is the exact Poisson interval of the
effective count N / phi, times phi, phi = sum r_j^2 / sum r_j over the trials' runs r_j
(`benchmark.metrics.clustered_rate_interval`; the plain Poisson interval of the runs is in the
CSV too, ``poisson_lo``/``poisson_hi``).

A cell **fails** when its rate lies above its target at a family-wise 5 % level: the one-sided
p-value of "rate above target" with the same dispersion
(`benchmark.metrics.clustered_rate_pvalue`), Holm's step-down over the table.

``raw_alarm_fraction`` is the fraction of monitored healthy samples at which the raw alarm
(statistic above threshold, before the hold) is on. A rule with a large fraction is
*hold-limited*: its healthy statistic crosses the threshold over and over in runs shorter than
`metrics.hold_s`, so the hold, not the threshold, sets its false-alarm rate, and a leak that
begins during one of those runs stretches it into a counted run that began before the onset:
an early alarm, never a detection (`docs/metrics.md`).
The table also gives the number of cells expected to lie above their 95 % interval's upper end
by chance alone (2.5 % of the cells), and each threshold's own sampling spread, which the
calibration sample leaves (the calibration's `n_calibration_` trials: an empirical quantile
from r exceedances scatters by about 1/sqrt(r) in rate).

Writes results/calibration.md (commentary above `<!-- generated -->` is kept) and
results/calibration.csv; with ``--conditions``, results/calibration_conditions.md and .csv
(calibrated under the default conditions, verified under each one given). ``--methods``
restricts the table to some methods.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from benchmark import metrics as M
from benchmark.compose import compose_job
from benchmark.fitted import fitted_detector
from benchmark.protocol import ROLE_VERIFICATION, decision_windows
from benchmark.provenance import command_line, stamp, updated_stamp, write_below_head
from benchmark.registry import valid_pairs
from benchmark.reports import update as table_update
from datasets.cache import TrialCache
from datasets.simulator import simulate

__all__ = ["holm", "main", "markdown", "previous_table", "replace_rows", "verify"]

RESULTS = Path(__file__).resolve().parents[2] / "results"
HOLD_LIMITED = 0.05  # raw alarm on over this fraction of healthy monitored time: hold-limited
CHUNK = 64  # verification trials simulated and scored at a time (bounded memory)
HEAD = """# Calibration: false alarms per hour on fresh healthy hours

Every threshold is calibrated to `decision.target_fa_per_h` on the healthy calibration trials
alone. This table checks that claim on healthy trials no calibration ever saw (role 6 seeds),
as a reviewer would: the observed counted alarm runs per monitored hour, a 95 %
interval, and a Holm-corrected one-sided test of "rate above target" over the whole table.
A trial that alarms often alarms again, so the interval and the test treat the runs as
clustered: their spread is widened by the dispersion phi = sum r^2 / sum r of the trials' run
counts r (the CSV also has the plain Poisson interval of the runs, too narrow for clusters).
"""

CONDITIONS_HEAD = """# False alarms per hour under each operating condition, on fresh healthy hours

Every threshold is calibrated under the default conditions alone (the paper's scenario:
open-loop sine, no load, no drift), as `sweep=robustness` calibrates, and then verified on
healthy trials no calibration ever saw (role 6 seeds) under each condition in turn: the
counted alarm runs per monitored hour, a 95 % interval for clustered runs, and a
Holm-corrected one-sided test of "rate above target" over the whole table (see
`results/calibration.md` for the definitions).
"""


def holm(pvalues, alpha: float = 0.05) -> np.ndarray:
    """(m,) bool: rejected by Holm's step-down at family-wise level alpha (p sorted ascending;
    the i-th smallest is rejected while p_(i) <= alpha / (m - i), i = 0, 1, ...)."""
    p = np.asarray(pvalues, dtype=np.float64)
    order = np.argsort(p)
    reject = np.zeros(p.size, bool)
    for rank, i in enumerate(order):
        if p[i] <= alpha / (p.size - rank):
            reject[i] = True
        else:
            break
    return reject


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def verify(variabilities=("paper", "rig"), hours: float = 8.0, seed: int = 0,
           cache: TrialCache | None = None, pairs=None, extra=(), conditions=None) -> pd.DataFrame:
    """One row per method x rule x variability: target, observed counted runs, monitored hours,
    rate, its exact Poisson interval, the one-sided p-value of "rate > target", the threshold's
    calibration method and trials. ``extra`` are further overrides for every job (tests).

    ``conditions`` (None: the default conditions only, and no ``condition`` column): operating
    conditions to verify under, each an override (``load=spring``, ``control=position``, ...) or
    ``default``; the detectors are then calibrated under the default conditions
    (``calibration_conditions=nominal``, as `sweep=robustness` does) and verified on fresh
    healthy trials under each condition, one row per method x rule x variability x condition."""
    cache = cache if cache is not None else TrialCache()
    pairs = pairs if pairs is not None else valid_pairs()
    rows = []
    cases = [(v, None) for v in variabilities] if conditions is None else \
        [(v, c) for v in variabilities for c in conditions]
    for variability, condition in cases:
        where = () if condition is None else (
            ("calibration_conditions=nominal",) if condition == "default"
            else (condition, "calibration_conditions=nominal"))
        label = variability if condition is None else f"{variability} {condition}"
        jobs = {}
        for method, rule in pairs:
            job, _ = compose_job([f"method={method}", f"decision={rule}",
                                  f"variability={variability}", "progress=false", *extra,
                                  *where])
            t0 = time.perf_counter()
            det, *_ = fitted_detector(job, cache)
            jobs[(method, rule)] = (job, det)
            _log(f"calibration: {label} {method}/{rule} fitted in "
                 f"{time.perf_counter() - t0:.1f} s")
        job0 = next(iter(jobs.values()))[0]
        duration = job0.scenario.duration_s
        counts = {key: 0 for key in jobs}
        alarmed = {key: 0 for key in jobs}
        squares = {key: 0 for key in jobs}
        raw_on = {key: 0 for key in jobs}
        raw_samples = {key: 0 for key in jobs}
        monitored = {key: 0.0 for key in jobs}
        t_mon = {key: decision_windows(j.decision)[3] for key, (j, _) in jobs.items()}
        per_trial_h = (duration - min(t_mon.values())) / 3600.0
        n_trials = int(np.ceil(hours / per_trial_h))
        t0 = time.perf_counter()
        for c in range(0, n_trials, CHUNK):
            idx = range(c, min(c + CHUNK, n_trials))
            batch = simulate(job0.healthy, seed, ROLE_VERIFICATION, idx, cache=None, split=job0.split)
            data = batch.measurements()
            nan_onset = np.full(data.n_trials, np.nan)
            for key, (job, det) in jobs.items():
                out = det.run(data)
                ok = np.asarray(out.status) == "ok"
                n = M.false_alarm_count(out.alarm, data.t_s, job.metrics["hold_s"], t_mon[key],
                                        nan_onset)
                counts[key] += int(n[ok].sum())
                alarmed[key] += int((n[ok] > 0).sum())
                squares[key] += int((np.asarray(n[ok], np.int64) ** 2).sum())
                mon = np.asarray(data.t_s) >= t_mon[key]
                raw_on[key] += int(np.asarray(out.alarm)[ok][:, mon].sum())
                raw_samples[key] += int(ok.sum()) * int(mon.sum())
                monitored[key] += float(ok.sum()) * (duration - t_mon[key]) / 3600.0
            done = min(c + CHUNK, n_trials)
            el = time.perf_counter() - t0
            _log(f"calibration: {label} verification trials {done}/{n_trials} "
                 f"({el:.0f} s, ETA {el / done * (n_trials - done):.0f} s)")
        for (method, rule), (job, det) in jobs.items():
            target = float(job.decision["target_fa_per_h"])
            k, h = counts[(method, rule)], monitored[(method, rule)]
            a = alarmed[(method, rule)]
            k2 = squares[(method, rule)]
            lo, hi = M.clustered_rate_interval(k, k2, h)
            plo, phi = M.poisson_interval(k, h)
            rule_obj = getattr(det, "decision_", None)
            rows.append({
                "method": method, "decision": rule, "variability": variability,
                **({} if condition is None else {"condition": condition}),
                "target_fa_per_h": target, "false_alarms": k, "monitored_h": h,
                "alarmed_trials": a, "runs_per_alarmed_trial": k / a if a else np.nan,
                "fa_per_h": k / h if h > 0 else np.nan, "ci_lo": lo, "ci_hi": hi,
                "poisson_lo": plo, "poisson_hi": phi,
                "dispersion": k2 / k if k else 1.0,
                "p_above_target": M.clustered_rate_pvalue(k, k2, h, target) if h > 0 else 1.0,
                "raw_alarm_fraction": (raw_on[(method, rule)] / raw_samples[(method, rule)]
                                       if raw_samples[(method, rule)] else np.nan),
                "calibration_method": getattr(rule_obj, "calibration_method_", "none"),
                "calibration_trials": int(getattr(rule_obj, "n_calibration_",
                                                  job.calibration_trials)),
            })
    df = pd.DataFrame(rows)
    df["failed"] = holm(df["p_above_target"].to_numpy()) if len(df) else []
    df["above_interval"] = df["target_fa_per_h"] < df["ci_lo"]
    return df


KEYS = ["method", "decision", "variability", "condition", "target_fa_per_h"]


def previous_table(path: Path, methods) -> pd.DataFrame:
    """The table at ``path`` (a calibration CSV) for `replace_rows`; ValueError (one line)
    when there is none or no ``methods`` were named."""
    if not methods:
        raise ValueError("needs --methods (the methods whose rows to replace)")
    table_update.require_tables(path)
    return pd.read_csv(path)


def replace_rows(previous: pd.DataFrame, new: pd.DataFrame) -> pd.DataFrame:
    """``previous`` with the cells of ``new``'s methods replaced by ``new``'s, each in its
    place (`benchmark.reports.update.replace_rows`, by method, rule, variability, condition
    and target), then `holm` over the whole table, as `verify` does over what it ran (the
    family is the table)."""
    out = table_update.replace_rows(previous, new, KEYS)
    out["failed"] = holm(out["p_above_target"].to_numpy())
    return out


def markdown(df: pd.DataFrame) -> str:
    """The generated part of calibration.md: summary lines and one table per variability."""
    n = len(df)
    cells = "method x rule x variability" + (" x condition" if "condition" in df else "")
    lines = [f"{n} cells ({cells}), each on "
             f"{df['monitored_h'].min():.1f}-{df['monitored_h'].max():.1f} monitored healthy hours. "
             f"Failed (rate above target at a family-wise 5 % level, Holm): "
             f"**{int(df['failed'].sum())}**. Cells whose interval lies wholly above the target: "
             f"{int(df['above_interval'].sum())}; by chance alone, with every rate exactly at "
             f"its target, about {0.025 * n:.1f} would.", ""]
    # hold-limited is a property of the healthy statistic where it was calibrated: under
    # another condition a rule that alarms all the time is not held by the hold
    held = (df["raw_alarm_fraction"] > HOLD_LIMITED) & (
        df["condition"].eq("default") if "condition" in df else True)
    if held.any():
        names = ", ".join(sorted({f"{r['method']}/{r['decision']}" for _, r in df[held].iterrows()}))
        lines += [f"**Hold-limited** (raw alarm on over {HOLD_LIMITED:.0%} of the healthy monitored "
                  f"time): {names}. Their healthy statistic crosses the threshold again and again "
                  f"in runs shorter than the hold, so the hold sets their rate; a leak that begins "
                  f"during such a run stretches it into a counted run that began before the "
                  f"onset, an early alarm and never a detection: the quicker such a rule "
                  f"responds to a leak, the more of its detections can become early alarms.", ""]
    by = ["variability", "condition"] if "condition" in df else ["variability"]
    for v, g in df.groupby(by, sort=False):
        v = v if isinstance(v, tuple) else (v,)
        title = f"variability={v[0]}" + (f", {v[1]}" if len(v) > 1 else "")
        lines += [f"## {title}", "",
                  "| method | rule | target /h | false alarms (alarmed trials) | hours | rate /h | "
                  "95 % interval | raw alarm on | calibration | verdict |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for i, r in g.iterrows():
            verdict = "**failed**" if r["failed"] else ("above (not significant)"
                                                         if r["above_interval"] else "holds")
            if held[i]:
                verdict += ", hold-limited"
            lines.append(f"| {r['method']} | {r['decision']} | {r['target_fa_per_h']:g} | "
                         f"{r['false_alarms']} ({r['alarmed_trials']}) | {r['monitored_h']:.1f} | "
                         f"{r['fa_per_h']:.2f} | {r['ci_lo']:.2f}-{r['ci_hi']:.2f} | "
                         f"{r['raw_alarm_fraction']:.1%} | {r['calibration_method']} "
                         f"({r['calibration_trials']} trials) | {verdict} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=8.0, help="monitored healthy hours per cell")
    ap.add_argument("--variability", nargs="+", default=["paper", "rig"])
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--conditions", nargs="+", metavar="CONDITION",
                    help="verify under these operating conditions (e.g. default load=spring "
                         "control=position), calibrated under the default ones; writes "
                         "calibration_conditions.md/.csv instead")
    ap.add_argument("--methods", nargs="+", metavar="METHOD",
                    help="only these methods (default: every registered one)")
    ap.add_argument("--update", action="store_true",
                    help="with --methods: verify only those methods and replace their rows in "
                         "the existing table at --out, the other rows read back unchanged and "
                         "the Holm test redone over the whole table (what the full run gives "
                         "when the other methods are as they were)")
    ap.add_argument("--override", action="append", default=[], dest="overrides",
                    metavar="KEY=VALUE",
                    help="a further override for every job, repeatable (e.g. "
                         "--methods residual_bank --override method.window_s=2)")
    a = ap.parse_args(argv)
    if a.hours <= 0:
        print(f"error: --hours={a.hours}: must be > 0", file=sys.stderr)
        return 2
    pairs = valid_pairs()
    if a.methods:
        known = {m for m, _ in pairs}
        bad = [m for m in a.methods if m not in known]
        if bad:
            print(f"error: --methods={bad[0]}: not a registered method (one of: "
                  f"{', '.join(sorted(known))})", file=sys.stderr)
            return 2
        pairs = [(m, r) for m, r in pairs if m in a.methods]
    # before any work: each override composes with every method it is given to, each
    # condition with the default calibration
    checks = [(f"{o} (method={m})", [f"method={m}", o]) for o in a.overrides
              for m in sorted({m for m, _ in pairs})]
    checks += [(f"--conditions={c}", [c, "calibration_conditions=nominal"])
               for c in a.conditions or () if c != "default"]
    for named, overrides in checks:
        try:
            compose_job([*overrides, "progress=false"])
        except Exception as e:  # noqa: BLE001 - named in one line
            print(f"error: {named}: {str(e).splitlines()[0]}", file=sys.stderr)
            return 2
    stem = "calibration_conditions" if a.conditions else "calibration"
    previous = None
    if a.update:
        try:
            previous = previous_table(a.out / f"{stem}.csv", a.methods)
        except ValueError as e:
            print(f"error: --update: {e}", file=sys.stderr)
            return 2
    t0 = time.perf_counter()
    df = verify(tuple(a.variability), a.hours, pairs=pairs, extra=tuple(a.overrides),
                conditions=a.conditions)
    if previous is not None:
        df = replace_rows(previous, df)
    a.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(a.out / f"{stem}.csv", index=False, float_format="%.6g")
    cmd = command_line("python -m benchmark.reports.calibration", argv)
    head = updated_stamp(a.out / f"{stem}.md", cmd) if a.update else stamp(cmd)
    write_below_head(a.out / f"{stem}.md", head + "\n" + markdown(df),
                     CONDITIONS_HEAD if a.conditions else HEAD)
    _log(f"calibration: wrote {a.out}/{stem}.md, .csv in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
