"""`python -m benchmark.perf`: the benchmark script of every issue — speed, memory and accuracy
figures printed in one run, each beside its reference and the ratio.

    python -m benchmark.perf [--only SECTION ...] [--json FILE]

Sections (each a module of `benchmark.perf` with `measure() -> dict`): the simulator
(`perf_sim`: `benchmark.perf.sim`), the EKF against filterpy (`perf_ekf`), the baseline
detectors (`perf_baselines`), the MLP (`perf_mlp`), the decision rules (`perf_rules`), the
streaming monitor (`perf_monitor`), and a warm `python -m benchmark method=ekf fault=internal`
(`evaluate`: wall time of the second of two runs). Tests never time code; this script
reports, it does not assert.
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time

# section name (as --only takes it) -> its module under benchmark.perf
SECTIONS = {"perf_sim": "sim", "perf_ekf": "ekf", "perf_baselines": "baselines", "perf_mlp": "mlp",
            "perf_rules": "rules", "perf_monitor": "monitor"}


def warm_evaluate() -> dict:
    """Wall time of `python -m benchmark method=ekf fault=internal`, cold then warm (same cache)."""
    out = {}
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, LEAKBENCH_CACHE=os.path.join(d, "cache"))
        cmd = [sys.executable, "-m", "benchmark", "method=ekf", "fault=internal",
               f"hydra.run.dir={d}/run", "progress=false"]
        for label in ("cold", "warm"):
            t0 = time.perf_counter()
            r = subprocess.run(cmd, env=env, capture_output=True, text=True)
            out[f"evaluate_{label}_wall_s"] = round(time.perf_counter() - t0, 2)
            if r.returncode != 0:
                out[f"evaluate_{label}_error"] = r.stderr.strip().splitlines()[-1:]
            # the second run must not find the first's summary.json and skip: new run dir
            cmd[-2] = f"hydra.run.dir={d}/run_{label}"
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", help=f"sections to run ({', '.join(SECTIONS)}, evaluate)")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    wanted = args.only or list(SECTIONS) + ["evaluate"]
    figures = {}
    for name in wanted:
        t0 = time.perf_counter()
        print(f"== {name}", flush=True)
        try:
            if name == "evaluate":
                res = warm_evaluate()
            else:
                if name not in SECTIONS:
                    raise SystemExit(f"error: --only {name}: unknown section "
                                     f"(one of {', '.join([*SECTIONS, 'evaluate'])})")
                mod = importlib.import_module(f"benchmark.perf.{SECTIONS[name]}")
                res = mod.measure()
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
