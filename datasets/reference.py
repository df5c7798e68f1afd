"""An independent reference integration of the truth model with `scipy.integrate.solve_ivp`.

It shares no numerical code with `datasets.kernel`: the right-hand side (docs/model.md#truth-model)
is written again here in plain Python, and the discrete friction mode is handled by integrating
piecewise between events that solve_ivp itself locates (terminal events, root-found on LSODA's
dense output):

- slipping in direction s (v, x move; Fc = (f_sl + (f_st - f_sl) exp(-|v|/a)) s + d v):
  v = 0 crossing against s -> stuck if |A (p1 - p2)| < f_st, else slipping along the force;
  x = x_min (moving down) or x = x_max (moving up) -> inelastic contact: x clamped, v = 0,
  stuck at that stop.
- stuck (x, v frozen: their derivatives are exactly 0): A (p1 - p2) = +f_st or -f_st crossing
  -> break-away in the direction of the force; at an end stop only the crossing pointing away
  from the stop frees the ram. A contact whose force already points away with |f_a| >= f_st
  breaks away at once.

The input u is a zero-order hold of the sampled input, so the integration restarts at every
sample time (the only times u changes), and also at every leak onset and at the end of every
leak ramp (where the leak flow has a kink), so LSODA never steps across a discontinuity.

Parameters are the scenario plant's nominal values (what `simulate` draws when the scenario's
`Variability` is all zero), or a trial's drawn deviations passed as `deviations`; the start state
is the simulator's (spool at rest, p1 = p2 = ps/2, x = x0, v = 0). The one change to the model:
the signed square root of the orifice laws is smoothed within 1e-2 Pa of zero (`SSQRT_DELTA_PA`),
which moves a pressure by at most ~1e-2 Pa and keeps LSODA fast where a chamber drains to tank or
fills to supply. Slow (0.5-1 ms of CPU per sample: 30-40 s per 40 s trial) but self-converged:
rtol 1e-10 against 1e-12 differs by 0.013 Pa and 5e-12 m on the stable plant over 2 s (0.17 Pa
and 1e-10 m on the limit-cycle plant `paper`).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from .scenario import Scenario
from .signals import make_input

RTOL = 1e-10
# Absolute tolerances per state [xsp (m), xsp' (m/s), p1, p2 (Pa), x (m), v (m/s)]: 1e-10 or less
# of each state's typical magnitude (1e-4 m, 0.1 m/s, 1e7 Pa, 0.3 m, 0.3 m/s).
ATOL = np.array([1e-14, 1e-11, 1e-4, 1e-4, 1e-11, 1e-11])
MAX_EVENTS_PER_SEGMENT = 200
BREAK_TOL_S = 1e-12

_KIND_CODE = {"external_1": 1, "external_2": 2, "internal": 3}


def _params(scenario: Scenario, deviations: dict | None) -> dict:
    p = scenario.plant
    dev = deviations or {}
    fr = float(dev.get("friction_factor", 1.0))
    return {
        "A": p.area_m2, "m": p.mass_kg, "xmin": p.x_min_m, "xmax": p.x_max_m,
        "d": p.viscous_nspm * fr, "fsl": p.f_slip_n * fr, "fst": p.f_stick_n * fr,
        "a": p.stribeck_mps, "ksp": p.valve_gain_mpv, "wn": p.wn_radps, "dm": p.damping,
        "V10": p.v1_0_m3, "V20": p.v2_0_m3,
        "ps": float(dev.get("ps_pa", p.ps_pa)), "pe": p.pe_pa,
        "beta": float(dev.get("beta_pa", p.beta_pa)),
        # Eq. 1: q = Cd w xsp sqrt(2/rho dp)
        "kv": p.cd * p.w_m * math.sqrt(2.0 / p.rho_kgpm3),
        "x0": float(dev.get("x0_m", scenario.x0_m)),
    }


# Below this pressure drop (Pa) the signed square root of the orifice laws is replaced by the
# odd cubic that meets it with the same value and slope at +-SSQRT_DELTA_PA (set 0 for the exact
# law). A chamber drained to tank or filled to supply through an open metering edge (a stuck ram,
# an end-stop contact) sits at the square root's infinitely stiff zero, where LSODA crawls; the
# cubic bounds the slope of the law at 1.25/sqrt(delta) and changes a pressure by at most about
# delta (1e-2 Pa): far below the errors this reference is meant to measure.
SSQRT_DELTA_PA = 1.0e-2


def _signed_sqrt(y: float) -> float:
    if y >= SSQRT_DELTA_PA:
        return math.sqrt(y)
    if y <= -SSQRT_DELTA_PA:
        return -math.sqrt(-y)
    if SSQRT_DELTA_PA <= 0.0:
        return math.copysign(math.sqrt(abs(y)), y)
    s = y / SSQRT_DELTA_PA
    return math.sqrt(SSQRT_DELTA_PA) * (1.25 * s - 0.25 * s * s * s)


def _active_leaks(leaks, t_on: float):
    """The leaks on at time t_on (on from their onset on; a ramp still rising when
    t_on < onset + ramp_s): tuples (code, gain, law_orifice, sqrt_dp_nom, onset, ramp_s or None).

    Each integration segment contains no onset and no ramp end, so its leaks are those active at
    its midpoint."""
    out = []
    for lk in leaks:
        if t_on < lk.onset_s:
            continue
        ramp = None
        if lk.profile == "ramp" and t_on < lk.onset_s + lk.ramp_s:
            ramp = lk.ramp_s
        out.append((_KIND_CODE[lk.kind], lk.coefficient_m3pspa, lk.law == "orifice",
                    math.sqrt(lk.orifice_dp_pa) if lk.law == "orifice" else 0.0,
                    lk.onset_s, ramp))
    return out


def leak_flows(active, t: float, p1: float, p2: float, pe: float):
    """(q_el1, q_el2, q_i) in m^3/s for the leaks `active` (from `_active_leaks`)."""
    q = [0.0, 0.0, 0.0]
    for code, k, orifice, sqdp, onset, ramp in active:
        dp = p1 - pe if code == 1 else (p2 - pe if code == 2 else p1 - p2)
        flow = k * sqdp * _signed_sqrt(dp) if orifice else k * dp
        if ramp is not None:
            flow *= (t - onset) / ramp
        q[code - 1] += flow
    return q


def _make_rhs(par: dict, u: float, mode: int, active):
    A, m, xmin, xmax = par["A"], par["m"], par["xmin"], par["xmax"]
    d, fsl, fst, a = par["d"], par["fsl"], par["fst"], par["a"]
    wn2 = par["wn"] ** 2
    c_sp = 2.0 * par["dm"] * par["wn"]
    target = par["ksp"] * u
    V10, V20, ps, pe, beta, kv = par["V10"], par["V20"], par["ps"], par["pe"], par["beta"], par["kv"]
    s = float(mode)

    def rhs(t, y):
        xsp, xspd, p1, p2, x, v = y
        if xsp >= 0.0:
            q1 = kv * xsp * _signed_sqrt(ps - p1)
            q2 = kv * xsp * _signed_sqrt(p2 - pe)
        else:
            q1 = kv * xsp * _signed_sqrt(p1 - pe)
            q2 = kv * xsp * _signed_sqrt(ps - p2)
        if active:
            qe1, qe2, qi = leak_flows(active, t, p1, p2, pe)
        else:
            qe1 = qe2 = qi = 0.0
        V1 = V10 + A * (x - xmin)
        V2 = V20 + A * (xmax - x)
        dp1 = beta / V1 * (q1 - A * v - qe1 - qi)
        dp2 = beta / V2 * (A * v - q2 - qe2 + qi)
        if mode == 0:
            dx = 0.0
            dv = 0.0
        else:
            fc = (fsl + (fst - fsl) * math.exp(-abs(v) / a)) * s + d * v
            dx = v
            dv = (A * (p1 - p2) - fc) / m
        return [xspd, wn2 * (target - xsp) - c_sp * xspd, dp1, dp2, dx, dv]

    return rhs


def _make_events(par: dict, mode: int, stop: int):
    """Terminal events of the current mode, each tagged with `.what`."""
    A, fst, xmin, xmax = par["A"], par["fst"], par["xmin"], par["xmax"]
    evs = []

    def ev(fn, direction, what):
        fn.terminal = True
        fn.direction = direction
        fn.what = what
        evs.append(fn)

    if mode != 0:
        s = float(mode)
        # v crosses 0 against s. The tiny offset keeps a start at v = 0 (a break-away) from
        # counting as a crossing: solve_ivp treats g = 0 at both ends of a step as one.
        ev(lambda t, y: s * y[5] + 1e-300, -1.0, "v_zero")
        # While slipping, x moves monotonically along s: only the stop ahead can be hit (a ram
        # leaving a stop starts exactly on it, which must not count as a contact).
        if mode < 0:
            ev(lambda t, y: y[4] - xmin, -1.0, "stop_low")
        else:
            ev(lambda t, y: y[4] - xmax, 1.0, "stop_high")
    else:
        if stop != 1:   # forward break-away possible unless held at x_max
            ev(lambda t, y: A * (y[2] - y[3]) - fst, 1.0, "break_fwd")
        if stop != -1:  # backward break-away possible unless held at x_min
            ev(lambda t, y: -A * (y[2] - y[3]) - fst, 1.0, "break_bwd")
    return evs


def _after_contact(par, y, stop):
    """Mode after an end-stop contact: stuck, unless the force already points away with
    |f_a| >= f_st."""
    fa = par["A"] * (y[2] - y[3])
    if stop == -1 and fa >= par["fst"]:
        return 1, 0
    if stop == 1 and -fa >= par["fst"]:
        return -1, 0
    return 0, stop


def reference_trajectory(scenario: Scenario, horizon_s: float, deviations: dict | None = None,
                         u: np.ndarray | None = None, rtol: float = RTOL) -> dict:
    """The truth trajectory of `scenario` over [0, horizon_s) at the sample times.

    deviations: optional drawn trial deviations (x0_m, beta_pa, friction_factor, ps_pa) as in
    `simulate`'s `trials` table; default the nominal plant (Variability(0,0,0,0)).
    u: optional input samples (V) to use instead of `make_input` (needed for signal=random,
    whose input comes from the trial's seed: `make_input(kind, params, t_s,
    simulator.trial_streams(seed, role, i)[1])`; a batch's `u_v` is rounded to float32, the
    kernel's input is not); at least as many as the horizon's samples.

    Returns arrays t_s, xsp_true_m, p1_true_pa, p2_true_pa, x_true_m, v_true_mps, q_el1_m3ps,
    q_el2_m3ps, q_i_m3ps (at t_k = k dt, k < round(horizon_s * sample_rate)) and 0-d arrays
    end_stop_s (first end-stop contact, NaN if none) and n_events (located mode switches).
    """
    dt = scenario.dt_s
    n = int(round(horizon_s * scenario.sample_rate_hz))
    if n < 1 or n > scenario.n_samples:
        raise ValueError(f"horizon_s={horizon_s} must give 1..{scenario.n_samples} samples")
    t_all = np.arange(scenario.n_samples) * dt
    if u is None:
        if scenario.signal_kind == "random":
            raise ValueError("signal=random draws its input from the trial's seed: pass u, "
                             "make_input('random', params, t_s, trial_streams(seed, role, i)[1])")
        u = make_input(scenario.signal_kind, dict(scenario.signal_params), t_all, None)
    u = np.asarray(u, dtype=float)
    if u.shape[0] < n:
        raise ValueError("u has fewer samples than the horizon")
    par = _params(scenario, deviations)
    leaks = list(scenario.leaks)
    breaks = sorted({lk.onset_s for lk in leaks}
                    | {lk.onset_s + lk.ramp_s for lk in leaks if lk.profile == "ramp"})

    y = np.array([0.0, 0.0, par["ps"] / 2.0, par["ps"] / 2.0, par["x0"], 0.0])
    mode, stop = 0, 0
    if y[4] <= par["xmin"]:
        y[4], stop = par["xmin"], -1
    elif y[4] >= par["xmax"]:
        y[4], stop = par["xmax"], 1
    names = ("xsp_true_m", "p1_true_pa", "p2_true_pa", "x_true_m", "v_true_mps",
             "q_el1_m3ps", "q_el2_m3ps", "q_i_m3ps")
    out = {k: np.empty(n) for k in names}
    first_contact = math.nan
    n_events = 0
    h_hint = None
    for k in range(n):
        tk = k * dt
        out["xsp_true_m"][k] = y[0]
        out["p1_true_pa"][k] = y[2]
        out["p2_true_pa"][k] = y[3]
        out["x_true_m"][k] = y[4]
        out["v_true_mps"][k] = y[5]
        # Leak flows at t_k as the label defines them: on from the onset on.
        q = leak_flows(_active_leaks(leaks, tk), tk, y[2], y[3], par["pe"])
        out["q_el1_m3ps"][k], out["q_el2_m3ps"][k], out["q_i_m3ps"][k] = q
        if k == n - 1:
            break
        t_end = (k + 1) * dt
        # Split at onsets and ramp ends strictly inside the period (not within BREAK_TOL_S of
        # its ends: a 1e-16 s segment only costs a restart).
        cuts = [tk] + [b for b in breaks if tk + BREAK_TOL_S < b < t_end - BREAK_TOL_S] + [t_end]
        for ta, tb in zip(cuts[:-1], cuts[1:]):
            active = _active_leaks(leaks, 0.5 * (ta + tb))
            t = ta
            count = 0
            while t < tb:
                rhs = _make_rhs(par, float(u[k]), mode, active)
                events = _make_events(par, mode, stop)
                span = tb - t
                first = None if h_hint is None else min(h_hint, span)
                sol = solve_ivp(rhs, (t, tb), y, method="LSODA", rtol=rtol, atol=ATOL,
                                events=events, first_step=first)
                if not sol.success:
                    raise RuntimeError(f"solve_ivp failed at t={t}: {sol.message}")
                if sol.t.shape[0] >= 3:
                    # The last full step (the final one is cut short by the segment's end) seeds
                    # the next solve, which saves LSODA's start-up from a tiny first step.
                    h_hint = max(float(sol.t[-2] - sol.t[-3]), 1e-9)
                if sol.status != 1:
                    y = sol.y[:, -1].copy()
                    t = tb
                    break
                # A terminal event: the earliest one that fired.
                fired = [(sol.t_events[i][0], i) for i in range(len(events)) if sol.t_events[i].size]
                te, i = min(fired)
                y = sol.y_events[i][0].copy()
                what = events[i].what
                t = float(te)
                n_events += 1
                count += 1
                if count > MAX_EVENTS_PER_SEGMENT:
                    raise RuntimeError(f"more than {MAX_EVENTS_PER_SEGMENT} events in one segment at t={t}")
                if what == "v_zero":
                    y[5] = 0.0
                    fa = par["A"] * (y[2] - y[3])
                    if abs(fa) < par["fst"]:
                        mode = 0
                    else:
                        mode = 1 if fa > 0.0 else -1
                elif what in ("stop_low", "stop_high"):
                    stop = -1 if what == "stop_low" else 1
                    y[4] = par["xmin"] if stop == -1 else par["xmax"]
                    y[5] = 0.0
                    if math.isnan(first_contact):
                        first_contact = t
                    mode, stop = _after_contact(par, y, stop)
                else:  # break-away
                    mode = 1 if what == "break_fwd" else -1
                    stop = 0
                    y[5] = 0.0
    out["t_s"] = np.arange(n) * dt
    out["end_stop_s"] = np.array(first_contact)
    out["n_events"] = np.array(n_events)
    return out


def compare(batch_truth: dict, ref: dict, trial: int = 0, t_from: int = 0) -> dict:
    """Errors of a simulated truth (a `TrialBatch.truth`, trial `trial`) against `ref`, over the
    reference's samples from `t_from` on: rms and max pressure error (Pa, both chambers
    pooled), max position error (m), max velocity error (m/s)."""
    n = ref["x_true_m"].shape[0]
    sl = slice(t_from, n)
    e1 = batch_truth["p1_true_pa"][trial, sl] - ref["p1_true_pa"][sl]
    e2 = batch_truth["p2_true_pa"][trial, sl] - ref["p2_true_pa"][sl]
    ex = batch_truth["x_true_m"][trial, sl] - ref["x_true_m"][sl]
    ev = batch_truth["v_true_mps"][trial, sl] - ref["v_true_mps"][sl]
    ep = np.concatenate([e1, e2])
    return {
        "rms_p_pa": float(np.sqrt(np.mean(ep ** 2))),
        "max_p_pa": float(np.max(np.abs(ep))),
        "max_x_m": float(np.max(np.abs(ex))),
        "max_v_mps": float(np.max(np.abs(ev))),
    }
