"""Regenerate committed tables: `python -m benchmark.reports.regenerate leaderboard`.

`leaderboard` runs the named sweeps (default: paper, levels, rig, rules) with `python -m benchmark
sweep=<name> hydra.sweep.dir=multirun/<name>` from the repository root, so a job already done
there is skipped (its summary.json carries the same config hash) and simulated trials and
fitted detectors come from the cache; then it writes `results/LEADERBOARD.md` (one section per
sweep: the leaderboard's tables, stamped with the command, commit, date and package versions)
and `results/LEADERBOARD.csv` (the method rows of every sweep, with a `sweep` column). Extra
arguments are passed to every sweep, e.g. `hydra/launcher=joblib`, or `include_plugins=true` to
add the methods installed packages register (the sweeps run the repository's own methods
otherwise). Exit status 1 if a sweep had a failed job (the tables are still written, with the
job's status=error).

`--fresh` deletes the sweep directories first (the trial cache is kept; it is keyed by
SIMULATOR_VERSION). Without it a finished job is skipped only when its config hash matches,
and that hash covers the project's code as well as the job's config
(`benchmark.digests.config_hash`), so after any change to benchmark/, datasets/ or methods/
every job runs again. `--no-run` only rebuilds the tables from the existing sweep
directories.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from benchmark import leaderboard as LB
from benchmark.provenance import MARKER, stamp
from benchmark.reports.calibration import HOLD_LIMITED

__all__ = ["DEFAULT_SWEEPS", "calibration_note", "leaderboard", "main", "ranking_head", "RESULTS",
           "ROOT", "run_sweep", "TITLES"]

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
DEFAULT_SWEEPS = ("paper", "levels", "rig", "rules")
# the reference baselines (conf/method/never.yaml, random.yaml): they are meant not to detect
BASELINES = ("never", "random")
TITLES = {
    "paper": "paper: every method x 3 leaks x Table 2's 2 levels, 20 + 20 trials per case",
    "levels": "levels: every method x 3 leaks x 11 coefficients (1e-13 to 3e-11 m^3/(s Pa)), 20 + 20 trials per case",
    "rig": "rig: the paper grid under rig-to-rig variability (variability=rig)",
    "rules": "rules: every residual method with each sequential rule it can use (cusum, glr; chi2 for the Kalman filters) on the paper grid, 20 + 20 trials per case",
    "ci": "ci: every method, 2 + 2 short trials per case (a smoke test, not a result)",
}


def run_sweep(name: str, extra: list[str], sweep_root: Path) -> tuple[int, float]:
    sweep_dir = sweep_root / name
    cmd = [sys.executable, "-m", "benchmark", f"sweep={name}", f"hydra.sweep.dir={sweep_dir}", *extra]
    print(f"regenerate: {' '.join(cmd[1:])}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    rc = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL).returncode
    wall = time.perf_counter() - t0
    print(f"regenerate: sweep={name} exited {rc} after {wall:.0f} s", file=sys.stderr, flush=True)
    return rc, wall


def ranking_head(out_dir: Path) -> str:
    """The discriminating view at the leaderboard's head: the generated part of
    ``out_dir/ranking.md`` (`benchmark.reports.ranking`: minimum detectable leak at a verified
    1 false alarm per hour under variability=rig, delay at a small leak, robustness, the
    held-out input, the critical-difference diagram), or a line saying it is missing."""
    path = out_dir / "ranking.md"
    if not path.exists() or MARKER not in path.read_text():
        return ("## Ranking\n\nNo `ranking.md` here: run `python -m benchmark.reports.ranking` "
                "for the view that ranks.\n\n")
    body = path.read_text().split(MARKER, 1)[1].strip()
    return ("## Ranking: the view that discriminates\n\n"
            "Copied from [ranking.md](ranking.md) (`python -m benchmark.reports.ranking`, its own "
            "run and stamp there), where its commentary is.\n\n" + body + "\n\n")


def calibration_note(out_dir: Path) -> str:
    """What false-alarm rate the sweeps' figures hold at: the target, and the method x rule x
    variability cells that ``out_dir/calibration.csv`` (`benchmark.reports.calibration`) found
    above it."""
    text = ("Every figure below holds at thresholds calibrated to `decision.target_fa_per_h` = 1 "
            "false alarm per hour on healthy calibration trials alone. ")
    path = out_dir / "calibration.csv"
    if not path.exists():
        return text + "No `calibration.csv` here verifies them.\n\n"
    cal = pd.read_csv(path)
    failed = cal[cal["failed"].astype(bool)]
    cells = ", ".join(f"{r.method}/{r.decision} under {r.variability} ({r.fa_per_h:.2g}/h)"
                      for r in failed.itertuples())
    text += (f"[calibration.md](calibration.md) verifies each method x rule x variability "
             f"on fresh healthy hours: {len(cal) - len(failed)} of {len(cal)} cells hold; "
             + (f"above target at a family-wise 5 % level: {cells}. A row of those methods with "
                "those rules runs at more false alarms than the others." if len(failed)
                else "none is above target at a family-wise 5 % level."))
    if "raw_alarm_fraction" in cal:
        held = cal[cal["raw_alarm_fraction"] > HOLD_LIMITED]
        names = sorted({f"{r.method}/{r.decision}" for r in held.itertuples()})
        if names:
            text += (f" Hold-limited (raw alarm on over {HOLD_LIMITED:.0%} of healthy time, so a "
                     f"leak arriving during a raw run is scored an early alarm): "
                     f"{', '.join(names)}.")
    return text + "\n\n"


def saturation_note(board) -> str:
    """Whether the paper grid ranks: the methods (alarming ones; the reference baselines left
    out) whose detection rate on it is below 1, read from the sweep's board."""
    if board is None:
        return ""
    m = board.methods
    m = m[~m["method"].isin(BASELINES)]
    below = m[m["detection_rate"] < 1.0]
    if below.empty:
        return ("On the paper's grid (Table 2's two levels per kind) every method detects every "
                "leak (detection rate 1 for each row), so those tables do not rank; they are kept "
                "as the reproduction's record.\n\n")
    rows = ", ".join(f"{r.method}/{r.decision} {r.detection_rate:.3g}" for r in below.itertuples())
    return (f"On the paper's grid (Table 2's two levels per kind) the detection rate is below 1 "
            f"for {rows}; every other method detects every leak there.\n\n")


def leaderboard(sweeps, extra, sweep_root: Path, out_dir: Path, command: str, run: bool = True) -> int:
    status = 0
    sections, tables = [], []
    paper_board = None
    for name in sweeps:
        if run:
            rc, _ = run_sweep(name, extra, sweep_root)
            if rc == 2:  # a configuration error: nothing ran
                return 2
            status = max(status, int(rc != 0))
        board = LB.build(sweep_root / name)
        if board is None:
            continue
        LB.write(board)
        if name == "paper":
            paper_board = board
        status = max(status, int(bool(board.failed_jobs())))
        sections.append(LB.to_markdown(board, title=TITLES.get(name, name), heading="##"))
        t = board.methods.copy()
        t.insert(0, "sweep", name)
        tables.append(t)
    out_dir.mkdir(parents=True, exist_ok=True)
    head = ("# Leaderboard\n\n"
            "Detection and isolation of leaks in the servovalve-driven cylinder (An & Sepehri 2005), "
            "scored by `benchmark/leaderboard.py` from every job of each named sweep "
            "(`conf/sweep/<name>.yaml`). One row per method; per-kind tables below it.\n\n"
            + stamp(command) + "\n" + ranking_head(out_dir)
            + "## The named sweeps\n\n" + calibration_note(out_dir)
            + saturation_note(paper_board))
    (out_dir / "LEADERBOARD.md").write_text(head + "\n".join(sections))
    pd.concat(tables, ignore_index=True).to_csv(out_dir / "LEADERBOARD.csv", index=False, float_format="%.6g") \
        if tables else None
    print(f"wrote {out_dir}/LEADERBOARD.md, LEADERBOARD.csv", file=sys.stderr)
    return status


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="python -m benchmark.reports.regenerate")
    ap.add_argument("what", choices=["leaderboard"])
    ap.add_argument("--sweeps", default=",".join(DEFAULT_SWEEPS),
                    help="comma-separated named sweeps (default: %(default)s)")
    ap.add_argument("--sweep-root", default=str(ROOT / "multirun"),
                    help="where the sweep directories are (default: multirun/ of the repository)")
    ap.add_argument("--out", default=str(RESULTS), help="output directory (default: results/)")
    ap.add_argument("--no-run", action="store_true", help="only rebuild from the existing sweep directories")
    ap.add_argument("--fresh", action="store_true",
                    help="delete the sweep directories first, so that no job is skipped (a job is "
                         "skipped on its config hash alone, which does not see code changes)")
    args, extra = ap.parse_known_args(argv)
    sweeps = [s for s in args.sweeps.split(",") if s]
    if args.fresh and not args.no_run:
        for name in sweeps:
            shutil.rmtree(Path(args.sweep_root) / name, ignore_errors=True)
    # the stamp names the command that regenerates from scratch (--no-run gives the same tables)
    command = "python -m benchmark.reports.regenerate " + " ".join(a for a in argv if a not in ("--no-run", "--fresh"))
    return leaderboard(sweeps, extra, Path(args.sweep_root), Path(args.out), command.strip(),
                       run=not args.no_run)


if __name__ == "__main__":
    sys.exit(main())
