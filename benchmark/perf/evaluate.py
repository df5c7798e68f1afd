"""The main job's cost: `python -m benchmark method=ekf fault=internal` cold (an empty trial
cache; numba's caches as they are) then warm (the same cache), each in a child process; and a
1,000-trial calibration's peak memory.

Per run: wall time (s), CPU time of the child (user + system, s: the figure that a loaded
machine disturbs least), its peak resident memory (MB) and, when it failed, the last line of
its stderr (``evaluate_<label>_error``). Figures are written by default (the job's two PNGs);
progress is off, so the timing holds no terminal output.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

__all__ = ["MEMORY_TRIALS", "measure", "measure_memory", "run_child"]

MEMORY_TRIALS = 1000  # calibration trials of the memory figure (the goal: under 1 GB peak)


def run_child(args, env, workdir) -> dict:
    """Run `python -m benchmark ARGS` in ``workdir``: wall_s, cpu_s, peak_rss_mb, returncode,
    stderr_tail (the last line of stderr)."""
    out_path, err_path = os.path.join(workdir, "stdout.txt"), os.path.join(workdir, "stderr.txt")
    with open(out_path, "w") as out, open(err_path, "w") as err:
        t0 = time.perf_counter()
        p = subprocess.Popen([sys.executable, "-m", "benchmark", *args], env=env, cwd=workdir,
                             stdout=out, stderr=err)
        _, status, usage = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    with open(err_path) as fh:
        lines = [ln for ln in fh.read().splitlines() if ln.strip()]
    return {"wall_s": round(wall, 2), "cpu_s": round(usage.ru_utime + usage.ru_stime, 2),
            "peak_rss_mb": round(usage.ru_maxrss / 1024, 1), "returncode": p.returncode,
            "stderr_tail": lines[-1] if lines else ""}


def measure() -> dict:
    """evaluate_{cold,warm}_{wall_s,cpu_s,peak_rss_mb} (+ _error when a run failed)."""
    out = {}
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, LEAKBENCH_CACHE=os.path.join(d, "cache"), MPLBACKEND="Agg")
        for label in ("cold", "warm"):
            # a new run directory each time: the second must not find the first's summary.json
            r = run_child(["method=ekf", "fault=internal", f"hydra.run.dir={d}/run_{label}",
                           "progress=false"], env, d)
            for key in ("wall_s", "cpu_s", "peak_rss_mb"):
                out[f"evaluate_{label}_{key}"] = r[key]
            if r["returncode"] != 0:
                out[f"evaluate_{label}_error"] = r["stderr_tail"]
    return out


def measure_memory(n_trials: int = MEMORY_TRIALS) -> dict:
    """calibration_{n}_peak_rss_mb: peak memory of `method=ekf fault=internal trials=2
    calibration_trials=n` from an empty trial cache (its wall and CPU time too)."""
    out = {}
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, LEAKBENCH_CACHE=os.path.join(d, "cache"), MPLBACKEND="Agg")
        r = run_child(["method=ekf", "fault=internal", "trials=2",
                       f"calibration_trials={n_trials}", "figures=false", "progress=false",
                       f"hydra.run.dir={d}/run"], env, d)
    tag = f"calibration_{n_trials}"
    out[f"{tag}_peak_rss_mb"] = r["peak_rss_mb"]
    out[f"{tag}_wall_s"] = r["wall_s"]
    out[f"{tag}_cpu_s"] = r["cpu_s"]
    if r["returncode"] != 0:
        out[f"{tag}_error"] = r["stderr_tail"]
    return out
