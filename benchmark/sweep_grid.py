"""The jobs of a named sweep (conf/sweep/<name>.yaml), as lists of overrides.

Two sweepers are used: Hydra's basic sweeper (`hydra.sweeper.params`, a product of axes) and
hydra-list-sweeper (`grid_params` crossed, `list_params` zipped, `ablative_params` the whole
grid repeated with one change each), for grids that are not a product. A sweep's method list
and its (method, rule) pairs are the registry's (`benchmark.registry` resolvers), so the sweep
is composed with Hydra to read its grid. `sweep_axes` gives the axes of either sweeper;
`sweep_jobs` expands them in the sweeper's order (the zipped list innermost, the ablative
copies outermost), so code that runs a sweep's jobs in-process (`benchmark.reports.curve`)
runs the same jobs as Hydra does.
"""
from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from benchmark.compose import compose_config
from datasets.errors import ConfigError

__all__ = ["ROOT", "multirun_job_count", "run_named_sweep", "sweep_axes", "sweep_jobs",
           "sweep_values", "sweeper_config"]

ROOT = Path(__file__).resolve().parent.parent


def sweep_values(parsed):
    """Each override as a list of concrete `key=value` strings (one per sweep value)."""
    out = []
    for o in parsed:
        key = o.get_key_element()
        if o.is_sweep_override():
            vals = list(o.sweep_string_iterator())
        else:
            vals = [o.get_value_element_as_str()]
        prefix = "+" if o.is_add() else ("~" if o.is_delete() else "")
        out.append([f"{prefix}{key}={v}" for v in vals])
    return out

def sweep_axes(sweeper: dict, given: dict | None = None, sweep_name=None) -> list:
    """The axes of a named sweep's grid, each a list of alternatives (lists of overrides).

    Hydra's basic sweeper (`params`): one axis per key; a key the command line also sets is
    replaced by it, as the sweeper does. The list sweeper (hydra-list-sweeper: `grid_params`
    crossed, `list_params` zipped into one axis, `ablative_params` one more axis whose first
    alternative is no change): a key the command line also sets would give a job two values,
    so it is an error.
    """
    given = given or {}
    parser = OverridesParser.create()

    def values(k, v):
        return sweep_values(parser.parse_overrides([f"{k}={v}"]))[0]

    if sweeper.get("params"):
        return [[[v] for v in values(k, v)] for k, v in sweeper["params"].items() if k not in given]
    if not any(sweeper.get(k) for k in ("grid_params", "list_params", "ablative_params")):
        return []
    varied = {**(sweeper.get("grid_params") or {}), **(sweeper.get("list_params") or {})}
    for ab in sweeper.get("ablative_params") or []:
        varied.update(ab)
    for k in varied:
        if k in given:
            raise ConfigError(k, given[k], f"sweep={sweep_name} varies {k} itself (leave it off the command line)")
    axes = [[[v] for v in values(k, v)] for k, v in (sweeper.get("grid_params") or {}).items()]
    zipped = [values(k, v) for k, v in (sweeper.get("list_params") or {}).items()]
    if zipped:
        if len({len(z) for z in zipped}) != 1:
            raise ConfigError("hydra.sweeper.list_params", sweep_name, "lists of different lengths")
        axes.append([list(t) for t in zip(*zipped)])
    if sweeper.get("ablative_params"):
        axes.append([[]] + [[f"{k}={v}" for k, v in ab.items()] for ab in sweeper["ablative_params"]])
    return axes

def sweeper_config(name: str, overrides=()) -> dict:
    """The resolved `hydra.sweeper` node of `python -m benchmark sweep=<name> <overrides>`
    (e.g. `include_plugins=true`)."""
    cfg = compose_config([f"sweep={name}", *overrides])
    return OmegaConf.to_container(cfg.hydra.sweeper, resolve=True)


def sweep_jobs(name: str, overrides=()) -> list[list[str]]:
    """Every job of named sweep `name` (composed with `overrides`, e.g. `include_plugins=true`)
    as its list of overrides, in the order Hydra runs them (the basic sweeper: the product, last
    axis fastest; the list sweeper: grid then zipped list fastest, each ablative change a repeat
    of the whole grid)."""
    sw = sweeper_config(name, overrides)
    axes = sweep_axes(sw, {}, name)
    ablative = sw.get("ablative_params") and axes.pop()
    jobs = [[o for alt in combo for o in alt] for combo in itertools.product(*axes)]
    if not ablative:
        return jobs
    out = []
    for change in ablative:
        keys = {c.split("=", 1)[0] for c in change}
        out += [[o for o in j if o.split("=", 1)[0] not in keys] + change for j in jobs]
    return out


def multirun_job_count(config) -> int | None:
    """The number of jobs a multirun's config (with its `hydra` node, as a callback gets it)
    launches: the product of the command line's sweep values and of its sweep's grid (the
    axes `sweep_axes` gives, a command-line key replacing the basic sweeper's). None when it
    cannot be told (a sweeper this module does not know)."""
    try:
        parsed = OverridesParser.create().parse_overrides(list(config.hydra.overrides.task))
        values = sweep_values(parsed)
        sweeper = OmegaConf.to_container(config.hydra.sweeper, resolve=True)
        given = {o.get_key_element(): ",".join(v.split("=", 1)[1] for v in vals)
                 for o, vals in zip(parsed, values)}
        axes = sweep_axes(sweeper, given, OmegaConf.select(config, "hydra.runtime.choices.sweep"))
    except Exception:  # noqa: BLE001 - progress only: an unknown count shows no ETA
        return None
    n = 1
    for vals in values:
        n *= len(vals)
    for axis in axes:
        n *= len(axis)
    return n


def run_named_sweep(name: str, overrides=(), sweep_dir=None, cwd=ROOT) -> None:
    """`python -m benchmark sweep=NAME [overrides]` in a child process (figures on the Agg
    backend), into `sweep_dir` when it is not the sweep's own multirun/NAME; a failing sweep
    stops the caller with its exit status in the message."""
    args = [f"sweep={name}", *overrides]
    if sweep_dir is not None and Path(sweep_dir).resolve() != (ROOT / "multirun" / name).resolve():
        args.append(f"hydra.sweep.dir={sweep_dir}")
    print("python -m benchmark " + " ".join(args), file=sys.stderr, flush=True)
    r = subprocess.run([sys.executable, "-m", "benchmark", *args], cwd=cwd,
                       env=dict(os.environ, MPLBACKEND="Agg"))
    if r.returncode != 0:
        raise SystemExit(f"sweep failed ({r.returncode}): python -m benchmark {' '.join(args)}")
