"""The leak-augmented EKF (methods.ekf_aug) on short simulated trials.

Trials of 20 s of the default plant (paper_stable, 3 V / 0.5 Hz sine), leaks at 12 s.
"""
import numpy as np
import pytest

from benchmark import metrics
from benchmark.reports.paper import TABLE2
from datasets.errors import ConfigError
from datasets.faults import CODES, Leak
from datasets.plant import load_plant
from datasets.scenario import Noise, Scenario, Variability
from datasets.simulator import simulate
from methods.ekf import kernel as ek
from methods.ekf_aug import kernel as ak
from methods.decision import MovingAverage, ZScore
from methods.ekf_aug import EKFAugDetector

DURATION_S = 20.0
ONSET_S = 12.0
KINDS = ("external_1", "external_2", "internal")
STATE = {"external_1": 0, "external_2": 1, "internal": 2}
TUNING = dict(q_diag=list(ek.TUNING_B_Q), r_diag=list(ek.WORKING_R), p0_diag=list(ek.WORKING_P0),
              x0=[0.0, 6.895e6, 6.895e6, None, 0.0, 0.0])
DECISION = dict(warmup_s=4.0, reference_s=(4.0, 10.0), target_fa_per_h=1.0, hold_s=0.5)


@pytest.fixture(scope="module")
def plant():
    return load_plant("paper_stable")


def scenario(plant, leaks=(), noise=True, variability=True):
    return Scenario(plant=plant, duration_s=DURATION_S,
                    noise=Noise() if noise else Noise(0.0, 0.0),
                    variability=Variability() if variability else Variability(0.0, 0.0, 0.0, 0.0),
                    leaks=tuple(leaks))


def low(kind):
    return TABLE2[(kind, "low")][0]


def run_filter(plant, batch):
    m = batch.measurements()
    x0 = np.array([np.nan if v is None else v for v in TUNING["x0"]])
    return ak.ekf_aug_batch(plant, m.u_v, m.x_m, m.p1_pa, m.p2_pa, m.dt_s, TUNING["q_diag"],
                            TUNING["r_diag"], TUNING["p0_diag"], x0, (1e-5,) * 3, (4.0,) * 3)


# ------------------------------------------------------------------------------------ model
STATES = [
    [6e-5, 8.0e6, 5.0e6, 0.25, 0.12, 2e-4, 1.5e-12, 0.7e-12, 3e-12],    # spool+, slipping+
    [-6e-5, 5.5e6, 7.5e6, 0.33, -0.15, -1e-4, 0.2e-12, 2.0e-12, 9e-12],  # spool-, slipping-
    [5e-5, 7.5e6, 5.0e6, 0.21, 2e-4, 1e-4, 1e-12, 0.0, 0.0],             # stuck
]
STEPS = np.array([1e-7, 1e3, 1e3, 1e-5, 1e-5, 1e-5, 1e-14, 1e-14, 1e-14])


@pytest.mark.parametrize("state", STATES)
def test_jacobian_matches_finite_differences(plant, state):
    prm = ek.pack_plant(plant)
    x = np.array(state)
    J = ak.jacobian_aug(x, 1.0, prm, 1e-3, 1e-3, 1e4)
    fd = np.empty((9, 9))
    for j in range(9):
        xp, xm = x.copy(), x.copy()
        xp[j] += STEPS[j]
        xm[j] -= STEPS[j]
        fd[:, j] = ((ak.f_aug(xp, 1.0, prm, 1e-3, 1e-3) - ak.f_aug(xm, 1.0, prm, 1e-3, 1e-3))
                    / (2 * STEPS[j]))
    scale = np.abs(J).max(axis=1, keepdims=True)
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-6 * scale.max())
    np.testing.assert_allclose(J / scale, fd / scale, atol=1e-6)
    nz = np.zeros((9, 9), bool)
    for a in range(9):
        nz[a, ak.JAC_NZ[a, :ak.JAC_NNZ[a]]] = True
    assert (J[~nz] == 0).all()  # the kernel's sparse prediction covers every non-zero


def test_without_leaks_the_model_is_the_working_ekfs(plant):
    prm = ek.pack_plant(plant)
    x = np.array(STATES[0][:6] + [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(ak.f_aug(x, 1.0, prm, 1e-3, 1e-3)[:6],
                                  ek.f_model(x[:6], 1.0, prm, 1e-3, 1e-3))
    np.testing.assert_array_equal(ak.jacobian_aug(x, 1.0, prm, 1e-3, 1e-3, 1e4)[:6, :6],
                                  ek.jacobian(x[:6], 1.0, prm, 1e-3, 1e-3, 1e4))


def test_frozen_leak_states_reproduce_the_ekf(plant):
    """With zero leak variances the leak states stay 0 and the filter is the working EKF."""
    batch = simulate(scenario(plant), 0, 1, range(2))
    m = batch.measurements()
    x0 = np.array([np.nan if v is None else v for v in TUNING["x0"]])
    res, est, kh, ksd, st = ak.ekf_aug_batch(plant, m.u_v, m.x_m, m.p1_pa, m.p2_pa, m.dt_s,
                                             TUNING["q_diag"], TUNING["r_diag"],
                                             TUNING["p0_diag"], x0, (0.0,) * 3, (0.0,) * 3)
    ref, ref_est, ref_st = ek.ekf_batch(plant, m.u_v, m.x_m, m.p1_pa, m.p2_pa, m.dt_s,
                                        TUNING["q_diag"], TUNING["r_diag"], TUNING["p0_diag"],
                                        x0, end_stops=True)
    assert (st == 0).all() and (ref_st == 0).all()
    assert (kh == 0).all() and (ksd == 0).all()
    np.testing.assert_allclose(res, ref[:, :, 1:3], rtol=0, atol=1.0)  # Pa; float32 outputs
    np.testing.assert_allclose(est, ref_est, rtol=1e-6)


def test_bad_leak_tuning_raises_config_error(plant):
    u = np.zeros((1, 5))
    with pytest.raises(ConfigError):
        ak.ekf_aug_batch(plant, u, u, u, u, 1e-3, TUNING["q_diag"], TUNING["r_diag"],
                         TUNING["p0_diag"], np.zeros(6), (1e-5,) * 2, (4.0,) * 3)
    with pytest.raises(ConfigError):
        EKFAugDetector(**TUNING, leak_q=(1e-5, -1.0, 1e-5))
    with pytest.raises(ConfigError) as err:  # the rule names its own keyword
        EKFAugDetector(**TUNING, decision=ZScore(tail="weibull"))
    assert err.value.key == "tail"
    with pytest.raises(ConfigError) as err:  # a rule that is not its score rule
        EKFAugDetector(**TUNING, decision=MovingAverage())
    assert err.value.key == "decision"


# --------------------------------------------------------------------------- the estimates
@pytest.mark.parametrize("kind", KINDS)
def test_noise_free_coefficient_settles_and_the_others_stay_small(plant, kind):
    """Noise-free trials of the default plant without deviations: from 5 s after onset the
    estimated coefficient is within 10% of the injected one, the other two below 10% of it."""
    k_true = low(kind)
    batch = simulate(scenario(plant, [Leak(kind, k_true, onset_s=ONSET_S)], noise=False,
                              variability=False), 0, 2, range(2))
    _, _, kh, _, st = run_filter(plant, batch)
    assert (st == 0).all()
    after = batch.t_s >= ONSET_S + 5.0
    own = kh[:, after, STATE[kind]] * ak.K_UNIT
    np.testing.assert_array_less(np.abs(own - k_true), 0.1 * k_true)
    others = np.delete(kh[:, after, :], STATE[kind], axis=-1) * ak.K_UNIT
    assert (others < 0.1 * k_true).all()
    before = batch.t_s < ONSET_S
    assert (kh[:, before, :] * ak.K_UNIT < 0.1 * k_true).all()


def test_healthy_estimates_stay_inside_their_own_three_sigma(plant):
    batch = simulate(scenario(plant), 0, 1, range(6))
    _, _, kh, ksd, st = run_filter(plant, batch)
    assert (st == 0).all()
    after = batch.t_s >= DECISION["warmup_s"]
    inside = np.abs(kh[:, after, :]) <= 3.0 * ksd[:, after, :]
    assert inside.mean() >= 0.99
    assert (kh >= 0).all()  # clamped


# ----------------------------------------------------------------------------- as a detector
@pytest.fixture(scope="module")
def detector(plant):
    # 100 healthy trials of 10 monitored s; a low target keeps these few trials' early alarms away
    cal = simulate(scenario(plant), 0, 1, range(100))
    rule = ZScore(**{**DECISION, "target_fa_per_h": 0.1})
    return EKFAugDetector(**TUNING, decision=rule).fit(cal.measurements(), plant)


@pytest.mark.parametrize("kind", KINDS)
def test_detects_isolates_and_sizes_the_leak(plant, detector, kind):
    batch = simulate(scenario(plant, [Leak(kind, low(kind), onset_s=ONSET_S)]), 0, 2, range(3))
    det = detector.run(batch.measurements())
    t = batch.t_s
    assert (det.status == "ok").all()
    hold = DECISION["hold_s"]
    fa, early = metrics.false_alarm(det.alarm, t, hold, DECISION["warmup_s"], np.full(3, ONSET_S))
    assert not early.any()
    first = metrics.detection_time(det.alarm, t, hold, DECISION["warmup_s"], np.full(3, ONSET_S))
    assert np.all(first - ONSET_S < 0.5 + hold)  # confirmed within 0.5 s plus the hold
    # in the first few hundred ms another coefficient may lead (the internal leak first moves
    # k_el2 / k_el1, which take 1.3-2.7 s to settle); from 1 s after onset the kind is right
    after = det.alarm & (t >= ONSET_S)
    assert (metrics.majority_isolated_kind(det.isolated, t, first) == CODES[kind]).all()
    assert (det.isolated[after & (t >= ONSET_S + 1.0)] == CODES[kind]).mean() > 0.99
    np.testing.assert_allclose(det.fault_size_indicator, low(kind), rtol=0.1)
    np.testing.assert_allclose(det.estimated_leak_lpm, batch.trials["mean_leak_lpm"], rtol=0.2)
    assert det.statistic.shape == (3, t.size, 4) and (det.score > 1).all()
    for name in ("k_el1_hat", "k_el2_hat", "k_i_hat", "k_el1_sd", "p1_hat_pa"):
        assert det.estimates[name].shape == (3, t.size)
    own = det.estimates[("k_el1_hat", "k_el2_hat", "k_i_hat")[STATE[kind]]]
    assert own[:, -1] == pytest.approx(det.fault_size_indicator, rel=1e-6)


def test_healthy_trials_and_state_round_trip(plant, detector):
    batch = simulate(scenario(plant), 0, 5, range(4))
    det = detector.run(batch.measurements())
    assert np.isnan(det.estimated_leak_lpm[~det.alarm.any(axis=1)]).all()
    assert detector.decision_.threshold_ > 0 and detector.decision_.n_calibration_ == 100
    state = detector.state()
    again = EKFAugDetector.from_state(detector.get_params(), state)
    other = again.run(batch.measurements())
    for name in ("alarm", "isolated", "statistic", "score", "fault_size_indicator"):
        np.testing.assert_array_equal(getattr(det, name), getattr(other, name), err_msg=name)


def test_two_simultaneous_leaks_raise_both_coefficients(plant):
    leaks = [Leak("external_1", low("external_1"), onset_s=ONSET_S),
             Leak("internal", low("internal"), onset_s=ONSET_S)]
    batch = simulate(scenario(plant, leaks, noise=False, variability=False), 0, 2, range(1))
    _, _, kh, _, _ = run_filter(plant, batch)
    end = kh[0, -1] * ak.K_UNIT
    assert end[0] == pytest.approx(low("external_1"), rel=0.1)
    assert end[2] == pytest.approx(low("internal"), rel=0.1)
    assert end[1] < 0.1 * low("external_1")


@pytest.mark.parametrize("rule", ["ma", "cusum"])
def test_its_rule_is_the_z_score_rule_on_the_decision_groups_calibration_keys(rule):
    from benchmark.compose import compose_job
    from benchmark.fitted import build_detector, takes_decision

    job, _ = compose_job(["method=ekf_aug", f"decision={rule}", "decision.warmup_s=3.0",
                          "decision.tail=gev", "metrics.hold_s=0.25"])
    det = build_detector(job.method, job.decision)
    assert type(det.decision) is ZScore
    assert det.decision.get_params() == {k: job.decision[k] for k in
                                         ("warmup_s", "reference_s", "target_fa_per_h", "hold_s",
                                          "tail")}
    assert det.decision.hold_s == 0.25 and det.decision.tail == "gev"
    assert not any(k in job.method for k in ("warmup_s", "reference_s", "target_fa_per_h",
                                             "hold_s", "tail"))
    assert not takes_decision(det)  # its rows say decision=none: the group's rule is not used


def test_reports_the_size_of_the_kind_isolated_even_when_the_ram_hits_a_stop_at_the_end(plant,
                                                                                      detector):
    """An external_1 leak of 2e-12 m^3/(s Pa) (about 0.73 L/min) drives the ram onto its end
    stop in the last 0.2 s of some 40 s trials; there the leading coefficient flips, so the last
    sample's isolated kind is wrong. The reported size follows the majority kind and holds each
    coefficient through the contact: within 10 % of the injected coefficient and mean flow."""
    sc = Scenario(plant=plant, duration_s=40.0, noise=Noise(), variability=Variability(),
                  leaks=(Leak("external_1", 2.0e-12, onset_s=18.0),))
    batch = simulate(sc, 0, 2, range(6))
    det = detector.run(batch.measurements())
    late = batch.trials["end_stop_s"].to_numpy() > 39.0
    assert late.any()  # the case the test is about exists
    assert (det.isolated[late, -1] != CODES["external_1"]).any()  # and the last sample is wrong
    np.testing.assert_allclose(det.fault_size_indicator, 2.0e-12, rtol=0.1)
    np.testing.assert_allclose(det.estimated_leak_lpm, batch.trials["mean_leak_lpm"], rtol=0.1)
