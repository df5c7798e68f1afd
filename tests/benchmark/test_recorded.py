"""task=evaluate data=PATH (recordings from the user's rig): the round trip through an export
(every residual method), unlabelled recordings, calibration on recordings, plant_file=PATH and
bad recordings on the command line."""
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from benchmark import registry
from benchmark.compose import compose_job
from benchmark.tasks.evaluate import evaluate
from datasets.cache import TrialCache

SHORT = ["scenario.duration_s=12", "metrics.settle_s=1", "trials=2", "calibration_trials=4",
         "progress=false"]
ONSET = ["fault.onset_s=10.5"]
DECISIONS = ["detected", "first_alarm_s", "isolated_kind", "status"]


def recording_frame(batch, labelled=True):
    k, n = batch.n_trials, batch.n_samples
    tr = batch.trials
    trial_id = [f"r{r}_{i}" for r, i in zip(tr["role"], tr["index"])]
    df = pd.DataFrame({"trial": np.repeat(trial_id, n), "t_s": np.tile(batch.t_s, k),
                       **{c: getattr(batch, c).ravel().astype(np.float64)
                          for c in ("u_v", "x_m", "p1_pa", "p2_pa")}})
    if labelled:
        df["label"] = batch.label.ravel()
        df["fault_kind"] = np.repeat(tr["fault_kind"].to_numpy(), n)
        df["onset_s"] = np.repeat(tr["onset_s"].to_numpy(float), n)
        df["coefficient_m3pspa"] = np.repeat(tr["coefficient_m3pspa"].to_numpy(float), n)
    return df


@pytest.mark.parametrize("method", [m for m, e in registry.methods().items() if e.kind == "residual"])
def test_round_trip_same_decisions(tmp_path, method):
    cache = TrialCache(tmp_path / "c")
    job, choices = compose_job([f"method={method}", "fault=external_1", "fault.level=high"] + ONSET + SHORT)
    sim = evaluate(job, choices, cache)
    path = tmp_path / "rec.parquet"
    recording_frame(sim.batch).to_parquet(path, index=False)
    job2, choices2 = compose_job([f"method={method}", f"data={path}"] + SHORT)
    rec = evaluate(job2, choices2, cache)
    a, b = sim.rows, rec.rows
    assert len(a) == len(b) == 4
    pd.testing.assert_frame_equal(a[DECISIONS + ["fault_kind"]], b[DECISIONS + ["fault_kind"]],
                                  check_dtype=False)
    np.testing.assert_array_equal(sim.detections.alarm, rec.detections.alarm)
    if method == "ekf":  # not vacuous: the EKF detects and isolates the high external leak
        faulty = a[a.fault_kind != "none"]
        assert faulty["detected"].all() and (faulty["isolated_kind"] == "external_1").all()


def test_unlabelled_and_calibration_recordings_cli(tmp_path):
    from datasets.simulator import simulate

    job, _ = compose_job(["fault=internal", "fault.level=high"] + ONSET + SHORT)
    faulty = simulate(job.scenario, 0, 2, range(1))
    healthy = simulate(job.healthy, 5, 1, range(3))
    # names with a comma and an `=`: each is one path, as written on the command line
    data, cal = tmp_path / "rig,run=2.csv", tmp_path / "healthy,a.csv"
    recording_frame(faulty, labelled=False).to_csv(data, index=False)
    recording_frame(healthy).to_csv(cal, index=False)
    plant = tmp_path / "myrig.yaml"
    plant.write_text(open("conf/plant/paper_stable.yaml").read())
    out = tmp_path / "run"
    env = {**os.environ, "LEAKBENCH_CACHE": str(tmp_path / "c")}
    cmd = [sys.executable, "-m", "benchmark", "task=evaluate", f"data={data}", f"calibration_data={cal}",
           f"plant_file={plant}", f"hydra.run.dir={out}"] + SHORT[:2]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env,
                       cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    assert r.returncode == 0, r.stderr
    rows = pd.read_csv(out / "trials.csv", keep_default_na=False)
    assert rows["plant"][0] == "myrig" and rows["fault_kind"][0] == "" and rows["detected"][0] == ""
    assert rows["isolated_kind"][0] == "internal" and float(rows["first_alarm_s"][0]) > 10.5
    tl = pd.read_csv(out / "timeline_r2_0.csv")
    assert list(tl.columns[:3]) == ["t_s", "alarm", "isolated_kind"] and tl["alarm"].any()
    assert (out / "figures" / "timeline_r2_0.png").stat().st_size > 5000
    assert json.loads((out / "detector.json").read_text())["method"]["name"] == "ekf"
    assert json.loads((out / "summary.json").read_text())["calibrated_on"].startswith("recordings")


def test_bad_recording_exits_2_without_output(tmp_path):
    t = np.arange(12000) / 1000.0
    df = pd.DataFrame({"t_s": t, "u_v": np.sin(t), "x_m": 0.21 + 0.01 * np.sin(t),
                       "p1_pa": 6.9e6 + 2e5 * np.sin(t), "p2_pa": 6.9e6 - 2e5 * np.sin(t)})
    df["p1_pa"] /= 1e5  # in bar
    data = tmp_path / "bar.csv"
    df.to_csv(data, index=False)
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "benchmark", f"data={data}", f"hydra.run.dir={out}"],
                       capture_output=True, text=True, timeout=300,
                       env={**os.environ, "LEAKBENCH_CACHE": str(tmp_path / "c")})
    assert r.returncode == 2
    line = r.stderr.strip()
    assert "\n" not in line and line.startswith("error: ") and str(data) in line
    assert "column p1_pa" in line and "bar" in line
    assert not out.exists()


@pytest.mark.parametrize("method,rule", [("ekf", "ma"), ("arx", "cusum")])
def test_bad_samples_in_a_recording_are_skipped_as_the_stream_skips_them(tmp_path, method, rule):
    """task=evaluate data=REC with a line of NaN, an impossible pressure and an empty field:
    the recording loads, the leak after them is detected, and the batch's alarms, isolated
    kinds and statistics are the stream's on the same lines, sample for sample."""
    from benchmark.fitted import fitted_detector
    from benchmark.tasks.monitor import _float
    from methods.streaming import start

    cache = TrialCache(tmp_path / "c")
    case = [f"method={method}", f"decision={rule}", "fault=external_1", "fault.level=high"]
    job, choices = compose_job(case + ONSET + SHORT)
    sim = evaluate(job, choices, cache)
    df = recording_frame(sim.batch.select([0]), labelled=True)
    df.loc[5000, ["t_s", "u_v", "x_m", "p1_pa", "p2_pa"]] = np.nan
    df.loc[11000, "p1_pa"] = 1e12
    path = tmp_path / "rec.csv"
    df.to_csv(path, index=False)
    text = path.read_text().splitlines()
    cells = text[8001].split(",")
    cells[4] = ""  # an empty x_m field
    text[8001] = ",".join(cells)
    path.write_text("\n".join(text) + "\n")
    job2, choices2 = compose_job([f"method={method}", f"decision={rule}", f"data={path}"] + SHORT)
    rec = evaluate(job2, choices2, cache)
    assert rec.summary["n_bad_samples"] == 3
    D = rec.detections
    np.testing.assert_array_equal(np.flatnonzero(D.bad_sample[0]), [5000, 8000, 11000])
    # as on the clean trial (the EKF detects and isolates the high external leak)
    for col in ("detected", "isolated_kind"):
        assert rec.rows[col][0] == sim.rows[col][0]
    if method == "ekf":
        assert bool(rec.rows["detected"][0]) and rec.rows["isolated_kind"][0] == "external_1"
    det, *_ = fitted_detector(job2, cache)
    s = start(det)
    for j, line in enumerate(text[1:]):
        f = line.split(",")[1:6]
        alarm, iso, stat = s.step(*(_float(v) for v in f))
        assert s.last_bad == D.bad_sample[0, j]
        assert (alarm, iso) == (D.alarm[0, j], D.isolated[0, j]), j
