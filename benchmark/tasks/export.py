"""task=export: N trials of the configured fault as one row per sample, and a PNG of trial 0.

A Parquet export carries its provenance in the file's key-value metadata under `leakbench`
(`docs/dataset_card.md`): the resolved config of what was simulated, the base seed and role,
the commit and the simulator version. An existing output is replaced only with
`overwrite=true` (checked at validation); a missing parent directory is created.
"""
from __future__ import annotations

import sys
import time

from benchmark.io_checks import make_parent
from benchmark.protocol import BENCHMARK_VERSION, ROLE_EVAL_FAULTY
from benchmark.provenance import commit
from datasets.export import plot_trial, to_frame, write_table
from datasets.scenario import SIMULATOR_VERSION
from datasets.simulator import simulate

__all__ = ["PROVENANCE_CONFIG_KEYS", "provenance", "run_export"]

# the parts of the job's config that decide what is simulated
PROVENANCE_CONFIG_KEYS = ("plant", "plant_file", "scenario", "fault", "signal", "noise",
                          "variability", "load", "control", "drift", "seed", "split",
                          "trials")


def provenance(job) -> dict:
    """The `leakbench` metadata of an export of `job`: config (the resolved keys above and the
    conditions' label), seed, role, commit (`+dirty` when the working tree differs),
    simulator_version and benchmark_version."""
    config = {k: job.raw[k] for k in PROVENANCE_CONFIG_KEYS if job.raw.get(k) is not None}
    config["conditions"] = job.scenario.conditions.label
    return {"config": config, "seed": job.seed, "split": job.split, "role": ROLE_EVAL_FAULTY, "commit": commit(),
            "simulator_version": SIMULATOR_VERSION, "benchmark_version": BENCHMARK_VERSION}


def run_export(job):
    t0 = time.perf_counter()
    batch = simulate(job.scenario, job.seed, ROLE_EVAL_FAULTY, range(job.trials), truth=True,
                     progress=job.progress, split=job.split)
    df = to_frame(batch)
    png = job.out.with_suffix(".png")
    make_parent(job.out)
    write_table(df, job.out, metadata=provenance(job))
    plot_trial(batch, png, 0)
    print(f"wrote {job.out} ({len(df)} rows, {job.trials} trials) and {png} "
          f"in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return str(job.out)
