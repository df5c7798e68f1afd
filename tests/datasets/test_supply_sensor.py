"""The added supply-pressure transducer (`sensors=supply_pressure`): an optional measured
channel `ps_pa`, absent by default, that leaves every other channel bit-identical."""
from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from datasets.batch import TrialBatch
from datasets.cache import TrialCache
from datasets.errors import ConfigError
from datasets.export import to_frame
from datasets.faults import NonLeakFault
from datasets.plant import load_plant
from datasets.recordings import load_recording, load_recordings
from datasets.scenario import Scenario
from datasets.simulator import simulate

PLANT = load_plant("paper_stable")
DROP = NonLeakFault("supply_drop", 0.1, onset_s=2.0)


def _scenario(sensor, **kw):
    return Scenario(PLANT, duration_s=4.0, supply_pressure_sensor=sensor, **kw)


@pytest.fixture(scope="module")
def pair():
    """Two trials with a supply drop at 2 s, without and with the supply sensor."""
    return (simulate(_scenario(False, nonleak_faults=(DROP,)), 0, 2, [0, 1], truth=True),
            simulate(_scenario(True, nonleak_faults=(DROP,)), 0, 2, [0, 1], truth=True))


def test_the_channel_is_absent_by_default_and_the_cache_key_unchanged():
    plain = Scenario(PLANT, duration_s=4.0)
    assert plain.supply_pressure_sensor is False
    assert "supply_pressure_sensor" not in plain.to_dict()
    assert simulate(plain, 0, 2, [0]).ps_pa is None
    assert _scenario(True).key(0) != plain.key(0)


def test_the_sensor_leaves_every_other_channel_bit_identical(pair):
    without, with_ps = pair
    assert without.ps_pa is None and with_ps.ps_pa.shape == with_ps.p1_pa.shape
    for name in ("u_v", "x_m", "p1_pa", "p2_pa", "label"):
        assert np.array_equal(getattr(without, name), getattr(with_ps, name)), name
    for name in without.truth:
        assert np.array_equal(without.truth[name], with_ps.truth[name]), name


def test_it_reads_the_drawn_supply_and_its_drop_with_the_transducer_noise(pair):
    _, b = pair
    sigma = Scenario(PLANT).noise.pressure_sigma_pa
    before, after = b.t_s < 2.0, b.t_s >= 2.0
    for j in range(b.n_trials):
        ps = b.trials["ps_pa"][j]  # the trial's drawn supply pressure
        err = b.ps_pa[j, before] - ps
        assert abs(err.mean()) < 4 * sigma / np.sqrt(before.sum())
        assert err.std() == pytest.approx(sigma, rel=0.05)
        assert b.ps_pa[j, after].mean() == pytest.approx(0.9 * ps, abs=4 * sigma / np.sqrt(after.sum()))
    # the two trials' noises are independent draws, not one sequence
    assert not np.allclose(b.ps_pa[0] - b.trials["ps_pa"][0], b.ps_pa[1] - b.trials["ps_pa"][1])


def test_select_concat_and_the_cache_carry_it(pair, tmp_path):
    _, b = pair
    b = TrialBatch(b.t_s, b.u_v, b.x_m, b.p1_pa, b.p2_pa, b.label, b.trials, ps_pa=b.ps_pa)
    assert np.array_equal(b.select([1]).ps_pa, b.ps_pa[[1]])
    assert np.array_equal(b.measurements().select([1, 0]).ps_pa, b.ps_pa[[1, 0]])
    assert np.array_equal(TrialBatch.concat([b, b]).ps_pa, np.concatenate([b.ps_pa, b.ps_pa]))
    lacking = dataclasses.replace(b, ps_pa=None)
    with pytest.raises(ValueError, match="ps_pa"):
        TrialBatch.concat([b, lacking])
    cache = TrialCache(tmp_path)
    sc = _scenario(True, nonleak_faults=(DROP,))
    first = simulate(sc, 0, 2, [0, 1], cache=cache)
    again = simulate(sc, 0, 2, [0, 1], cache=cache)
    assert cache.hits == 1 and np.array_equal(first.ps_pa, again.ps_pa)
    assert np.array_equal(again.ps_pa, b.ps_pa)


def test_export_writes_it_after_p2_and_a_recording_reads_it_back(pair, tmp_path):
    _, b = pair
    df = to_frame(b)
    assert list(df.columns[4:7]) == ["p1_pa", "p2_pa", "ps_pa"]
    path = tmp_path / "rec.csv"
    df.to_csv(path, index=False)
    rec = load_recording(path, PLANT)
    assert np.array_equal(rec.ps_pa, b.ps_pa) and np.array_equal(rec.p1_pa, b.p1_pa)
    assert rec.measurements().ps_pa is rec.ps_pa
    assert to_frame(pair[0]).columns.tolist().count("ps_pa") == 0


def _recording(pair, tmp_path, change, name="bad.csv"):
    df = to_frame(pair[1])
    change(df)
    path = tmp_path / name
    df.to_csv(path, index=False)
    return path


def test_a_recording_with_a_bad_supply_column_is_refused_naming_it(pair, tmp_path):
    def nan_row(df):
        df.loc[5, "ps_pa"] = np.nan

    def in_mpa(df):
        df["ps_pa"] = df["ps_pa"] / 1e6

    for change, why in ((nan_row, "not finite"), (in_mpa, "MPa")):
        with pytest.raises(ConfigError, match=why) as e:
            load_recording(_recording(pair, tmp_path, change), PLANT)
        assert e.value.key == "data" and "ps_pa" in str(e.value)


def test_recordings_evaluated_together_must_share_their_sensors(pair, tmp_path):
    with_ps = _recording(pair, tmp_path, lambda df: None, "with.csv")
    without = _recording(pair, tmp_path, lambda df: df.pop("ps_pa"), "without.csv")
    with pytest.raises(ConfigError, match="ps_pa") as e:
        load_recordings([str(with_ps), str(without)], PLANT)
    assert "without.csv" in str(e.value)
    both = load_recordings([str(with_ps), str(with_ps)], PLANT)
    assert both.ps_pa.shape == (4, pair[1].n_samples)


@pytest.mark.parametrize("value,why", [("maybe", "true or false"), (1, "true or false")])
def test_the_sensors_group_is_checked(value, why):
    from benchmark.compose import compose_job

    with pytest.raises(ConfigError, match=why) as e:
        compose_job([f"sensors.supply_pressure={value}"])
    assert e.value.key == "sensors.supply_pressure"


def test_the_supply_pressure_option_reaches_the_scenario():
    from benchmark.compose import compose_job

    job, _ = compose_job(["sensors=supply_pressure", "fault=supply_drop"])
    assert job.scenario.supply_pressure_sensor and job.healthy.supply_pressure_sensor
    assert job.calibration.supply_pressure_sensor
    job, _ = compose_job([])
    assert not job.scenario.supply_pressure_sensor
