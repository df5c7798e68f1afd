"""Operating-condition axes: load, control, drift (non-leak faults: test_nonleak_faults.py).

Each default must leave today's trials bit-identical (hashes captured before the axes existed);
each axis is checked against the physics it claims.
"""
from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from datasets import kernel as K
from datasets.conditions import (Conditions, Control, Drift, Load, conditions_from_config,
                                 hydraulic_stiffness_npm, realise, reference_m, velocity_gain_mps_per_v)
from datasets.errors import ConfigError
from datasets.faults import Leak
from datasets.plant import load_plant
from datasets.scenario import Noise, Scenario, Variability
from datasets.simulator import (condition_stream, pack_leaks, pack_params, simulate, trial_streams)

PLANT = load_plant("paper_stable")
EXACT = dict(noise=Noise(0.0, 0.0), variability=Variability(0.0, 0.0, 0.0, 0.0))
EXT1_HIGH = 3.334e-12

# Captured from `datasets.simulator.simulate` before the condition axes were added (seed 3,
# role 2, trials 0 and 5): sha256 of u, x, p1, p2, label, every truth array and the trials
# table; and the scenarios' cache keys; at the sub-step they were captured at (the `Scenario`
# default then).
CAPTURED_SUBSTEP_S = 1.0e-4
REFERENCE = {
    "healthy": ("819de0a10b0b3f2b91f5aa67c1d5bc670ba779029013fbb5acc31f1284f18e72",
                "373d4108b934f85313032820603862c6deeb3005568190afc84556107c03ddd1"),
    "ext1": ("bb26cbc94df82408eb69b1cb9f3665904643aac8af536d17799548da8cabbd36",
             "dbe9b07e332b00fb8b2f97f3634278903d9ea3da9f00c49316a5c52a3f3bbf2f"),
}


def _reference_scenarios(**kw):
    kw = {"substep_s": CAPTURED_SUBSTEP_S, **kw}
    return {"healthy": Scenario(PLANT, duration_s=4.0, **kw),
            "ext1": Scenario(PLANT, duration_s=4.0, leaks=(Leak("external_1", EXT1_HIGH, onset_s=2.0),), **kw)}


def _hash(b) -> str:
    m = hashlib.sha256()
    for a in (b.u_v, b.x_m, b.p1_pa, b.p2_pa, b.label):
        m.update(np.ascontiguousarray(a).tobytes())
    for k in sorted(b.truth):
        m.update(np.ascontiguousarray(b.truth[k]).tobytes())
    m.update(b.trials.to_csv(index=False).encode())
    return m.hexdigest()


# --- defaults: bit-identical ------------------------------------------------------------------

@pytest.mark.parametrize("explicit", [False, True])
def test_defaults_are_bit_identical_to_before_the_axes(explicit):
    kw = {"conditions": Conditions(Load("none"), Control("open"), Drift("none"))} if explicit else {}
    for name, sc in _reference_scenarios(**kw).items():
        b = simulate(sc, 3, 2, [0, 5], truth=True)
        assert _hash(b) == REFERENCE[name][0], name
        assert sc.key(3, 2, [0, 5]) == REFERENCE[name][1], name
        assert "conditions" not in sc.canonical_json()


def test_fourth_stream_leaves_the_first_three_unchanged():
    ss3 = np.random.SeedSequence([7, 2, 11]).spawn(3)
    ss4 = np.random.SeedSequence([7, 2, 11]).spawn(4)
    for a, b in zip(ss3, ss4[:3]):
        assert a.spawn_key == b.spawn_key
        assert np.array_equal(a.generate_state(8), b.generate_state(8))
    draws3 = [g.standard_normal(5) for g in trial_streams(7, 2, 11)]
    fourth = condition_stream(7, 2, 11).standard_normal(5)
    assert all(not np.array_equal(fourth, d) for d in draws3)
    assert np.array_equal(fourth, np.random.default_rng(ss4[3]).standard_normal(5))


def test_an_axis_on_changes_the_cache_key_and_label():
    base = Scenario(PLANT)
    sc = Scenario(PLANT, conditions=Conditions(control=Control("position")))
    assert sc.key(0) != base.key(0)
    assert sc.conditions.label == "control=position"
    both = Conditions(load=Load("mass", mass_kg=5.0), drift=Drift("thermal"))
    assert both.label == "load=mass,drift=thermal"


def test_config_groups_compose_into_conditions():
    from benchmark.compose import compose_job

    job, _ = compose_job([])
    assert job.scenario.conditions.is_default and job.healthy.conditions.is_default
    job, choices = compose_job(["load=spring", "control=position", "drift=thermal"])
    c = job.scenario.conditions
    assert (c.load.kind, c.control.kind, c.drift.kind) == ("spring", "position", "thermal")
    assert c.label == "load=spring,control=position,drift=thermal"
    assert job.healthy.conditions == c
    with pytest.raises(ConfigError, match="load.stiffnes"):
        compose_job(["load=spring", "+load.stiffnes=3.0"])


def test_bad_condition_values_are_config_errors():
    for bad in ({"load": {"kind": "bungee"}}, {"load": {"kind": "mass", "mass_kg": -1.0}},
                {"load": {"kind": "spring", "stiffness_npm": [3.0, 1.0]}},
                {"control": {"kind": "position", "u_limit_v": 0.0}},
                {"control": {"kind": "position", "reference": "chirp"}}):
        with pytest.raises(ConfigError):
            conditions_from_config(bad)


# --- load ------------------------------------------------------------------------------------

def _break_away(cond):
    """(A dp at the last stuck sample, the largest one-sample rise of A dp while stuck, load force
    at break-away) of the first break-away from rest."""
    sc = Scenario(PLANT, duration_s=1.0, conditions=cond, **EXACT)
    b = simulate(sc, 0, 2, [0], truth=True)
    v = b.truth["v_true_mps"][0]
    fa = PLANT.area_m2 * (b.truth["p1_true_pa"][0] - b.truth["p2_true_pa"][0])
    k = int(np.argmax(v != 0.0))  # first sample in motion
    assert k > 1 and v[k] > 0.0
    rise = np.max(np.abs(np.diff(fa[:k])))
    return fa[k - 1], rise, b


def test_spring_load_moves_the_stick_slip_boundary_as_its_force_predicts():
    fst = PLANT.f_stick_n
    fa0, rise0, _ = _break_away(Conditions())
    assert fst - rise0 <= fa0 <= fst
    # A preload F0 pushing towards x_min (F = -F0): break-away needs A dp = f_st + F0.
    f0 = 600.0
    fa1, rise1, _ = _break_away(Conditions(load=Load("spring", stiffness_npm=0.0, preload_n=f0)))
    assert fst + f0 - rise1 <= fa1 <= fst + f0
    # A stretched spring pulling forwards, F = -k (x - x0) = +k * 0.025 m: needs f_st - that.
    k = 2.0e4
    pull = k * 0.025
    fa2, rise2, b = _break_away(Conditions(load=Load("spring", stiffness_npm=k, preload_n=0.0,
                                                     x0_m=0.21 + 0.025)))
    assert fst - pull - rise2 <= fa2 <= fst - pull
    assert b.trials["load_stiffness_npm"].iloc[0] == k


def _ring_frequency_hz(added_kg: float) -> tuple[float, float]:
    """Free oscillation of a nearly frictionless ram, valve closed, started from a 1 bar pressure
    imbalance: (measured frequency, sqrt(k_h / m) / 2 pi) with the added mass applied by
    `conditions.realise` (the simulator's path)."""
    plant = PLANT.replace(f_slip_n=1e-6, f_stick_n=1e-6, viscous_nspm=1.0)
    sc = Scenario(plant, duration_s=0.3, conditions=Conditions(load=Load("mass", mass_kg=added_kg)), **EXACT)
    n = sc.n_samples
    t_s = np.arange(n) * sc.dt_s
    P = pack_params(plant)
    dev = {"ps_pa": plant.ps_pa, "beta_pa": plant.beta_pa}
    ref, ctrl, sched, row = realise(sc.conditions, sc, dev, P, t_s, condition_stream(0, 0, 0))
    assert row["load_mass_kg"] == added_kg and P[K.P_M] == plant.mass_kg + added_kg
    ps = plant.ps_pa
    y0 = np.array([0.0, 0.0, ps / 2 + 1.0e5, ps / 2, 0.21, 0.0])
    rec, flows, state = np.empty((5, n)), np.empty((3, n)), np.empty(1)
    K.simulate_trial_cl(np.zeros(n), ref, ctrl, sched, sc.dt_s, 1.0e-5, P, pack_leaks(()), y0, rec, flows, state)
    v = rec[4]
    s = np.signbit(v[1:]) != np.signbit(v[:-1])
    idx = np.nonzero(s)[0]
    tz = t_s[idx] + sc.dt_s * v[idx] / (v[idx] - v[idx + 1])  # interpolated zero crossings
    f = (len(tz) - 1) / (2.0 * (tz[-1] - tz[0]))
    kh = hydraulic_stiffness_npm(plant, 0.21)
    return f, math.sqrt(kh / (plant.mass_kg + added_kg)) / (2 * math.pi)


def test_added_mass_lowers_the_hydraulic_natural_frequency_as_sqrt_kh_over_m():
    f0, pred0 = _ring_frequency_hz(0.0)
    f1, pred1 = _ring_frequency_hz(40.0)
    assert f0 == pytest.approx(pred0, rel=0.02)
    assert f1 == pytest.approx(pred1, rel=0.02)
    assert f1 / f0 == pytest.approx(math.sqrt(10.0 / 50.0), rel=0.02)


def test_random_force_load_is_drawn_from_the_fourth_stream():
    c = Conditions(load=Load("force", force_rms_n=300.0, bandwidth_hz=2.0))
    sc = Scenario(PLANT, duration_s=4.0, conditions=c)
    t_s = np.arange(sc.n_samples) * sc.dt_s
    dev = {"ps_pa": PLANT.ps_pa, "beta_pa": PLANT.beta_pa}
    a = realise(c, sc, dev, pack_params(PLANT), t_s, condition_stream(0, 2, 4))[2][K.S_FEXT]
    b = realise(c, sc, dev, pack_params(PLANT), t_s, condition_stream(0, 2, 4))[2][K.S_FEXT]
    other = realise(c, sc, dev, pack_params(PLANT), t_s, condition_stream(0, 2, 5))[2][K.S_FEXT]
    assert np.array_equal(a, b) and not np.array_equal(a, other)
    assert np.std(a) == pytest.approx(300.0, rel=1e-9)
    # Same noise and deviations as the trial without the load (common random numbers).
    plain = simulate(Scenario(PLANT, duration_s=4.0), 0, 2, [4])
    loaded = simulate(sc, 0, 2, [4])
    assert plain.trials["beta_pa"].iloc[0] == loaded.trials["beta_pa"].iloc[0]
    assert not np.array_equal(plain.x_m, loaded.x_m)
    # A range draws per trial.
    cr = Conditions(load=Load("mass", mass_kg=[10.0, 20.0]))
    m = simulate(Scenario(PLANT, duration_s=1.0, conditions=cr), 0, 2, [0, 1, 2]).trials["load_mass_kg"]
    assert m.between(10.0, 20.0).all() and m.nunique() == 3


# --- control ---------------------------------------------------------------------------------

def _closed(kp, leak=None, duration=40.0, amplitude=0.05, f=0.1):
    c = Conditions(control=Control("position", kp_vpm=kp, amplitude_m=amplitude, frequency_hz=f))
    sc = Scenario(PLANT, duration_s=duration, conditions=c, leaks=(leak,) if leak else ())
    b = simulate(sc, 0, 2, [0], truth=True)
    r = reference_m(c.control, b.t_s, sc.x0_m, None)
    return b, r


def test_position_loop_tracks_a_slow_sine_within_the_loop_gain_tolerance():
    kp, a, f = 200.0, 0.05, 0.1
    b, r = _closed(kp, amplitude=a, f=f)
    w = 2 * math.pi * f
    wc = kp * velocity_gain_mps_per_v(PLANT)  # first-order loop: bandwidth kp k_v (rad/s)
    predicted = a * w / math.hypot(w, wc)       # steady sine tracking error amplitude
    # Friction lowers the flow gain (the load pressure takes up to f_st/A of the drop): allow 2x,
    # plus a few encoder steps of the quantised feedback.
    tol = 2.0 * predicted + 5 * 3.0e-5
    err = r - b.truth["x_true_m"][0]
    after = b.t_s >= 5.0
    assert np.max(np.abs(err[after])) < tol
    assert np.max(np.abs(err[after])) > 0.3 * predicted  # it is a P loop: some error remains
    # The detectors see the controller's output, saturated at the limit.
    u = b.u_v[0]
    assert np.max(np.abs(u)) <= 10.0
    assert np.allclose(u[after], np.clip(kp * (r[after] - b.x_m[0][after]), -10, 10), atol=1e-5)


def test_closed_loop_hides_the_drift_an_external_leak_causes():
    leak = Leak("external_1", EXT1_HIGH, onset_s=18.0)
    b, r = _closed(200.0, leak=leak, f=0.5)
    err = r - b.truth["x_true_m"][0]
    before = (b.t_s > 5.0) & (b.t_s < 18.0)
    after = b.t_s > 22.0
    assert abs(err[after].mean()) < 2e-3 and np.abs(err[after]).max() < 2.0 * np.abs(err[before]).max() + 2e-3
    assert np.isnan(b.trials["end_stop_s"].iloc[0])
    # Open loop with the same leak the ram drifts onto x_min.
    ol = simulate(Scenario(PLANT, duration_s=40.0, leaks=(leak,)), 0, 2, [0], truth=True)
    x = ol.truth["x_true_m"][0]
    assert x[ol.t_s > 35.0].mean() < x[(ol.t_s > 10) & (ol.t_s < 18)].mean() - 0.1
    assert np.isfinite(ol.trials["end_stop_s"].iloc[0])


def test_reference_kinds():
    t = np.arange(8000) * 1e-3
    c = Control("position", reference="steps", amplitude_m=0.02, period_s=4.0)
    r = reference_m(c, t, 0.2, None)
    assert set(np.round(np.unique(r), 12)) == {0.18, 0.22}
    cr = Control("position", reference="random", amplitude_m=0.02, bandwidth_hz=0.5)
    r1 = reference_m(cr, t, 0.2, np.random.default_rng(1))
    assert np.std(r1 - 0.2) == pytest.approx(0.02)


# --- drift -----------------------------------------------------------------------------------

def test_thermal_drift_follows_the_configured_rate():
    d = Drift("thermal", beta_rel_per_s=-1.25e-3, ps_rel_per_s=-5e-3)
    sc = Scenario(PLANT, duration_s=40.0, conditions=Conditions(drift=d))
    t_s = np.arange(sc.n_samples) * sc.dt_s
    dev = {"ps_pa": 13.7e6, "beta_pa": 700e6}
    _, _, sched, row = realise(sc.conditions, sc, dev, pack_params(PLANT), t_s, None)
    assert np.allclose(sched[K.S_BETA], 700e6 * (1 - 1.25e-3 * t_s), rtol=1e-14)
    assert np.allclose(sched[K.S_PS], 13.7e6 * (1 - 5e-3 * t_s), rtol=1e-14)
    b = simulate(sc, 0, 2, [0, 1], truth=True)
    tr = b.trials
    t_end = b.t_s[-1]
    assert np.allclose(tr["beta_end_pa"], tr["beta_pa"] * (1 - 1.25e-3 * t_end), rtol=1e-12)
    assert np.allclose(tr["ps_end_pa"], tr["ps_pa"] * (1 - 5e-3 * t_end), rtol=1e-12)
    # The plant feels it: a symmetric valve holds p1 + p2 ~ ps (+ pe), which now falls by 20 %.
    psum = b.truth["p1_true_pa"][0] + b.truth["p2_true_pa"][0]
    late = b.t_s > 36.0
    assert psum[late].mean() == pytest.approx((tr["ps_pa"].iloc[0] * (1 - 5e-3 * b.t_s[late])).mean(), rel=0.02)


def test_evaluate_labels_conditions_and_nonleak_faults(tmp_path):
    from benchmark.compose import compose_job
    from benchmark.tasks.evaluate import evaluate
    from datasets.cache import TrialCache

    common = ["method=arx", "trials=2", "calibration_trials=4", f"cache_dir={tmp_path}", "progress=false"]
    job, ch = compose_job(["fault=bias_x"] + common)
    ev = evaluate(job, ch, TrialCache(str(tmp_path)))
    r = ev.rows
    assert list(r["fault_kind"]) == ["bias_x"] * 2 + ["none"] * 2
    assert (r["conditions"] == "default").all()
    assert list(r["fault_size_unit"]) == ["m", "m", "", ""]
    assert list(r["fault_size"][:2]) == [5.0e-4] * 2 and r["fault_size"][2:].isna().all()
    assert list(r.columns[7:11]) == ["coefficient_m3pspa", "mean_leak_lpm", "fault_size", "fault_size_unit"]
    assert ev.summary["fault_kind"] == "bias_x" and ev.summary["n_faulty"] == 0
    assert ev.summary["detection_rate"] is None and ev.summary["n_nonleak"] == 2
    assert "false_isolation_rate" in ev.summary and "nonleak_alarm_rate" in ev.summary
    assert np.array(ev.summary["confusion_matrix"]["counts"])[6].sum() == 2  # row bias_x
    job, ch = compose_job(["control=position", "fault=external_1"] + common)
    ev = evaluate(job, ch, TrialCache(str(tmp_path)))
    assert (ev.rows["conditions"] == "control=position").all()
    leak = ev.rows[ev.rows["fault_kind"] == "external_1"]
    assert (leak["fault_size_unit"] == "L/min").all()
    assert np.array_equal(leak["fault_size"], leak["mean_leak_lpm"]) and (leak["fault_size"] > 0).all()
    assert np.abs(ev.batch.u_v).max() <= 10.0
