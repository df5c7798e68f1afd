"""Bad input, fuzzed: every case gives one line `error: ...` naming the key (or the file) and
the value, exit status 2, and leaves no file in the working directory.

Most cases run in-process through the command line's entry function, `benchmark.cli.main`,
with Hydra's entry replaced by a failure: a bad input must be caught before Hydra would write
its job directory. A handful run as subprocesses of `python -m benchmark`, among them errors
found only once a job runs (a method parameter checked when it fits, a recording identify
refuses), whose job directory must be removed again.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark import app, cli

FS = 1000.0


def good_frame(seconds=12.0) -> pd.DataFrame:
    """A healthy recording that passes every check (12 s: longer than the reference window)."""
    t = np.arange(int(seconds * FS)) / FS
    return pd.DataFrame({"t_s": t, "u_v": 3 * np.sin(np.pi * t), "x_m": 0.21 + 0.01 * np.sin(t),
                         "p1_pa": 6.9e6 + 2e5 * np.sin(t), "p2_pa": 6.9e6 - 2e5 * np.sin(t)})


def _with(df, **changes):
    df = df.copy()
    for col, (row, value) in changes.items():
        df[col] = df[col].astype(object) if isinstance(value, str) else df[col]
        df.loc[row, col] = value
    return df


def _recordings(d: Path) -> dict:
    """name -> (path, a fragment the error must hold besides `key=path`)."""
    g = good_frame()
    frames = {
        "nan": (_with(g, p1_pa=(100, np.nan)), "column p1_pa, row 101"),
        "inf": (_with(g, x_m=(7, np.inf)), "column x_m, row 8"),
        "missing_column": (g.drop(columns="p2_pa"), "column p2_pa"),
        "text_cell": (_with(g, u_v=(3, "abc")), "column u_v, row 4"),
        "time_backwards": (_with(g, t_s=(50, 0.01)), "column t_s"),
        "gap": (g.drop(index=range(500, 520)).reset_index(drop=True), "gap"),
        "rate_off": (g.assign(t_s=g.t_s * 1.05), "sample rate"),
        "mpa": (g.assign(p1_pa=g.p1_pa / 1e6, p2_pa=g.p2_pa / 1e6), "MPa"),
        "bar": (g.assign(p1_pa=g.p1_pa / 1e5, p2_pa=g.p2_pa / 1e5), "bar"),
        "mm": (g.assign(x_m=g.x_m * 1e3), "mm"),
        "pressure_range": (_with(g, p1_pa=(9, 3.0e7)), "column p1_pa, row 10"),
        "short": (good_frame(5.0), "shorter than the reference window"),
        "label": (g.assign(label=np.where(np.arange(len(g)) == 20, 9, 0)), "column label, row 21"),
        "fault_kind": (g.assign(fault_kind="bogus"), "column fault_kind"),
        "two_kinds": (g.assign(fault_kind=np.where(np.arange(len(g)) < 10, "none", "internal")),
                      "more than one fault_kind"),
        "nul_trial": (g.assign(trial="a\x00b"), "column trial"),
        "one_row": (g.iloc[:1], "fewer than 2 samples"),
        "header_only": (g.iloc[:0], "no rows"),
    }
    out = {}
    for name, (df, fragment) in frames.items():
        p = d / f"{name}.csv"
        df.to_csv(p, index=False)
        out[name] = (p, fragment)
    (d / "empty.csv").write_bytes(b"")
    out["empty"] = (d / "empty.csv", "cannot read")
    (d / "binary.csv").write_bytes(bytes(range(256)) * 4)
    out["binary"] = (d / "binary.csv", "cannot read")
    (d / "corrupt.parquet").write_bytes(b"PAR1 this is not parquet")
    out["corrupt_parquet"] = (d / "corrupt.parquet", "cannot read")
    (d / "rec.txt").write_text("t_s,u_v\n")
    out["suffix"] = (d / "rec.txt", "must end in .csv or .parquet")
    out["missing"] = (d / "no_such_recording.csv", "no such file")
    return out


def _detectors(d: Path, good_npz: Path) -> dict:
    """name -> (detector.npz path, fragment). Each a copy of a valid file pair with one fault."""
    from benchmark.compose import compose_job

    job, _ = compose_job(["method=ekf"])
    base = {"method": job.method, "decision": job.decision, "plant": job.plant.to_dict(),
            "sample_rate_hz": 1000.0}
    target_file = d / "written_by_the_detector_file.txt"
    cases = {
        "nested_target": ({**base, "method": {**job.method, "q_diag": {
            "_target_": "shutil.copyfile", "src": str(good_npz), "dst": str(target_file)}}},
            "method.q_diag._target_"),
        "foreign_target": ({**base, "method": {**job.method, "_target_": "shutil.copyfile"}},
                           "method._target_"),
        "foreign_rule": ({**base, "decision": {**job.decision, "_target_": "os.system"}},
                         "rule._target_"),
        "partial": ({**base, "method": {**job.method, "_partial_": True}}, "method._partial_"),
        "interpolation": ({**base, "method": {**job.method, "name": "${oc.env:HOME}"}},
                          "interpolations are not data"),
        "unknown_key": ({**base, "command": "rm -rf /"}, "command: unknown key"),
        "method_list": ({**base, "method": [1, 2]}, "method: must be a mapping"),
        "unregistered_name": ({**base, "method_name": "evil"}, "not a registered method"),
    }
    out = {}
    for name, (meta, fragment) in cases.items():
        npz = d / f"{name}.npz"
        npz.write_bytes(good_npz.read_bytes())
        npz.with_suffix(".json").write_text(json.dumps(meta))
        out[name] = (npz, fragment)
    npz = d / "bad_json.npz"
    npz.write_bytes(good_npz.read_bytes())
    npz.with_suffix(".json").write_text('{"method": {"name": "ekf",\n  oops}')
    out["bad_json"] = (npz, "line 2: not valid JSON")
    npz = d / "bad_npz.npz"
    npz.write_bytes(b"PK\x03\x04 not a zip")
    npz.with_suffix(".json").write_text(json.dumps(base))
    out["bad_npz"] = (npz, "cannot load its fitted state")
    npz = d / "pickled.npz"
    np.savez(npz, obj=np.array([{"a": 1}], dtype=object))
    npz.with_suffix(".json").write_text(json.dumps(base))
    out["pickled_npz"] = (npz, "cannot load its fitted state")
    npz = d / "lonely.npz"
    npz.write_bytes(good_npz.read_bytes())
    out["no_json"] = (npz, "needs lonely.json beside it")
    return out


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    good = d / "good.csv"
    good_frame().to_csv(good, index=False)
    np.savez(d / "good.npz", a=np.zeros(3))
    plants = {}
    from datasets.plant import load_plant

    text = "\n".join(f"{k}: {v!r}" if k != "name" else f"name: {v}"
                     for k, v in load_plant("paper_stable").to_dict().items()) + "\n"
    for name, body in {"syntax": "area_m2: [1\n mass_kg 3\n", "unknown": text + "colour: red\n",
                       "negative": text.replace("beta_pa: 689000000.0", "beta_pa: -5.0"),
                       "list": "- 1\n- 2\n", "twice": text + "mass_kg: 12.0\n",
                       # YAML 1.1 reads 1e30 (no dot) as text: a plant file reads it as a number
                       "exponent": text.replace("beta_pa: 689000000.0", "beta_pa: -7e8")}.items():
        (d / f"plant_{name}.yaml").write_text(body)
        plants[name] = d / f"plant_{name}.yaml"
    (d / "plant_binary.yaml").write_bytes(b"\xff\xfe\x00\x01" * 8)
    plants["binary"] = d / "plant_binary.yaml"
    (d / "follow_binary.csv").write_bytes(b"t_s,u_v\n\x00\x01\x02")
    (d / "existing.parquet").write_bytes(b"an earlier export")
    (d / "existing.yaml").write_text("name: an earlier identification\n")
    (d / "a_dir.yaml").mkdir()
    (d / "a_dir.parquet").mkdir()
    (d / "a_file").write_text("not a directory")
    return {"dir": d, "good": good, "recordings": _recordings(d), "plants": plants,
            "detectors": _detectors(d, d / "good.npz")}


def _files(root: Path) -> set:
    return {p.relative_to(root) for p in root.rglob("*")}


@pytest.fixture
def run_main(tmp_path, monkeypatch, capsys):
    """argv -> the one error line of `benchmark.cli.main(argv)`, run in an empty working
    directory; asserts exit status 2, one line and no new file."""
    monkeypatch.chdir(tmp_path)

    def hydra_would_start():
        raise AssertionError("the command line was accepted: Hydra would start")

    # the command line imports Hydra's entry late (start-up time): replace it where it lives
    monkeypatch.setattr(app, "hydra_entry", hydra_would_start)

    def run(argv):
        with pytest.raises(SystemExit) as e:
            cli.main(list(argv))
        err = capsys.readouterr().err.strip().splitlines()
        assert e.value.code == 2, err
        assert len(err) == 1 and err[0].startswith("error: "), err
        assert _files(tmp_path) == set(), _files(tmp_path)
        return err[0]

    return run


# (command line, what the line must name): keys the user set, with their values
OVERRIDES = [
    # unknown names and keys
    (["fault=external_3"], "fault=external_3"),
    (["method=nope"], "method=nope"),
    (["signal=square"], "signal=square"),
    (["task=foo"], "task=foo"),
    (["sweep=nope"], "sweep=nope"),
    (["fault=external_1", "fault.coefficent=1e-12"], "fault.coefficent"),
    (["foo=1"], "foo=1"),
    (["+foo=1"], "foo=1"),
    (["method.colour=red"], "method.colour=red"),
    (["decision.tail=foo"], "decision.tail=foo"),
    (["+signal.foo=1"], "signal.foo"),
    (["method=observer", "method.poles=[1]"], "method.poles"),
    # fault values
    (["fault=external_1", "fault.coefficient=-1e-12"], "fault.coefficient=-1e-12"),
    (["fault=external_1", "fault.onset_s=[20,12]"], "fault.onset_s=[20"),
    (["fault=external_1", "fault.coefficient=nan"], "fault.coefficient=nan"),
    (["fault=internal", "fault.law=turbulent"], "fault.law=turbulent"),
    (["fault=external_1", "fault.profile=sawtooth"], "fault.profile=sawtooth"),
    (["fault=external_1", "fault.onset_s=50"], "fault.onset_s=50"),
    (["fault=external_1", "fault.onset_s=3"], "fault.onset_s=3"),
    (["fault=external_1", "fault.onset_s=38"], "fault.onset_s=38"),
    (["fault=external_1", "fault.level=medium"], "fault.level=medium"),
    (["fault.level=high"], "fault.level=high"),
    (["confounder=sensor_bias", "fault=external_1"], "confounder=sensor_bias"),  # removed group
    # non-leak faults and the second leak
    (["fault=bias_p1", "fault.offset_pa=nan"], "fault.offset_pa=nan"),
    (["fault=bias_p2", "fault.offset_pa=-1"], "fault.offset_pa=-1"),
    (["fault=bias_x", "fault.offset_m=-1"], "fault.offset_m=-1"),
    (["fault.offset_m=-1"], "fault.offset_m=-1"),
    (["fault=supply_drop", "fault.drop_rel=1"], "fault.drop_rel=1"),
    (["fault=bias_p1", "+fault.offset_m=1e-3"], "fault.offset_m"),
    (["fault=bias_x", "fault.onset_s=[20,12]"], "fault.onset_s=[20"),
    (["fault=bias_x", "fault.onset_s=3"], "fault.onset_s=3"),
    (["fault=supply_drop", "fault.profile=ramp", "fault.ramp_s=0"], "fault.ramp_s=0"),
    (["fault=internal", "+fault.with_internal=1e-12"], "fault.with_internal=1e-12"),
    (["fault=external_1_internal", "fault.with_internal=-1"], "fault.with_internal=-1"),
    # sizes, seeds and the memory they need
    (["trials=0"], "trials=0"),
    (["calibration_trials=0"], "calibration_trials=0"),
    (["seed=-1"], "seed=-1"),
    (["trials=100000000"], "trials=100000000"),
    (["calibration_trials=1000000000"], "calibration_trials=1000000000"),
    (["task=export", "trials=100000000", "out=x.parquet"], "trials=100000000"),
    # the scenario and the plant
    (["scenario.duration_s=5"], "scenario.duration_s=5"),
    (["scenario.duration_s=inf"], "scenario.duration_s=inf"),
    (["scenario.sample_rate_hz=0"], "scenario.sample_rate_hz=0"),
    (["scenario.substep_s=1"], "scenario.substep_s=1"),
    (["scenario.x0_m=2"], "scenario.x0_m=2"),
    (["plant.beta_pa=-5"], "plant.beta_pa=-5"),
    (["noise.pressure_sigma_pa=-1"], "noise.pressure_sigma_pa=-1"),
    # the decision rule and the metrics: windows longer than the trial, bad values
    (["decision.window_s=-1"], "decision.window_s=-1"),
    (["decision.window_s=100"], "decision.window_s=100"),
    (["decision.warmup_s=100"], "decision.warmup_s=100"),
    (["decision.reference_s=[10,4]"], "decision.reference_s=[10, 4]"),
    (["decision.reference_s=[4,50]"], "decision.reference_s=[4, 50]"),
    (["decision.isolation=foo"], "decision.isolation=foo"),
    (["decision.target_fa_per_h=0"], "decision.target_fa_per_h=0"),
    (["metrics.hold_s=-1"], "metrics.hold_s=-1"),
    # methods' own parameters and method x rule pairs
    (["method.q_diag=[1,1]"], "method.q_diag=[1, 1]"),
    (["method=ekf_aug", "method.leak_q=[1,1]"], "method.leak_q=[1, 1]"),
    (["method=ekf_aug", "decision.tail=foo"], "decision.tail=foo"),
    (["method=mlp", "decision=chi2"], "decision=chi2"),
    (["method=ekf_aug", "decision=cusum"], "decision=cusum"),
    (["method=arx", "decision=chi2"], "decision=chi2"),
    (["method=mlp", "method.training.trials=2"], "method.training.trials=2"),
    # the input signal
    (["signal.frequency_hz=0"], "signal.frequency_hz=0"),
    (["signal.frequency_hz=900"], "signal.frequency_hz=900"),
    (["signal=random", "signal.low_hz=2"], "signal.low_hz=2"),
    (["signal.amplitude_v=1e9"], "signal.amplitude_v=1000000000.0: amplitude + |offset| must be <= 10 V"),
    (["signal=steps", "signal.amplitude_v=10.5"], "signal.amplitude_v=10.5"),
    # a key of another option of the group: the options that have it
    (["fault.level=high"], "fault.level=high: unknown key of the chosen fault; fault=external_1, external_2, internal have it"),
    # two of Hydra's modes (Hydra raises a traceback)
    (["-m", "method=ekf,arx", "--cfg", "job"], "--cfg --multirun: only one"),
    # flags Hydra's argparse would answer with its usage text, and --cfg validated too
    (["--nonsense-flag"], "--nonsense-flag: not a flag"),
    (["--info", "nope"], "--info nope: must be one of all"),
    (["--config-name", "nope"], "--config-name nope: must be one of config"),
    (["--cfg", "job", "method=nope"], "method=nope: unknown method"),
    (["--cfg", "job", "fault.level=high"], "fault.level=high: unknown key of the chosen fault"),
    # a group option's own name or kind, removed or re-added groups, placing keys
    (["fault=external_1", "fault.kind=internal"], "fault.kind=internal: is set by the fault option"),
    (["method.name=evil"], "method.name=evil: is set by the method option"),
    (["~method"], "~method: a config group cannot be removed"),
    (["+method=arx"], "+method=arx: method is in the config already"),
    (["=ekf"], "=ekf: not an override"),
    (["hydra.run.dir="], "hydra.run.dir=: must name a directory"),
    (["hydra.job.name=../../x"], "hydra.job.name=../../x: must not contain a '..'"),
    (["hydra.output_subdir=../esc"], "hydra.output_subdir=../esc: must not contain"),
    # metrics keys
    (["metrics.mdl_rate=1.5"], "metrics.mdl_rate=1.5: must be a fraction"),
    (["metrics.mdl_rate=0"], "metrics.mdl_rate=0"),
    (["metrics.mdl_within_s=-5"], "metrics.mdl_within_s=-5"),
    (["metrics.settle_s=-1"], "metrics.settle_s=-1"),
    (["metrics.before_s=0"], "metrics.before_s=0"),
    (["metrics.hold_s=abc"], "metrics.hold_s=abc: must be a number"),
    # a check between two keys names the one the user wrote
    (["metrics.hold_s=39"], "metrics.hold_s=39: scenario.duration_s=40.0 must be at least"),
    (["scenario.sample_rate_hz=1e7"], "scenario.sample_rate_hz=1e7: scenario.substep_s"),
    # keys of another task
    (["detector=foo.npz"], "detector=foo.npz: task=evaluate does not read it"),
    (["task=export", "out=x.csv", "data=foo.csv"], "data=foo.csv: task=export does not read it"),
    (["task=monitor", "detector=x.npz", "method=arx"], "method=arx: task=monitor runs the method"),
    # method and fault parameters named by their key
    (["decision=cusum", "decision.drift=-1"], "decision.drift=-1: must be >= 0"),
    (["method.q_diag=abc"], "method.q_diag=abc: must be a number"),
    (["method.end_stops=maybe"], "method.end_stops=maybe: must be true or false"),
    (["method.x0=[0,0,0]"], "method.x0=[0, 0, 0]: must be 6 values"),
    (["method.v0_mps=0"], "method.v0_mps=0: must be > 0"),
    (["method=ekf_aug", "method.x0=[0,0,0]"], "method.x0=[0, 0, 0]: must be 6 values"),
    (["method=arx", "method.na_grid=[-1]"], "method.na_grid=[-1]"),
    (["method=arx", "method.validation_fraction=1.5"], "method.validation_fraction=1.5"),
    (["method=arx", "method.max_fit_trials=0"], "method.max_fit_trials=0"),
    (["method=mlp", "method.training.epochs=-1"], "method.training.epochs=-1: unknown key"),
    (["fault=external_1", "fault.levels.low=-1"], "fault.levels.low=-1: must be a finite number"),
    (["fault=external_1", "fault.coefficient=1"], "fault.coefficient=1: must be <= 1e-10"),
    (["noise.pressure_sigma_pa=1e12"], "noise.pressure_sigma_pa=1000000000000.0: must be <="),
    # flags and top-level keys
    (["progress=maybe"], "progress=maybe"),
    (["include_plugins=maybe"], "include_plugins=maybe"),
    (["calibration_conditions=foo"], "calibration_conditions=foo"),
    (["out=x.parquet"], "out=x.parquet"),
    (["seed=${nope}"], "seed=${nope}"),
    # Hydra's own grammar and settings
    (["method=ekf,arx"], "method=ekf,arx"),
    (["fault=external_1", "fault.coefficient=[1"], "fault.coefficient=[1"),
    (["hydra.run.dir=/proc/leakbench-run"], "hydra.run.dir=/proc/leakbench-run"),
    (["-m", "hydra.sweep.dir=/proc/leakbench-sweep", "method=ekf,arx"], "hydra.sweep.dir=/proc/leakbench-sweep"),
    (["hydra.job.chdir=maybe"], "hydra.job.chdir=maybe"),
    (["sweep=ci", "hydra/launcher=joblib", "hydra.launcher.timeout_min=5"], "hydra.launcher.timeout_min=5"),
    (["cache_dir=/proc/leakbench-cache"], "cache_dir=/proc/leakbench-cache"),
    # export and identify outputs
    (["task=export"], "out=None"),
    (["task=export", "out=x.txt"], "out=x.txt"),
    (["task=export", "out=/proc/x.parquet"], "out=/proc/x.parquet"),
    (["task=export", "out=/etc/hostname/x.parquet"], "out=/etc/hostname/x.parquet: /etc/hostname is not a directory"),
    (["task=export", "fault=external_1", "fault.onset_s=40", "out=x.parquet"], "fault.onset_s=40"),
    (["task=export", "overwrite=yes", "out=x.parquet"], "overwrite=yes"),
    (["task=identify"], "data=None"),
    (["task=monitor"], "detector=None"),
    (["task=monitor", "detector=missing.npz"], "detector=missing.npz"),
]


@pytest.mark.parametrize("argv,named", OVERRIDES, ids=[" ".join(a) for a, _ in OVERRIDES])
def test_a_bad_override_is_one_line_naming_it(run_main, argv, named):
    line = run_main(argv)
    assert named in line, line


# (command line with {placeholders} of the inputs fixture, what the line must name)
PATHS = [
    (["cache_dir={a_file}"], "cache_dir={a_file}: is not a directory"),
    (["task=export", "out={existing.parquet}"], "out={existing.parquet}: exists"),
    (["task=export", "out={a_dir.parquet}"], "out={a_dir.parquet}: is a directory"),
    (["task=identify", "data={good}", "out=plant.txt"], "out=plant.txt"),
    (["task=identify", "data={good}", "out={existing.yaml}"], "out={existing.yaml}: exists (add overwrite=true"),
    (["task=identify", "data={good}", "out={a_dir.yaml}"], "out={a_dir.yaml}: is a directory"),
    (["task=identify", "data={good}", "out=/proc/plant.yaml"], "out=/proc/plant.yaml"),
    (["plant={plant_syntax}"], "plant={plant_syntax}: line 3: not valid YAML"),
    (["plant={plant_unknown}"], "plant={plant_unknown}: line 21: colour=red"),
    (["plant={plant_negative}"], "plant={plant_negative}: line 17: beta_pa=-5.0"),
    (["plant={plant_list}"], "plant={plant_list}: must hold a mapping"),
    (["plant={plant_twice}"], "plant={plant_twice}: line 21: not valid YAML (mass_kg given twice)"),
    (["plant={plant_exponent}"], "beta_pa=-700000000.0"),
    (["plant={plant_binary}"], "plant={plant_binary}"),
    (["plant=/no/such/plant.yaml"], "plant=/no/such/plant.yaml: no such file"),
    (["plant_file={good}"], "plant_file={good}: must end in .yaml"),
    (["task=monitor", "detector={good.npz}", "follow={follow_binary.csv}"],
     "follow={follow_binary.csv}: line 2: a NUL byte"),
    (["task=monitor", "detector={good.npz}", "follow=no_such.csv"], "follow=no_such.csv: no such file"),
    (["calibration_data={good}"], "calibration_data={good}: needs data=PATH"),
]


def _fill(text: str, inputs) -> str:
    d = inputs["dir"]
    names = {"good": inputs["good"], "dir": d, "a_file": d / "a_file",
             "existing.parquet": d / "existing.parquet", "existing.yaml": d / "existing.yaml",
             "a_dir.yaml": d / "a_dir.yaml",
             "a_dir.parquet": d / "a_dir.parquet",
             "good.npz": d / "good.npz", "follow_binary.csv": d / "follow_binary.csv",
             **{f"plant_{k}": v for k, v in inputs["plants"].items()}}
    for k, v in names.items():
        text = text.replace("{" + k + "}", str(v))
    return text


@pytest.mark.parametrize("argv,named", PATHS, ids=[" ".join(a) for a, _ in PATHS])
def test_a_bad_path_is_one_line_naming_it(run_main, inputs, argv, named):
    if "follow=" in " ".join(argv):  # a valid detector for the follow checks
        det = inputs["detectors"]["nested_target"][0].with_name("valid.npz")
        det.write_bytes((inputs["dir"] / "good.npz").read_bytes())
        meta = json.loads(inputs["detectors"]["nested_target"][0].with_suffix(".json").read_text())
        meta["method"]["q_diag"] = [1.0e-14, 1.0e+9, 1.0e+9, 1.0e-10, 1.0e-4, 1.0e-8]
        det.with_suffix(".json").write_text(json.dumps(meta))
        argv = [a.replace("{good.npz}", str(det)) for a in argv]
    line = run_main([_fill(a, inputs) for a in argv])
    assert _fill(named, inputs) in line, line


RECORDING_NAMES = ["nan", "inf", "missing_column", "text_cell", "time_backwards", "gap", "rate_off",
                   "mpa", "bar", "mm", "pressure_range", "short", "label", "fault_kind", "two_kinds",
                   "nul_trial", "one_row", "header_only", "empty", "binary", "corrupt_parquet",
                   "suffix", "missing"]
USES = {"data": lambda bad, good: [f"data={bad}"],
        "calibration_data": lambda bad, good: [f"data={good}", f"calibration_data={bad}"],
        "identify": lambda bad, good: ["task=identify", f"data={bad}", "out=plant.yaml"]}


# every recording as data=; a few as calibration_data= and to identify (the same checks)
# a non-finite or impossible sample in an evaluated recording is a bad sample, skipped by the
# detector (methods.bad_samples) and no input error; calibration and identification refuse it
SKIPPED_IN_DATA = ("nan", "inf", "pressure_range")
RECORDING_CASES = ([(n, "data") for n in RECORDING_NAMES if n not in SKIPPED_IN_DATA]
                   + [(n, "calibration_data") for n in SKIPPED_IN_DATA]
                   + [(n, "calibration_data") for n in ("gap", "mpa", "short", "binary", "missing")]
                   + [(n, "identify") for n in ("inf", "rate_off", "nul_trial", "empty")])


@pytest.mark.parametrize("name,use", RECORDING_CASES)
def test_a_bad_recording_names_its_key_file_and_row(run_main, inputs, name, use):
    path, fragment = inputs["recordings"][name]
    line = run_main(USES[use](path, inputs["good"]))
    key = "calibration_data" if use == "calibration_data" else "data"
    assert f"error: {key}={path}: " in line, line
    assert fragment in line, line


DETECTOR_NAMES = ["nested_target", "foreign_target", "foreign_rule", "partial", "interpolation",
                  "unknown_key", "method_list", "unregistered_name", "bad_json", "bad_npz",
                  "pickled_npz", "no_json"]


@pytest.mark.parametrize("name", DETECTOR_NAMES)
def test_a_bad_detector_file_is_refused_before_anything_is_built(run_main, inputs, name):
    npz, fragment = inputs["detectors"][name]
    line = run_main(["task=monitor", f"detector={npz}"])
    assert f"error: detector={npz}: " in line and fragment in line, line
    assert not (inputs["dir"] / "written_by_the_detector_file.txt").exists()


def test_the_fuzz_runs_at_least_100_cases():
    n = len(OVERRIDES) + len(PATHS) + len(RECORDING_CASES) + len(DETECTOR_NAMES)
    assert n >= 100 + len(SUBPROCESS)


def test_a_legitimate_grid_of_kinds_and_levels_is_accepted():
    # fault.level applies to each faulty kind of the grid (not to the default fault=none)
    cli.check_command_line(["-m", "method=ekf,arx", "fault=external_1,internal", "fault.level=high"])
    # Hydra composes the multirun's own config with the default fault=none: the key is forced
    argv = ["-m", "method=ekf,arx", "fault=external_1,internal", "fault.level=high", "trials=2"]
    assert cli.grid_overrides(argv) == ["-m", "method=ekf,arx", "fault=external_1,internal",
                                        "++fault.level=high", "trials=2"]
    assert cli.grid_overrides(["fault=internal", "fault.level=high"]) == ["fault=internal", "fault.level=high"]


def test_a_list_value_inside_a_swept_group_is_forced_like_any_plain_value():
    # a list is one value, not a sweep: its commas used to leave it unforced, and Hydra then
    # refused the multirun with its own multi-line error (exit 1)
    argv = ["-m", "fault=external_1,internal", "fault.onset_s=[14.3,21.7]",
            "fault.coefficient=1e-12,2e-12"]
    assert cli.grid_overrides(argv) == ["-m", "fault=external_1,internal",
                                        "++fault.onset_s=[14.3,21.7]",
                                        "fault.coefficient=1e-12,2e-12"]


# subprocesses: the real command line, and errors found only once a job has started
SUBPROCESS = [
    (["hydra.run.dir=/proc/leakbench-run"], "hydra.run.dir=/proc/leakbench-run"),
    # found when the method fits: the job directory Hydra made is removed again
    (["method=arx", "method.na_grid=[0]", "calibration_trials=2", "trials=1", "progress=false",
      "scenario.duration_s=12", "metrics.settle_s=1", "fault=external_1", "fault.onset_s=10.5",
      "decision.target_fa_per_h=1000"], "method.na_grid=[0]"),
    (["task=identify", "data={faulty}", "out=plant.yaml"], "is labelled faulty"),
    (["task=monitor", "detector={nested_target}"], "method.q_diag._target_"),
]


@pytest.mark.parametrize("argv,named", SUBPROCESS, ids=[" ".join(a) for a, _ in SUBPROCESS])
def test_the_command_line_in_a_subprocess(tmp_path, inputs, argv, named):
    faulty = inputs["dir"] / "faulty.csv"
    if not faulty.exists():
        good_frame().assign(fault_kind="external_1", onset_s=11.0).to_csv(faulty, index=False)
    fill = {"{faulty}": str(faulty), "{nested_target}": str(inputs["detectors"]["nested_target"][0])}
    for k, v in fill.items():
        argv = [a.replace(k, v) for a in argv]
    r = subprocess.run([sys.executable, "-m", "benchmark", *argv], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0], r.stderr
    assert _files(tmp_path) == set(), _files(tmp_path)
    assert not (inputs["dir"] / "written_by_the_detector_file.txt").exists()


def test_a_methods_value_error_becomes_its_key_and_the_users_value():
    from benchmark.detector_config import param_error
    from datasets.errors import ConfigError

    params = {"q_diag": [1, 2], "warmup_s": 4.0}
    e = param_error(ValueError("q_diag: must have 6 entries"), "method", "ekf_paper", params)
    assert str(e) == "method.q_diag=[1, 2]: must have 6 entries"
    # a key named after another method's prefix (ekf.q_diag raised for ekf_paper) is the parameter
    e = param_error(ConfigError("ekf.q_diag", [1, 2], "must have 6 entries"), "method", "ekf_paper", params)
    assert str(e) == "method.q_diag=[1, 2]: must have 6 entries"
    # a message that names no parameter keeps the group and the method
    e = param_error(ValueError("the filter diverged"), "method", "ekf_paper", params)
    assert str(e) == "method=ekf_paper: the filter diverged"


@pytest.mark.parametrize("onset,why", [
    ("[20,12]", "lo <= hi"),                       # reversed
    ("[5,20]", "reference_s"),                     # starts inside the reference window
    ("[14,39]", "after-window"),                   # its latest draw leaves no after-window
    ("[14,40]", "scenario.duration_s=40"),         # reaches the end of the trial
    ("[14]", "range [lo, hi]"),                     # not a pair
])
def test_a_bad_onset_range_is_refused_naming_the_key(onset, why):
    from benchmark.compose import compose_job
    from datasets.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        compose_job(["fault=internal", f"fault.onset_s={onset}"])
    assert e.value.key == "fault.onset_s" and why in str(e.value) and "\n" not in str(e.value)


def test_split_must_be_dev_or_test():
    from benchmark.compose import compose_job
    from datasets.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        compose_job(["split=train"])
    assert e.value.key == "split"
