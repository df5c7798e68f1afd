"""The multiple-hypothesis EKF bank (methods.mh_ekf) on short simulated trials.

Trials of 20 s of the default plant (paper_stable, 3 V / 0.5 Hz sine), faults at 10 s, the
method's YAML tuning (conf/method/mh_ekf.yaml) unless a test says otherwise.
"""
from pathlib import Path

import numpy as np
import pytest
import yaml

from datasets.conditions import Conditions, Load
from datasets.errors import ConfigError
from datasets.faults import CODES, Leak, NonLeakFault
from datasets.plant import load_plant
from datasets.scenario import Scenario
from datasets.simulator import simulate
from methods.decision import ZScore
from methods.ekf import kernel as ek
from methods.mh_ekf import MHEKFDetector
from methods.mh_ekf import model as mm
from methods.mh_ekf.rule import LikelihoodRatioScore

DURATION_S = 20.0
ONSET_S = 10.0
YAML = Path(__file__).resolve().parents[2] / "conf" / "method" / "mh_ekf.yaml"
# a high target rate: six short calibration trials cannot place a 1/h threshold (it would be
# extrapolated far beyond them); these tests check isolation and sizing, not the rate
DECISION = dict(warmup_s=4.0, reference_s=(4.0, 8.0), target_fa_per_h=100.0, hold_s=0.5)


def keywords(**over):
    cfg = yaml.safe_load(YAML.read_text())
    kw = {k: v for k, v in cfg.items() if k not in ("_target_", "tags")}
    kw.update(over)
    return kw


@pytest.fixture(scope="module")
def plant():
    return load_plant("paper_stable")


def scenario(plant, leaks=(), nonleak=(), load=None):
    cond = Conditions(load=load) if load is not None else Conditions()
    return Scenario(plant=plant, duration_s=DURATION_S, leaks=tuple(leaks),
                    nonleak_faults=tuple(nonleak), conditions=cond)


def unfitted(plant, **over):
    det = MHEKFDetector(**keywords(**over))
    det.plant_ = plant
    return det


@pytest.fixture(scope="module")
def fitted(plant):
    det = MHEKFDetector(**keywords(decision=LikelihoodRatioScore(**DECISION)))
    return det.fit(simulate(scenario(plant), 7, 1, range(6)).measurements(), plant)


# ------------------------------------------------------------------------------------ model
STATES = [
    [6e-5, 8.0e6, 5.0e6, 0.25, 0.12, 2e-4, 150.0],    # spool +, slipping +
    [-6e-5, 5.5e6, 7.5e6, 0.33, -0.15, -1e-4, -80.0],  # spool -, slipping -
    [5e-5, 7.5e6, 5.0e6, 0.21, 2e-4, 1e-4, 40.0],      # stuck
]
THETA = (0.0, 2e-12, 1.5e-12, 3e-12, 2e5, 2e5, 5e-4, 0.1)
STEPS = np.array([1e-7, 1e3, 1e3, 1e-5, 1e-5, 1e-5, 1e-2])


@pytest.mark.parametrize("h", range(mm.N_HYP))
@pytest.mark.parametrize("state", STATES)
def test_jacobian_matches_finite_differences(plant, h, state):
    prm = ek.pack_plant(plant)
    x = np.array(state + [THETA[h]])
    xn = np.empty(8)
    F = np.empty((8, 8))
    mm.model_mh(h, x, 0.5, prm, 1e-3, 1e-3, 1e4, xn, F, True)
    steps = np.append(STEPS, max(THETA[h], 1e-3) * 1e-4)
    for b in range(8):
        if b == 7 and h == mm.H_NONE:
            continue
        lo, hi = x.copy(), x.copy()
        lo[b] -= steps[b]
        hi[b] += steps[b]
        f_lo, f_hi, scratch = np.empty(8), np.empty(8), np.empty((8, 8))
        mm.model_mh(h, lo, 0.5, prm, 1e-3, 1e-3, 1e4, f_lo, scratch, False)
        mm.model_mh(h, hi, 0.5, prm, 1e-3, 1e-3, 1e4, f_hi, scratch, False)
        fd = (f_hi - f_lo) / (2 * steps[b])
        np.testing.assert_allclose(F[:, b], fd, rtol=1e-4, atol=1e-9 * np.abs(fd).max() + 1e-12,
                                   err_msg=f"h={h} column {b}")


def test_jacobian_has_only_its_structural_non_zeros(plant):
    prm = ek.pack_plant(plant)
    for h in range(mm.N_HYP):
        for state in STATES:
            F = np.empty((8, 8))
            mm.model_mh(h, np.array(state + [THETA[h]]), 0.5, prm, 1e-3, 1e-3, 1e4, np.empty(8),
                        F, True)
            allowed = np.zeros((8, 8), bool)
            for a in range(8):
                allowed[a, mm.JAC_NZ[a, :mm.JAC_NNZ[a]]] = True
            assert not F[~allowed].any(), h


def test_none_hypothesis_without_load_is_the_working_ekf(plant):
    """With the load force fixed at 0 the none filter's innovations are the working EKF's."""
    b = simulate(scenario(plant), 3, 1, range(1))
    m = b.measurements()
    det = unfitted(plant, load_q=0.0, load_p0=0.0)
    out = det.filter(m)
    res, _, _ = ek.ekf_batch(plant, m.u_v, m.x_m, m.p1_pa, m.p2_pa, m.dt_s, det.q_diag,
                             det.r_diag, det.p0_diag, det.x0_array(), end_stops=True)
    np.testing.assert_allclose(out["residual"], res[:, :, 1:].astype(np.float32), rtol=1e-4,
                               atol=1.0)


# ------------------------------------------------------------------------------- behaviour
def after_onset(a, t_s, from_s):
    return a[:, t_s >= from_s]


def test_bias_hypothesis_wins_on_a_biased_trial_and_sizes_it(plant):
    b = simulate(scenario(plant, nonleak=[NonLeakFault("bias_p1", 2e5, onset_s=ONSET_S)]), 5, 2,
                 range(2))
    out = unfitted(plant).filter(b.measurements())
    t = b.t_s
    kind = after_onset(out["kind"], t, ONSET_S + 6.0)
    assert (kind == CODES["bias_p1"]).mean() > 0.8
    b_end = out["theta"][:, -1, CODES["bias_p1"]]
    np.testing.assert_allclose(b_end, 2e5, rtol=0.25)


def test_supply_drop_hypothesis_wins_and_sizes_it(plant):
    b = simulate(scenario(plant, nonleak=[NonLeakFault("supply_drop", 0.1, onset_s=ONSET_S)]),
                 5, 2, range(2))
    out = unfitted(plant).filter(b.measurements())
    kind = after_onset(out["kind"], b.t_s, ONSET_S + 2.0)
    assert (kind == CODES["supply_drop"]).mean() > 0.8
    np.testing.assert_allclose(out["theta"][:, -1, CODES["supply_drop"]], 0.1, rtol=0.3)


def test_load_state_absorbs_a_constant_force(plant):
    """A constant 600 N on the ram (a spring of zero stiffness with a preload) moves the none
    filter's load estimate by about -600 N against the same trials without it."""
    s0 = scenario(plant)
    s1 = scenario(plant, load=Load(kind="spring", stiffness_npm=0.0, preload_n=600.0))
    f0 = unfitted(plant).filter(simulate(s0, 4, 1, range(2)).measurements())["load"]
    f1 = unfitted(plant).filter(simulate(s1, 4, 1, range(2)).measurements())["load"]
    late = slice(int(10.0 * 1000), None)
    shift = (f1[:, late].astype(float) - f0[:, late]).mean(axis=1)
    np.testing.assert_allclose(shift, -600.0, rtol=0.2)


@pytest.mark.parametrize("kind", ["external_1", "internal"])
def test_leak_is_detected_isolated_and_sized(plant, fitted, kind):
    coef = {"external_1": 1.589e-12, "internal": 1.589e-12}[kind]
    b = simulate(scenario(plant, leaks=[Leak(kind, coef, onset_s=ONSET_S)]), 5, 2, range(3))
    out = fitted.run(b.measurements())
    assert (out.score > 1).all()
    iso = out.isolated[:, b.t_s >= ONSET_S + 3.0]
    assert ((iso == CODES[kind]).sum(axis=1) > 0.5 * (iso > 0).sum(axis=1)).all()
    true_lpm = b.trials["mean_leak_lpm"].to_numpy(float)
    np.testing.assert_allclose(out.estimated_fault_size, true_lpm, rtol=0.3)
    np.testing.assert_array_equal(out.estimated_leak_lpm, out.estimated_fault_size)


def test_healthy_trials_rarely_alarm_and_size_nothing(plant, fitted):
    b = simulate(scenario(plant), 5, 5, range(4))
    out = fitted.run(b.measurements())
    quiet = out.score <= 1
    assert quiet.sum() >= 3
    assert np.isnan(out.estimated_fault_size[quiet]).all()
    assert np.isnan(out.estimated_leak_lpm[quiet]).all()


def test_stream_gives_the_batch_alarms_on_a_biased_trial(plant, fitted):
    from methods.streaming import start

    b = simulate(scenario(plant, nonleak=[NonLeakFault("supply_drop", 0.1, onset_s=ONSET_S)]),
                 5, 2, range(1))
    m = b.measurements()
    out = fitted.run(m)
    s = start(fitted)
    cols = [np.asarray(a[0], np.float64) for a in (m.u_v, m.x_m, m.p1_pa, m.p2_pa)]
    alarm = np.zeros(m.n_samples, bool)
    iso = np.zeros(m.n_samples, np.int8)
    for j in range(m.n_samples):
        alarm[j], iso[j], _ = s.step(float(m.t_s[j]), cols[0][j], cols[1][j], cols[2][j],
                                     cols[3][j])
    assert alarm.any()
    np.testing.assert_array_equal(alarm, out.alarm[0])
    np.testing.assert_array_equal(iso, out.isolated[0])


# -------------------------------------------------------------------------------- keywords
@pytest.mark.parametrize("key, value", [
    ("fault_q", [1.0] * 6), ("fault_q", "1e-5"), ("fault_p0", [1.0] * 6 + [-1.0]),
    ("load_q", -1.0), ("load_p0", float("nan")), ("forget_s", 0.0), ("nu", -1.0),
    ("tail", "pareto")])
def test_bad_keywords_are_refused_naming_the_key(key, value):
    with pytest.raises(ConfigError) as e:
        MHEKFDetector(**keywords(**{key: value}))
    assert f"method.{key}" in str(e.value)


def test_a_foreign_rule_is_refused():
    with pytest.raises(ConfigError) as e:
        MHEKFDetector(**keywords(decision=ZScore()))
    assert "decision" in str(e.value)
