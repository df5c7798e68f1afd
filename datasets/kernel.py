"""The truth model's integrator: a numba kernel, parallel over trials.

State per trial y = [xsp, xsp_dot, p1, p2, x, v] plus a discrete friction mode (0 stuck,
+1 slipping forward, -1 slipping backward) and, while stuck, which end stop (if any) holds the
ram. Between events the continuous state is advanced by classical RK4 with sub-steps of at most
`h_max` seconds; events are located inside the sub-step (docs/model.md#integrator-accuracy):

- slip -> stick or reversal: v crosses zero; located by linear interpolation of v, the step is
  redone to the crossing and v set to exactly 0; then stuck if |f_a| < f_st, else slipping in
  the direction of f_a.
- stick -> slip: |f_a| - f_st crosses zero (f_a = A (p1 - p2) + the load force); located likewise.
  While stuck, x and v are exactly constant.
- end stops (inelastic): x crosses x_min or x_max; the step is redone to the contact, x clamped,
  v = 0, stuck at the stop; break-away only when |f_a| >= f_st pointing away from it.
- a leak's onset splits the sub-step, so a step fault starts exactly at its onset.

In end-stop contact the valve orifice terms get stiff (the pressure drop across the open metering
edge tends to zero and d ssqrt(dp)/d dp is unbounded); a sub-step whose linearised pressure
eigenvalue times h exceeds RK4's real-axis stability bound is sub-cycled.

The input u is held constant over each sample period (a DAC's zero-order hold).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# Per-trial parameter vector layout (float64), filled by `datasets.simulator.pack_params`.
# P_KL, P_XL0, P_FEXT: an external load on the ram the detectors do not know (datasets.conditions):
# F_load = P_FEXT - P_KL * (x - P_XL0) (N); all zero by default, which adds an exact 0.0.
P_A, P_M, P_XMIN, P_XMAX, P_D, P_FSL, P_FST, P_ASTR, P_KSP, P_WN, P_DM, P_V10, P_V20, P_PS, P_PE, \
    P_BETA, P_KV, P_KL, P_XL0, P_FEXT = range(20)
N_PARAMS = 20
# Controller vector of `simulate_trial_cl` (datasets.conditions.Control): on (0/1), kp (V/m),
# ki (V/(m s)), u limit (V), encoder step (m) of the measured position the loop closes on.
C_ON, C_KP, C_KI, C_ULIM, C_ENC = range(5)
N_CTRL = 5
# Per-sample schedule rows of `simulate_trial_cl` (held over each sample period): the load
# force P_FEXT (N), supply pressure P_PS (Pa), bulk modulus P_BETA (Pa).
S_FEXT, S_PS, S_BETA = range(3)
# Leak table layout (per trial, per leak): kind code, coefficient, onset, profile (0 step,
# 1 ramp), ramp_s, law (0 laminar, 1 orifice), sqrt(orifice_dp_pa).
L_KIND, L_COEF, L_ONSET, L_PROFILE, L_RAMP, L_LAW, L_SQDP = range(7)
N_LEAKF = 7

RK4_STABLE = 2.0  # |lambda*h| kept below RK4's real-axis bound (2.785) with margin
MAX_SUBCYCLE = 512
MAX_EVENTS = 16


@njit(cache=True, inline="always")
def ssqrt(y):
    return math.copysign(math.sqrt(abs(y)), y)


@njit(cache=True, inline="always")
def leak_terms(p1, p2, t, t_on, pe, leaks):
    """Leak flows (m^3/s) (q_el1, q_el2, q_i) at chamber pressures p1, p2 (Pa) and time t; a leak
    is on when t_on >= its onset (t_on: a time inside the current step, so a step ending at an
    onset has the leak off at all its stages)."""
    q_el1 = 0.0
    q_el2 = 0.0
    q_i = 0.0
    for j in range(leaks.shape[0]):
        kind = int(leaks[j, L_KIND])
        if kind == 0 or t_on < leaks[j, L_ONSET]:
            continue
        act = 1.0
        if leaks[j, L_PROFILE] == 1.0:
            act = min(1.0, max(0.0, (t - leaks[j, L_ONSET]) / leaks[j, L_RAMP]))
        if kind == 1:
            dp = p1 - pe
        elif kind == 2:
            dp = p2 - pe
        else:
            dp = p1 - p2
        if leaks[j, L_LAW] == 0.0:
            q = leaks[j, L_COEF] * dp
        else:
            q = leaks[j, L_COEF] * leaks[j, L_SQDP] * ssqrt(dp)
        if kind == 1:
            q_el1 += act * q
        elif kind == 2:
            q_el2 += act * q
        else:
            q_i += act * q
    return q_el1, q_el2, q_i


@njit(cache=True, inline="always")
def load_drive(p1, p2, x, P):
    """The force driving the ram, f_a = A (p1 - p2) + the external load F_load (N)."""
    return P[P_A] * (p1 - p2) + (P[P_FEXT] - P[P_KL] * (x - P[P_XL0]))


@njit(cache=True, inline="always")
def drive_force(y, P):
    """`load_drive` at the state vector y."""
    return load_drive(y[2], y[3], y[4], P)


@njit(cache=True, inline="always")
def deriv(xsp, xspd, p1, p2, x, v, u, mode, t, t_on, P, leaks):
    """dy/dt of the truth model (docs/model.md#truth-model) for friction mode `mode`, as a
    6-tuple: the state is passed and returned as scalars, so the RK4 stages stay in registers.
    The order of its operations fixes every trial to the bit (the trial cache and the committed
    tables rest on it): reorder nothing without bumping SIMULATOR_VERSION."""
    A = P[P_A]
    ps = P[P_PS]
    pe = P[P_PE]
    kv = P[P_KV] * xsp
    if xsp >= 0.0:
        q1 = kv * ssqrt(ps - p1)
        q2 = kv * ssqrt(p2 - pe)
    else:
        q1 = kv * ssqrt(p1 - pe)
        q2 = kv * ssqrt(ps - p2)
    q_el1, q_el2, q_i = leak_terms(p1, p2, t, t_on, pe, leaks)
    V1 = P[P_V10] + A * (x - P[P_XMIN])
    V2 = P[P_V20] + A * (P[P_XMAX] - x)
    beta = P[P_BETA]
    wn = P[P_WN]
    dxspd = wn * wn * (P[P_KSP] * u - xsp) - 2.0 * P[P_DM] * wn * xspd
    dp1 = beta / V1 * (q1 - A * v - q_el1 - q_i)
    dp2 = beta / V2 * (A * v - q2 - q_el2 + q_i)
    if mode == 0:
        return xspd, dxspd, dp1, dp2, 0.0, 0.0
    s = float(mode)
    fst = P[P_FST]
    fsl = P[P_FSL]
    fc = (fsl + (fst - fsl) * math.exp(-abs(v) / P[P_ASTR])) * s + P[P_D] * v
    return xspd, dxspd, dp1, dp2, v, (load_drive(p1, p2, x, P) - fc) / P[P_M]


@njit(cache=True)
def rk4(y, u, mode, t, h, P, leaks, out):
    """One classical RK4 step of h seconds from (t, y) into out; while stuck (mode 0) x and v
    are held exactly. Its four `deriv` are inlined (numba's IR inlining); rk4 itself is not:
    inlined into both its call sites in `advance`, each trial loop would take about a minute to
    compile instead of about 10 s, for some 7 % of run time."""
    t_on = t + 0.5 * h
    y0, y1, y2, y3, y4, y5 = y[0], y[1], y[2], y[3], y[4], y[5]
    hh = 0.5 * h
    a0, a1, a2, a3, a4, a5 = deriv(y0, y1, y2, y3, y4, y5, u, mode, t, t_on, P, leaks)
    b0, b1, b2, b3, b4, b5 = deriv(y0 + hh * a0, y1 + hh * a1, y2 + hh * a2, y3 + hh * a3,
                                   y4 + hh * a4, y5 + hh * a5, u, mode, t + hh, t_on, P, leaks)
    c0, c1, c2, c3, c4, c5 = deriv(y0 + hh * b0, y1 + hh * b1, y2 + hh * b2, y3 + hh * b3,
                                   y4 + hh * b4, y5 + hh * b5, u, mode, t + hh, t_on, P, leaks)
    d0, d1, d2, d3, d4, d5 = deriv(y0 + h * c0, y1 + h * c1, y2 + h * c2, y3 + h * c3,
                                   y4 + h * c4, y5 + h * c5, u, mode, t + h, t_on, P, leaks)
    h6 = h / 6.0
    out[0] = y0 + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
    out[1] = y1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    out[2] = y2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    out[3] = y3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
    if mode == 0:
        out[4] = y4
        out[5] = 0.0
    else:
        out[4] = y4 + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
        out[5] = y5 + h6 * (a5 + 2.0 * b5 + 2.0 * c5 + d5)


@njit(cache=True, inline="always")
def pressure_stiffness(y, P, leaks):
    """Largest linearised pressure eigenvalue magnitude (1/s): beta/V * d(outflow)/dp."""
    A = P[P_A]
    xsp = abs(y[0])
    kv = P[P_KV] * xsp
    p1 = y[2]
    p2 = y[3]
    ps = P[P_PS]
    pe = P[P_PE]
    if y[0] >= 0.0:
        d1 = ps - p1
        d2 = p2 - pe
    else:
        d1 = p1 - pe
        d2 = ps - p2
    g1 = 0.5 * kv / math.sqrt(max(abs(d1), 1.0))
    g2 = 0.5 * kv / math.sqrt(max(abs(d2), 1.0))
    for j in range(leaks.shape[0]):
        kind = int(leaks[j, L_KIND])
        if kind == 0:
            continue
        if leaks[j, L_LAW] == 0.0:
            g = leaks[j, L_COEF]
        else:
            if kind == 1:
                dp = p1 - pe
            elif kind == 2:
                dp = p2 - pe
            else:
                dp = p1 - p2
            g = 0.5 * leaks[j, L_COEF] * leaks[j, L_SQDP] / math.sqrt(max(abs(dp), 1.0))
        if kind != 2:
            g1 += g
        if kind != 1:
            g2 += g
    V1 = P[P_V10] + A * (y[4] - P[P_XMIN])
    V2 = P[P_V20] + A * (P[P_XMAX] - y[4])
    return P[P_BETA] * max(g1 / V1, g2 / V2)


@njit(cache=True, inline="always")
def can_break_away(fa, stop, P):
    if abs(fa) < P[P_FST]:
        return False
    # At an end stop only a force pointing away from it frees the ram.
    if stop > 0 and fa > 0.0:
        return False
    if stop < 0 and fa < 0.0:
        return False
    return True


@njit(cache=True, inline="always")
def advance(y, mode, stop, u, t, h, P, leaks, ynew):
    """Advance y by h seconds from t, handling events; returns (mode, stop, contact_time).

    contact_time is the time of a new end-stop contact in this step, or -1.
    ynew (6,) is scratch.
    """
    contact = -1.0
    remaining = h
    events = 0
    while remaining > 0.0:
        hs = remaining
        rk4(y, u, mode, t, hs, P, leaks, ynew)
        theta = 2.0
        kind = 0  # 1 velocity zero, 2 end stop low, 3 end stop high, 4 break-away
        if events < MAX_EVENTS:
            if mode != 0:
                if mode * ynew[5] < 0.0:
                    th = y[5] / (y[5] - ynew[5])
                    if th < theta:
                        theta = th
                        kind = 1
                if ynew[4] > P[P_XMAX]:
                    th = (P[P_XMAX] - y[4]) / (ynew[4] - y[4])
                    if th < theta:
                        theta = th
                        kind = 3
                elif ynew[4] < P[P_XMIN]:
                    th = (P[P_XMIN] - y[4]) / (ynew[4] - y[4])
                    if th < theta:
                        theta = th
                        kind = 2
            else:
                fa1 = drive_force(ynew, P)
                if can_break_away(fa1, stop, P):
                    g0 = abs(drive_force(y, P)) - P[P_FST]
                    g1 = abs(fa1) - P[P_FST]
                    if g0 < 0.0:
                        theta = -g0 / (g1 - g0)
                    else:
                        theta = 0.0
                    kind = 4
        if kind == 0:
            for i in range(6):
                y[i] = ynew[i]
            return mode, stop, contact
        events += 1
        theta = min(max(theta, 0.0), 1.0)
        hp = theta * hs
        if hp > 0.0:
            rk4(y, u, mode, t, hp, P, leaks, ynew)
            for i in range(6):
                y[i] = ynew[i]
        t += hp
        remaining -= hp
        if kind == 4:
            mode = 1 if drive_force(y, P) > 0.0 else -1
            stop = 0
        else:
            y[5] = 0.0
            if kind == 2 or kind == 3:
                y[4] = P[P_XMIN] if kind == 2 else P[P_XMAX]
                stop = -1 if kind == 2 else 1
                mode = 0
                if contact < 0.0:
                    contact = t
            else:
                fa = drive_force(y, P)
                if abs(fa) < P[P_FST]:
                    mode = 0
                else:
                    mode = 1 if fa > 0.0 else -1
        if remaining < 1e-15:
            remaining = 0.0
    return mode, stop, contact


@njit(cache=True)
def step_sample(y, mode, stop, uk, t0, dt, nsub, P, leaks, ynew, first_contact):
    """Advance y over one sample period [t0, t0 + dt) with input uk held; returns (mode, stop,
    first_contact)."""
    hs = dt / nsub
    for s in range(nsub):
        ts = t0 + s * hs
        te = ts + hs
        t = ts
        while t < te - 1e-13:
            # A leak onset inside the sub-step ends the segment there.
            seg_end = te
            for j in range(leaks.shape[0]):
                on = leaks[j, L_ONSET]
                if leaks[j, L_KIND] != 0.0 and t + 1e-12 < on < seg_end - 1e-12:
                    seg_end = on
            h = seg_end - t
            lam = pressure_stiffness(y, P, leaks)
            m = 1
            if lam * h > RK4_STABLE:
                m = min(MAX_SUBCYCLE, int(math.ceil(lam * h / RK4_STABLE)))
            hh = h / m
            for i in range(m):
                mode, stop, c = advance(y, mode, stop, uk, t + i * hh, hh, P, leaks, ynew)
                if c >= 0.0 and first_contact != first_contact:
                    first_contact = c
            t = seg_end
    return mode, stop, first_contact


@njit(cache=True)
def _record(y, t0, k, P, leaks, rec, flows):
    rec[0, k] = y[0]
    rec[1, k] = y[2]
    rec[2, k] = y[3]
    rec[3, k] = y[4]
    rec[4, k] = y[5]
    flows[0, k], flows[1, k], flows[2, k] = leak_terms(y[2], y[3], t0, t0, P[P_PE], leaks)


@njit(cache=True, inline="always")
def _start(y0, dt, h_max):
    """The integrator's state at t = 0, shared by both trial loops: a copy of y0, scratch for
    a step's end state, the stick/slip mode (0 stuck, +-1 sliding, from the
    initial velocity y0[5]), no end-stop contact, no contact time yet, and the sub-steps per
    sample period (ceil(dt / h_max))."""
    y = y0.copy()
    mode = 0
    if y[5] != 0.0:
        mode = 1 if y[5] > 0.0 else -1
    return (y, np.empty(6), mode, 0, np.nan,
            max(1, int(math.ceil(dt / h_max - 1e-9))))


@njit(cache=True)
def simulate_trial(u, dt, h_max, P, leaks, y0, rec, flows, state):
    """Integrate one trial. rec (5, n): xsp, p1, p2, x, v at each sample time t_k = k*dt;
    flows (3, n): q_el1, q_el2, q_i at t_k; state (1,): the first end-stop contact time (s, or
    NaN)."""
    n = u.shape[0]
    y, ynew, mode, stop, first_contact, nsub = _start(y0, dt, h_max)
    for k in range(n):
        t0 = k * dt
        _record(y, t0, k, P, leaks, rec, flows)
        if k == n - 1:
            break
        mode, stop, first_contact = step_sample(y, mode, stop, u[k], t0, dt, nsub, P, leaks, ynew,
                                                first_contact)
    state[0] = first_contact


@njit(cache=True)
def simulate_trial_cl(u, ref, ctrl, sched, dt, h_max, P, leaks, y0, rec, flows, state):
    """`simulate_trial` under operating conditions (datasets.conditions): before each sample
    period the schedule `sched` (3, n) sets the load force, supply pressure and bulk modulus
    (P is modified: pass a copy), and with ctrl[C_ON] a position loop sets the input from the
    measured (encoder-quantised) position x_m(t_k):

        e_k = ref_k - x_m(t_k);  u_k = clip(kp e_k + ki I_k, +-u_lim),  I_{k+1} = I_k + e_k dt

    (the integral is frozen while the output is saturated in the direction of e_k: anti-windup).
    The input actually applied is written to u[k] (what the detectors see as u_v); with the loop
    off u is the open-loop input and ref is ignored."""
    n = u.shape[0]
    y, ynew, mode, stop, first_contact, nsub = _start(y0, dt, h_max)
    integ = 0.0
    closed = ctrl[C_ON] != 0.0
    enc = ctrl[C_ENC]
    ulim = ctrl[C_ULIM]
    for k in range(n):
        t0 = k * dt
        P[P_FEXT] = sched[S_FEXT, k]
        P[P_PS] = sched[S_PS, k]
        P[P_BETA] = sched[S_BETA, k]
        _record(y, t0, k, P, leaks, rec, flows)
        if closed:
            xm = y[4]
            if enc > 0.0:
                xm = np.rint(xm / enc) * enc
            e = ref[k] - xm
            uc = ctrl[C_KP] * e + ctrl[C_KI] * integ
            if uc > ulim:
                uc = ulim
                if e < 0.0:
                    integ += e * dt
            elif uc < -ulim:
                uc = -ulim
                if e > 0.0:
                    integ += e * dt
            else:
                integ += e * dt
            u[k] = uc
        if k == n - 1:
            break
        mode, stop, first_contact = step_sample(y, mode, stop, u[k], t0, dt, nsub, P, leaks, ynew,
                                                first_contact)
    state[0] = first_contact


@njit(parallel=True, cache=True)
def simulate_batch(u, dt, h_max, P, leaks, y0, rec, flows, state):
    """Run `simulate_trial` for every trial (prange): u (k, n), P (k, N_PARAMS),
    leaks (k, L, N_LEAKF), y0 (k, 6); outputs rec (k, 5, n), flows (k, 3, n), state (k, 1)."""
    for i in prange(u.shape[0]):
        simulate_trial(u[i], dt, h_max, P[i], leaks[i], y0[i], rec[i], flows[i], state[i])


@njit(parallel=True, cache=True)
def simulate_batch_cl(u, ref, ctrl, schedule, dt, h_max, P, leaks, y0, rec, flows, state):
    """`simulate_trial_cl` for every trial: as `simulate_batch` plus ref (k, n), ctrl (k, N_CTRL),
    schedule (k, 3, n); u is overwritten with the applied input in closed loop."""
    for i in prange(u.shape[0]):
        simulate_trial_cl(u[i], ref[i], ctrl[i], schedule[i], dt, h_max, P[i], leaks[i], y0[i],
                          rec[i], flows[i], state[i])
