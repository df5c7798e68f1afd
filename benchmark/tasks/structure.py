"""task=structure: structural fault analysis of the actuator with `faultdiagnosistoolbox`.

    python -m benchmark task=structure
    python -m benchmark task=structure out=results     (also refreshes the committed copy)

Analyses `datasets.structure_model` (`benchmark.structure_analysis`): detectability and
isolability of the seven faults with the three sensors and the load force unknown, the MSO
sets, and the sensors that `SensorPlacementIsolability` proposes adding. Prints the tables
(Markdown) on stdout and writes in the job directory:

- `structure.md`: the tables, with the provenance stamp;
- `structure.json`: every result as data (matrices over the faults in label order, entry
  [i][j] = 1 when fault i cannot be isolated from fault j);
- `isolability.png`: the isolability matrices with the three sensors and with the proposed
  sensors added;
- `detectability.png`: the model's Dulmage-Mendelsohn decomposition with its fault equations,
  and the fault signature matrix of the MSO sets.

With `out=DIR` (created if missing) it also writes `DIR/structure.md` below that file's
hand-written head (the commentary above its `<!-- generated -->` line is kept) and
`DIR/isolability.png`. Progress lines go to stderr (`progress=false` silences them).
"""
from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

from benchmark.io_checks import check_dir

__all__ = ["COMMAND", "run_structure"]

COMMAND = "python -m benchmark task=structure out=results"


class _Steps:
    """Progress on stderr: each step's name as it starts, and its time when it took over 2 s."""

    def __init__(self, enabled: bool):
        self.enabled, self.name, self.t = enabled, None, time.perf_counter()

    def __call__(self, name: str | None) -> None:
        now = time.perf_counter()
        if self.enabled and self.name is not None and now - self.t > 2.0:
            print(f"structure: {self.name} took {now - self.t:.1f} s", file=sys.stderr, flush=True)
        self.name, self.t = name, now
        if self.enabled and name is not None:
            print(f"structure: {name} ...", file=sys.stderr, flush=True)


def _job_dir() -> Path:
    from hydra.core.hydra_config import HydraConfig

    if HydraConfig.initialized():
        return Path(HydraConfig.get().runtime.output_dir)
    return Path.cwd()


def _versions() -> str:
    from importlib import metadata

    return ", ".join(f"{p} {metadata.version(p)}" for p in ("faultdiagnosistoolbox", "sympy"))


def run_structure(job, job_dir: Path | None = None) -> dict:
    """Run the analysis, print it, write the job's files (see the module docstring); returns
    the result dict (as `structure.json` holds it)."""
    # a missing directory is created (as task=export creates its file's parent), once the
    # analysis is done: a failed job leaves nothing behind
    out_dir = check_dir("out", job.out) if job.out is not None else None
    job_dir = Path(job_dir) if job_dir is not None else _job_dir()
    t0 = time.perf_counter()
    steps = _Steps(job.progress)
    steps("importing faultdiagnosistoolbox")
    from benchmark.provenance import stamp, write_below_head
    from benchmark.structure_analysis import analyse, with_sensors
    from benchmark.structure_report import (DEFAULT_HEAD, plot_detectability, plot_isolability,
                                            render_markdown)
    from datasets.structure_model import build_model

    result = analyse(step=steps)
    steps("figures")
    model = build_model()
    proposed = result["sensor_placement"][0]["sets"][0]["sensors"]
    label = ", ".join({"F_load": "a load cell"}.get(s, s) for s in proposed) or "no sensor"
    job_dir.mkdir(parents=True, exist_ok=True)
    plot_isolability(model, with_sensors(model, proposed), label, job_dir / "isolability.png")
    plot_detectability(model, result, job_dir / "detectability.png")
    steps(None)
    result["timings"]["total_s"] = time.perf_counter() - t0

    generated = (stamp(COMMAND) + f"\nStructural analysis with {_versions()}.\n\n"
                 + render_markdown(result))
    print(generated)
    (job_dir / "structure.json").write_text(json.dumps(result, indent=1) + "\n")
    (job_dir / "structure.md").write_text(DEFAULT_HEAD + generated)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_below_head(out_dir / "structure.md", generated, DEFAULT_HEAD)
        shutil.copyfile(job_dir / "isolability.png", out_dir / "isolability.png")
    where = f"{job_dir}" + (f" and {out_dir}" if out_dir is not None else "")
    print(f"structure: wrote structure.md, structure.json, isolability.png, detectability.png "
          f"in {where} ({result['timings']['total_s']:.1f} s)", file=sys.stderr)
    return result
