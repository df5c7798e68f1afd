"""Degenerate but valid setups warn (calibration too short for its target rate, healthy trials
at an end stop) and never refuse; sizes that cannot fit in memory are refused before any
allocation; plant=PATH is recorded as that plant; the job's runtime configuration errors exit 2
and remove the job directory Hydra made."""
import shutil
import sys
from pathlib import Path

import pandas as pd
import pytest

from benchmark import app
from benchmark.compose import CONF_DIR, compose_job
from benchmark.setup_checks import (MIN_EXPECTED_ALARMS, calibration_warning, check_memory,
                                    end_stop_warning, memory_estimate)
from datasets.errors import ConfigError


def test_a_short_calibration_warns_with_its_rule():
    job, _ = compose_job(["calibration_trials=2"])
    w = calibration_warning(job)
    assert w is not None and "calibration_trials=2" in w and "extrapolated" in w
    assert job.warnings == (w,)


def test_the_default_calibration_does_not_warn():
    job, _ = compose_job([])
    # 500 trials x 30 monitored s at 1 per hour: 4.2 expected false alarms
    assert job.calibration_trials * 30 / 3600 * 1.0 >= MIN_EXPECTED_ALARMS
    assert calibration_warning(job) is None and job.warnings == ()


def test_healthy_trials_at_an_end_stop_warn_and_faulty_ones_do_not():
    rows = pd.DataFrame({"fault_kind": ["none", "none", "external_1"],
                         "end_stop_s": [float("nan"), 2.25, 30.0]})
    w = end_stop_warning(rows)
    assert w is not None and w.startswith("1 of 2 healthy trials reach an end stop (first at 2.25 s)")
    assert end_stop_warning(rows.iloc[[0, 2]]) is None


def test_a_job_that_cannot_fit_in_memory_is_refused_by_its_largest_size():
    job, _ = compose_job(["trials=50"])
    one = sum(memory_estimate(job.task, job.scenario.n_samples, 1, 1).values())
    # one trial of each kind fits, the job's 50 + 500 do not: the larger count is named
    with pytest.raises(ConfigError, match=r"^calibration_trials=500: needs about"):
        check_memory(job, limit=int(2 * one))
    check_memory(job, limit=2**40)


def test_a_trial_too_long_for_any_count_is_refused_by_its_duration():
    job, _ = compose_job(["trials=1", "calibration_trials=1"])
    one = sum(memory_estimate(job.task, job.scenario.n_samples, 1, 1).values())
    with pytest.raises(ConfigError, match=r"^scenario.duration_s=40.0: needs about"):
        check_memory(job, limit=int(one / 2))


def _plant_file(tmp_path) -> Path:
    p = tmp_path / "myrig.yaml"
    shutil.copyfile(CONF_DIR / "plant" / "paper.yaml", p)
    return p


def test_plant_path_is_recorded_as_that_plant(tmp_path):
    job, _ = compose_job([f"plant_file={_plant_file(tmp_path)}"])
    assert job.plant_label == "myrig" and job.raw["plant"]["name"] == "myrig"
    assert job.raw["plant"]["stribeck_mps"] == job.plant.stribeck_mps  # the file's, not the default's


@pytest.fixture
def in_process_job(tmp_path, monkeypatch):
    """Run the Hydra task function in-process with the evaluate task replaced by `fake`."""
    monkeypatch.chdir(tmp_path)

    def run(argv, fake):
        monkeypatch.setattr(app, "runner", lambda task: fake)  # tasks are imported when run
        monkeypatch.setattr(sys, "argv", ["benchmark", *argv])
        app.hydra_entry()

    return run


def test_the_job_names_the_plant_file_and_warns(in_process_job, tmp_path, capsys):
    seen = {}

    def fake(job, choices, hc):
        seen["plant"] = choices["plant"]
        out = Path(hc.runtime.output_dir)
        pd.DataFrame({"fault_kind": ["none"], "end_stop_s": [3.0]}).to_csv(out / "trials.csv")
        return {}

    in_process_job([f"plant_file={_plant_file(tmp_path)}", "calibration_trials=2",
                    f"hydra.run.dir={tmp_path}/run"], fake)
    err = capsys.readouterr().err
    assert seen["plant"] == "myrig"
    assert "warning: calibration_trials=2:" in err
    assert "warning: 1 of 1 healthy trials reach an end stop" in err


def test_a_config_error_met_by_a_running_job_exits_2_and_removes_its_dir(in_process_job, tmp_path, capsys):
    def fake(job, choices, hc):
        raise ConfigError("method.q_diag", [1, 1], "must have 6 entries")

    before = set(tmp_path.iterdir())
    with pytest.raises(SystemExit) as e:
        in_process_job(["calibration_trials=600"], fake)
    assert e.value.code == 2
    assert capsys.readouterr().err.strip().splitlines() == ["error: method.q_diag=[1, 1]: must have 6 entries"]
    assert set(tmp_path.iterdir()) == before  # no outputs/ left
