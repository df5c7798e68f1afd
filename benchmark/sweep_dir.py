"""The jobs of a sweep directory: which jobs the sweep has, and what each left behind.

`sweep_jobs(sweep_dir)` lists every job of the sweep: for Hydra's basic sweeper the grid is
re-expanded from the sweep's config (`multirun.yaml`) as the sweeper expands it, so a job that
never wrote its directory is listed too; for another sweeper (or without `multirun.yaml`) the
job directories that exist are the jobs. A job that raised (`job_error.txt`) or left no
`summary.json`/`trials.csv` is `status=error`; a job whose trials include `diverged` or
`error` rows carries the worst of them. The registry's resolvers are registered, so a sweep
whose method list is `${leakbench.methods:...}` re-expands.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
# Hydra's own expansion of a basic sweep and of a job's directory name: the leaderboard must
# find exactly the directories Hydra wrote (Hydra exposes these only from its core plugins)
from hydra._internal.config_loader_impl import get_overrides_dirname
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.utils import setup_globals
from omegaconf import OmegaConf, open_dict

from benchmark.registry import register_resolvers

__all__ = ["GROUP", "JOB_ERROR_FILE", "JobRecord", "STATUS_ORDER", "load_multirun_cfg",
           "override_map", "sweep_jobs"]

GROUP = ["method", "plant", "variability", "decision", "conditions"]
STATUS_ORDER = {"ok": 0, "diverged": 1, "error": 2}
JOB_ERROR_FILE = "job_error.txt"  # written by benchmark.callbacks for a job that raised
CONF_DIR = Path(__file__).resolve().parent.parent / "conf"

@dataclass
class JobRecord:
    num: int
    name: str                 # the job's subdirectory of the sweep dir
    overrides: list
    path: Path
    status: str = "ok"        # ok | diverged | error
    detail: str = ""
    labels: dict = field(default_factory=dict)
    summary: dict | None = None
    rows: pd.DataFrame | None = None


def load_multirun_cfg(sweep_dir: Path):
    p = sweep_dir / "multirun.yaml"
    return OmegaConf.load(p) if p.exists() else None


def _grid(mcfg) -> list[list[str]]:
    """Each job's overrides, in job-number order, as Hydra's basic sweeper makes them: the
    sweep config's `hydra.sweeper.params` first, then the command line's task overrides (a key
    given on both takes the command line's values)."""
    params = OmegaConf.select(mcfg, "hydra.sweeper.params") or {}
    lines = [f"{k}={v}" for k, v in params.items()]
    lines += list(OmegaConf.select(mcfg, "hydra.overrides.task") or [])
    parsed = OverridesParser.create().parse_overrides(lines)
    batches = BasicSweeper.split_arguments(parsed, None)
    return [job for batch in batches for job in batch]


def _subdir(mcfg, num: int, overrides: list[str]) -> str:
    """The job's subdirectory: `hydra.sweep.subdir` resolved with its num and override_dirname."""
    setup_globals()  # the ${now:} resolver, for a subdir that uses it
    od = mcfg.hydra.job.config.override_dirname
    parsed = OverridesParser.create().parse_overrides(list(overrides))
    dirname = get_overrides_dirname(overrides=parsed, exclude_keys=list(od.exclude_keys),
                                    item_sep=od.item_sep, kv_sep=od.kv_sep)
    hydra_node = OmegaConf.create({"hydra": OmegaConf.to_container(mcfg.hydra, resolve=False)})
    with open_dict(hydra_node):
        hydra_node.hydra.job.num = num
        hydra_node.hydra.job.override_dirname = dirname
    return str(OmegaConf.select(hydra_node, "hydra.sweep.subdir"))


def _is_basic_sweeper(mcfg) -> bool:
    target = OmegaConf.select(mcfg, "hydra.sweeper._target_") or ""
    return target.endswith("BasicSweeper")


def override_map(overrides) -> dict:
    out = {}
    for o in overrides:
        k, _, v = o.lstrip("+~").partition("=")
        out[k] = v
    return out


def _job_labels(mcfg, overrides) -> dict:
    """method, fault_kind, level of a job from its overrides (for jobs that wrote nothing)."""
    ov = override_map(overrides)
    choices = (OmegaConf.select(mcfg, "hydra.runtime.choices") if mcfg is not None else None) or {}
    fault = ov.get("fault", choices.get("fault", "none"))
    if "fault.coefficient" in ov and ov["fault.coefficient"] not in ("null", "None"):
        level = "custom"
    else:
        level = ov.get("fault.level") or (OmegaConf.select(mcfg, "fault.level") if mcfg is not None else None) or "low"
    coefficient = ov.get("fault.coefficient")
    try:
        coefficient = float(coefficient) if coefficient not in (None, "null", "None") else np.nan
    except ValueError:
        coefficient = np.nan
    if coefficient != coefficient and level in ("low", "high"):  # Table 2's, from conf/fault/
        table = CONF_DIR / "fault" / f"{fault}.yaml"
        if table.exists():
            coefficient = float((OmegaConf.load(table).get("levels") or {}).get(level, np.nan))
    return {"method": ov.get("method", choices.get("method", "?")),
            "plant": ov.get("plant", choices.get("plant", "")),
            "variability": ov.get("variability", choices.get("variability", "")),
            "decision": ov.get("decision", choices.get("decision", "")),
            "conditions": "default", "fault_kind": fault,
            "level": "none" if fault == "none" else level, "coefficient_m3pspa": coefficient}


def sweep_jobs(sweep_dir, multirun_cfg=None) -> tuple[list[JobRecord], list[str]]:
    """(every job of the sweep, the other directories of sweep_dir that are not its jobs)."""
    register_resolvers()
    sweep_dir = Path(sweep_dir)
    mcfg = multirun_cfg if multirun_cfg is not None else load_multirun_cfg(sweep_dir)
    jobs = []
    if mcfg is not None and _is_basic_sweeper(mcfg):
        for num, ovs in enumerate(_grid(mcfg)):
            name = _subdir(mcfg, num, ovs)
            jobs.append(JobRecord(num, name, list(ovs), sweep_dir / name))
    else:  # another sweeper (or no multirun.yaml): the job directories that exist
        subdirs = sorted(p.parent.parent for p in sweep_dir.glob("*/.hydra/overrides.yaml"))
        for num, d in enumerate(subdirs):
            ovs = [str(o) for o in OmegaConf.load(d / ".hydra" / "overrides.yaml")]
            jobs.append(JobRecord(num, d.name, ovs, d))
    names = {j.name for j in jobs}
    others = sorted(p.name for p in sweep_dir.iterdir() if p.is_dir() and p.name not in names
                    and ((p / "summary.json").exists() or (p / ".hydra").exists())) \
        if sweep_dir.is_dir() else []
    for j in jobs:
        _load_job(j, mcfg)
    # a job that wrote no rows takes the labels (plant, variability, decision, conditions) of a
    # job that did and differs from it only in the fault, so it is grouped with its method
    def rest(job):
        return sorted(o for o in job.overrides if not o.lstrip("+~").startswith("fault"))
    done = {}
    for j in jobs:
        if j.rows is not None and len(j.rows):
            done.setdefault((j.labels.get("method"), tuple(rest(j))), j.labels)
    for j in jobs:
        if j.rows is None:
            like = done.get((j.labels.get("method"), tuple(rest(j))))
            if like is not None:
                j.labels.update({k: like[k] for k in GROUP})
    return jobs, others


def _load_job(j: JobRecord, mcfg) -> None:
    j.labels = _job_labels(mcfg, j.overrides)
    if not j.path.is_dir():
        j.status, j.detail = "error", "not run (no job directory)"
        return
    err = j.path / JOB_ERROR_FILE
    if err.exists():
        lines = [ln for ln in err.read_text().strip().splitlines() if ln.strip()]
        j.status, j.detail = "error", (lines[0].strip() if lines else "job failed")
        return
    sp, tp = j.path / "summary.json", j.path / "trials.csv"
    if not sp.exists():
        j.status, j.detail = "error", "no summary.json"
        return
    if not tp.exists():
        j.status, j.detail = "error", "no trials.csv"
        return
    try:
        j.summary = json.loads(sp.read_text())
        j.rows = pd.read_csv(tp, keep_default_na=False, na_values=[""])
    except Exception as e:  # noqa: BLE001
        j.status, j.detail = "error", f"unreadable output: {type(e).__name__}: {e}"
        j.summary = j.rows = None
        return
    faulty = j.rows[j.rows["fault_kind"] != "none"]
    if len(faulty):
        first = faulty.iloc[0]
        j.labels.update(fault_kind=first["fault_kind"], level=first["level"],
                        coefficient_m3pspa=float(first["coefficient_m3pspa"]))
    if len(j.rows):
        j.labels.update({k: j.rows[k].iloc[0] for k in GROUP})
    st = j.rows["status"].astype(str)
    bad = st[st != "ok"]
    if len(bad):
        j.status = max(bad.unique(), key=lambda s: STATUS_ORDER.get(s, 2))
        if j.status not in STATUS_ORDER:
            j.status = "error"
        j.detail = ", ".join(f"{n}/{len(st)} trials {s}" for s, n in bad.value_counts().items())


