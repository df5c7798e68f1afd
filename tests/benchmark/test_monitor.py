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
# so the two-parameter Gumbel tail calibrates them (what is checked is monitor == evaluate)
SHORT = ["scenario.duration_s=16", "metrics.settle_s=1", "calibration_trials=6", "trials=1",
         "decision.tail=gumbel"]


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
                                                ("observer", "glr", 5), ("ekf_aug", "ma", 4)])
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
