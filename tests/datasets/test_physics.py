"""Physical and bookkeeping properties of the simulator's truth model (docs/model.md#truth-model).

Closed-form checks (spool held closed, ram stuck), exact stillness while stuck, pressure bounds,
leak onset and labels, determinism and common random numbers, end stops.
"""
import math

import numpy as np
import pytest

from datasets.faults import Leak
from datasets.plant import load_plant
from datasets.scenario import Noise, Scenario, Variability
from datasets.simulator import simulate

PLANT = load_plant("paper_stable")
NONE_VAR = Variability(0.0, 0.0, 0.0, 0.0)
NO_NOISE = Noise(0.0, 0.0)
CLOSED = (("amplitude_v", 0.0), ("frequency_hz", 0.5), ("phase_rad", 0.0))  # u = 0 throughout
HIGH = {"external_1": 3.334e-12, "external_2": 4.257e-12, "internal": 11.503e-12}
CODE = {"external_1": 1, "external_2": 2, "internal": 3}
FLOW = {"external_1": "q_el1_m3ps", "external_2": "q_el2_m3ps", "internal": "q_i_m3ps"}


def _closed_leak(law, k, **extra):
    sc = Scenario(PLANT, duration_s=0.2, signal_params=CLOSED, noise=NO_NOISE,
                  variability=NONE_VAR,
                  leaks=(Leak("external_1", k, onset_s=0.0, law=law, **extra),))
    b = simulate(sc, 0, 0, [0], truth=True)
    T = {name: a[0] for name, a in b.truth.items()}
    v = T["v_true_mps"]
    moving = np.nonzero(v != 0.0)[0]
    kb = int(moving[0]) if moving.size else v.shape[0]  # first sample after break-away
    V1 = PLANT.v1_0_m3 + PLANT.area_m2 * (sc.x0_m - PLANT.x_min_m)
    return sc, b, T, kb, V1


def _breakaway_time_bounds(b, T, kb):
    """Break-away happens between the last stuck sample and the first moving one."""
    return b.t_s[kb - 1], b.t_s[kb]


def test_closed_spool_laminar_leak_decays_exponentially():
    k = HIGH["external_1"]
    sc, b, T, kb, V1 = _closed_leak("laminar", k)
    pe, p10 = PLANT.pe_pa, PLANT.ps_pa / 2.0
    assert np.all(T["xsp_true_m"] == 0.0)
    # The ram breaks away when A (p2 - p1) reaches f_st; predicted from the closed form.
    lam = PLANT.beta_pa * k / V1
    p1_break = p10 - PLANT.f_stick_n / PLANT.area_m2
    t_break = math.log((p10 - pe) / (p1_break - pe)) / lam
    assert 10 < kb < b.t_s.shape[0], "the ram should stay stuck a while, then break away"
    lo, hi = _breakaway_time_bounds(b, T, kb)
    assert lo < t_break <= hi
    t = b.t_s[:kb]
    pred = pe + (p10 - pe) * np.exp(-lam * t)
    np.testing.assert_allclose(T["p1_true_pa"][:kb], pred, rtol=1e-9, atol=0)
    # Stuck: v exactly 0, x exactly x0, p2 untouched (no flow in or out of chamber 2).
    assert np.all(T["v_true_mps"][:kb] == 0.0)
    assert np.all(T["x_true_m"][:kb] == sc.x0_m)
    assert np.all(T["p2_true_pa"][:kb] == p10)
    # The recorded leak flow is the law's.
    np.testing.assert_allclose(T["q_el1_m3ps"][:kb], k * (T["p1_true_pa"][:kb] - pe), rtol=1e-12)


def test_closed_spool_orifice_leak_sqrt_decays_linearly():
    k, dp_nom = HIGH["external_1"], 5.0e6
    sc, b, T, kb, V1 = _closed_leak("orifice", k, orifice_dp_pa=dp_nom)
    pe, p10 = PLANT.pe_pa, PLANT.ps_pa / 2.0
    assert 10 < kb < b.t_s.shape[0]
    t = b.t_s[:kb]
    # dp1/dt = -beta/V1 k sqrt(dp_nom) sqrt(p1 - pe)  =>  sqrt(p1 - pe) falls linearly.
    slope = PLANT.beta_pa * k * math.sqrt(dp_nom) / (2.0 * V1)
    pred = math.sqrt(p10 - pe) - slope * t
    np.testing.assert_allclose(np.sqrt(T["p1_true_pa"][:kb] - pe), pred, rtol=1e-9, atol=0)
    assert np.all(T["v_true_mps"][:kb] == 0.0)
    assert np.all(T["x_true_m"][:kb] == sc.x0_m)
    np.testing.assert_allclose(T["q_el1_m3ps"][:kb],
                               k * math.sqrt(dp_nom) * np.sqrt(T["p1_true_pa"][:kb] - pe), rtol=1e-12)
    p1_break = p10 - PLANT.f_stick_n / PLANT.area_m2
    t_break = (math.sqrt(p10 - pe) - math.sqrt(p1_break - pe)) / slope
    lo, hi = _breakaway_time_bounds(b, T, kb)
    assert lo < t_break <= hi


def test_closed_spool_no_leak_nothing_moves():
    sc = Scenario(PLANT, duration_s=0.5, signal_params=CLOSED, noise=NO_NOISE, variability=NONE_VAR)
    T = simulate(sc, 0, 0, [0], truth=True).truth
    assert np.all(T["x_true_m"] == sc.x0_m)
    assert np.all(T["v_true_mps"] == 0.0)
    assert np.all(T["p1_true_pa"] == PLANT.ps_pa / 2.0)
    assert np.all(T["p2_true_pa"] == PLANT.ps_pa / 2.0)


def test_stuck_ram_stays_exactly_still():
    sc = Scenario(PLANT, duration_s=6.0)
    b = simulate(sc, 0, 0, range(2), truth=True)
    fst = PLANT.f_stick_n * b.trials["friction_factor"].to_numpy()
    for j in range(2):
        x = b.truth["x_true_m"][j]
        v = b.truth["v_true_mps"][j]
        fa = PLANT.area_m2 * (b.truth["p1_true_pa"][j] - b.truth["p2_true_pa"][j])
        stuck = v == 0.0
        assert 0.01 < stuck.mean() < 0.5, "the sine input should stick the ram at each reversal"
        # Within every run of stuck samples, x is constant bit for bit.
        idx = np.nonzero(stuck[1:] & stuck[:-1])[0]
        assert np.all(x[idx + 1] == x[idx])
        # Stuck with |f_a| clearly below f_st at both ends of a period: still stuck after it.
        calm = stuck[:-1] & (np.abs(fa[:-1]) < 0.99 * fst[j]) & (np.abs(fa[1:]) < 0.99 * fst[j])
        assert calm.sum() > 50
        k = np.nonzero(calm)[0]
        assert np.all(v[k + 1] == 0.0)
        assert np.all(x[k + 1] == x[k])
        # Moving (not stuck) only after |f_a| has reached f_st: a sample that starts a slip run
        # after a stuck one has seen |f_a| >= f_st somewhere in the period (checked at the end).
        starts = np.nonzero(stuck[:-1] & ~stuck[1:])[0]
        assert starts.size > 0
        assert np.all(np.abs(fa[starts + 1]) >= 0.95 * fst[j])


@pytest.mark.parametrize("kind", [None, "external_1", "external_2", "internal"])
def test_pressures_stay_within_supply_and_tank(kind):
    leaks = () if kind is None else (Leak(kind, HIGH[kind]),)
    sc = Scenario(PLANT, leaks=leaks)
    b = simulate(sc, 0, 0, range(2), truth=True)
    ps = b.trials["ps_pa"].to_numpy()[:, None]
    tol = 100.0  # Pa: integrator tolerance
    for name in ("p1_true_pa", "p2_true_pa"):
        p = b.truth[name]
        assert np.all(np.isfinite(p))
        assert np.all(p <= ps + tol), (name, float((p - ps).max()))
        assert np.all(p >= PLANT.pe_pa - tol), (name, float((PLANT.pe_pa - p).max()))


@pytest.mark.parametrize("kind", ["external_1", "external_2", "internal"])
@pytest.mark.parametrize("profile,onset", [("step", 1.0), ("step", 1.00025), ("ramp", 0.5)])
def test_leak_flows_zero_before_onset_and_labels(kind, profile, onset):
    lk = Leak(kind, HIGH[kind], onset_s=onset, profile=profile, ramp_s=0.5)
    sc = Scenario(PLANT, duration_s=2.0, leaks=(lk,))
    b = simulate(sc, 0, 0, range(2), truth=True)
    before = b.t_s < onset
    assert before.any() and (~before).any()
    for name in FLOW.values():
        q = b.truth[name]
        assert np.all(q[:, before] == 0.0), name
        if name != FLOW[kind]:
            assert np.all(q == 0.0), name
    q = b.truth[FLOW[kind]]
    assert np.all(q[:, b.t_s > onset + (0.01 if profile == "ramp" else 0.0)] != 0.0)
    assert b.label.dtype == np.int8
    assert np.all(b.label[:, before] == 0)
    assert np.all(b.label[:, ~before] == CODE[kind])
    assert list(b.trials["fault_kind"]) == [kind, kind]
    assert np.all(b.trials["mean_leak_lpm"] > 0)
    healthy = simulate(Scenario(PLANT, duration_s=2.0), 0, 0, range(2))
    assert np.all(healthy.label == 0)


def _before_onset_equal(onset, include_onset):
    """Truth of a faulty trial equals the healthy trial's up to (and maybe at) the onset."""
    base = Scenario(PLANT, duration_s=1.2)
    faulty = Scenario(PLANT, duration_s=1.2, leaks=(Leak("external_1", HIGH["external_1"], onset_s=onset),))
    h = simulate(base, 0, 0, [0], truth=True).truth
    f = simulate(faulty, 0, 0, [0], truth=True).truth
    t = np.arange(h["x_true_m"].shape[1]) / base.sample_rate_hz
    sel = t <= onset if include_onset else t < onset
    for name in ("xsp_true_m", "p1_true_pa", "p2_true_pa", "x_true_m", "v_true_mps"):
        assert np.array_equal(h[name][:, sel], f[name][:, sel]), name


@pytest.mark.parametrize("onset", [1.0, 1.00025, 1.0003333])
def test_leak_does_not_act_before_onset(onset):
    _before_onset_equal(onset, include_onset=False)


def test_state_at_onset_sample_is_untouched_by_the_leak():
    # Onsets at ten successive sample times: whether the last stage of the step that ends at
    # the onset lands on or just before it depends on rounding, so some of them catch it at any
    # sub-step.
    for k in range(1000, 1010):
        _before_onset_equal(k * (1.0 / 1000.0), include_onset=True)


def test_same_seed_bit_identical():
    sc = Scenario(PLANT, duration_s=2.0, leaks=(Leak("internal", HIGH["internal"], onset_s=1.0),))
    a = simulate(sc, 7, 1, [0, 3], truth=True)
    b = simulate(sc, 7, 1, [0, 3], truth=True)
    for name in ("u_v", "x_m", "p1_pa", "p2_pa", "label"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in a.truth:
        assert np.array_equal(a.truth[name], b.truth[name]), name
    assert a.trials.equals(b.trials)
    # Trial 3 alone is trial 3 of the batch.
    c = simulate(sc, 7, 1, [3], truth=True)
    assert np.array_equal(c.p1_pa[0], a.p1_pa[1])
    assert np.array_equal(c.truth["p2_true_pa"][0], a.truth["p2_true_pa"][1])


def test_other_seed_changes_noise_not_truth_without_variability():
    sc = Scenario(PLANT, duration_s=1.0, variability=NONE_VAR)
    a = simulate(sc, 0, 0, [0], truth=True)
    b = simulate(sc, 1, 0, [0], truth=True)
    for name in a.truth:
        assert np.array_equal(a.truth[name], b.truth[name]), name
    assert not np.array_equal(a.p1_pa, b.p1_pa)
    assert not np.array_equal(a.p2_pa, b.p2_pa)
    assert np.array_equal(a.x_m, b.x_m)  # quantised truth, no noise
    # With variability the seed moves the plant too.
    scv = Scenario(PLANT, duration_s=1.0)
    av = simulate(scv, 0, 0, [0], truth=True)
    bv = simulate(scv, 1, 0, [0], truth=True)
    assert not np.array_equal(av.truth["p1_true_pa"], bv.truth["p1_true_pa"])


def test_common_random_numbers_across_faults():
    onset = 1.0
    healthy = Scenario(PLANT, duration_s=2.0)
    faulty = Scenario(PLANT, duration_s=2.0, leaks=(Leak("internal", HIGH["internal"], onset_s=onset),))
    h = simulate(healthy, 3, 2, range(3), truth=True)
    f = simulate(faulty, 3, 2, range(3), truth=True)
    cols = ["x0_m", "beta_pa", "friction_factor", "ps_pa"]
    assert h.trials[cols].equals(f.trials[cols])
    assert np.array_equal(h.u_v, f.u_v)
    before = h.t_s < onset
    for meas, true in (("p1_pa", "p1_true_pa"), ("p2_pa", "p2_true_pa")):
        eh = getattr(h, meas) - h.truth[true]
        ef = getattr(f, meas) - f.truth[true]
        # Same noise realisation: identical before onset (same truth), and after it equal up to
        # the float32 rounding of the measured value (|p| < 2e7 Pa: ulp/2 = 1 Pa).
        assert np.array_equal(eh[:, before], ef[:, before])
        np.testing.assert_allclose(eh, ef, atol=1.0, rtol=0)
        assert np.std(eh[:, ~before] - ef[:, ~before]) < 1.0
    assert not np.array_equal(h.truth["p1_true_pa"], f.truth["p1_true_pa"])
    # Different trials have different noise.
    assert not np.array_equal(h.p1_pa[0] - h.truth["p1_true_pa"][0], h.p1_pa[1] - h.truth["p1_true_pa"][1])


@pytest.mark.parametrize("kind,stop,window", [("external_1", "x_min_m", (31.0, 35.0)),
                                               ("external_2", "x_max_m", (29.5, 32.5))])
def test_high_external_leak_drifts_to_end_stop(kind, stop, window):
    """docs/model.md#end-stop-contact: external_1 high reaches x_min at ~33.8 s, external_2 high x_max
    at ~30.8 s (the exact time depends on the start position: one 2 s cycle apart)."""
    sc = Scenario(PLANT, leaks=(Leak(kind, HIGH[kind]),))
    b = simulate(sc, 0, 0, range(3), truth=True)
    x_stop = getattr(PLANT, stop)
    for j in range(3):
        x = b.truth["x_true_m"][j]
        assert np.all((x >= PLANT.x_min_m) & (x <= PLANT.x_max_m))
        t_c = b.trials["end_stop_s"].iloc[j]
        assert np.isfinite(t_c) and window[0] < t_c < window[1], t_c
        at = np.nonzero(x == x_stop)[0]
        assert at.size > 0
        k = at[0]
        # First sample on the stop is the first sample at or after the contact time.
        assert b.t_s[k - 1] < t_c <= b.t_s[k] + 1e-12
        assert b.truth["v_true_mps"][j, k] == 0.0
    healthy = simulate(Scenario(PLANT), 0, 0, [0])
    assert np.isnan(healthy.trials["end_stop_s"].iloc[0])


# --- onsets drawn per trial from a range, and the dev/test seed namespaces -------------------

def _sha(b) -> str:
    """sha256 of a batch's measured signals, labels and trials table (no truth)."""
    import hashlib
    m = hashlib.sha256()
    for a in (b.u_v, b.x_m, b.p1_pa, b.p2_pa, b.label):
        m.update(np.ascontiguousarray(a).tobytes())
    m.update(b.trials.to_csv(index=False).encode())
    return m.hexdigest()


# Captured from `simulate` before onset ranges and splits existed: 16 s trials of the default
# scenario, seed 0 (internal leak 8.854e-12 m^3/(s Pa) at 12 s, role 2, trials 0 and 3;
# healthy, role 5, trial 1), at the sub-step they were captured at (the `Scenario` default then).
# Today's seeds are now the dev split's.
CAPTURED_SUBSTEP_S = 1.0e-4
BEFORE_RANGES = {"faulty": "93b3ff274af394d975b928a4ebcf8ab686908d8fa8965a76cfad209063b5e4bc",
                 "healthy": "8c3a3d80650bc198f19ef0b3e879ca890f9f597050b968e0c77693d80d844599"}
RANGE = (11.0, 13.5)


def _internal(onset):
    return Scenario(PLANT, duration_s=16.0, substep_s=CAPTURED_SUBSTEP_S,
                    leaks=(Leak("internal", 8.854e-12, onset_s=onset),))


def test_a_fixed_onset_and_the_dev_split_give_the_trials_of_before():
    assert _sha(simulate(_internal(12.0), 0, 2, [0, 3])) == BEFORE_RANGES["faulty"]
    assert _sha(simulate(_internal(12.0), 0, 2, [0, 3], split="dev")) == BEFORE_RANGES["faulty"]
    assert _sha(simulate(Scenario(PLANT, duration_s=16.0, substep_s=CAPTURED_SUBSTEP_S), 0, 5, [1],
                         split="dev")) == BEFORE_RANGES["healthy"]


def test_a_degenerate_range_gives_the_trials_of_its_fixed_onset():
    a, b = simulate(_internal(12.0), 0, 2, [0, 3]), simulate(_internal([12.0, 12.0]), 0, 2, [0, 3])
    assert _sha(a) == _sha(b)  # the draw takes nothing from the simulation's streams


def test_range_onsets_are_drawn_per_trial_within_the_range_and_label_each_trial():
    b = simulate(_internal(list(RANGE)), 0, 2, range(6))
    onsets = b.trials["onset_s"].to_numpy()
    assert np.all((onsets >= RANGE[0]) & (onsets <= RANGE[1]))
    assert len(set(onsets)) == 6  # one draw per trial
    for j, onset in enumerate(onsets):  # each trial's label starts at its own onset
        assert b.label[j][b.t_s < onset].max() == 0 and np.all(b.label[j][b.t_s >= onset] == CODE["internal"])
    # the noise and deviations are those of the fixed-onset trials (common random numbers)
    fixed = simulate(_internal(12.0), 0, 2, range(6))
    np.testing.assert_array_equal(b.trials["beta_pa"], fixed.trials["beta_pa"])
    np.testing.assert_array_equal(b.u_v, fixed.u_v)


def test_a_trials_drawn_onset_is_independent_of_the_number_of_trials():
    few = simulate(_internal(list(RANGE)), 0, 2, [2])
    many = simulate(_internal(list(RANGE)), 0, 2, range(5))
    assert few.trials["onset_s"].iloc[0] == many.trials["onset_s"].iloc[2]
    assert _sha(few) == _sha(many.select(2))


@pytest.mark.parametrize("onset", [[13.0, 12.0], [-1.0, 12.0], [12.0, 16.0], [12.0], [12.0, "x"]])
def test_bad_onset_ranges_are_refused_naming_the_key(onset):
    from datasets.errors import ConfigError
    with pytest.raises(ConfigError) as e:
        _internal(onset)
    assert e.value.key == "fault.onset_s" and "\n" not in str(e.value)


def test_dev_and_test_splits_draw_from_disjoint_streams_for_every_role():
    from benchmark.protocol import ROLE_NAMES
    from datasets.simulator import SPLITS, condition_stream, draw_stream, trial_streams

    def states(split):
        out = []
        for role in ROLE_NAMES:
            for i in range(3):
                gens = [*trial_streams(0, role, i, split), condition_stream(0, role, i, split),
                        draw_stream(0, role, i, split)]
                out += [g.bit_generator.state["state"]["state"] for g in gens]
        return out
    dev, test = states("dev"), states("test")
    assert len(set(dev)) == len(dev) and len(set(test)) == len(test)
    assert not set(dev) & set(test)
    assert SPLITS == ("dev", "test")
    a = simulate(_internal(12.0), 0, 2, [0, 3], split="test")
    assert _sha(a) != BEFORE_RANGES["faulty"]
    assert not np.array_equal(a.p1_pa, simulate(_internal(12.0), 0, 2, [0, 3], split="dev").p1_pa)
    with pytest.raises(ValueError):
        simulate(_internal(12.0), 0, 2, [0], split="train")
