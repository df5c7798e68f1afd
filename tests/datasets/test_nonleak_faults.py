"""Faults that are not leaks: bias_p1, bias_p2, bias_x, supply_drop (datasets.faults.NonLeakFault),
and simultaneous leaks sharing one onset draw."""
from __future__ import annotations

import numpy as np
import pytest

from datasets.conditions import Conditions, Control
from datasets.errors import ConfigError
from datasets.faults import ALL_KINDS, CODES, Leak, NonLeakFault
from datasets.plant import load_plant
from datasets.scenario import Scenario
from datasets.simulator import activation, simulate, trial_faults

PLANT = load_plant("paper_stable")


def _sim(*faults, **kw):
    sc = Scenario(PLANT, duration_s=4.0, nonleak_faults=faults, **kw)
    return simulate(sc, 0, 2, [0, 1], truth=True)


@pytest.fixture(scope="module")
def plain():
    return simulate(Scenario(PLANT, duration_s=4.0), 0, 2, [0, 1], truth=True)


def test_kinds_take_the_codes_after_the_leaks_in_design_order():
    assert ALL_KINDS == ("none", "external_1", "external_2", "internal",
                         "bias_p1", "bias_p2", "bias_x", "supply_drop")
    assert [CODES[k] for k in ALL_KINDS] == list(range(8))
    with pytest.raises(ConfigError):
        Leak("bias_p1", 1e-12)
    with pytest.raises(ConfigError):
        NonLeakFault("external_1", 1.0)


@pytest.mark.parametrize("kind,code", [("bias_p1", 4), ("bias_p2", 5)])
def test_a_pressure_bias_offsets_one_transducer_from_onset_and_leaves_the_truth(kind, code, plain):
    b = _sim(NonLeakFault(kind, 3.0e5, onset_s=2.0))
    on = b.t_s >= 2.0
    biased, other = (b.p1_pa, b.p2_pa) if kind == "bias_p1" else (b.p2_pa, b.p1_pa)
    pb, po = (plain.p1_pa, plain.p2_pa) if kind == "bias_p1" else (plain.p2_pa, plain.p1_pa)
    assert np.allclose(biased[:, on] - pb[:, on], 3.0e5, atol=0.5)  # float32 readings
    assert np.array_equal(biased[:, ~on], pb[:, ~on]) and np.array_equal(other, po)
    assert np.array_equal(b.x_m, plain.x_m)
    for k in plain.truth:  # the chamber is fine
        assert np.array_equal(b.truth[k], plain.truth[k]), k
    assert (b.label[:, on] == code).all() and (b.label[:, ~on] == 0).all()
    assert (b.trials["fault_kind"] == kind).all() and (b.trials["onset_s"] == 2.0).all()
    assert (b.trials["fault_size"] == 3.0e5).all() and (b.trials["fault_size_unit"] == "Pa").all()


def test_bias_x_offsets_the_measured_position_only(plain):
    b = _sim(NonLeakFault("bias_x", 5.0e-4, onset_s=2.0))
    on = b.t_s >= 2.0
    assert np.allclose(b.x_m[:, on] - plain.x_m[:, on], 5.0e-4, atol=1e-7)
    assert np.array_equal(b.x_m[:, ~on], plain.x_m[:, ~on])
    assert np.array_equal(b.p1_pa, plain.p1_pa) and np.array_equal(b.p2_pa, plain.p2_pa)
    assert np.array_equal(b.truth["x_true_m"], plain.truth["x_true_m"])  # the ram is where it was
    assert (b.label[:, on] == 6).all() and (b.label[:, ~on] == 0).all()
    assert (b.trials["fault_size_unit"] == "m").all()


def test_bias_x_under_a_position_loop_moves_the_ram_by_minus_the_offset():
    """The loop acts on the biased reading: it drives the measured position to the reference,
    so the true position settles offset_m below where it would be."""
    loop = Conditions(control=Control("position"))
    sc = dict(duration_s=6.0, conditions=loop)
    plain = simulate(Scenario(PLANT, **sc), 0, 2, [0], truth=True)
    b = simulate(Scenario(PLANT, nonleak_faults=(NonLeakFault("bias_x", 2.0e-3, onset_s=2.0),), **sc),
                 0, 2, [0], truth=True)
    before, late = b.t_s < 2.0, b.t_s > 4.0
    dx = b.truth["x_true_m"][0] - plain.truth["x_true_m"][0]
    assert np.array_equal(dx[before], np.zeros(before.sum()))
    assert dx[late].mean() == pytest.approx(-2.0e-3, rel=0.1)


def test_supply_drop_lowers_ps_from_onset_and_is_identical_before(plain):
    b = _sim(NonLeakFault("supply_drop", 0.2, onset_s=2.0))
    before = b.t_s <= 2.0
    for k in b.truth:
        assert np.array_equal(b.truth[k][:, before], plain.truth[k][:, before]), k
    psum = b.truth["p1_true_pa"][0] + b.truth["p2_true_pa"][0]
    assert psum[b.t_s > 3.0].mean() == pytest.approx(0.8 * b.trials["ps_pa"].iloc[0], rel=0.02)
    assert (b.label[0, b.t_s >= 2.0] == 7).all() and (b.label[0, b.t_s < 2.0] == 0).all()
    assert b.trials["fault_size_unit"].iloc[0] == "1"


def test_a_ramp_grows_the_fault_over_ramp_s(plain):
    b = _sim(NonLeakFault("bias_p2", 2.0e5, onset_s=1.0, profile="ramp", ramp_s=2.0))
    d = (b.p2_pa - plain.p2_pa)[0]
    at = lambda t: int(round(t * 1000))  # noqa: E731
    assert d[at(0.5)] == 0.0
    assert d[at(2.0)] == pytest.approx(1.0e5, abs=1.0)
    assert d[at(3.5)] == pytest.approx(2.0e5, abs=1.0)
    assert (b.label[0, at(1.0):] == 5).all()  # labelled from onset, as a ramped leak is
    a = activation(NonLeakFault("bias_p2", 1.0, onset_s=1.0, profile="ramp", ramp_s=2.0),
                   np.array([0.0, 1.0, 2.0, 3.0, 4.0]))
    np.testing.assert_allclose(a, [0.0, 0.0, 0.5, 1.0, 1.0])


def test_an_onset_range_is_drawn_per_trial_and_matches_a_leaks_draw():
    rng = (1.0, 3.0)
    bias = Scenario(PLANT, duration_s=4.0, nonleak_faults=(NonLeakFault("bias_p1", 2e5, onset_s=rng),))
    leak = Scenario(PLANT, duration_s=4.0, leaks=(Leak("external_1", 1e-12, onset_s=rng),))
    b = simulate(bias, 0, 2, [0, 1, 2])
    onsets = b.trials["onset_s"].to_numpy()
    assert len(set(onsets)) == 3 and ((onsets >= 1.0) & (onsets <= 3.0)).all()
    for j, i in enumerate([0, 1, 2]):
        (lk,), () = trial_faults(leak, 0, 2, i)
        assert onsets[j] == lk.onset_s  # trial i: the same onset whichever fault it has
        first = int(np.argmax(b.label[j] > 0))
        assert b.t_s[first] >= onsets[j] > b.t_s[first] - b.dt_s
    assert np.array_equal(simulate(bias, 0, 2, [2]).trials["onset_s"], onsets[2:])  # chunk-free


def test_leaks_of_one_onset_range_share_its_draw():
    both = (Leak("external_1", 1.589e-12, onset_s=(1.0, 3.0)), Leak("internal", 8.854e-12, onset_s=(1.0, 3.0)))
    sc = Scenario(PLANT, duration_s=4.0, leaks=both)
    b = simulate(sc, 0, 2, [0, 1], truth=True)
    for j, i in enumerate([0, 1]):
        lks, _ = trial_faults(sc, 0, 2, i)
        assert lks[0].onset_s == lks[1].onset_s == b.trials["onset_s"].iloc[j]
        on = b.t_s >= lks[0].onset_s
        assert (b.label[j, on] == 1).all() and (b.label[j, ~on] == 0).all()  # the first listed
        assert (b.truth["q_el1_m3ps"][j, on] > 0).all() and (b.truth["q_i_m3ps"][j, on] != 0).all()
        assert not b.truth["q_i_m3ps"][j, ~on].any()
    assert (b.trials["n_leaks"] == 2).all()


def test_bad_non_leak_faults_and_mixtures_are_config_errors():
    for kw, key in ((dict(kind="bias_p1", size=-1.0), "fault.offset_pa"),
                    (dict(kind="bias_x", size=float("nan")), "fault.offset_m"),
                    (dict(kind="supply_drop", size=1.0), "fault.drop_rel"),
                    (dict(kind="bias_p2", size=1.0, onset_s=(3.0, 1.0)), "fault.onset_s"),
                    (dict(kind="bias_p2", size=1.0, profile="ramp", ramp_s=0.0), "fault.ramp_s"),
                    (dict(kind="bias_p2", size=1.0, profile="saw"), "fault.profile")):
        with pytest.raises(ConfigError) as e:
            NonLeakFault(**kw)
        assert e.value.key == key
    bias = NonLeakFault("bias_p1", 1.0)
    with pytest.raises(ConfigError, match="leaks or one non-leak fault"):
        Scenario(PLANT, leaks=(Leak("internal", 1e-12),), nonleak_faults=(bias,))
    with pytest.raises(ConfigError, match="leaks or one non-leak fault"):
        Scenario(PLANT, nonleak_faults=(bias, NonLeakFault("bias_x", 1e-4)))
    with pytest.raises(ConfigError, match="duration"):
        Scenario(PLANT, duration_s=4.0, nonleak_faults=(NonLeakFault("bias_x", 1e-4, onset_s=(1.0, 5.0)),))


def test_the_cache_key_of_a_scenario_without_one_is_unchanged():
    base = Scenario(PLANT)
    assert "nonleak_faults" not in base.canonical_json()
    sc = Scenario(PLANT, nonleak_faults=(NonLeakFault("bias_p1", 2e5),))
    assert "bias_p1" in sc.canonical_json() and sc.key(0) != base.key(0)
    assert Scenario(PLANT, nonleak_faults=(NonLeakFault("bias_p2", 2e5),)).key(0) != sc.key(0)


def test_fault_configs_compose_into_faults():
    from benchmark.compose import compose_job

    job, _ = compose_job(["fault=bias_p1"])
    assert job.scenario.nonleak_faults == (NonLeakFault("bias_p1", 2.0e5, onset_s=18.0),)
    assert job.healthy.nonleak_faults == () and job.healthy.leaks == ()  # healthy trials are
    assert job.calibration.nonleak_faults == ()                          # and calibration too
    assert job.level == "custom"
    job, _ = compose_job(["fault=bias_x", "fault.offset_m=1e-3", "fault.onset_s=[12,20]",
                          "fault.profile=ramp", "fault.ramp_s=4"])
    assert job.scenario.nonleak_faults == (NonLeakFault("bias_x", 1e-3, onset_s=(12.0, 20.0),
                                                        profile="ramp", ramp_s=4.0),)
    job, _ = compose_job(["fault=supply_drop"])
    assert job.scenario.nonleak_faults[0].size == 0.1
    job, _ = compose_job(["fault=external_1_internal"])
    ext, internal = job.scenario.leaks
    assert (ext.kind, internal.kind) == ("external_1", "internal")
    assert internal.coefficient_m3pspa == 8.854e-12 and internal.onset_s == ext.onset_s
    assert internal.orifice_dp_pa == PLANT.ps_pa / 4.0 and job.fault["kind"] == "external_1"
    with pytest.raises(ConfigError, match="fault.offset_m"):
        compose_job(["fault=bias_p1", "+fault.offset_m=1e-3"])
    with pytest.raises(ConfigError, match="fault.with_internal"):
        compose_job(["fault=internal", "+fault.with_internal=1e-12"])
