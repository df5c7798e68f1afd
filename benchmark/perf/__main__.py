"""`python -m benchmark.perf`: the benchmark script of every issue — speed, memory and accuracy
figures printed in one run, each beside its reference and the ratio.

    python -m benchmark.perf [--only SECTION ...] [--json FILE]

Sections (each a module of `benchmark.perf` with `measure() -> dict`): the simulator
(`perf_sim`: `benchmark.perf.sim`), the EKF against filterpy (`perf_ekf`), the baseline
detectors (`perf_baselines`), the MLP (`perf_mlp`), the multiple-hypothesis EKF bank
(`perf_mh_ekf`), the decision rules (`perf_rules`), the
streaming monitor (`perf_monitor`), the residual bank's batch and stream
(`perf_residual_bank`), `python -m benchmark method=ekf fault=internal` from an empty trial
cache, then warm (`evaluate`: `benchmark.perf.evaluate`; wall and CPU time, peak memory,
`evaluate_<run>_error` when a run failed) and the peak memory of a 1,000-trial calibration
(`memory`). Tests never time code; this script reports, it does not assert.
"""
from __future__ import annotations

import argparse
import importlib
import json
import time

# section name (as --only takes it) -> (its module under benchmark.perf, its function)
SECTIONS = {"perf_sim": ("sim", "measure"), "perf_ekf": ("ekf", "measure"),
            "perf_baselines": ("baselines", "measure"), "perf_mlp": ("mlp", "measure"),
            "perf_rules": ("rules", "measure"), "perf_monitor": ("monitor", "measure"),
            "perf_residual_bank": ("residual_bank", "measure"),
            "perf_mh_ekf": ("mh_ekf", "measure"),
            "evaluate": ("evaluate", "measure"), "memory": ("evaluate", "measure_memory")}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", help=f"sections to run ({', '.join(SECTIONS)})")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    wanted = args.only or list(SECTIONS)
    figures = {}
    for name in wanted:
        t0 = time.perf_counter()
        print(f"== {name}", flush=True)
        try:
            if name not in SECTIONS:
                raise SystemExit(f"error: --only {name}: unknown section "
                                 f"(one of {', '.join(SECTIONS)})")
            module, function = SECTIONS[name]
            res = getattr(importlib.import_module(f"benchmark.perf.{module}"), function)()
        except ModuleNotFoundError as e:
            print(f"  (not available: {e})")
            continue
        for k, v in res.items():
            print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
        print(f"  ({time.perf_counter() - t0:.1f} s)", flush=True)
        figures[name] = res
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(figures, fh, indent=2, default=str)


if __name__ == "__main__":
    main()
