"""Recompute a sweep's leaderboard: `python -m benchmark.reports.leaderboard DIR`.

Writes `leaderboard.csv`, `leaderboard_cases.csv`, `leaderboard_jobs.csv` and `leaderboard.md`
in DIR (`benchmark.leaderboard`) and prints the Markdown. Exit status 1 if any job of the sweep
has status error, 2 if DIR is not a sweep of evaluate jobs, else 0.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmark.leaderboard import build, to_markdown, write

__all__ = ["main"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmark.reports.leaderboard",
                                 description="Recompute leaderboard.csv/.md of a sweep directory.")
    ap.add_argument("sweep_dir", help="a sweep directory (holding multirun.yaml and the job directories)")
    ap.add_argument("--quiet", action="store_true", help="do not print the Markdown")
    args = ap.parse_args(argv)
    d = Path(args.sweep_dir)
    if not d.is_dir():
        print(f"error: sweep_dir={d}: not a directory", file=sys.stderr)
        return 2
    board = build(d)
    if board is None:
        print(f"error: sweep_dir={d}: not a sweep of evaluate jobs", file=sys.stderr)
        return 2
    write(board)
    if not args.quiet:
        print(to_markdown(board))
    bad = board.failed_jobs()
    if bad:
        print(f"error: {len(bad)} of {len(board.jobs)} jobs failed: "
              + ", ".join(f"{j} ({s})" for j, s in bad), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
