"""`simulate`: labelled trials of a scenario, from their seeds, through the numba kernel.

Trial i of role r under seed s draws everything random from `SeedSequence([s, r, i])` (in the
`dev` split; `test` appends a word: `trial_entropy`), spawned into three independent streams:
plant deviations, input (for `signal=random`), sensor noise. So trial i has the same deviations
and noise whatever its fault kind, level or input (common random numbers), and
`variability=none` changes only the noise between seeds. Operating conditions
(`datasets.conditions`: load, control, drift) draw from a fourth child of the same
SeedSequence (`condition_stream`), leaving the first three unchanged; with all of them off a
trial takes exactly the original kernel path (bit-identical, same cache key). A fault onset
given as a range is drawn per trial from a sequence of its own (`draw_stream`), so a fixed
onset's trials are unchanged by it. A non-leak fault (`datasets.faults.NonLeakFault`) acts on
the sensors after integration (a bias) or on the supply-pressure schedule (a supply drop), so
its trial takes the kernel path that reads that schedule, as operating conditions do.
"""
from __future__ import annotations

import sys
import time

import numpy as np
import pandas as pd

from . import kernel as K
from .batch import TrialBatch
from .faults import CODES
from .plant import PlantParams
from .scenario import Scenario
from .signals import RANDOM_SIGNALS, make_input

CHUNK = 64  # trials per kernel call: bounds the float64 truth arrays in memory
M3PS_TO_LPM = 6.0e4


def pack_params(p: PlantParams, beta=None, ps=None, friction=1.0) -> np.ndarray:
    """The kernel's per-trial parameter vector (layout `kernel.P_*`)."""
    P = np.empty(K.N_PARAMS)
    P[K.P_A] = p.area_m2
    P[K.P_M] = p.mass_kg
    P[K.P_XMIN] = p.x_min_m
    P[K.P_XMAX] = p.x_max_m
    P[K.P_D] = p.viscous_nspm * friction
    P[K.P_FSL] = p.f_slip_n * friction
    P[K.P_FST] = p.f_stick_n * friction
    P[K.P_ASTR] = p.stribeck_mps
    P[K.P_KSP] = p.valve_gain_mpv
    P[K.P_WN] = p.wn_radps
    P[K.P_DM] = p.damping
    P[K.P_V10] = p.v1_0_m3
    P[K.P_V20] = p.v2_0_m3
    P[K.P_PS] = p.ps_pa if ps is None else ps
    P[K.P_PE] = p.pe_pa
    P[K.P_BETA] = p.beta_pa if beta is None else beta
    P[K.P_KV] = p.valve_coeff
    P[K.P_KL] = 0.0    # no external load (datasets.conditions sets these)
    P[K.P_XL0] = 0.0
    P[K.P_FEXT] = 0.0
    return P


def pack_leaks(leaks) -> np.ndarray:
    """The kernel's leak table (L, N_LEAKF); at least one row (kind 0 = no leak)."""
    L = np.zeros((max(1, len(leaks)), K.N_LEAKF))
    for j, lk in enumerate(leaks):
        L[j, K.L_KIND] = lk.code
        L[j, K.L_COEF] = lk.coefficient_m3pspa
        L[j, K.L_ONSET] = lk.onset_s
        L[j, K.L_PROFILE] = 1.0 if lk.profile == "ramp" else 0.0
        L[j, K.L_RAMP] = lk.ramp_s
        L[j, K.L_LAW] = 1.0 if lk.law == "orifice" else 0.0
        L[j, K.L_SQDP] = np.sqrt(lk.orifice_dp_pa)
    return L


# The seed namespaces. `dev` is the one every trial had before splits existed ([seed, role, i]);
# `test` appends a word. SeedSequence pads its entropy with zeros to four words, so a 0 would
# alias `dev` ([s, r, i] == [s, r, i, 0]); 1 cannot, and no `dev` entropy has a fourth word 1
# (the draw stream's is DRAW_STREAM = 99).
SPLITS = ("dev", "test")
SPLIT_WORDS = {"dev": (), "test": (1,)}
DRAW_STREAM = 99  # the last entropy word of a trial's draw stream (onsets, training coefficients)


def trial_entropy(seed: int, role: int, index: int, split: str = "dev") -> list[int]:
    """The SeedSequence entropy of trial `index` of `role` under `seed` in `split`."""
    if split not in SPLIT_WORDS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}, not {split!r}")
    return [int(seed), int(role), int(index), *SPLIT_WORDS[split]]


def trial_streams(seed: int, role: int, index: int, split: str = "dev"):
    """The three independent generators of one trial: deviations, input, noise."""
    ss = np.random.SeedSequence(trial_entropy(seed, role, index, split))
    return [np.random.default_rng(s) for s in ss.spawn(3)]


def condition_stream(seed: int, role: int, index: int, split: str = "dev"):
    """The trial's fourth generator, for its operating conditions (datasets.conditions): the
    fourth child of the same SeedSequence (children are keyed by their index, so the first three
    are exactly `trial_streams`'s and adding this stream changes none of them)."""
    ss = np.random.SeedSequence(trial_entropy(seed, role, index, split))
    return np.random.default_rng(ss.spawn(4)[3])


def supply_sensor_stream(seed: int, role: int, index: int, split: str = "dev"):
    """The trial's fifth generator, for the added supply-pressure transducer's noise
    (`sensors=supply_pressure`): the fifth child of the trial's SeedSequence, so adding the
    sensor changes none of the other channels."""
    ss = np.random.SeedSequence(trial_entropy(seed, role, index, split))
    return np.random.default_rng(ss.spawn(5)[4])


def draw_stream(seed: int, role: int, index: int, split: str = "dev"):
    """The trial's generator for what the protocol draws per trial (an onset from a range; a
    training trial's coefficient and onset): `SeedSequence(entropy + [DRAW_STREAM])`, a sequence
    of its own, so drawing from it changes none of the simulation's streams."""
    return np.random.default_rng(np.random.SeedSequence(
        trial_entropy(seed, role, index, split) + [DRAW_STREAM]))


def _fixed_onsets(faults, rng_of) -> tuple:
    """`faults` with fixed onsets: each range takes one uniform draw from ``rng_of()`` (called
    once, only when a range is present), in the order of `faults`; faults given the same range
    share its draw, so leaks configured together (`fault.with_internal`) start together."""
    if not any(f.drawn for f in faults):
        return tuple(faults)
    rng = rng_of()
    drawn = {}
    out = []
    for f in faults:
        if f.drawn:
            r = f.onset_range_s
            if r not in drawn:
                drawn[r] = rng.uniform(*r)
            f = f.at(drawn[r])
        out.append(f)
    return tuple(out)


def trial_leaks(leaks, seed: int, role: int, index: int, split: str = "dev") -> tuple:
    """The leaks of one trial with fixed onsets (s): a leak whose onset is a range (lo, hi) takes
    a uniform draw from the trial's `draw_stream` (in the order of `leaks`; leaks of one range
    share a draw); a fixed onset draws nothing. Trial i's onsets therefore depend on its seed,
    role, index and split only, not on how many trials are simulated or in which chunk."""
    return _fixed_onsets(leaks, lambda: draw_stream(seed, role, index, split))


def trial_faults(scenario: Scenario, seed: int, role: int, index: int, split: str = "dev"):
    """(leaks, non-leak faults) of one trial with fixed onsets (s), each drawn as `trial_leaks`
    draws: a scenario holds leaks or a non-leak fault, so a bias with the onset range of a leak
    starts on trial i when that leak would (the kinds are compared on matched onsets)."""
    return (trial_leaks(scenario.leaks, seed, role, index, split),
            trial_leaks(scenario.nonleak_faults, seed, role, index, split))


def activation(fault, t_s: np.ndarray) -> np.ndarray:
    """a(t) (n,) of a fault with a fixed onset at the sample times: 0 before onset, then 1
    (step) or (t - onset) / ramp_s up to 1 (ramp)."""
    after = t_s >= fault.onset_s
    if fault.profile == "ramp":
        return np.where(after, np.minimum((t_s - fault.onset_s) / fault.ramp_s, 1.0), 0.0)
    return after.astype(np.float64)


def draw_deviations(scenario: Scenario, rng) -> dict:
    """Plant deviations of one trial: four uniforms on [-1, 1] always drawn (so spreads of zero
    leave the noise stream untouched), scaled by the scenario's spreads."""
    u = rng.uniform(-1.0, 1.0, size=4)
    var = scenario.variability
    p = scenario.plant
    return {
        "x0_m": scenario.x0_m + u[0] * var.x0_m,
        "beta_pa": p.beta_pa * (1.0 + u[1] * var.beta_rel),
        "friction_factor": 1.0 + u[2] * var.friction_rel,
        "ps_pa": p.ps_pa * (1.0 + u[3] * var.ps_rel),
    }


def _first(leaks):
    """The earliest-onset leak of a trial's (fixed-onset) leaks, or None."""
    return min(leaks, key=lambda lk: lk.onset_s) if leaks else None


def _label(t_s: np.ndarray, leaks, nonleak) -> np.ndarray:
    """Label codes per sample of a trial with `leaks` or `nonleak` faults (fixed onsets): the
    kind of the earliest-onset leak, or of the non-leak fault, from its onset on, else 0."""
    lab = np.zeros(t_s.shape[0], dtype=np.int8)
    first = _first(leaks) or _first(nonleak)
    if first is not None:
        lab[t_s >= first.onset_s] = first.code
    return lab


def _mean_leak_lpm(flows: np.ndarray, t_s: np.ndarray, firsts) -> np.ndarray:
    """(k,) mean total leak flow (L/min) of each trial from its first leak's onset on; 0 without
    a leak. flows (k, 3, n): the leak flows (m^3/s), summed in absolute value over the three
    kinds, for the trials with a leak only. Trials sharing one onset are averaged in one call, as
    before onsets could differ (a row-by-row mean rounds differently)."""
    out = np.zeros(flows.shape[0])
    onsets = [None if f is None else f.onset_s for f in firsts]
    for onset in dict.fromkeys(onsets):
        if onset is None:
            continue
        rows = [j for j, o in enumerate(onsets) if o == onset]
        after = t_s >= onset
        if after.any():
            sel = np.abs(flows if len(rows) == flows.shape[0] else flows[rows]).sum(axis=1)
            out[rows] = sel[:, after].mean(axis=1) * M3PS_TO_LPM
    return out


def simulate(scenario: Scenario, seed: int, role: int, indices, truth: bool = False,
             cache=None, progress: bool = False, split: str = "dev") -> TrialBatch:
    """Simulate trials `indices` of `role` under `seed` in seed namespace `split` (`SPLITS`),
    through `cache` when one is given.

    Returns a `TrialBatch`; with `truth=True` it also holds the true states and leak flows
    (never cached: recomputed, which the kernel's determinism makes identical).
    """
    indices = [int(i) for i in np.atleast_1d(indices)]
    trial_entropy(seed, role, 0, split)  # an unknown split fails before any work
    parts = []
    t0 = time.perf_counter()
    for c in range(0, len(indices), CHUNK):
        chunk = indices[c:c + CHUNK]
        part = None
        if cache is not None and not truth:
            part = cache.load(scenario, seed, role, chunk, split)
        if part is None:
            part = _simulate_chunk(scenario, seed, role, chunk, truth, split)
            if cache is not None and not truth:
                cache.save(scenario, seed, role, chunk, part, split)
        parts.append(part)
        if progress and len(indices) > CHUNK:
            done = min(c + CHUNK, len(indices))
            print(f"  simulated {done}/{len(indices)} trials ({time.perf_counter() - t0:.1f} s)",
                  file=sys.stderr, flush=True)
    return parts[0] if len(parts) == 1 else TrialBatch.concat(parts)


def _simulate_chunk(scenario: Scenario, seed: int, role: int, indices, truth: bool,
                    split: str = "dev") -> TrialBatch:
    n = scenario.n_samples
    k = len(indices)
    dt = scenario.dt_s
    t_s = np.arange(n) * dt
    P = np.empty((k, K.N_PARAMS))
    drawn = [trial_faults(scenario, seed, role, idx, split) for idx in indices]
    per_trial = [lks for lks, _ in drawn]
    nonleak = [nl[0] if nl else None for _, nl in drawn]  # a scenario holds at most one
    leaks = np.stack([pack_leaks(lks) for lks in per_trial])
    y0 = np.zeros((k, 6))
    u = np.empty((k, n))
    rows = []
    noise_rngs = []
    signal_params = dict(scenario.signal_params)
    common_input = None
    if scenario.signal_kind not in RANDOM_SIGNALS:
        common_input = make_input(scenario.signal_kind, signal_params, t_s, None)
    cond = scenario.conditions
    # operating conditions (datasets.conditions) and a supply drop need the kernel's per-sample
    # path; a sensor bias takes it too, as it always has (its trials stay bit-identical)
    on = not cond.is_default or bool(scenario.nonleak_faults)
    if on:
        from .conditions import realise
        ref = np.zeros((k, n))
        ctrl = np.zeros((k, K.N_CTRL))
        sched = np.empty((k, 3, n))
    for j, idx in enumerate(indices):
        r_dev, r_in, r_noise = trial_streams(seed, role, idx, split)
        dev = draw_deviations(scenario, r_dev)
        P[j] = pack_params(scenario.plant, beta=dev["beta_pa"], ps=dev["ps_pa"],
                           friction=dev["friction_factor"])
        y0[j] = [0.0, 0.0, dev["ps_pa"] / 2.0, dev["ps_pa"] / 2.0, dev["x0_m"], 0.0]
        u[j] = (make_input(scenario.signal_kind, signal_params, t_s, r_in)
                if common_input is None else common_input)
        noise_rngs.append(r_noise)
        rows.append({"seed": int(seed), "role": int(role), "index": idx, **dev})
        if on:
            ref[j], ctrl[j], sched[j], extra = realise(cond, scenario, dev, P[j], t_s,
                                                       condition_stream(seed, role, idx, split))
            rows[-1].update(extra)
            if nonleak[j] is not None and nonleak[j].kind == "supply_drop":
                _drop_supply(sched[j, K.S_PS], nonleak[j], t_s)
            elif nonleak[j] is not None and nonleak[j].kind == "bias_x" and ctrl[j, K.C_ON]:
                # a position loop acts on the biased reading: e = r - (x + b) = (r - b) - x
                ref[j] -= nonleak[j].size * activation(nonleak[j], t_s)
    rec = np.empty((k, 5, n))
    flows = np.empty((k, 3, n))
    state = np.empty((k, 1))
    if on:
        K.simulate_batch_cl(u, ref, ctrl, sched, dt, scenario.substep_s, P, leaks, y0, rec, flows, state)
    else:
        K.simulate_batch(u, dt, scenario.substep_s, P, leaks, y0, rec, flows, state)

    noise = scenario.noise
    x_m = np.empty((k, n), dtype=np.float32)
    p1 = np.empty((k, n), dtype=np.float32)
    p2 = np.empty((k, n), dtype=np.float32)
    for j in range(k):
        e = noise_rngs[j].standard_normal((2, n)) * noise.pressure_sigma_pa
        p1[j] = rec[j, 1] + e[0]
        p2[j] = rec[j, 2] + e[1]
        x = rec[j, 3]
        x = np.round(x / noise.encoder_step_m) * noise.encoder_step_m if noise.encoder_step_m > 0 else x
        f = nonleak[j]
        if f is not None and f.kind in ("bias_p1", "bias_p2"):  # the transducer, not the chamber
            (p1 if f.kind == "bias_p1" else p2)[j] += f.size * activation(f, t_s)
        elif f is not None and f.kind == "bias_x":  # the encoder's reading: the ram is where it was
            x = x + f.size * activation(f, t_s)
        x_m[j] = x
    ps_meas = None
    if scenario.supply_pressure_sensor:
        # the supply the valve sees (a drop or a condition's schedule included), plus noise
        ps_meas = np.empty((k, n), dtype=np.float32)
        for j, idx in enumerate(indices):
            ps_true = sched[j, K.S_PS] if on else np.full(n, P[j, K.P_PS])
            e = supply_sensor_stream(seed, role, idx, split).standard_normal(n)
            ps_meas[j] = ps_true + e * noise.pressure_sigma_pa

    label = np.stack([_label(t_s, lks, nonleak[j:j + 1] if nonleak[j] else ())
                      for j, lks in enumerate(per_trial)])
    mean_lpm = _mean_leak_lpm(flows, t_s, [_first(lks) for lks in per_trial])
    for j, row in enumerate(rows):
        first = _first(per_trial[j])  # this trial's earliest leak, its onset drawn
        f = nonleak[j]
        row.update({
            "fault_kind": first.kind if first else (f.kind if f else "none"),
            "coefficient_m3pspa": first.coefficient_m3pspa if first else 0.0,
            "onset_s": first.onset_s if first else (f.onset_s if f else np.nan),
            "profile": first.profile if first else (f.profile if f else ""),
            "law": first.law if first else "",
            "n_leaks": len(scenario.leaks),
            "mean_leak_lpm": float(mean_lpm[j]),
            "end_stop_s": float(state[j, 0]),
        })
        if f is not None:
            # a leak's size is its mean_leak_lpm (benchmark.rows), so a table without a non-leak
            # trial keeps the columns it always had
            row.update(fault_size=f.size, fault_size_unit=f.unit)
    trials = pd.DataFrame(rows)
    tr = None
    if truth:
        tr = {"xsp_true_m": rec[:, 0], "p1_true_pa": rec[:, 1], "p2_true_pa": rec[:, 2],
              "x_true_m": rec[:, 3], "v_true_mps": rec[:, 4], "q_el1_m3ps": flows[:, 0],
              "q_el2_m3ps": flows[:, 1], "q_i_m3ps": flows[:, 2]}
    return TrialBatch(t_s, u.astype(np.float32), x_m, p1, p2, label, trials, tr, ps_meas)


def _drop_supply(ps: np.ndarray, fault, t_s: np.ndarray) -> None:
    """ps (n,) (Pa) falls by the fraction fault.size times its activation, in place."""
    ps[:] = np.where(t_s >= fault.onset_s, ps * (1.0 - fault.size * activation(fault, t_s)), ps)


def code_of(kind: str) -> int:
    return CODES[kind]
