"""The sweep leaderboard: the callback's tables agree with a second computation straight from
the jobs' trials.csv; every job appears, a broken one as status=error."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from benchmark import leaderboard as LB
from benchmark.reports import leaderboard as LB_CLI
from benchmark.reports import regenerate



def run(args, cwd, cache, module="benchmark"):
    env = dict(os.environ, LEAKBENCH_CACHE=str(cache), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """sweep=ci on the two EKFs: 2 methods x 2 fault cases, 2 faulty + 2 healthy trials each."""
    base = tmp_path_factory.mktemp("lb")
    d = base / "ci"
    r = run(["sweep=ci", "method=ekf,ekf_paper", f"hydra.sweep.dir={d}"], base, base / "cache")
    assert r.returncode == 0, r.stderr[-3000:]
    return d, r, base


def flag(col):
    return col.astype(str).str.lower() == "true"


def test_second_path_agrees_with_the_callback(sweep):
    d, _, _ = sweep
    board = pd.read_csv(d / "leaderboard.csv").set_index("method")
    rows = pd.concat([pd.read_csv(p) for p in sorted(d.glob("*/trials.csv"))], ignore_index=True)
    assert len(rows) == 2 * 2 * 4
    for method, g in rows.groupby("method"):
        f = g[g["fault_kind"] != "none"]
        h = g[g["fault_kind"] == "none"].drop_duplicates(["seed", "role", "index"])
        assert len(h) == 2  # the healthy trials are shared by the fault cases ...
        hh = g[g["fault_kind"] == "none"]
        assert len(hh) == 2 * 2  # ... and evaluated in each, with the same result
        assert (hh.groupby("index")[["score", "false_alarm", "first_alarm_s"]].nunique(dropna=False) <= 1).all().all()
        det = flag(f["detected"])
        b = board.loc[method]
        assert b["n_faulty"] == len(f) and b["n_healthy"] == len(h)
        assert b["detection_rate"] == pytest.approx(det.mean())
        assert b["false_alarm_rate"] == pytest.approx(flag(h["false_alarm"]).mean())
        if det.any():
            # leaderboard.csv holds 6 significant figures (%.6g); with onsets drawn from a range
            # the delays are off the sample grid, so they are compared to that precision
            assert b["median_detection_delay_s"] == pytest.approx(f["detection_delay_s"][det].median(), rel=1e-5)
            iso = (f["isolated_kind"].fillna("") == f["fault_kind"])[det]
            assert b["isolation_accuracy"] == pytest.approx(iso.mean())
            assert b["detection_rate_lo"] <= b["detection_rate"] <= b["detection_rate_hi"]
        else:
            assert np.isnan(b["median_detection_delay_s"]) and np.isnan(b["isolation_accuracy"])
        us = [json.loads((d / j / "summary.json").read_text())["us_per_sample_per_trial"]
              for j in pd.read_csv(d / "leaderboard_jobs.csv").query("method == @method")["job"]]
        assert b["us_per_sample_per_trial"] == pytest.approx(np.median(us), rel=1e-5)


def test_cases_agree_with_each_jobs_summary(sweep):
    d, _, _ = sweep
    cases = pd.read_csv(d / "leaderboard_cases.csv")
    assert len(cases) == 4
    for _, c in cases.iterrows():
        s = json.loads((d / c["job"] / "summary.json").read_text())
        assert (s["method"], s["fault_kind"], s["level"]) == (c["method"], c["fault_kind"], c["level"])
        assert c["detection_rate"] == pytest.approx(s["detection_rate"])
        if s["isolation_accuracy"] is None:
            assert np.isnan(c["isolation_accuracy"])
        else:
            assert c["isolation_accuracy"] == pytest.approx(s["isolation_accuracy"])


def test_recomputed_from_the_directory_equals_the_callbacks(sweep, tmp_path):
    d, r, base = sweep
    before = {n: (d / n).read_text() for n in ("leaderboard.csv", "leaderboard_cases.csv", "leaderboard.md")}
    again = run([str(d), "--quiet"], base, base / "cache", module="benchmark.reports.leaderboard")
    assert again.returncode == 0, again.stderr
    for n, text in before.items():
        assert (d / n).read_text() == text, n
    assert before["leaderboard.md"].strip() in r.stdout  # the callback printed it


def test_missing_summary_or_job_dir_is_status_error(sweep, tmp_path, capsys):
    d, _, base = sweep
    copy = tmp_path / "ci"
    shutil.copytree(d, copy)
    jobs = pd.read_csv(copy / "leaderboard_jobs.csv")
    no_summary, no_dir = jobs["job"][0], jobs["job"][3]
    (copy / no_summary / "summary.json").unlink()
    shutil.rmtree(copy / no_dir)
    (copy / "stale_job_of_an_older_grid").mkdir()
    (copy / "stale_job_of_an_older_grid" / "summary.json").write_text("{}")
    board = LB.build(copy)
    status = board.jobs.set_index("job")["status"]
    assert len(board.jobs) == 4  # every job of the sweep is listed, the stale dir is not
    assert status[no_summary] == "error" and status[no_dir] == "error"
    detail = board.jobs.set_index("job")["detail"]
    assert "summary.json" in detail[no_summary] and "not run" in detail[no_dir]
    assert board.ignored_dirs == ["stale_job_of_an_older_grid"]
    cases = board.cases.set_index("job")
    assert cases.loc[no_summary, "status"] == "error"
    md = LB.to_markdown(board)
    assert no_summary in md and no_dir in md
    assert LB_CLI.main([str(copy), "--quiet"]) == 1
    assert "error: 2 of 4 jobs failed" in capsys.readouterr().err


def test_non_ok_trial_status_is_the_jobs_status(sweep, tmp_path):
    d, _, _ = sweep
    copy = tmp_path / "ci"
    shutil.copytree(d, copy)
    job = sorted(p.parent for p in copy.glob("*method=ekf/trials.csv"))[0]
    rows = pd.read_csv(job / "trials.csv")
    rows.loc[0, "status"] = "diverged"
    rows.to_csv(job / "trials.csv", index=False)
    board = LB.build(copy)
    j = board.jobs.set_index("job").loc[job.name]
    assert j["status"] == "diverged" and "1/4 trials diverged" in j["detail"]
    assert board.methods.set_index("method").loc["ekf", "status"] == "diverged"
    assert board.failed_jobs() == [] or all(n != job.name for n, _ in board.failed_jobs())


RAISING = """
from methods.ekf import EKFDetector


class RaisingEKF(EKFDetector):
    def fit(self, *args, **kwargs):
        raise RuntimeError("injected failure")
"""


def test_a_job_that_raises_is_listed_and_the_sweep_exits_1(tmp_path):
    # a detector that passes validation and raises in fit (importable from the run's cwd)
    (tmp_path / "raising_detector.py").write_text(RAISING)
    d = tmp_path / "fail"
    r = run(["sweep=ci", "method=ekf,ekf_paper", "fault=internal", "trials=1",
             "method._target_=raising_detector.RaisingEKF", f"hydra.sweep.dir={d}"],
            tmp_path, tmp_path / "cache")
    assert r.returncode == 1, r.stderr[-3000:]
    jobs = pd.read_csv(d / "leaderboard_jobs.csv")
    assert len(jobs) == 2 and (jobs["status"] == "error").all()  # the sweep went on after the first
    assert jobs["detail"].str.contains("RuntimeError: injected failure").all()
    for name in jobs["job"]:
        assert (d / name / "job_error.txt").read_text().startswith("RuntimeError: injected failure")
    assert "### Methods" in r.stdout
    assert "error: 2 of 2 jobs failed" in r.stderr


def _fake_job(root: Path, name: str, method: str, kind: str, coef: float, detected, sizes, delays):
    d = root / name
    (d / ".hydra").mkdir(parents=True)
    (d / ".hydra" / "overrides.yaml").write_text(f"- method={method}\n- fault={kind}\n- fault.coefficient={coef}\n")
    n = len(detected)
    base = dict(method=method, plant="paper_stable", variability="paper", decision="ma",
                conditions="default", role=2, seed=0, onset_s=18.0, duration_s=40.0, status="ok",
                isolated_kind=kind, change_p1_pa=1.0, change_p2_pa=1.0, end_stop_s=np.nan)
    faulty = [dict(base, fault_kind=kind, level="custom", coefficient_m3pspa=coef,
                   mean_leak_lpm=coef * 1e12, index=i, detected=detected[i],
                   detection_delay_s=delays[i] if detected[i] else np.nan,
                   first_alarm_s=18 + delays[i] if detected[i] else np.nan,
                   false_alarm=None, early_alarm=False, fault_size_indicator=sizes[i],
                   score=10 + sizes[i], time_to_isolate_s=np.nan, estimated_leak_lpm=np.nan)
              for i in range(n)]
    healthy = [dict(base, fault_kind="none", level="none", coefficient_m3pspa=np.nan,
                    mean_leak_lpm=np.nan, role=5, index=i, detected=None, detection_delay_s=np.nan,
                    first_alarm_s=np.nan, isolated_kind="", false_alarm=False, early_alarm=None,
                    fault_size_indicator=0.0, score=-float(i), time_to_isolate_s=np.nan,
                    estimated_leak_lpm=np.nan, onset_s=np.nan) for i in range(n)]
    from benchmark.rows import COLUMNS
    pd.DataFrame(faulty + healthy, columns=list(COLUMNS)).to_csv(d / "trials.csv", index=False)
    (d / "summary.json").write_text(json.dumps({"us_per_sample_per_trial": 1.0, "fit_s": 0.0}))


def test_level_monotonicity_and_minimum_detectable_leak(tmp_path):
    # a synthetic sweep directory (no multirun.yaml: the job directories are the jobs)
    rng = np.random.default_rng(0)
    coefs = [1e-13, 1e-12, 2e-12, 5e-12, 1e-11]
    all_c, all_s = [], []
    for k, c in enumerate(coefs):
        n = 20
        detected = [k >= 2 or i < 5 for i in range(n)]         # levels 2.. detected in 100%
        delays = [6.0 if k == 2 else 1.0 for _ in range(n)]      # level 2 too slow (> 5 s)
        sizes = list(c * 1e12 + rng.normal(0, 0.05, n))
        all_c += [c] * n
        all_s += sizes
        _fake_job(tmp_path, f"job{k}", "m", "internal", c, detected, sizes, delays)
    board = LB.build(tmp_path)
    m = board.methods.set_index("method").loc["m"]
    assert m["n_levels_internal"] == 5
    assert m["level_rho_internal"] == pytest.approx(stats.spearmanr(all_c, all_s).statistic)
    assert m["mdl_coefficient_m3pspa_internal"] == pytest.approx(5e-12)
    assert m["mdl_lpm_internal"] == pytest.approx(5.0)
    assert m["auroc"] == pytest.approx(1.0)
    assert np.isnan(m["level_rho_external_1"])
    assert len(board.jobs) == 5 and (board.jobs["status"] == "ok").all()


def test_regenerate_writes_stamped_tables_from_sweep_dirs(sweep, tmp_path):
    d, _, base = sweep
    rc = regenerate.leaderboard(["ci"], [], base, tmp_path, "python -m benchmark.reports.regenerate leaderboard",
                                run=False)
    assert rc == 0
    md = (tmp_path / "LEADERBOARD.md").read_text()
    assert "Regenerate with `python -m benchmark.reports.regenerate leaderboard`" in md and "Benchmark version" in md and "; commit " in md
    assert "## ci" in md and "### Methods" in md
    table = pd.read_csv(tmp_path / "LEADERBOARD.csv")
    assert list(table["sweep"].unique()) == ["ci"]
    assert sorted(table["method"]) == sorted(pd.read_csv(d / "leaderboard.csv")["method"])


def test_the_leaderboard_opens_with_the_ranking_and_the_verified_rates(sweep, tmp_path):
    """Its head is ranking.md's generated view; the sweeps below say which method x rule cells
    calibration.md found above the target."""
    d, _, base = sweep
    (tmp_path / "ranking.md").write_text("# Ranking\n\nthe MLP leads\n<!-- generated -->\n| rank | method |\n")
    pd.DataFrame({"method": ["ekf", "arx"], "decision": ["ma", "cusum"],
                  "variability": ["paper", "rig"], "fa_per_h": [0.5, 7.9],
                  "failed": [False, True]}).to_csv(tmp_path / "calibration.csv", index=False)
    regenerate.leaderboard(["ci"], [], base, tmp_path, "cmd", run=False)
    md = (tmp_path / "LEADERBOARD.md").read_text()
    assert md.index("| rank | method |") < md.index("## ci")
    assert "the MLP leads" not in md  # the view, not ranking.md's own commentary
    assert "1 of 2 cells hold" in md and "arx/cusum under rig (7.9/h)" in md
