"""Trade-off curves (benchmark/reports/tradeoff.py) on tiny settings: two methods, short and
few trials, one leak kind, the three targets, the default rule."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from benchmark.reports import tradeoff as T

TINY = ["calibration_trials=16", "scenario.duration_s=26.0"]  # the onset range ends at 21.7 s, 4 s after-window


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("tradeoff")
    mp = pytest.MonkeyPatch()
    mp.setenv("LEAKBENCH_CACHE", str(d / "cache"))
    try:
        assert T.main(["--methods", "arx", "linear_kf", "--rules", "ma", "--trials", "3", "--hours", "0.05",
                       "--kinds", "internal", "--out", str(d), *[f"{o}" for o in TINY]]) == 0
    finally:
        mp.undo()
    return d


def test_csv_has_every_pair_target_and_size_with_its_verification(out):
    t = pd.read_csv(out / "tradeoff.csv")
    pairs = set(zip(t["method"], t["rule"]))
    assert pairs == {("arx", "ma"), ("linear_kf", "ma")}
    assert sorted(t["target_fa_per_h"].unique()) == [0.1, 1.0, 10.0]
    assert sorted(t["factor"].unique()) == [0.5, 1.0]
    assert (t["n_trials"] == 3).all() and (t["mean_leak_lpm"] > 0).all()
    verified = t[t["target_fa_per_h"] >= 1]
    assert (verified["verification"] == "verified").all()
    assert (verified["ci_lo"] <= verified["fa_per_h"]).all() and (verified["fa_per_h"] <= verified["ci_hi"]).all()
    low = t[t["target_fa_per_h"] == 0.1]
    assert low["fa_per_h"].isna().all()
    assert set(low["verification"]) <= {"extrapolated (tail fit)", "not verified"}


def test_md_has_a_table_per_size_with_the_target_columns(out):
    md = (out / "tradeoff.md").read_text()
    assert "<!-- generated -->" in md and "Regenerate with `python -m benchmark.reports.tradeoff" in md
    heads = [line for line in md.splitlines() if line.startswith("| method/rule")]
    assert len(heads) == 2  # one kind x two sizes
    for h in heads:
        cols = [c.strip() for c in h.strip("|").split("|")]
        assert cols == ["method/rule", "0.1/h", "FA at 0.1/h", "1/h", "FA at 1/h", "10/h", "FA at 10/h"]
    assert "extrapolated (tail fit)" in md and "L/min" in md
    assert (out / "tradeoff.png").stat().st_size > 10_000


def test_median_delay_never_rises_with_the_target_on_the_same_trials(out):
    t = pd.read_csv(out / "tradeoff.csv").sort_values("target_fa_per_h", kind="stable")
    for _, g in t.groupby(["method", "rule", "kind", "factor"]):
        assert (g["early_alarm_rate"] == 0).all()  # else a lower threshold may lose a detection
        d = g["median_delay_s"].to_numpy(float)
        assert np.isfinite(d).all() and np.all(np.diff(d) <= 0), g
        assert np.all(np.diff(g["p_within_5s"].to_numpy(float)) >= 0)


def test_each_trials_delay_never_rises_with_the_target_unless_it_alarmed_early(out, monkeypatch):
    """Exact, trial by trial, on the trials of the run above (their caches)."""
    from benchmark.reports import operating_points as O
    from datasets.cache import TrialCache

    monkeypatch.setenv("LEAKBENCH_CACHE", str(out / "cache"))
    fits = O.fit_at_targets("linear_kf", "ma", T.TARGETS, "paper", TrialCache(), TINY)
    r = O.score_case(fits, "internal", 0.5 * 8.854e-12, 3, TrialCache())
    d = r.pivot(index="index", columns="target_fa_per_h", values="delay_s")
    early = r.groupby("index")["early_alarm"].any()
    d = d[~early].to_numpy(float)
    assert len(d) and np.isfinite(d).all()
    assert np.all(np.diff(d, axis=1) <= 0)


def test_the_cases_draw_their_onsets_from_the_named_sweeps_range():
    import yaml

    from benchmark.reports import operating_points as O

    curve = yaml.safe_load(open("conf/sweep/curve.yaml"))
    assert list(O.ONSET_RANGE_S) == curve["fault"]["onset_s"]
    assert "fault.onset_s=[14.3,21.7]" in O.case_overrides("internal", 1e-12)
