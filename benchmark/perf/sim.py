"""The simulator's figures: cost, memory, and accuracy against the solve_ivp reference.

`measure()` returns a flat dict:

- `default_substep_s`: the sub-step of the configured scenario (`python -m benchmark`'s healthy
  trials with no override: conf/scenario/, conf/plant/ and the rest of the root config), which
  every figure without a substep tag uses;
- `sim_cpu_ms_per_trial`: the headline figure, CPU (time.process_time, all threads) per 40 s
  trial of that scenario amortised over 64 trials in one `simulate` call, sensors and noise
  included (`cpu_s_64_trials` / 64), against `target_sim_cpu_ms_per_trial` (8 ms); `sim_rms_p_pa`
  and `sim_max_x_m`: its accuracy, the `stable40` figures at the default sub-step;
- `cpu_ms_per_trial`: CPU per trial of the same scenario, one trial per `simulate` call (so it
  includes the per-call overhead: input, noise, trials table), best of `n_cpu_trials` after a
  warm-up (the least disturbed by other load on the machine);
- `cpu_ms_per_trial_<h>` and `kernel_cpu_ms_per_trial_<h>` for each tested sub-step <h>
  (e.g. `0.5ms`): the same through `simulate`, and the numba kernel alone
  (`kernel.simulate_trial` on the nominal plant);
- `wall_s_64_trials`, `cpu_s_64_trials`: one `simulate` of 64 trials (default sub-step, on
  `n_threads` numba threads);
- `peak_mb_64_trials`, `peak_mb_128_trials`, `peak_ratio_128_to_64`, `peak_mb_per_extra_trial`:
  tracemalloc peak of `simulate` (measurements only, as a sweep calls it) for 64 and 128 trials.
  Growth is affine: a fixed workspace of one kernel chunk (`simulator.CHUNK` trials of float64
  states and flows) plus the float32 measurements and int8 labels of every trial; memory does
  not depend on the sub-step, so this uses the largest one tested, to be quick; `maxrss_mb`;
- accuracy against `datasets.reference.reference_trajectory` (no deviations, no noise), for each
  sub-step <h>: `stable40_rms_p_pa_<h>`, `stable40_max_p_pa_<h>`, `stable40_max_x_m_<h>` over
  the full 40 s healthy `paper_stable` trial; `ext1high40_*` the same with the external_1 high
  leak (3.334e-12, onset 18 s), which drifts onto x_min at ~32 s (end-stop contact for the last
  8 s), also `ext1high40_end_stop_err_s_<h>`; `paper4_*` over 4 s on plant `paper` (the
  limit-cycle plant: reported, not gated); `ref_cpu_s_*` the reference's cost; the gate:
  `gate_rms_p_pa` (5e3) and `gate_max_x_m` (1e-5).

`measure_conditions()` (the operating conditions): `cpu_ms_per_trial_default` and, for each operating-condition
axis on (one at a time, the conf/ defaults of its group) and for a sensor bias and a supply drop
(`fault=bias_p1`, `fault=supply_drop`, which take the same per-sample kernel path),
`cpu_ms_per_trial_<axis>=<kind>` and its ratio to the default `ratio_<axis>=<kind>` (target `target_condition_ratio`, 1.2); the same
best-of-n protocol as `cpu_ms_per_trial`.

Reports, never asserts. The reference costs about 30-40 s of CPU per 40 s trajectory.
"""
from __future__ import annotations

import dataclasses
import gc
import resource
import time
import tracemalloc

import numpy as np

SUBSTEPS = (1.0e-4, 2.5e-4, 5.0e-4, 1.0e-3)
GATE_RMS_P_PA = 5.0e3
GATE_MAX_X_M = 1.0e-5
TARGET_CPU_MS = 8.0  # the goal for sim_cpu_ms_per_trial (CPU ms per 40 s trial)
EXT1_HIGH = 3.334e-12


def _tag(h: float) -> str:
    return f"{h * 1e3:g}ms"


def _kernel_cpu_ms(scenario, h: float, repeats: int) -> float:
    """CPU ms of the bare kernel on one nominal trial of `scenario` at sub-step h."""
    from datasets import kernel as K
    from datasets.signals import make_input
    from datasets.simulator import pack_leaks, pack_params

    n = scenario.n_samples
    t_s = np.arange(n) * scenario.dt_s
    u = make_input(scenario.signal_kind, dict(scenario.signal_params), t_s, None)
    P = pack_params(scenario.plant)
    L = pack_leaks(scenario.leaks)
    ps = scenario.plant.ps_pa
    y0 = np.array([0.0, 0.0, ps / 2, ps / 2, scenario.x0_m, 0.0])
    rec, flows, state = np.empty((5, n)), np.empty((3, n)), np.empty(1)
    K.simulate_trial(u, scenario.dt_s, h, P, L, y0, rec, flows, state)  # compile / load cache
    times = []
    for _ in range(repeats):
        c0 = time.process_time()
        K.simulate_trial(u, scenario.dt_s, h, P, L, y0, rec, flows, state)
        times.append(time.process_time() - c0)
    return min(times) * 1e3


def _simulate_cpu_ms(scenario, repeats: int) -> float:
    from datasets.simulator import simulate

    simulate(scenario, 0, 0, [0])  # warm-up
    times = []
    for i in range(repeats):
        c0 = time.process_time()
        simulate(scenario, 0, 0, [i])
        times.append(time.process_time() - c0)
    return min(times) * 1e3


def _peak_mb(scenario, n_trials: int) -> float:
    from datasets.simulator import simulate

    gc.collect()
    tracemalloc.start()
    tracemalloc.reset_peak()
    batch = simulate(scenario, 0, 0, range(n_trials))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del batch
    gc.collect()
    return peak / 2 ** 20


def _accuracy(prefix: str, scenario, horizon_s: float, substeps, out: dict, end_stop=False):
    from datasets.reference import compare, reference_trajectory
    from datasets.simulator import simulate

    c0 = time.process_time()
    ref = reference_trajectory(scenario, horizon_s)
    out[f"ref_cpu_s_{prefix}"] = time.process_time() - c0
    out[f"ref_events_{prefix}"] = int(ref["n_events"])
    if end_stop:
        out[f"{prefix}_ref_end_stop_s"] = float(ref["end_stop_s"])
    for h in substeps:
        sc = dataclasses.replace(scenario, substep_s=h)
        b = simulate(sc, 0, 0, [0], truth=True)
        err = compare(b.truth, ref)
        tag = _tag(h)
        out[f"{prefix}_rms_p_pa_{tag}"] = err["rms_p_pa"]
        out[f"{prefix}_max_p_pa_{tag}"] = err["max_p_pa"]
        out[f"{prefix}_max_x_m_{tag}"] = err["max_x_m"]
        if end_stop:
            out[f"{prefix}_end_stop_err_s_{tag}"] = float(b.trials["end_stop_s"].iloc[0]) - float(ref["end_stop_s"])


def measure(n_cpu_trials: int = 3, substeps=SUBSTEPS, accuracy: bool = True,
            with_leak: bool = True, paper_horizon_s: float = 4.0) -> dict:
    import numba

    from benchmark.compose import compose_job
    from datasets.faults import Leak
    from datasets.plant import load_plant
    from datasets.scenario import Noise, Scenario, Variability
    from datasets.simulator import simulate

    stable = load_plant("paper_stable")
    default = compose_job(())[0].healthy
    h0 = default.substep_s
    substeps = tuple(sorted(set(substeps) | {h0}))  # the default's figures are always measured
    out = {"default_substep_s": h0, "n_threads": numba.get_num_threads(),
           "target_sim_cpu_ms_per_trial": TARGET_CPU_MS}

    # Cost.
    out["cpu_ms_per_trial"] = _simulate_cpu_ms(default, n_cpu_trials)
    for h in substeps:
        sc = dataclasses.replace(default, substep_s=h)
        out[f"cpu_ms_per_trial_{_tag(h)}"] = (out["cpu_ms_per_trial"] if h == h0
                                              else _simulate_cpu_ms(sc, n_cpu_trials))
        out[f"kernel_cpu_ms_per_trial_{_tag(h)}"] = _kernel_cpu_ms(sc, h, n_cpu_trials)
    simulate(default, 0, 0, range(2))
    w0, c0 = time.perf_counter(), time.process_time()
    simulate(default, 0, 0, range(64))
    out["wall_s_64_trials"] = time.perf_counter() - w0
    out["cpu_s_64_trials"] = time.process_time() - c0
    out["sim_cpu_ms_per_trial"] = out["cpu_s_64_trials"] / 64 * 1e3

    # Memory (independent of the sub-step: use the largest tested, for speed).
    quick = dataclasses.replace(default, substep_s=max(substeps))
    out["peak_mb_64_trials"] = _peak_mb(quick, 64)
    out["peak_mb_128_trials"] = _peak_mb(quick, 128)
    out["peak_ratio_128_to_64"] = out["peak_mb_128_trials"] / out["peak_mb_64_trials"]
    out["peak_mb_per_extra_trial"] = (out["peak_mb_128_trials"] - out["peak_mb_64_trials"]) / 64
    out["maxrss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    # Accuracy against the reference.
    if accuracy:
        exact = dict(noise=Noise(0.0, 0.0), variability=Variability(0.0, 0.0, 0.0, 0.0))
        out["gate_rms_p_pa"] = GATE_RMS_P_PA
        out["gate_max_x_m"] = GATE_MAX_X_M
        _accuracy("stable40", Scenario(stable, **exact), 40.0, substeps, out)
        out["sim_rms_p_pa"] = out[f"stable40_rms_p_pa_{_tag(h0)}"]
        out["sim_max_x_m"] = out[f"stable40_max_x_m_{_tag(h0)}"]
        if with_leak:
            sc = Scenario(stable, leaks=(Leak("external_1", EXT1_HIGH, onset_s=18.0),), **exact)
            _accuracy("ext1high40", sc, 40.0, substeps, out, end_stop=True)
        paper = Scenario(load_plant("paper"), duration_s=paper_horizon_s, **exact)
        _accuracy(f"paper{paper_horizon_s:g}", paper, paper_horizon_s, substeps, out)
    return out


TARGET_CONDITION_RATIO = 1.2


def condition_cases() -> dict:
    """'<axis>=<kind>' -> (Conditions with that one axis on, with its conf/<axis>/<kind>.yaml
    values, ()), then 'fault=<kind>' -> (default Conditions, the non-leak fault of
    conf/fault/<kind>.yaml): the cases that take the kernel's per-sample path."""
    from omegaconf import OmegaConf

    from datasets.conditions import Conditions, conditions_from_config
    from datasets.faults_config import faults_from_config
    from datasets.plant import CONF_DIR, load_plant

    cases = {}
    for axis, kinds in (("load", ("spring", "mass", "force")), ("control", ("position",)),
                        ("drift", ("thermal",))):
        for kind in kinds:
            data = OmegaConf.to_container(OmegaConf.load(CONF_DIR / axis / f"{kind}.yaml"))
            cases[f"{axis}={kind}"] = (conditions_from_config({axis: data}), ())
    plant = load_plant("paper_stable")
    for kind in ("bias_p1", "supply_drop"):
        data = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "fault" / f"{kind}.yaml"))
        cases[f"fault={kind}"] = (Conditions(), faults_from_config(data, plant)[1])
    return cases


def measure_conditions(n_cpu_trials: int = 5) -> dict:
    from benchmark.compose import compose_job

    default = compose_job(())[0].healthy  # the configured scenario, as `measure` takes it
    out = {"target_condition_ratio": TARGET_CONDITION_RATIO,
           "cpu_ms_per_trial_default": _simulate_cpu_ms(default, n_cpu_trials)}
    for name, (cond, nonleak) in condition_cases().items():
        ms = _simulate_cpu_ms(dataclasses.replace(default, conditions=cond, nonleak_faults=nonleak),
                              n_cpu_trials)
        out[f"cpu_ms_per_trial_{name}"] = ms
        out[f"ratio_{name}"] = ms / out["cpu_ms_per_trial_default"]
    return out


if __name__ == "__main__":
    import sys

    if "--conditions" in sys.argv[1:]:
        for key, value in measure_conditions().items():
            print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
        raise SystemExit(0)
    for key, value in measure().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
