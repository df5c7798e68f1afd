"""task=monitor: on a piped CSV it prints the alarm/isolation changes of `run` on the
same trial (the EKF with the moving average, and other methods and rules); follow=PATH reads a
growing file and stops cleanly on an interrupt; bad input exits 2."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark.compose import compose_job
from benchmark.tasks.monitor import load_fitted
from datasets.simulator import simulate
from datasets.faults import KINDS

ROOT = Path(__file__).resolve().parents[2]
# six calibration trials keep this quick; six maxima cannot carry the GEV tail's fitted shape,
# so the two-parameter Gumbel tail calibrates them (what is checked is monitor == evaluate);
# no trial figures (a second and a half of each fit's job, and no test here looks at them)
SHORT = ["scenario.duration_s=16", "metrics.settle_s=1", "calibration_trials=6", "trials=1",
         "decision.tail=gumbel", "figures=false"]


def _evaluate_and_record(tmp, extra=()):
    """task=evaluate (writes detector.npz/json) and the evaluated faulty trial as a CSV."""
    env = {**os.environ, "LEAKBENCH_CACHE": str(tmp / "c")}
    run = tmp / "run"
    case = ["fault=internal", "fault.level=high", "fault.onset_s=11", *extra]
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=evaluate", *case,
                        f"hydra.run.dir={run}"] + SHORT,
                       capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)
    assert r.returncode == 0, r.stderr
    job, _ = compose_job(case + SHORT)
    b = simulate(job.scenario, 0, 2, range(1))
    csv = tmp / "stream.csv"
    pd.DataFrame({"t_s": b.t_s, **{c: getattr(b, c)[0].astype(np.float64)
                                    for c in ("u_v", "x_m", "p1_pa", "p2_pa")}}).to_csv(csv, index=False)
    return tmp, run / "detector.npz", b, csv, env


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    return _evaluate_and_record(tmp_path_factory.mktemp("monitor"))


def expected_events(npz, b):
    """The alarm/isolation changes of `run` on trial 0 of b. `run` sees it beside a copy of
    itself, as an evaluation sees several trials per block (numpy sums chi2's reference level
    in another order on a one-trial block; see methods/decision/chi2.py)."""
    from datasets.batch import TrialBatch

    det, _ = load_fitted(npz)
    D = det.run(TrialBatch.concat([b, b]).measurements())
    alarm, iso = D.alarm[0], D.isolated[0]
    change = np.flatnonzero((np.diff(alarm.astype(int)) != 0) | (np.diff(iso) != 0)) + 1
    if alarm[0] or iso[0] != -1:
        change = np.concatenate([[0], change])
    return [(float(b.t_s[j]), bool(alarm[j]), KINDS[iso[j]] if iso[j] >= 0 else None) for j in change]


def test_piped_csv_prints_run_alarm_times(fitted):
    tmp, npz, b, csv, env = fitted
    with open(csv) as fh:
        r = subprocess.run([sys.executable, "-m", "benchmark", "task=monitor", f"detector={npz}",
                            f"hydra.run.dir={tmp / 'mon'}"], stdin=fh, capture_output=True,
                           text=True, timeout=600, cwd=ROOT, env=env)
    assert r.returncode == 0, r.stderr
    events = [json.loads(line) for line in r.stdout.splitlines()]
    want = expected_events(npz, b)
    assert len(want) > 0 and any(a for _, a, _ in want)
    assert [(e["t_s"], e["alarm"], e["isolated_kind"]) for e in events] == want
    assert "stopped at end of input" in r.stderr


def _monitor_piped(tmp, npz, csv, env, name):
    with open(csv) as fh:
        r = subprocess.run([sys.executable, "-m", "benchmark", "task=monitor", f"detector={npz}",
                            f"hydra.run.dir={tmp / name}"], stdin=fh, capture_output=True,
                           text=True, timeout=600, cwd=ROOT, env=env)
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


@pytest.mark.parametrize("method,rule,n_stat", [("arx", "cusum", 5), ("linear_kf", "chi2", 5),
                                                ("observer", "ma", 2), ("ekf", "glr", 5),
                                                ("ekf_aug", "ma", 4)])
def test_piped_csv_prints_run_alarm_times_for_other_methods_and_rules(tmp_path, method, rule,
                                                                       n_stat):
    tmp, npz, b, csv, env = _evaluate_and_record(tmp_path, [f"method={method}", f"decision={rule}"])
    events = _monitor_piped(tmp, npz, csv, env, "mon")
    want = expected_events(npz, b)
    assert len(want) > 0 and any(a for _, a, _ in want)
    assert [(e["t_s"], e["alarm"], e["isolated_kind"]) for e in events] == want
    # the signed rules' five channels; ekf_aug's three z-scores and their max
    assert all(len(e["statistic"]) == n_stat for e in events)


def test_follow_growing_file_and_interrupt(fitted):
    tmp, npz, b, csv, env = fitted
    grow = tmp / "grow.csv"
    lines = csv.read_text().splitlines(keepends=True)
    grow.write_text("".join(lines[:2000]))
    p = subprocess.Popen([sys.executable, "-m", "benchmark", "task=monitor", f"detector={npz}",
                          f"follow={grow}", f"hydra.run.dir={tmp / 'fol'}"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
    import threading

    guard = threading.Timer(240, p.kill)  # never hang the suite on a blocked readline
    guard.start()
    try:
        time.sleep(3)
        with open(grow, "a") as fh:
            fh.write("".join(lines[2000:]))
        deadline = time.time() + 120
        first = p.stdout.readline()  # the first alarm, once the appended samples are read
        assert json.loads(first)["alarm"] is True and time.time() < deadline
        time.sleep(1)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        guard.cancel()
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    assert "stopped at interrupt" in err
    assert f"{len(lines) - 1} samples" in err


def test_bad_line_exits_2(fitted):
    tmp, npz, b, csv, env = fitted
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=monitor", f"detector={npz}",
                        f"hydra.run.dir={tmp / 'bad'}"], input="t_s,u_v,x_m,p1_pa,p2_pa\n0,0,0.2,oops,1\n",
                       capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert r.returncode == 2 and r.stderr.startswith("error: stdin=line 2")


def test_missing_detector_exits_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=monitor", f"detector={tmp_path / 'x.npz'}"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.startswith("error: detector=")


def _rows_csv(path, b, trials=(0,), trial_column=False, nan_line_at=None):
    """trials of b as CSV lines (float64 values); a whole line of NaN at t = nan_line_at s."""
    frames = []
    for i in trials:
        df = pd.DataFrame({"t_s": b.t_s.astype(np.float64),
                           **{c: getattr(b, c)[i].astype(np.float64)
                              for c in ("u_v", "x_m", "p1_pa", "p2_pa")}})
        if trial_column:
            df.insert(0, "trial", f"run{i}")
        frames.append(df)
    df = pd.concat(frames, ignore_index=True)
    if nan_line_at is not None:
        j = int(np.flatnonzero(np.isclose(df["t_s"], nan_line_at))[0])
        df.loc[j, ["t_s", "u_v", "x_m", "p1_pa", "p2_pa"]] = np.nan
    df.to_csv(path, index=False)
    return path


def test_a_nan_line_is_one_bad_sample_event_and_the_leak_after_it_is_detected(tmp_path):
    """A 40 s leak recording with a line of NaN at 5 s and an internal leak from 18 s: one
    bad_sample event at 5 s (the slot of the NaN line), then the leak is detected and
    isolated. The job directory is named as Hydra names them (with = and ,) and the detector
    path is given unquoted."""
    env = {**os.environ, "LEAKBENCH_CACHE": str(tmp_path / "c")}
    run = tmp_path / "outputs" / "2025-01-01" / "12-00-00_fault=internal,fault.level=high"
    case = ["fault=internal", "fault.level=high"]
    long = ["calibration_trials=6", "trials=1", "metrics.settle_s=1"]
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=evaluate", *case, *long,
                        f"hydra.run.dir={run}"], capture_output=True, text=True, timeout=900,
                       cwd=ROOT, env=env)
    assert r.returncode == 0, r.stderr
    job, _ = compose_job(case + long)
    b = simulate(job.scenario, 0, 2, range(1))
    assert b.t_s[-1] > 39.9 and b.trials["onset_s"][0] == 18.0
    csv = _rows_csv(tmp_path / "rec.csv", b, nan_line_at=5.0)
    events = _monitor_piped(tmp_path, run / "detector.npz", csv, env, "mon")
    bad = [e for e in events if e.get("event") == "bad_sample"]
    assert len(bad) == 1 and bad[0]["t_s"] == pytest.approx(5.0) and bad[0]["sample"] == 5000
    assert "not finite" in bad[0]["reason"] and bad[0]["alarm"] is False
    alarms = [e for e in events if e.get("event") is None and e["alarm"]]
    assert alarms and 18.0 < alarms[0]["t_s"] < 23.0
    assert alarms[-1]["isolated_kind"] == "internal"


def test_a_multi_trial_file_is_monitored_trial_by_trial(fitted, tmp_path):
    tmp, npz, _, _, env = fitted
    job, _ = compose_job(["fault=internal", "fault.level=high", "fault.onset_s=11"] + SHORT)
    b = simulate(job.scenario, 0, 2, range(2))
    csv = _rows_csv(tmp_path / "two.csv", b, trials=(0, 1), trial_column=True)
    events = _monitor_piped(tmp_path, npz, csv, env, "mon2")
    for i in (0, 1):
        got = [(e["t_s"], e["alarm"], e["isolated_kind"]) for e in events if e["trial"] == f"run{i}"]
        assert got == expected_events(npz, b.select([i])) and any(a for _, a, _ in got)


def test_a_trial_that_resumes_after_another_is_refused_naming_the_trial_column(fitted, tmp_path):
    tmp, npz, b, _, env = fitted
    lines = ["trial,t_s,u_v,x_m,p1_pa,p2_pa"]
    for tid, t in (("a", 0.0), ("b", 0.0), ("a", 0.001)):
        lines.append(f"{tid},{t},0.0,0.21,6.9e6,6.9e6")
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=monitor", f"detector={npz}",
                        f"hydra.run.dir={tmp_path / 'res'}"], input="\n".join(lines) + "\n",
                       capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    last = r.stderr.strip().splitlines()[-1]  # progress (a kernel's first compilation) may precede it
    assert r.returncode == 2 and last.startswith("error: stdin=line 4")
    assert "column trial" in last and "'a' resumes" in last


def test_detector_latest_takes_the_newest_job_directory(fitted, tmp_path):
    import shutil

    tmp, npz, b, csv, env = fitted
    for name, age in (("old", 100), ("new", 0)):
        d = tmp_path / "outputs" / "2025-01-01" / f"12-00-00_{name}=1,x=2"
        d.mkdir(parents=True)
        for suffix in (".npz", ".json"):
            shutil.copy(npz.with_suffix(suffix), d / f"detector{suffix}")
            os.utime(d / f"detector{suffix}", (time.time() - age, time.time() - age))
    with open(csv) as fh:
        r = subprocess.run([sys.executable, "-m", "benchmark", "task=monitor", "detector=latest",
                            f"hydra.run.dir={tmp_path / 'mon'}"], stdin=fh, capture_output=True,
                           text=True, timeout=600, cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    assert "detector=latest: outputs/2025-01-01/12-00-00_new=1,x=2/detector.npz" in r.stderr
    want = expected_events(npz, b)
    assert [(e["t_s"], e["alarm"], e["isolated_kind"]) for e in map(json.loads, r.stdout.splitlines())] == want


def test_detector_latest_without_a_job_directory_exits_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=monitor", "detector=latest"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.startswith("error: detector=latest: no job directory")


@pytest.mark.parametrize("text", ["", "t_s,u_v,x_m,p1_pa,p2_pa\n"])
def test_an_input_without_a_sample_exits_2_naming_stdin(fitted, text):
    tmp, npz, b, csv, env = fitted
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=monitor", f"detector={npz}",
                        f"hydra.run.dir={tmp / 'empty'}"], input=text,
                       capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert r.returncode == 2 and r.stderr.startswith("error: stdin=") and "no sample" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and r.stdout == ""


def test_a_supply_pressure_column_rides_along_in_every_event_and_changes_no_decision(fitted, tmp_path):
    tmp, npz, b, csv, env = fitted
    df = pd.read_csv(csv)
    df["ps_pa"] = 1.2e7 + np.arange(len(df), dtype=np.float64)
    with_ps = tmp_path / "with_ps.csv"
    df.to_csv(with_ps, index=False)
    events = _monitor_piped(tmp, npz, with_ps, env, "mon_ps")
    plain = _monitor_piped(tmp, npz, csv, env, "mon_plain")
    assert [{k: v for k, v in e.items() if k != "ps_pa"} for e in events] == plain
    assert events and all(e["ps_pa"] == 1.2e7 + e["sample"] for e in events)
    r = subprocess.run([sys.executable, "-m", "benchmark", "task=monitor", f"detector={npz}",
                        f"hydra.run.dir={tmp / 'bad_ps'}"],
                       input="t_s,u_v,x_m,p1_pa,p2_pa,ps_pa\n0,0,0.2,6e6,6e6,oops\n",
                       capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert r.returncode == 2 and r.stderr.startswith("error: stdin=line 2") and "ps_pa" in r.stderr
