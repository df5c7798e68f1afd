"""task=export: N trials of the configured fault as one row per sample, and a PNG of trial 0."""
from __future__ import annotations

import sys
import time

from benchmark.protocol import ROLE_EVAL_FAULTY
from datasets.export import plot_trial, to_frame, write_table
from datasets.simulator import simulate

__all__ = ["run_export"]


def run_export(job):
    t0 = time.perf_counter()
    batch = simulate(job.scenario, job.seed, ROLE_EVAL_FAULTY, range(job.trials), truth=True,
                     progress=job.progress)
    df = to_frame(batch)
    png = job.out.with_suffix(".png")
    write_table(df, job.out)
    plot_trial(batch, png, 0)
    print(f"wrote {job.out} ({len(df)} rows, {job.trials} trials) and {png} "
          f"in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return str(job.out)
