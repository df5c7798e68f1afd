"""The residual bank: its residuals on noise-free trials (zero mean when healthy, a response to
each fault of its signature matrix and none to the decoupled ones), the matrix and a residual
against the structural toolbox's own (`faultdiagnosistoolbox`: `MSO`, `FSM`, `SeqResGen`),
the isolation of fired patterns, and its refusal of bad keywords."""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from benchmark.compose import compose_job
from datasets import simulator
from datasets.errors import ConfigError
from datasets.faults import CODES
from methods.residual_bank import ResidualBankDetector
from methods.residual_bank import kernel as K
from methods.residual_bank.rule import SignatureTest
from methods.residual_bank.signature import FSM, MSO_EQUATIONS, RESIDUALS, isolate

DURATION_S = 30.0
ONSET_S = 18.0
BEFORE = (10.0, 18.0)   # the healthy part of a trial (s)
AFTER = (22.0, 30.0)    # after the onset, the 4 s moving mean settled (s)
TAU_S = 1.0 / (2.0 * np.pi * 10.0)
# L/min: the largest |mean| a residual may keep on a healthy noise-free trial, and the largest
# change a decoupled fault may give it (2 % of the 0.75 L/min mean flow of Table 2's low
# external leak); a sensitive residual must move by at least 4x that (the smallest response
# seen is bias_p1 on r7, about 0.06 L/min)
HEALTHY_MEAN_LPM = 0.015
DECOUPLED_LPM = 0.015
RESPONDS_LPM = 0.06


def noise_free(fault: str):
    """One noise-free trial without variability (the nominal plant) of ``fault``, and its
    residuals (n, 4) in L/min."""
    job, _ = compose_job([f"fault={fault}", "noise=none", "variability=none",
                          f"scenario.duration_s={DURATION_S}", f"fault.onset_s={ONSET_S}",
                          "progress=false"] if fault != "none" else
                         ["noise=none", "variability=none", f"scenario.duration_s={DURATION_S}",
                          "progress=false"])
    scenario = job.scenario if fault != "none" else job.healthy
    data = simulator.simulate(scenario, 0, 2, range(1)).measurements()
    res, *_ = K.bank_batch(K.pack_generator(job.plant, data.dt_s, TAU_S),
                           K.pack_test(4000, 4.0, 10.0, 10.0), data.t_s, data.u_v, data.x_m,
                           data.p1_pa, data.p2_pa, np.zeros(data.u_v.shape, bool))
    return job, data, res[0].astype(np.float64)


_TRIALS = {}


def trial(fault):
    if fault not in _TRIALS:
        _TRIALS[fault] = noise_free(fault)
    return _TRIALS[fault]


def change(fault) -> np.ndarray:
    """(4,) the largest change of each residual's mean across the onset, of the plain mean and
    of the mean weighted by sign(p1 - p2) (L/min)."""
    _, data, r = trial(fault)
    t = data.t_s
    sgn = np.sign(np.asarray(data.p1_pa[0], np.float64) - np.asarray(data.p2_pa[0], np.float64))
    before = (t >= BEFORE[0]) & (t < BEFORE[1])
    after = (t >= AFTER[0]) & (t < AFTER[1])
    plain = np.abs(r[after].mean(0) - r[before].mean(0))
    signed = np.abs((r * sgn[:, None])[after].mean(0) - (r * sgn[:, None])[before].mean(0))
    return np.maximum(plain, signed)


def test_residuals_have_zero_mean_on_a_healthy_noise_free_trial():
    _, data, r = trial("none")
    mon = data.t_s >= 10.0
    assert np.abs(r[mon].mean(axis=0)).max() < HEALTHY_MEAN_LPM
    assert np.isfinite(r).all()


@pytest.mark.parametrize("fault", ["external_1", "external_2", "internal", "bias_p1", "bias_p2",
                                   "supply_drop"])
def test_each_residual_responds_to_its_faults_and_not_to_the_decoupled_ones(fault):
    col = FSM[:, CODES[fault] - 1]
    d = change(fault)
    for i, name in enumerate(RESIDUALS):
        if col[i]:
            assert d[i] > RESPONDS_LPM, f"{name} does not respond to {fault}: {d[i]:.4f} L/min"
        else:
            assert d[i] < DECOUPLED_LPM, f"{name} responds to {fault}: {d[i]:.4f} L/min"


def test_a_position_bias_is_structurally_seen_but_below_every_response():
    """bias_x enters every residual only through the chamber volumes (its column is all ones),
    by far too little to show: the documented limit of the method."""
    assert FSM[:, CODES["bias_x"] - 1].all()
    assert change("bias_x").max() < DECOUPLED_LPM


def test_an_external_leak_adds_its_flow_to_its_chamber_and_the_sum():
    _, data, r = trial("external_1")
    job = trial("external_1")[0]
    b = simulator.simulate(job.scenario, 0, 2, range(1))
    after = (data.t_s >= AFTER[0]) & (data.t_s < AFTER[1])
    k = float(b.trials["coefficient_m3pspa"].iloc[0])
    flow = k * (np.asarray(data.p1_pa[0], np.float64) - job.plant.pe_pa) * 6e4
    assert r[after, 0].mean() == pytest.approx(flow[after].mean(), rel=0.03)
    assert r[after, 2].mean() == pytest.approx(flow[after].mean(), rel=0.03)


# ---- the structural toolbox ------------------------------------------------------------------

def toolbox_model():
    """The actuator's `DiagnosisModel` with plain (not real-valued) symbols: the toolbox's code
    generation solves for symbols it declares itself, which a real-valued symbol never matches."""
    fdt = pytest.importorskip("faultdiagnosistoolbox")
    import sympy as sym

    from datasets import structure_model as S

    rels = [r if isinstance(r, list) else r.subs({s: sym.Symbol(s.name) for s in r.free_symbols})
            for r in S.MODEL_DEF["rels"]]
    model = fdt.DiagnosisModel({**S.MODEL_DEF, "rels": rels}, name="actuator")
    model.e = list(S.EQUATIONS)
    return model, {n: i for i, n in enumerate(S.EQUATIONS)}


@pytest.fixture(scope="module")
def toolbox():
    return toolbox_model()


def test_the_residuals_are_msos_of_the_model_and_the_matrix_is_the_toolboxs(toolbox):
    model, index = toolbox
    msos = {tuple(sorted(int(e) for e in m)) for m in model.MSO()}
    sets = [np.array(sorted(index[e] for e in MSO_EQUATIONS[r])) for r in RESIDUALS]
    for r, s in zip(RESIDUALS, sets):
        assert tuple(s.tolist()) in msos, r
    np.testing.assert_array_equal(np.asarray(model.FSM(sets), dtype=int), FSM)


def _generated(model, index, name, residual_equation, tmp_path, monkeypatch):
    """The toolbox's `SeqResGen` Python residual generator of MSO ``name`` (residual equation
    ``residual_equation``), imported from tmp_path."""
    mso = [index[e] for e in MSO_EQUATIONS[name]]
    gamma = model.Matching([e for e in mso if e != index[residual_equation]])
    monkeypatch.chdir(tmp_path)
    fn = f"tb_{name}"
    model.SeqResGen(gamma, index[residual_equation], fn, language="Python",
                    user_functions={"ssqrt": "ssqrt"})
    spec = importlib.util.spec_from_file_location(fn, tmp_path / f"{fn}.py")
    mod = importlib.util.module_from_spec(spec)
    mod.ssqrt = lambda y: np.sign(y) * np.sqrt(np.abs(y))

    def piecewise(*branches):  # sympy's Piecewise as the generated code calls it
        for value, condition in branches:
            if condition:
                return value

    mod.Piecewise = piecewise
    spec.loader.exec_module(mod)
    return getattr(mod, fn)


def _lowpass(w):
    alpha = 1e-3 / (TAU_S + 1e-3)
    y = np.zeros_like(w)
    acc = 0.0
    for j in range(1, w.size):
        acc += alpha * (w[j] - acc)
        y[j] = acc
    return y


@pytest.mark.parametrize("name,equation,chamber", [("r1", "e_p1", 1), ("r2", "e_p2", 2),
                                                   ("r6", "e_p2", 2)])
def test_residual_equals_the_toolbox_generated_one(toolbox, tmp_path, monkeypatch, name,
                                                   equation, chamber):
    """The toolbox's generated residual (Pa/s: beta / V times the flow balance, Euler spool
    and backward differences), scaled to L/min and low-passed as ours, on a noise-free
    external_1 leak: its 1 s means agree with ours to within 1 % of the leak's flow (the
    difference is the toolbox's Euler spool against our exact hold)."""
    from datasets.structure_model import parameter_values

    model, index = toolbox
    fn = _generated(model, index, name, equation, tmp_path, monkeypatch)
    job, data, r = trial("external_1")
    plant = job.plant
    z = np.stack([np.asarray(a[0], np.float64) for a in (data.u_v, data.x_m, data.p1_pa,
                                                         data.p2_pa)], axis=1)
    state = {"vsp": 0.0, "xsp": 0.0, "x": z[0, 1], "p1": z[0, 2], "p2": z[0, 3]}
    prm = parameter_values(plant)
    out = np.zeros(len(z))
    for j, zj in enumerate(z):
        out[j], state = fn(zj, state, prm, data.dt_s)
    x = z[:, 1]
    vol = (plant.v1_0_m3 + plant.area_m2 * (x - plant.x_min_m) if chamber == 1 else
           plant.v2_0_m3 + plant.area_m2 * (plant.x_max_m - x))
    # chamber 1's balance is written beta/V1 (q1 - A v - ...) - dp1, ours q1 - A v - V1/beta dp1;
    # chamber 2's beta/V2 (A v - q2 + ...) - dp2, ours the same sign
    theirs = _lowpass(out * vol / plant.beta_pa * 6e4)
    ours = r[:, RESIDUALS.index(name)]
    n = 1000
    mon = np.arange(10000, len(z) - n, n)
    c_ours, c_theirs = np.cumsum(ours), np.cumsum(theirs)
    m_ours = (c_ours[mon + n] - c_ours[mon]) / n
    m_theirs = (c_theirs[mon + n] - c_theirs[mon]) / n
    np.testing.assert_allclose(m_ours, m_theirs, atol=0.0075)
    if name != "r2":  # the leak's chamber: both see the 0.75 L/min leak
        assert m_ours[-1] > 0.5


def test_the_switched_residual_follows_one_chamber_balance_at_a_time():
    """r7 filters chamber 2's balance while the spool extends and chamber 1's while it
    retracts (the toolbox cannot generate it: it would solve the valve law's Piecewise for
    p_s): away from the spool's zero crossings it is one of r1, r2."""
    _, _, r = trial("none")
    close = np.minimum(np.abs(r[:, 3] - r[:, 0]), np.abs(r[:, 3] - r[:, 1]))
    assert np.mean(close < 2e-3) > 0.9
    assert np.abs(r[:, 3] - r[:, 1]).min() < 1e-4 and np.abs(r[:, 3] - r[:, 0]).min() < 1e-4


# ---- isolation ----------------------------------------------------------------------------

def levels(fired, high=5.0, low=0.1):
    """Test levels (8,) whose plain channels give the fired pattern at lambda_z = 1."""
    stat = np.full(8, low)
    stat[:4] = np.where(np.asarray(fired, bool), high, low)
    return stat


@pytest.mark.parametrize("fired,d1,d2,code", [
    ((1, 0, 1, 1), 0.5, 0.0, CODES["external_1"]),
    ((1, 0, 1, 1), -0.1, 0.0, CODES["bias_p1"]),
    ((0, 1, 1, 1), 0.0, 0.5, CODES["external_2"]),
    ((0, 1, 1, 1), 0.0, -0.1, CODES["bias_p2"]),
    ((1, 1, 0, 1), 0.0, 0.0, CODES["internal"]),
    ((1, 1, 1, 0), 0.4, 0.4, CODES["supply_drop"]),
    ((1, 1, 1, 1), 0.4, 0.4, CODES["bias_x"]),
])
def test_a_fired_pattern_is_isolated_by_its_column(fired, d1, d2, code):
    assert isolate(levels(fired), levels(fired), np.ones(8), 1.0, 0.1, d1, d2, FSM) == code


def test_a_pattern_between_columns_goes_to_the_one_whose_decoupled_residuals_are_quietest():
    # r1 and r6 fired: external_1 (r7 missing) or supply_drop (r2 missing), one residual off
    # each; r7 near its threshold, r2 silent: external_1
    stat = levels((1, 0, 1, 0))
    stat[3] = 0.8
    assert isolate(stat, stat, np.ones(8), 1.0, 0.1, 0.5, 0.0, FSM) == CODES["external_1"]
    stat[3], stat[1] = 0.0, 0.8
    assert isolate(stat, stat, np.ones(8), 1.0, 0.1, 0.5, 0.0, FSM) == CODES["supply_drop"]


def _noisy(fault):
    job, _ = compose_job([f"fault={fault}", f"scenario.duration_s={DURATION_S}",
                          f"fault.onset_s={ONSET_S}", "progress=false"])
    return job, simulator.simulate(job.scenario, 0, 2, range(1)).measurements()


def test_without_the_envelope_a_position_step_is_reported_as_such_while_its_impulse_is_in_the_window():
    """With the envelope off, a bias_x step alarms on its onset impulse with the internal
    leak's pattern: bias_x for the first window_s of the run; a persisting internal leak
    becomes internal after it (the detector fitted on 8 healthy trials, with the sensors'
    noise). With the default envelope the impulse lies inside the supply bound."""
    job, _ = _noisy("bias_x")
    cal = simulator.simulate(job.healthy, 0, 1, range(8)).measurements()
    det = ResidualBankDetector(envelope_supply_rel=0.0, envelope_beta_rel=0.0,
                               decision=SignatureTest()).fit(cal, job.plant)
    _, data = _noisy("bias_x")
    out = det.run(data)
    after = data.t_s >= ONSET_S
    assert set(np.unique(out.isolated[0][out.alarm[0] & after]).tolist()) == {CODES["bias_x"]}
    _, data = _noisy("internal")
    out = det.run(data)
    alarmed = out.alarm[0] & after
    first = data.t_s[np.argmax(alarmed)]
    early = alarmed & (data.t_s < first + det.step_s(det.window_s))
    late = alarmed & (data.t_s >= first + det.step_s(det.window_s) + 0.01)
    assert late.any() and (out.isolated[0][late] == CODES["internal"]).all()
    assert np.mean(out.isolated[0][early] == CODES["bias_x"]) > 0.9


def test_min_change_floors_every_channels_alarm_level():
    job, data = _noisy("external_1")
    cal = simulator.simulate(job.healthy, 0, 1, range(8)).measurements()
    det = ResidualBankDetector(min_change_lpm=0.05, decision=SignatureTest()).fit(cal, job.plant)
    levels = det.decision_.threshold_ * det.decision_.lam_c_
    assert levels.min() >= 0.05 * (1 - 1e-12)
    out = det.run(data)  # Table 2's low external leak (0.75 L/min) still alarms, as itself
    after = data.t_s >= ONSET_S + 1.0
    assert out.alarm[0][after].all() and (out.isolated[0][after] == CODES["external_1"]).all()


def _levels(data, plant, envelope):
    """The eight channels' levels (L/min, unit scales) on ``data`` with the nominal ``plant``
    and the envelope's bounds ``envelope`` (supply, bulk modulus)."""
    _, stat, *_ = K.bank_batch(K.pack_generator(plant, data.dt_s, TAU_S),
                               K.pack_test(4000, 4.0, 10.0, 10.0, supply_rel=envelope[0],
                                           beta_rel=envelope[1]),
                               data.t_s, data.u_v, data.x_m, data.p1_pa, data.p2_pa,
                               np.zeros(data.u_v.shape, bool))
    return stat[0, :, :K.N_TEST].astype(np.float64)


def _drifting(*fault):
    """A noise-free trial without variability under drift=thermal (the supply pressure 1 %
    and the bulk modulus 5 % below the nominal by its end), with the ``fault`` overrides
    (none: healthy)."""
    job, _ = compose_job([*fault, "noise=none", "variability=none", "drift=thermal",
                          f"scenario.duration_s={DURATION_S}", "progress=false"])
    return job, simulator.simulate(job.scenario, 0, 2, range(1)).measurements()


def test_a_drift_within_the_envelopes_bounds_leaves_no_channel_beyond_it():
    """Healthy under the drift, every channel's change of mean reaches several healthy scales
    without the envelope (the drift is a slow supply drop to r1, r2 and r6); with bounds of
    the drift's size (1 % and 5 %, and a little more: the bound is first order) no channel
    is left more than a hundredth of that beyond its envelope."""
    job, data = _drifting()
    mon = data.t_s >= 10.5
    raw = _levels(data, job.plant, (0.0, 0.0))[mon].max(axis=0)
    inside = _levels(data, job.plant, (0.011, 0.055))[mon].max(axis=0)
    assert raw[[0, 1, 2]].min() > 0.02  # L/min: the drift moves r1, r2, r6 far
    assert inside.max() < 0.01 * raw.max()


def test_the_envelope_leaves_r7_free_of_the_supply_and_sees_a_leak_on_it():
    """The supply bound does not widen r7 (it holds no supply-side flow): with the bulk
    modulus's bound 0, r7's plain and sign-weighted levels are those without the envelope,
    to the bit; an external leak of a tenth of Table 2's low level (about 0.06 L/min, inside
    r1's and r6's envelope) still moves r7 beyond it."""
    job, data = _drifting("fault=external_1", f"fault.onset_s={ONSET_S}")
    both = _levels(data, job.plant, (0.0, 0.0))
    supply_only = _levels(data, job.plant, (0.02, 0.0))
    np.testing.assert_array_equal(supply_only[:, [3, 7]], both[:, [3, 7]])
    job, small = _drifting("fault=external_1", f"fault.onset_s={ONSET_S}",
                           "fault.coefficient=1.589e-13")
    after = small.t_s >= AFTER[0]
    lev = _levels(small, job.plant, (0.011, 0.055))[after].max(axis=0)
    assert lev[[0, 2]].max() < 0.01  # r1 and r6: the leak is inside the supply envelope
    # r7 sees it beyond its envelope, at several times its healthy scale (~0.002 L/min)
    assert max(lev[3], lev[7]) > 0.01


# ---- keywords -----------------------------------------------------------------------------

@pytest.mark.parametrize("key,value", [("filter_hz", 0.0), ("filter_hz", -1.0),
                                       ("filter_hz", "10"), ("filter_hz", float("nan")),
                                       ("window_s", 0.0), ("window_s", None),
                                       ("decoupling_rel", -0.1), ("decoupling_rel", 1.0),
                                       ("min_change_lpm", -1e-3)])
def test_bad_keywords_are_refused_naming_the_key(key, value):
    with pytest.raises(ConfigError, match=rf"^method\.{key}="):
        ResidualBankDetector(**{key: value})


def test_a_residual_far_below_the_largest_change_counts_as_quiet():
    # supply_drop's pattern with r7 just over its threshold but at 2 % of the largest change:
    # r7 counts as quiet (decoupled to the model's accuracy), so supply_drop, not bias_x
    stat = levels((1, 1, 1, 1), high=50.0)
    stat[3] = 1.05
    assert isolate(stat, stat, np.ones(8), 1.0, 0.1, 0.4, 0.4, FSM) == CODES["supply_drop"]
    assert isolate(stat, stat, np.ones(8), 1.0, 0.0, 0.4, 0.4, FSM) == CODES["bias_x"]


def test_a_rule_other_than_its_own_is_refused():
    from methods.decision import MovingAverage

    with pytest.raises(ConfigError, match="^decision="):
        ResidualBankDetector(decision=MovingAverage())


def test_a_filter_above_the_nyquist_frequency_is_refused_at_fit():
    job, data, _ = trial("none")
    det = ResidualBankDetector(filter_hz=600.0, decision=SignatureTest())
    with pytest.raises(ConfigError, match=r"^method\.filter_hz=600"):
        det.fit(data, job.plant)
