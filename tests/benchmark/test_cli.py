"""The command line's up-front validation: unknown names give one line naming them, exit status
2 and no file; named sweeps and launcher overrides validate."""
from __future__ import annotations

import subprocess
import sys

import pytest

from benchmark.cli import check_command_line
from datasets.errors import ConfigError


def run(args, cwd):
    return subprocess.run([sys.executable, "-m", "benchmark", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args", [
    ["method=nope"],
    ["fault=nope"],
    ["sweep=nope"],
    ["-m", "method=ekf,nope"],
    ["-m", "fault=internal,nope"],
    ["sweep=ci", "method=ekf,nope"],
    ["sweep=paper", "fault=nope"],
])
def test_unknown_name_is_one_line_exit_2_no_file(tmp_path, args):
    r = run(args, tmp_path)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "nope" in lines[0], r.stderr
    group = next(a for a in args if "nope" in a).split("=")[0]
    assert f"unknown {group}" in lines[0]
    assert list(tmp_path.iterdir()) == []  # no Hydra job or sweep directory


def test_bad_value_inside_a_named_sweep_names_the_key(tmp_path):
    r = run(["sweep=ci", "fault.onset_s=3"], tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "fault.onset_s=3" in lines[0], r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("launcher,key", [("joblib", "n_jobs=2"), ("submitit_local", "timeout_min=5"),
                                          ("submitit_slurm", "timeout_min=5")])
def test_launcher_overrides_are_accepted(launcher, key):
    check_command_line(["sweep=ci", f"hydra/launcher={launcher}", f"hydra.launcher.{key}"])


def test_a_key_the_launcher_does_not_have_is_named():
    # Hydra itself would refuse it after the sweep started; the command line names it first
    with pytest.raises(ConfigError, match=r"^hydra.launcher.timeout_min=5: unknown key"):
        check_command_line(["sweep=ci", "hydra/launcher=joblib", "hydra.launcher.timeout_min=5"])


@pytest.mark.parametrize("args", [
    ["sweep=paper", "method=ekf"],            # a command-line axis replaces the sweep's
    ["sweep=paper", "fault.level=high"],      # fault.* keys apply under a named sweep
    ["sweep=levels", "fault=internal", "fault.coefficient=1e-12,2e-12"],
    ["-m", "method=ekf,ekf_paper", "fault=internal", "trials=2"],
])
def test_sweep_restrictions_check_command_line(args):
    check_command_line(args)


def test_command_line_axis_is_validated_not_the_replaced_grid():
    with pytest.raises(ConfigError, match="fault.coefficient=-1"):
        check_command_line(["sweep=levels", "fault.coefficient=-1"])


@pytest.mark.parametrize("args", [
    ["sweep=curve", "fault=internal"],            # a grid_params key
    ["sweep=curve", "decision=glr"],              # a list_params key
    ["sweep=robustness", "load=spring"],          # an ablative_params key
])
def test_a_key_a_list_sweep_varies_is_refused_on_the_command_line(args):
    name, key = args[0].split("=")[1], args[1].split("=")[0]
    with pytest.raises(ConfigError, match=f"sweep={name} varies {key} itself"):
        check_command_line(args)


def test_a_key_a_list_sweep_does_not_vary_is_accepted():
    check_command_line(["sweep=rules", "load=spring", "trials=2"])


def test_a_key_of_a_group_a_named_sweep_varies_is_taken_when_every_job_has_it():
    """`method.KEY` beside a named sweep that varies `method`: the multirun's own config has the
    default method, which lacks the key, so it is forced for Hydra (`++`); each job is still
    checked with its own method, and a sweep with a method that lacks the key is refused."""
    from benchmark.cli import grid_overrides

    args = ["sweep=robustness", "hydra.sweeper.grid_params.method=residual_bank",
            "method.envelope_supply_rel=0.01"]
    check_command_line(args)
    assert grid_overrides(args)[-1] == "++method.envelope_supply_rel=0.01"
    with pytest.raises(ConfigError, match=r"^method\.envelope_supply_rel=0\.01: unknown key"):
        check_command_line(["sweep=robustness", "method.envelope_supply_rel=0.01"])
    with pytest.raises(ConfigError, match=r"^method\.envelope_supply_rel=2: must be in"):
        check_command_line(args[:2] + ["method.envelope_supply_rel=2"])
    # outside a named sweep nothing is forced
    assert grid_overrides(["method=ekf", "method.window_s=2"]) == ["method=ekf", "method.window_s=2"]


def test_a_path_list_key_keeps_an_existing_file_with_commas_whole(tmp_path):
    from benchmark.cli import quote_paths

    one = tmp_path / "rec,1.csv"
    one.write_text("t_s\n")
    d = tmp_path / "run=2"
    assert quote_paths([f"data={one}"]) == [f"data=['{one}']"]
    # not a file: the commas separate paths, each quoted once one of them needs it
    assert quote_paths(["data=a.csv,b.csv"]) == ["data=a.csv,b.csv"]
    assert quote_paths([f"data={d}/a.csv,{d}/b.csv"]) == [f"data=['{d}/a.csv','{d}/b.csv']"]
    assert quote_paths(["out=x,y.parquet"]) == ["out='x,y.parquet'"]
