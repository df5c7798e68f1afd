"""The numba kernel against the independent solve_ivp reference (`datasets.reference`).

Gate (at the configured default sub-step, conf/scenario/'s `substep_s`: the one every job runs
at, not the `Scenario` dataclass's finer 0.1 ms): rms pressure error < 5e3 Pa and max position
error < 1e-5 m over the horizon. The scenarios have no trial deviations and no noise, so the
simulator's truth is the reference's trajectory.
"""
import math

import numpy as np
import pytest

from benchmark.compose import compose_config
from datasets.faults import Leak
from datasets.plant import load_plant
from datasets.reference import compare, reference_trajectory
from datasets.scenario import Noise, Scenario, Variability
from datasets.simulator import simulate

PLANT = load_plant("paper_stable")
SUBSTEP_S = float(compose_config(()).scenario.substep_s)  # `python -m benchmark`'s default
EXACT = dict(noise=Noise(0.0, 0.0), variability=Variability(0.0, 0.0, 0.0, 0.0), substep_s=SUBSTEP_S)
RMS_P_GATE_PA = 5.0e3
MAX_X_GATE_M = 1.0e-5
TOWARD_X_MIN = (("amplitude_v", 3.0), ("frequency_hz", 0.5), ("phase_rad", math.pi))

CASES = {
    # 3 s of the default input: two reversals, each with a stick phase.
    "healthy": (Scenario(PLANT, duration_s=3.0, **EXACT), 3.0),
    # external_1 at 3x the Table 2 high level, step onset at a sample time.
    "external_1": (Scenario(PLANT, duration_s=2.5, leaks=(Leak("external_1", 1.0e-11, onset_s=1.0),),
                            **EXACT), 2.5),
    # Start near x_min and drive toward it: inelastic contact at 0.28 s, held until the input
    # reverses at 1 s, then break-away from the stop.
    "end_stop": (Scenario(PLANT, duration_s=1.5, x0_m=0.03, signal_params=TOWARD_X_MIN, **EXACT), 1.5),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    sc, horizon = CASES[request.param]
    ref = reference_trajectory(sc, horizon)
    batch = simulate(sc, 0, 0, [0], truth=True)
    return request.param, sc, ref, batch


def test_default_substep_is_what_the_cases_use(case):
    name, sc, ref, batch = case
    assert sc.substep_s == SUBSTEP_S


def test_kernel_matches_reference(case):
    name, sc, ref, batch = case
    err = compare(batch.truth, ref)
    assert err["rms_p_pa"] < RMS_P_GATE_PA, (name, sc.substep_s, err)
    assert err["max_x_m"] < MAX_X_GATE_M, (name, sc.substep_s, err)


def test_mode_and_contact_agree(case):
    name, sc, ref, batch = case
    # Stuck samples (v exactly 0) agree except within a sample of a switch.
    s_ref = ref["v_true_mps"] == 0.0
    s_sim = batch.truth["v_true_mps"][0] == 0.0
    assert s_ref.any()
    disagree = np.nonzero(s_ref != s_sim)[0]
    near_switch = np.zeros_like(s_ref)
    sw = np.nonzero(s_ref[1:] != s_ref[:-1])[0]
    for k in sw:
        near_switch[max(k - 1, 0):k + 3] = True
    assert np.all(near_switch[disagree]), disagree
    t_ref = float(ref["end_stop_s"])
    t_sim = float(batch.trials["end_stop_s"].iloc[0])
    if name == "end_stop":
        assert math.isfinite(t_ref) and abs(t_sim - t_ref) < 1e-6, (t_sim, t_ref)
        assert np.all(ref["x_true_m"] >= PLANT.x_min_m)
    else:
        assert math.isnan(t_ref) and math.isnan(t_sim)


def test_reference_closed_spool_leak_is_exact():
    """The reference on its own: spool closed, laminar external_1 leak from t = 0, ram stuck:
    p1 = pe + (p1_0 - pe) exp(-beta k t / V1) until break-away."""
    k = 3.334e-12
    sc = Scenario(PLANT, duration_s=0.1, signal_params=(("amplitude_v", 0.0),),
                  leaks=(Leak("external_1", k, onset_s=0.0),), **EXACT)
    ref = reference_trajectory(sc, 0.1)
    stuck = np.nonzero(ref["v_true_mps"] != 0.0)[0]
    kb = int(stuck[0])
    assert kb > 10
    V1 = PLANT.v1_0_m3 + PLANT.area_m2 * (sc.x0_m - PLANT.x_min_m)
    pred = PLANT.pe_pa + (PLANT.ps_pa / 2 - PLANT.pe_pa) * np.exp(-PLANT.beta_pa * k * ref["t_s"][:kb] / V1)
    np.testing.assert_allclose(ref["p1_true_pa"][:kb], pred, rtol=1e-8)
    assert np.all(ref["x_true_m"][:kb] == sc.x0_m)
    assert np.all(ref["p2_true_pa"][:kb] == PLANT.ps_pa / 2)
