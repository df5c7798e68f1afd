"""Bad input files: recordings (`data=`, `calibration_data=`), followed files, plant paths and
detector files. Every case gives one line `error: KEY=VALUE: why` naming the key the user
typed (or the file and what in it), exit status 2, and leaves no file behind.

As in tests/benchmark/test_bad_input.py, most cases run in-process through `benchmark.cli.main`
with Hydra's entry replaced by a failure (`run_main`): the input must be refused before Hydra
would write a job directory. Subprocesses run what only a job meets (a followed file's first
line, the figures a job writes) and the real command line once.

The detector files are tampered copies of a real one, written by `task=evaluate` on an
unlabelled recording with `figures=false` (which is itself one of the cases: no figure).
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark.detector_config import read_detector_file
from benchmark.tasks.monitor import Monitor
from datasets.errors import ConfigError
from test_bad_input import _files, good_frame, run_main  # noqa: F401 - run_main is a fixture


def _write(d: Path, name: str, df: pd.DataFrame) -> Path:
    p = d / name
    df.to_parquet(p, index=False) if p.suffix == ".parquet" else df.to_csv(p, index=False)
    return p


def _duplicated_header(d: Path) -> Path:
    """A CSV whose header names p1_pa twice (pandas would read the second as p1_pa.1)."""
    lines = good_frame().to_csv(index=False).splitlines()
    p = d / "duplicated.csv"
    p.write_text("\n".join([lines[0] + ",p1_pa"] + [line + ",1.0" for line in lines[1:]]) + "\n")
    return p


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("files")
    g = good_frame()  # 12 s at 1 kHz
    faulty = dict(fault_kind="external_1", onset_s=11.0, coefficient_m3pspa=1e-12)
    loud = g.copy()
    loud.loc[100, "u_v"] = 30.0  # beyond the amplifier's 10 V: a bad sample (datasets.sample_bounds)
    out = {
        "good": _write(d, "good.csv", g),
        "onset_after_end": _write(d, "onset_after_end.csv", g.assign(**{**faulty, "onset_s": 50.0})),
        "onset_at_end": _write(d, "onset_at_end.csv", g.assign(**{**faulty, "onset_s": 12.0})),
        "onset_negative": _write(d, "onset_negative.csv", g.assign(**{**faulty, "onset_s": -1.0})),
        "coefficient_negative": _write(d, "coefficient_negative.csv",
                                       g.assign(**{**faulty, "coefficient_m3pspa": -1e-12})),
        "coefficient_inf": _write(d, "coefficient_inf.csv",
                                  g.assign(**{**faulty, "coefficient_m3pspa": np.inf})),
        "coefficient_nan": _write(d, "coefficient_nan.csv",
                                  g.assign(**{**faulty, "coefficient_m3pspa": np.nan})),
        "duplicated_csv": _duplicated_header(d),
        "loud": _write(d, "loud.csv", loud),
        "labelled_leak": _write(d, "labelled_leak.csv", g.assign(fault_kind="internal", onset_s=11.0)),
        "unlabelled": _write(d, "unlabelled.csv", g),
    }
    import pyarrow as pa
    import pyarrow.parquet as pq

    # pandas will not write a name twice to Parquet; pyarrow (and other writers) will
    columns = [pa.array(g[c].to_numpy()) for c in g.columns]
    pq.write_table(pa.Table.from_arrays([*columns, columns[-1]], names=[*g.columns, "p2_pa"]),
                   d / "duplicated.parquet")
    out["duplicated_parquet"] = d / "duplicated.parquet"
    for name in ("a_dir.csv", "a_dir.yaml", "a_dir"):
        (d / name).mkdir()
        out[name] = d / name
    (d / "no_header.csv").write_text("time,valve\n0.0,1.0\n")
    out["no_header"] = d / "no_header.csv"
    out["dir"] = d
    return out


# (argv with {names} of the files fixture, the key=value the line starts with, a fragment of why)
RECORDINGS = [
    # 1. an onset the recording does not reach (or before it starts) would score an early alarm
    (["data={onset_after_end}"], "data={onset_after_end}", "column onset_s, row 1: onset 50 s"),
    (["data={onset_at_end}"], "data={onset_at_end}", "column onset_s, row 1: onset 12 s"),
    (["data={onset_negative}"], "data={onset_negative}", "column onset_s, row 1: onset -1 s"),
    # 2. the leak's size: finite and >= 0
    (["data={coefficient_negative}"], "data={coefficient_negative}",
     "column coefficient_m3pspa, row 1: coefficient -1e-12"),
    (["data={coefficient_inf}"], "data={coefficient_inf}", "column coefficient_m3pspa, row 1: coefficient inf"),
    (["data={coefficient_nan}"], "data={coefficient_nan}", "column coefficient_m3pspa, row 1: coefficient nan"),
    # 3. a column named twice: which one is the signal?
    (["data={duplicated_csv}"], "data={duplicated_csv}", "column p1_pa: named twice in the header (columns 4 and 6)"),
    (["data={duplicated_parquet}"], "data={duplicated_parquet}", "column p2_pa: named twice"),
    (["data={good}", "calibration_data={duplicated_csv}"], "calibration_data={duplicated_csv}", "column p1_pa"),
    # 4. calibration recordings must be clean: a bad sample there is an error (README, "Your own rig")
    (["data={good}", "calibration_data={loud}"], "calibration_data={loud}",
     "column u_v, row 101: u_v=30 outside [-11, 11]: a bad sample"),
    (["task=identify", "data={loud}", "out=plant.yaml"], "data={loud}", "column u_v, row 101"),
    # 6. an empty list names no recording (it would evaluate simulated trials instead)
    (["data=[]"], "data=[]", "names no file"),
    (["data={good}", "calibration_data=[]"], "calibration_data=[]", "names no file"),
    # 7. a directory is not a missing file
    (["data={a_dir.csv}"], "data={a_dir.csv}", "is a directory"),
    (["data={a_dir}"], "data={a_dir}", "is a directory"),
    (["data={good}", "calibration_data={a_dir.csv}"], "calibration_data={a_dir.csv}", "is a directory"),
    (["task=identify", "data={a_dir.csv}", "out=plant.yaml"], "data={a_dir.csv}", "is a directory"),
    (["plant={a_dir.yaml}"], "plant={a_dir.yaml}", "is a directory"),
    (["plant_file={a_dir.yaml}"], "plant_file={a_dir.yaml}", "is a directory"),
]


def _fill(text: str, files) -> str:
    for k, v in files.items():
        text = text.replace("{" + k + "}", str(v))
    return text


@pytest.mark.parametrize("argv,key_value,why", RECORDINGS, ids=[" ".join(a) for a, _, _ in RECORDINGS])
def test_a_bad_recording_or_path_is_one_line_naming_its_key(run_main, files, argv, key_value, why):
    line = run_main([_fill(a, files) for a in argv])
    assert line.startswith(f"error: {_fill(key_value, files)}: "), line
    assert why in line, line


def test_a_bad_sample_in_an_evaluated_recording_is_skipped_not_refused(files):
    # the same |u| = 30 V that calibration refuses: data= keeps it for the detector to skip
    from benchmark import cli

    cli.check_command_line(["task=evaluate", f"data={files['loud']}"])


def test_a_labelled_healthy_recording_with_its_onset_and_size_is_accepted(files, tmp_path):
    from benchmark import cli

    ok = _write(tmp_path, "ok.csv", good_frame().assign(fault_kind="external_1", onset_s=11.0,
                                                        coefficient_m3pspa=1e-12))
    none = _write(tmp_path, "none.csv", good_frame().assign(fault_kind="none", onset_s=np.nan,
                                                            coefficient_m3pspa=0.0))
    cli.check_command_line(["task=evaluate", f"data=[{ok},{none}]"])


def test_a_followed_directory_is_named_as_one(run_main, files, detector):
    line = run_main(["task=monitor", f"detector={detector['good']}", f"follow={files['a_dir']}"])
    assert line.startswith(f"error: follow={files['a_dir']}: is a directory"), line


def _run(argv, cwd):
    r = subprocess.run([sys.executable, "-m", "benchmark", *argv], cwd=cwd, capture_output=True,
                       text=True, timeout=600)
    return r, r.stderr.strip().splitlines()


def test_a_labelled_calibration_recording_is_refused_before_any_warning(files, tmp_path):
    # 12 s of calibration expect far fewer than one false alarm: the job would warn first
    r, lines = _run(["task=evaluate", f"data={files['good']}",
                     f"calibration_data={files['labelled_leak']}"], tmp_path)
    assert r.returncode == 2, r.stderr
    assert lines == [f"error: calibration_data={files['labelled_leak']}: trial 0 is labelled "
                     "internal: calibration recordings must be healthy"], r.stderr
    assert _files(tmp_path) == set(), _files(tmp_path)


# ---- a real detector file (and figures=false), and tampered copies of it ----------------------

@pytest.fixture(scope="module")
def evaluated(files, tmp_path_factory):
    """task=evaluate on an unlabelled recording with figures=false: its job directory."""
    run = tmp_path_factory.mktemp("evaluated") / "run"
    r, _ = _run(["task=evaluate", f"data={files['unlabelled']}", "figures=false", "trials=1",
                 "calibration_trials=6", "decision.tail=gumbel", "progress=false",
                 f"hydra.run.dir={run}"], files["dir"])
    assert r.returncode == 0, r.stderr
    return run


def test_figures_false_writes_no_figure(evaluated):
    # 9. the unlabelled trial's timeline is a table, its figure a figure
    assert (evaluated / "timeline_0.csv").is_file()
    assert not (evaluated / "figures").exists(), sorted(p.name for p in evaluated.rglob("*"))


def _tampered(d: Path, name: str, good: Path, meta=None, state=None) -> Path:
    npz = d / f"{name}.npz"
    if state is None:
        shutil.copyfile(good, npz)
    else:
        np.savez(npz, **state)
    shutil.copyfile(good.with_suffix(".json"), npz.with_suffix(".json"))
    if meta is not None:
        npz.with_suffix(".json").write_text(json.dumps(meta))
    return npz


def _meta_with(meta: dict, dotted: str, value) -> dict:
    meta = json.loads(json.dumps(meta))
    *parents, last = dotted.split(".")
    node = meta
    for p in parents:
        node = node[p]
    node[last] = value
    return meta


# name -> (the json key to set, its value) or (the npz entry to set, its array): the fragment
JSON_CASES = {
    "decision_unknown": ("decision.evil", 1, "decision.evil: unknown key (decision=ma takes window_s"),
    "method_unknown": ("method.evil", 1, "method.evil: unknown key (method=ekf takes"),
    "string_for_number": ("method.dp_floor_pa", "_target_",
                          "method.dp_floor_pa: '_target_' is a string; method=ekf takes a number"),
    "string_in_list": ("method.q_diag", [1e-14, "x", 1e9, 1e-10, 1e-4, 1e-8],
                       "method.q_diag[1]: 'x' is a string; method=ekf takes number entries"),
    "number_for_boolean": ("method.end_stops", 3, "method.end_stops: 3 is a number; method=ekf takes a boolean"),
    "rule_string_for_number": ("decision.window_s", "4", "decision.window_s: '4' is a string"),
    "plant_unknown": ("plant.colour", "red", "plant.colour: 'red': unknown plant parameter"),
    "plant_negative": ("plant.beta_pa", -5.0, "plant.beta_pa: -5.0: must be > 0"),
    "rate_text": ("sample_rate_hz", "abc", "sample_rate_hz: 'abc': must be a finite number > 0"),
    "rate_zero": ("sample_rate_hz", 0, "sample_rate_hz: 0: must be a finite number > 0"),
    "name_mismatch": ("method.name", "arx", "method.name: 'arx' is not the method these parameters are for"),
    "method_error": ("method.q_diag", [1.0, 2.0], "method.q_diag: [1.0, 2.0]: must have 6 entries"),
}
STATE_CASES = {
    "string_state": ("decision.scale_", np.array(["a", "b"]), "decision.scale_: holds <U1 values"),
    "bytes_state": ("decision.threshold_", np.array(b"1"), "decision.threshold_: holds |S1 values"),
    "extra_entry": ("evil", np.zeros(3), "evil: unknown entry (not in the fitted state of ekf)"),
    "extra_rule_entry": ("decision.evil_", np.zeros(3), "decision.evil_: unknown entry"),
    "plant_name_number": ("plant.name", np.array(3.0), "plant.name: holds float64"),
    "plant_text": ("plant.beta_pa", np.array("x"), "plant.beta_pa: holds <U1"),
    "missing_entry": ("decision.scale_", None, "state: lacks scale_ (a fitted entry of ekf)"),
}


@pytest.fixture(scope="module")
def detector(evaluated, tmp_path_factory):
    """name -> (a tampered detector.npz, the fragment its refusal must hold); 'good' -> the
    job's own file."""
    d = tmp_path_factory.mktemp("detectors")
    good = d / "good.npz"
    shutil.copyfile(evaluated / "detector.npz", good)
    shutil.copyfile(evaluated / "detector.json", good.with_suffix(".json"))
    meta = json.loads(good.with_suffix(".json").read_text())
    state = dict(np.load(good))
    out = {"good": good}
    for name, (dotted, value, fragment) in JSON_CASES.items():
        out[name] = (_tampered(d, name, good, meta=_meta_with(meta, dotted, value)), fragment)
    for name, (entry, value, fragment) in STATE_CASES.items():
        changed = {k: v for k, v in state.items() if k != entry}
        if value is not None:
            changed[entry] = value
        out[name] = (_tampered(d, name, good, state=changed), fragment)
    return out


def test_the_jobs_own_detector_file_is_accepted(detector):
    from benchmark import cli

    cli.check_command_line(["task=monitor", f"detector={detector['good']}"])


@pytest.mark.parametrize("name", [*JSON_CASES, *STATE_CASES])
def test_a_tampered_detector_file_is_refused_before_hydra_starts(run_main, detector, name):
    npz, fragment = detector[name]
    line = run_main(["task=monitor", f"detector={npz}"])
    assert line.startswith(f"error: detector={npz}: "), line
    assert fragment in line, line


def test_an_unknown_rule_key_is_one_line_from_the_command_line(detector, tmp_path):
    # it was a Hydra InstantiationException traceback (exit 1) once the job had its directory
    npz, fragment = detector["decision_unknown"]
    r, lines = _run(["task=monitor", f"detector={npz}"], tmp_path)
    assert r.returncode == 2 and len(lines) == 1 and fragment in lines[0], r.stderr
    assert _files(tmp_path) == set(), _files(tmp_path)


def test_methods_of_one_target_are_told_apart_by_their_name(detector, tmp_path):
    # ekf_paper shares ekf's class: its file is rebuilt as ekf_paper, not as the first match
    meta = json.loads(detector["good"].with_suffix(".json").read_text())
    npz = _tampered(tmp_path, "paper", detector["good"], meta=_meta_with(meta, "method.name", "ekf_paper"))
    assert read_detector_file(npz)["method_name"] == "ekf_paper"


def test_a_followed_file_without_the_header_names_follow(detector, files, tmp_path):
    # 8. found by the job on the file's first line: the job directory is removed again
    follow = files["no_header"]
    r, lines = _run(["task=monitor", f"detector={detector['good']}", f"follow={follow}"], tmp_path)
    assert r.returncode == 2, r.stderr
    assert lines == [f"error: follow={follow}: line 1: header lacks t_s, u_v, x_m, p1_pa, p2_pa"], r.stderr
    assert _files(tmp_path) == set(), _files(tmp_path)


def test_the_monitors_errors_name_follow_or_stdin():
    mon = Monitor(None, source="rig.csv", key="follow")
    with pytest.raises(ConfigError) as e:
        mon.feed("time,valve\n")
    assert str(e.value) == "follow=rig.csv: line 1: header lacks t_s, u_v, x_m, p1_pa, p2_pa"
    with pytest.raises(ConfigError) as e:
        Monitor(None).feed("time,valve\n")
    assert str(e.value) == "stdin=line 1: header lacks t_s, u_v, x_m, p1_pa, p2_pa"
