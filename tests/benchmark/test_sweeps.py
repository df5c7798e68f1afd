"""Named sweeps (conf/sweep/): their grids come from the registry, and every job of each
validates. Runs of them: tests/benchmark/test_sweep_runs.py."""
from __future__ import annotations

from pathlib import Path

import pytest
from omegaconf import OmegaConf

from benchmark import registry
from benchmark.cli import check_command_line
from benchmark.compose import compose_config
from benchmark.sweep_grid import sweep_jobs, sweeper_config

ROOT = Path(__file__).resolve().parents[2]
CONF = ROOT / "conf"
SWEEPS = sorted(p.stem for p in (CONF / "sweep").glob("*.yaml"))
METHODS = sorted(registry.methods())
KINDS = ("external_1", "external_2", "internal")


def params(name):
    """The swept keys of a named sweep, resolved: the basic sweeper's `params`, or the list
    sweeper's crossed `grid_params` and zipped `list_params` together."""
    sw = sweeper_config(name)
    return sw.get("params") or {**sw.get("grid_params", {}), **sw.get("list_params", {})}


def values(name, key):
    return [v.strip() for v in str(params(name)[key]).split(",")]


def test_the_named_sweeps_exist():
    assert {"paper", "levels", "rig", "ci"} <= set(SWEEPS)


@pytest.mark.parametrize("name", SWEEPS)
def test_no_sweep_yaml_lists_methods(name):
    """A sweep names no method: its method list, or its (method, rule) pairs, are the
    registry's (a new method joins every sweep that fits it without an edit here)."""
    text = (CONF / "sweep" / f"{name}.yaml").read_text()
    body = "\n".join(line.split("#")[0] for line in text.splitlines())
    for m in registry.methods():
        assert f"method: {m}" not in body and f"{m}," not in body and f",{m}" not in body, m
    raw = OmegaConf.to_container(OmegaConf.load(CONF / "sweep" / f"{name}.yaml").hydra.sweeper)
    method_axis = (raw.get("params") or raw.get("grid_params") or {}).get("method")
    assert (method_axis is not None and "${leakbench.methods:" in method_axis) \
        or "${leakbench.cases:" in str(raw.get("list_params"))


@pytest.mark.parametrize("name", ["ci", "paper", "levels", "rig", "robustness"])
def test_product_sweeps_run_every_registered_method(name):
    assert sorted({o.split("=", 1)[1] for j in sweep_jobs(name) for o in j
                   if o.startswith("method=")}) == METHODS


@pytest.mark.parametrize("name", ["rules", "curve"])
def test_pair_sweeps_run_exactly_the_valid_method_rule_pairs(name):
    """rules: the sequential rules (cusum, glr, chi2) each residual method can use; curve:
    every rule each method can use (a scorer once, with the default rule), under each
    variability."""
    rules = ["cusum", "glr", "chi2"] if name == "rules" else list(registry.rules())
    want = set(registry.valid_pairs(rules))
    jobs = [dict(o.split("=", 1) for o in j) for j in sweep_jobs(name)]
    got = {(j["method"], j["decision"]) for j in jobs
           if j.get("fault.law", "laminar") == "laminar" and j.get("fault.profile", "step") == "step"}
    assert got == want
    if name == "rules":
        assert all(registry.methods()[j["method"]].kind == "residual" for j in jobs)
    # one method's rules are adjacent in the zipped axis, so they share one residual run
    order = [j["method"] for j in jobs[:len(want)]]
    assert order == sorted(order, key=order.index) and len(set(order)) == len({m for m, _ in want})


def test_include_plugins_is_not_part_of_a_job():
    """include_plugins shapes a sweep's grid; a job's config (its identity) does not carry it,
    nor does its directory name."""
    from benchmark.compose import compose_job

    job, _ = compose_job(["include_plugins=true", "method=ekf", "fault=internal"])
    assert "include_plugins" not in job.raw
    for name in SWEEPS:
        cfg = compose_config([f"sweep={name}"])
        assert "include_plugins" in cfg.hydra.job.config.override_dirname.exclude_keys, name


@pytest.mark.parametrize("name", SWEEPS)
def test_sweep_is_a_global_multirun_into_its_own_dir(name):
    text = (CONF / "sweep" / f"{name}.yaml").read_text()
    assert text.startswith("# @package _global_")
    cfg = OmegaConf.load(CONF / "sweep" / f"{name}.yaml")
    assert cfg.hydra.mode == "MULTIRUN"
    assert cfg.hydra.sweep.dir == f"multirun/{name}"
    # no job number in the job directory: it stays the same when the grid grows
    assert "hydra.job.num" not in OmegaConf.to_container(cfg)["hydra"]["sweep"]["subdir"]


@pytest.mark.parametrize("name", SWEEPS)
def test_every_value_of_every_sweep_validates(name):
    check_command_line([f"sweep={name}"])  # composes and validates each value of each axis


def compose(overrides):
    return compose_config(overrides)


def test_paper_grid():
    assert sorted(values("paper", "fault")) == sorted(KINDS)
    assert sorted(values("paper", "fault.level")) == ["high", "low"]
    cfg = compose(["sweep=paper", "method=ekf", "fault=internal", "fault.level=high"])
    assert cfg.trials == 20  # the sweep's value wins over the root config's
    assert cfg.hydra.sweep.dir == "multirun/paper"


def test_rig_is_the_paper_grid_under_rig_variability():
    for key in ("method", "fault", "fault.level"):
        assert values("rig", key) == values("paper", key)
    assert values("rig", "variability") == ["rig"]
    assert compose(["sweep=rig"]).trials == compose(["sweep=paper"]).trials


def test_levels_grid_spans_every_kind():
    coefficients = sorted(float(v) for v in values("levels", "fault.coefficient"))
    assert sorted(values("levels", "fault")) == sorted(KINDS)
    for kind in KINDS:
        low = OmegaConf.load(CONF / "fault" / f"{kind}.yaml").levels.low
        inside = [c for c in coefficients if 0.1 * low <= c <= 3.0 * low]
        assert len(inside) >= 6, (kind, inside)


def test_ci_sweep_is_short():
    cfg = compose(["sweep=ci"])
    assert cfg.trials == 2 and cfg.calibration_trials <= 10
    assert cfg.scenario.duration_s <= 32


@pytest.mark.parametrize("name", SWEEPS)
def test_every_sweep_but_the_table2_reproduction_draws_its_onsets_from_a_range(name):
    cfg = compose([f"sweep={name}"])
    onset = OmegaConf.to_container(cfg.fault)["onset_s"]
    if name == "paper":  # the Table 2 reproduction keeps the paper's 18 s
        assert onset == 18.0
        return
    lo, hi = onset
    scale = cfg.scenario.duration_s / 40.0  # [14.3, 21.7] s of a 40 s trial, proportionately
    assert lo == pytest.approx(14.3 * scale, abs=0.05) and hi == pytest.approx(21.7 * scale, abs=0.05)
