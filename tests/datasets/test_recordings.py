"""Recordings: the format, every bad-recording error, resampling and the export round trip."""
import numpy as np
import pandas as pd
import pytest

from datasets.errors import ConfigError
from datasets.export import to_frame, write_table
from datasets.plant import load_plant
from datasets.recordings import load_recording, load_recordings

PLANT = load_plant("paper_stable")
FS = 1000.0


def good(n=1000, trial=None):
    t = np.arange(n) / FS
    df = pd.DataFrame({"t_s": t, "u_v": 3 * np.sin(np.pi * t), "x_m": 0.21 + 0.01 * np.sin(t),
                       "p1_pa": 6.9e6 + 2e5 * np.sin(t), "p2_pa": 6.9e6 - 2e5 * np.sin(t)})
    if trial is not None:
        df.insert(0, "trial", trial)
    return df


def write(tmp_path, df, name="rec.csv"):
    p = tmp_path / name
    if p.suffix == ".csv":
        df.to_csv(p, index=False)
    else:
        df.to_parquet(p, index=False)
    return p


def load(p, **kw):
    return load_recording(p, PLANT, FS, kw.pop("min_duration_s", 0.5), **kw)


def error_of(tmp_path, df, **kw):
    p = write(tmp_path, df)
    with pytest.raises(ConfigError) as e:
        load(p, **kw)
    msg = str(e.value)
    assert "\n" not in msg and str(p) in msg
    return msg


def test_good_unlabelled_csv_and_parquet(tmp_path):
    for name in ("a.csv", "a.parquet"):
        b = load(write(tmp_path, good(), name))
        assert b.n_trials == 1 and b.n_samples == 1000
        assert b.u_v.dtype == np.float32
        np.testing.assert_array_equal(b.t_s, np.arange(1000) * (1.0 / FS))  # as the simulator
        assert not b.trials["labelled"][0] and b.trials["fault_kind"][0] == ""
        assert (b.label == 0).all()
        m = b.measurements()
        assert m.dt_s == pytest.approx(1e-3)


def test_several_trials_and_time_offset(tmp_path):
    a, c = good(trial="run_a"), good(trial="run_b")
    c["t_s"] += 100.0  # a recording need not start at zero
    b = load(write(tmp_path, pd.concat([a, c])))
    assert b.n_trials == 2 and list(b.trials["trial"]) == ["run_a", "run_b"]
    assert b.trials["t0_s"][1] == pytest.approx(100.0)
    np.testing.assert_array_equal(b.p1_pa[0], b.p1_pa[1])


def test_labels_from_onset_and_kind(tmp_path):
    df = good()
    df["fault_kind"] = "internal"
    df["onset_s"] = 0.6
    df["coefficient_m3pspa"] = 1e-12
    b = load(write(tmp_path, df))
    assert b.trials["labelled"][0] and b.trials["fault_kind"][0] == "internal"
    assert (b.label[0, b.t_s >= 0.6] == 3).all() and (b.label[0, b.t_s < 0.6] == 0).all()


def test_missing_column(tmp_path):
    msg = error_of(tmp_path, good().drop(columns="p2_pa"))
    assert "column p2_pa" in msg and "missing column" in msg


def test_nan_and_inf(tmp_path):
    df = good()
    df.loc[41, "x_m"] = np.nan
    msg = error_of(tmp_path, df)
    assert "column x_m" in msg and "row 42" in msg and "not finite" in msg
    df = good()
    df.loc[7, "p1_pa"] = np.inf
    assert "row 8" in error_of(tmp_path, df)


def test_time_not_increasing(tmp_path):
    df = good()
    df.loc[100, "t_s"] = df.loc[99, "t_s"]
    msg = error_of(tmp_path, df)
    assert "column t_s" in msg and "row 101" in msg and "not increasing" in msg


def test_bad_values_print_as_plain_numbers(tmp_path):
    df = good()
    df.loc[41, "x_m"] = np.nan
    assert "value nan is not finite" in error_of(tmp_path, df)
    df = good()
    df.loc[100, "t_s"] = df.loc[99, "t_s"]
    msg = error_of(tmp_path, df)
    assert "np." not in msg and f"({df.loc[99, 't_s']:g} then {df.loc[99, 't_s']:g})" in msg


def test_sample_rate_off(tmp_path):
    df = good()
    df["t_s"] = np.arange(1000) / 500.0
    msg = error_of(tmp_path, df)
    assert "sample rate 500 Hz" in msg and "1%" in msg


def test_gap(tmp_path):
    df = good().drop(index=range(300, 303))
    msg = error_of(tmp_path, df)
    assert "gap" in msg and "row 301" in msg


def test_resampled_within_tolerance(tmp_path):
    df = good(2000)
    df["t_s"] = np.arange(2000) / (FS * 1.005)  # 0.5% fast clock: resampled onto 1 kHz
    df["x_m"] = 0.21 + 0.01 * np.sin(df["t_s"])
    b = load(write(tmp_path, df))
    assert b.trials["resampled"][0]
    assert b.n_samples == int(np.floor(df.t_s.iloc[-1] * FS)) + 1
    np.testing.assert_allclose(b.x_m[0], 0.21 + 0.01 * np.sin(b.t_s), atol=1e-6)


@pytest.mark.parametrize("scale,unit", [(1e-6, "MPa"), (1e-5, "bar"), (1 / 6894.757, "psi")])
def test_pressure_units(tmp_path, scale, unit):
    df = good()
    df["p1_pa"] *= scale
    msg = error_of(tmp_path, df)
    assert "column p1_pa" in msg and f"looks like {unit}" in msg


def test_position_in_mm(tmp_path):
    df = good()
    df["x_m"] *= 1000.0
    msg = error_of(tmp_path, df)
    assert "column x_m" in msg and "looks like mm" in msg


def test_pressure_out_of_range(tmp_path):
    df = good()
    df.loc[500, "p2_pa"] = 20e6
    msg = error_of(tmp_path, df)
    assert "column p2_pa" in msg and "row 501" in msg and "outside [pe - margin, ps + margin]" in msg
    df = good()
    df.loc[10, "p1_pa"] = -3e6
    assert "row 11" in error_of(tmp_path, df)


def test_too_short(tmp_path):
    msg = error_of(tmp_path, good(1000), min_duration_s=10.0)
    assert "shorter than the reference window" in msg


def test_bad_label(tmp_path):
    df = good()
    df["fault_kind"] = "leaky"
    assert "column fault_kind" in error_of(tmp_path, df)


def test_export_round_trip(tmp_path):
    from benchmark.compose import compose_job
    from datasets.simulator import simulate

    job, _ = compose_job(["fault=external_2", "scenario.duration_s=12", "fault.onset_s=10.5",
                          "metrics.settle_s=1"])
    sim = simulate(job.scenario, 0, 2, range(2), truth=True)
    for name in ("e.parquet", "e.csv"):
        p = tmp_path / name
        write_table(to_frame(sim), p)
        b = load_recordings(str(p), job.plant, FS, 10.0)
        for c in ("t_s", "u_v", "x_m", "p1_pa", "p2_pa", "label"):
            np.testing.assert_array_equal(getattr(b, c), getattr(sim, c))
        for c in ("fault_kind", "onset_s", "coefficient_m3pspa", "index", "seed"):
            assert list(b.trials[c]) == list(sim.trials[c])
        np.testing.assert_allclose(b.trials["mean_leak_lpm"], sim.trials["mean_leak_lpm"], rtol=1e-12)


def test_keep_mode_stores_bad_samples_as_nan_and_counts_them(tmp_path):
    """bad_samples='keep' (recordings to monitor): a NaN line, an impossible pressure and a
    row whose time is not finite are kept as NaN samples in their grid slots; the refusing
    default still refuses them."""
    df = good()
    df.loc[100, ["t_s", "u_v", "x_m", "p1_pa", "p2_pa"]] = np.nan  # a whole line of NaN
    df.loc[200, "p1_pa"] = 1e12
    df.loc[300, "t_s"] = np.nan
    df.loc[400, "u_v"] = np.inf
    p = write(tmp_path, df)
    b = load_recording(p, PLANT, FS, 0.5, bad_samples="keep")
    assert b.n_samples == 1000 and not b.trials["resampled"][0]
    nan = np.isnan(b.p1_pa[0])
    np.testing.assert_array_equal(np.flatnonzero(nan), [100, 200, 300, 400])
    assert np.isnan(b.u_v[0, nan]).all() and np.isnan(b.x_m[0, nan]).all()
    assert b.trials["n_bad_samples"][0] == 4
    np.testing.assert_array_equal(b.p2_pa[0, ~nan], df["p2_pa"].to_numpy(np.float32)[~nan])
    with pytest.raises(ConfigError, match="row 101"):
        load(p)


def test_keep_mode_refuses_a_trial_without_a_good_sample_and_still_checks_units(tmp_path):
    df = good()
    df["p1_pa"] = np.nan
    with pytest.raises(ConfigError, match="no good sample"):
        load(write(tmp_path, df), bad_samples="keep")
    df = good()
    df["p1_pa"] *= 1e-5
    df.loc[5, "p1_pa"] = np.nan
    with pytest.raises(ConfigError, match="looks like bar"):
        load(write(tmp_path, df), bad_samples="keep")
