"""The residual bank's numba kernels: the residual generator's per-sample function
(`bank_sample`), the structured test's (`test_sample`), and the batch kernel that loops over
both (`bank_batch`), parallel over trials; the streams call the same two functions.

Generator (one sample j, SI inside, residuals out in L/min), the measured x, p1, p2 and the
spool state xsp_j predicted from the applied inputs u_0..u_{j-1}:

    q1_j, q2_j        Eq. 1 valve flows at xsp_j, the measured pressures and the nominal p_s
    w1_j = (q1_j + q1_{j-1})/2 - A (x_j - x_{j-1})/T - V1(xm)/beta (p1_j - p1_{j-1})/T
    w2_j = A (x_j - x_{j-1})/T - (q2_j + q2_{j-1})/2 - V2(xm)/beta (p2_j - p2_{j-1})/T
    r1 = LP[w1],  r2 = LP[w2]            (chamber 1 and 2 flow balances, MSO r1 and r2)
    r6 = r1 + r2                         (internal flow and ram velocity eliminated)
    r7 = LP[w2] while xsp >= 0, LP[w1] while xsp < 0 (the chamber the supply does not
                                         feed; one filter, held on a sample across xsp = 0)

with xm = (x_j + x_{j-1})/2, T the sample period, and LP the first-order low-pass
y_j = y_{j-1} + alpha (w_j - y_{j-1}), alpha = T / (tau + T) (backward Euler of 1/(tau s + 1)):
the differences of the measured position and pressures filtered so are the causal filtered
derivative s/(tau s + 1) (exactly: LP of the backward difference equals (y - LP[y]) / tau).
The spool is the model's second-order system (omega_n, d_m, k_sp) discretised exactly for
the sample-held input (zero-order hold), from rest. Healthy and noise-free, each residual is
the discretisation error only; a leak adds its flow (r1 = q_el1 + q_i, r2 = q_el2 - q_i).

Test (per sample, on the residuals and s = sign(p1 - p2) of the measured pressures), eight
channels c: a_c = r_c for c = 0..3 and a_c = s r_{c-4} for c = 4..7 (the internal leak's flow
follows the sign of p1 - p2, so it averages out of a plain mean over a cycle):

    m_c      causal moving mean of a_c over n_w samples (`methods.decision.windows`)
    ref_c    mean of m_c over the reference window [r0, r1) (0 until the window has ended)
    d_c      m_c - ref_c;  level_c = |d_c| / lambda_c   (lambda_c = 1 before calibration)
    z        max_c level_c
    fired_i  max(level_i, level_{i+4}) > lambda_z, for residual i = r1, r2, r6, r7, and its
             change D_i = max(|d_i|, |d_{i+4}|) (L/min) above decoupling_rel max_j D_j
    alarm    z > lambda_z at t >= t_mon (only once fitted); isolated = `signature.isolate`,
             except that an internal-leak pattern is reported as bias_x until its alarm run
             has lasted step_s (the detector's window_s + 5 tau)

Envelope (optional, `pack_test`'s supply_rel, beta_rel > 0): the generator also filters, like
the residuals, their sensitivities to a relative error of the nominal supply pressure (p_s dq/dp_s
of the supply-side valve flow; r7 has none) and of the bulk modulus (the compressibility flows
V p'/beta); the test takes each channel's |d_c| less the largest change such errors within the
bounds can make (`test_sample`).

All arithmetic is float64 and identical in the batch and the stream (the same functions).
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from numba import njit, prange

from methods.decision.windows import moving_mean_step
from methods.residual_bank.signature import FSM, isolate
from methods.stream_common import ST_ERROR, ST_OK

__all__ = ["M3PS_TO_LPM", "N_RES", "N_SENS", "N_TEST", "G_OUT", "G_SIZE", "pack_generator",
           "bank_sample", "pack_test", "ring_width", "test_sample", "bank_batch", "T_LAMC",
           "T_LAMZ", "T_MODE", "T_GOUT", "T_REL", "T_STEP"]

M3PS_TO_LPM = 6e4  # m^3/s -> L/min
N_RES = 4          # r1, r2, r6, r7
N_TEST = 2 * N_RES  # plain and sign-weighted means

# generator state: plant, filter, spool transition, then the running state and the outputs
(G_A, G_V10, G_V20, G_XMIN, G_XMAX, G_PS, G_PE, G_BETA, G_VC, G_DT, G_ALPHA, G_PHI, G_GAM,
 G_XSP, G_VSP, G_X, G_P1, G_P2, G_Q1, G_Q2, G_F1, G_F2, G_F7, G_XSPP, G_OUT) = (
    0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 15, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28)
# the residuals' sensitivities (L/min per unit relative change) to the supply pressure (r1, r2,
# r6, r7) and to the bulk modulus (r1, r2, r6, r7), right after the residuals: the test reads
# g[G_OUT:G_OUT + N_RES + N_SENS]; then their filters' states and the last supply sensitivities
N_SENS = 2 * N_RES
G_SENS = G_OUT + N_RES
(G_FS1, G_FS2, G_FB1, G_FB2, G_FB7, G_SS1, G_SS2) = range(G_SENS + N_SENS, G_SENS + N_SENS + 7)
G_SIZE = G_SS2 + 1
# |p_s - p| below which the supply sensitivity takes this floor (Pa): q ~ sqrt(p_s - p) has an
# infinite derivative at 0, where the flow itself vanishes
SENS_DP_FLOOR_PA = 1.0e4


def spool_transition(plant, dt_s: float):
    """(Phi (2, 2), Gamma (2,)): the exact zero-order-hold discretisation at dt_s (s) of the
    spool x_sp'' = omega_n^2 (k_sp u - x_sp) - 2 d_m omega_n x_sp' (state [x_sp, x_sp'])."""
    wn, dm = plant.wn_radps, plant.damping
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * dm * wn]])
    b = np.array([0.0, wn * wn * plant.valve_gain_mpv])
    aug = np.zeros((3, 3))
    aug[:2, :2] = a
    aug[:2, 2] = b
    e = scipy.linalg.expm(aug * dt_s)
    return e[:2, :2], e[:2, 2]


def pack_generator(plant, dt_s: float, tau_s: float) -> np.ndarray:
    """The generator's initial state (G_SIZE float64) for the nominal ``plant`` at period dt_s
    (s) with the low-pass time constant tau_s (s)."""
    s = np.zeros(G_SIZE)
    s[G_A], s[G_V10], s[G_V20] = plant.area_m2, plant.v1_0_m3, plant.v2_0_m3
    s[G_XMIN], s[G_XMAX], s[G_PS], s[G_PE] = plant.x_min_m, plant.x_max_m, plant.ps_pa, plant.pe_pa
    s[G_BETA], s[G_VC], s[G_DT] = plant.beta_pa, plant.valve_coeff, dt_s
    s[G_ALPHA] = dt_s / (tau_s + dt_s)
    phi, gam = spool_transition(plant, dt_s)
    s[G_PHI:G_PHI + 4] = phi.ravel()
    s[G_GAM:G_GAM + 2] = gam
    return s


@njit(cache=True, inline="always")
def _ssqrt(y):
    return math.copysign(math.sqrt(abs(y)), y)


@njit(cache=True)
def bank_sample(g, o, j, u, x, p1, p2):
    """One sample of the generator on its state at g[o:o + G_SIZE]: sample index j (0 first),
    input u (V), measured x (m), p1, p2 (Pa); the residuals r1, r2, r6, r7 (L/min) into
    g[o + G_OUT:o + G_OUT + 4]. Returns ST_OK, or ST_ERROR if a residual is not finite."""
    xsp = g[o + G_XSP]
    ps = g[o + G_PS]
    pe = g[o + G_PE]
    vc = g[o + G_VC]
    # q and, for the envelope, p_s dq/dp_s of the supply-side flow (the other flow has none)
    if xsp >= 0.0:
        q1 = vc * xsp * _ssqrt(ps - p1)
        q2 = vc * xsp * _ssqrt(p2 - pe)
        ss1 = 0.5 * vc * xsp * ps / math.sqrt(max(abs(ps - p1), SENS_DP_FLOOR_PA))
        ss2 = 0.0
    else:
        q1 = vc * xsp * _ssqrt(p1 - pe)
        q2 = vc * xsp * _ssqrt(ps - p2)
        ss1 = 0.0
        ss2 = -0.5 * vc * xsp * ps / math.sqrt(max(abs(ps - p2), SENS_DP_FLOOR_PA))
    if j > 0:
        dt = g[o + G_DT]
        area = g[o + G_A]
        xm = 0.5 * (x + g[o + G_X])
        v1 = g[o + G_V10] + area * (xm - g[o + G_XMIN])
        v2 = g[o + G_V20] + area * (g[o + G_XMAX] - xm)
        flow = area * (x - g[o + G_X]) / dt
        w1 = 0.5 * (q1 + g[o + G_Q1]) - flow - v1 / g[o + G_BETA] * (p1 - g[o + G_P1]) / dt
        w2 = flow - 0.5 * (q2 + g[o + G_Q2]) - v2 / g[o + G_BETA] * (p2 - g[o + G_P2]) / dt
        alpha = g[o + G_ALPHA]
        g[o + G_F1] += alpha * (w1 - g[o + G_F1])
        g[o + G_F2] += alpha * (w2 - g[o + G_F2])
        # r7 filters the balance that holds no supply flow over the whole sample: chamber 2's
        # while the spool extends, chamber 1's while it retracts; a sample across the spool's
        # zero holds it (either balance's trapezoid would carry one supply-side flow)
        xspp = g[o + G_XSPP]
        # the bulk modulus's share beta dw/dbeta = V p'/beta (the compressibility flows)
        sb1 = v1 / g[o + G_BETA] * (p1 - g[o + G_P1]) / dt
        sb2 = v2 / g[o + G_BETA] * (p2 - g[o + G_P2]) / dt
        if xsp >= 0.0 and xspp >= 0.0:
            g[o + G_F7] += alpha * (w2 - g[o + G_F7])
            g[o + G_FB7] += alpha * (sb2 - g[o + G_FB7])
        elif xsp < 0.0 and xspp < 0.0:
            g[o + G_F7] += alpha * (w1 - g[o + G_F7])
            g[o + G_FB7] += alpha * (sb1 - g[o + G_FB7])
        g[o + G_FS1] += alpha * (0.5 * (ss1 + g[o + G_SS1]) - g[o + G_FS1])
        g[o + G_FS2] += alpha * (0.5 * (ss2 + g[o + G_SS2]) - g[o + G_FS2])
        g[o + G_FB1] += alpha * (sb1 - g[o + G_FB1])
        g[o + G_FB2] += alpha * (sb2 - g[o + G_FB2])
    g[o + G_X] = x
    g[o + G_P1] = p1
    g[o + G_P2] = p2
    g[o + G_Q1] = q1
    g[o + G_Q2] = q2
    r1 = g[o + G_F1] * 6e4
    r2 = g[o + G_F2] * 6e4
    g[o + G_OUT] = r1
    g[o + G_OUT + 1] = r2
    g[o + G_OUT + 2] = r1 + r2
    g[o + G_OUT + 3] = g[o + G_F7] * 6e4
    g[o + G_SENS] = g[o + G_FS1] * 6e4
    g[o + G_SENS + 1] = g[o + G_FS2] * 6e4
    g[o + G_SENS + 2] = (g[o + G_FS1] + g[o + G_FS2]) * 6e4
    g[o + G_SENS + 3] = 0.0  # r7 holds no supply-side flow
    g[o + G_SENS + 4] = g[o + G_FB1] * 6e4
    g[o + G_SENS + 5] = g[o + G_FB2] * 6e4
    g[o + G_SENS + 6] = (g[o + G_FB1] + g[o + G_FB2]) * 6e4
    g[o + G_SENS + 7] = g[o + G_FB7] * 6e4
    g[o + G_SS1] = ss1
    g[o + G_SS2] = ss2
    g[o + G_XSPP] = xsp
    # the spool over the sample's hold: x_{j+1} = Phi x_j + Gamma u_j
    vsp = g[o + G_VSP]
    g[o + G_XSP] = g[o + G_PHI] * xsp + g[o + G_PHI + 1] * vsp + g[o + G_GAM] * u
    g[o + G_VSP] = g[o + G_PHI + 2] * xsp + g[o + G_PHI + 3] * vsp + g[o + G_GAM + 1] * u
    if not (math.isfinite(r1) and math.isfinite(r2)):
        return ST_ERROR
    return ST_OK


# test state: window, counters, reference window, thresholds, mode, generator output index,
# the isolation's decoupling share, the position-step time and the alarm run's start, then
# totals, reference sums, reference levels and the ring of totals
(T_NW, T_J, T_REFDONE, T_REFN, T_R0, T_R1, T_TMON, T_LAMZ, T_MODE, T_GOUT, T_REL, T_STEP,
 T_RUN0, T_LAMC) = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13)
T_TOT = T_LAMC + N_TEST
T_REFSUM = T_TOT + N_TEST
T_REF = T_REFSUM + N_TEST
# the envelope: its two bounds (relative supply pressure, relative bulk modulus), then per
# channel and parameter (index 2 c + k) the moving mean's total, reference sum and reference
# of the sensitivity, and the raw levels |d_c| / lambda_c that the isolation's tie-break reads
N_ENV = 2 * N_TEST
T_DS = T_REF + N_TEST
T_DB = T_DS + 1
T_ETOT = T_DB + 1
T_EREFSUM = T_ETOT + N_ENV
T_EREF = T_EREFSUM + N_ENV
T_RAW = T_EREF + N_ENV
T_RING = T_RAW + N_TEST


@njit(cache=True)
def ring_width(supply_rel, beta_rel):
    """Channels per slot of the test's ring: the eight means, and the sixteen sensitivities'
    when the envelope is on (either bound > 0); `pack_test` and `test_sample` both read it."""
    return N_TEST + (N_ENV if (supply_rel > 0.0 or beta_rel > 0.0) else 0)


def pack_test(n_w: int, r0: float, r1: float, t_mon: float, lam_c=None, lam_z=np.inf,
              decide=False, decoupling_rel=0.0, step_s=0.0, supply_rel=0.0,
              beta_rel=0.0) -> np.ndarray:
    """The test's initial state: window n_w samples, reference window [r0, r1) (s), first
    monitored time t_mon (s), per-channel scales lam_c (N_TEST; ones if None), threshold
    lam_z on z, whether it alarms and isolates (``decide``; else statistics only), and the
    share of the largest residual change below which a residual counts as quiet for the
    isolation (``decoupling_rel``, `signature.isolate`), how long (s) an internal-leak
    pattern is taken for a position step (``step_s``; 0: never), and the envelope's bounds on
    the relative errors of the nominal supply pressure and bulk modulus (``supply_rel``,
    ``beta_rel``; both 0: no envelope, see `test_sample`)."""
    s = np.zeros(T_RING + ring_width(float(supply_rel), float(beta_rel)) * int(n_w))
    s[T_DS], s[T_DB] = supply_rel, beta_rel
    s[T_REL] = decoupling_rel
    s[T_STEP] = step_s
    s[T_RUN0] = np.nan
    s[T_NW], s[T_R0], s[T_R1], s[T_TMON] = n_w, r0, r1, t_mon
    s[T_LAMZ] = lam_z
    s[T_MODE] = 1.0 if decide else 0.0
    s[T_GOUT] = -1.0
    s[T_LAMC:T_LAMC + N_TEST] = 1.0 if lam_c is None else np.asarray(lam_c, np.float64)
    return s


@njit(cache=True)
def test_sample(b, o, t, r, sgn, stat, fsm):
    """The structured test at one sample on its state at b[o:]: time t (s), the residuals and
    their sensitivities ``r (N_RES + N_SENS,)`` (L/min; the generator's outputs), sgn =
    sign(p1 - p2); the eight levels and z into ``stat (9,)``. Returns (alarm 0/1, isolated
    code or -1).

    With the envelope on (a bound delta_s or delta_b > 0), channel c's level is
    max(|d_c| - E_c, 0) / lambda_c, E_c = sum_k delta_k (|M_ck| + |Mref_ck|): M_ck the moving
    mean of the channel's sensitivity to parameter k (the supply pressure's, the bulk
    modulus's; sign-weighted like the channel, and for the bulk modulus on a sign-weighted
    channel its absolute value), Mref_ck its mean over the reference window. To first order a
    relative error theta_k of the nominal parameter adds theta_k M_ck to the channel's mean, so
    while |theta_k| <= delta_k (constant or drifting) the change d_c moves by at most E_c."""
    nw = int(b[o + T_NW])
    j = int(b[o + T_J])
    ds = b[o + T_DS]
    db = b[o + T_DB]
    width = ring_width(ds, db)
    env = width > N_TEST
    slot = o + T_RING + width * (j % nw)
    cnt = float(min(j + 1, nw))
    pending = b[o + T_REFDONE] == 0.0
    in_ref = pending and t >= b[o + T_R0] and t < b[o + T_R1]
    if pending and not in_ref and t >= b[o + T_R1]:
        n_ref = b[o + T_REFN]
        for c in range(N_TEST):
            b[o + T_REF + c] = b[o + T_REFSUM + c] / n_ref if n_ref > 0 else 0.0
        for c in range(N_ENV):
            b[o + T_EREF + c] = b[o + T_EREFSUM + c] / n_ref if n_ref > 0 else 0.0
        b[o + T_REFDONE] = 1.0
    z = 0.0
    d1 = 0.0
    d2 = 0.0
    for c in range(N_TEST):
        a = r[c] if c < N_RES else sgn * r[c - N_RES]
        m = moving_mean_step(b, o + T_TOT + c, slot + c, j >= nw, cnt, a)
        if in_ref:
            b[o + T_REFSUM + c] += m
        d = m - b[o + T_REF + c]
        if c == 0:
            d1 = d
        elif c == 1:
            d2 = d
        lev = abs(d) / b[o + T_LAMC + c]
        b[o + T_RAW + c] = lev
        if env:
            bound = 0.0
            for k in range(2):
                e = r[N_RES + N_RES * k + c % N_RES]
                if c >= N_RES:
                    e = sgn * e
                    # the compressibility flows are large and of both signs within a cycle,
                    # and the bulk modulus also moves where sign(p1 - p2) switches, which the
                    # first-order term misses: bound them by their absolute value
                    if k == 1:
                        e = abs(e)
                i = 2 * c + k
                me = moving_mean_step(b, o + T_ETOT + i, slot + N_TEST + i, j >= nw, cnt, e)
                if in_ref:
                    b[o + T_EREFSUM + i] += me
                bound += (ds if k == 0 else db) * (abs(me) + abs(b[o + T_EREF + i]))
            ex = abs(d) - bound
            if ex < 0.0:
                ex = 0.0
            lev = ex / b[o + T_LAMC + c]
        stat[c] = lev
        if lev > z or lev != lev:
            z = lev
    if in_ref:
        b[o + T_REFN] += 1.0
    stat[N_TEST] = z
    b[o + T_J] = j + 1
    if b[o + T_MODE] == 0.0 or t < b[o + T_TMON] or not (z > b[o + T_LAMZ]):
        b[o + T_RUN0] = np.nan
        return 0, -1
    if b[o + T_RUN0] != b[o + T_RUN0]:
        b[o + T_RUN0] = t
    code = isolate(stat, b[o + T_RAW:o + T_RAW + N_TEST], b[o + T_LAMC:o + T_LAMC + N_TEST],
                   b[o + T_LAMZ], b[o + T_REL], d1, d2, fsm)
    # a step of the position reading is an impulse of -A dx in r1 and +A dx in r2 (r6 and
    # the volumes barely change): the internal leak's pattern, for as long as the impulse
    # stays in the moving mean; a leak persists
    if code == 3 and t - b[o + T_RUN0] < b[o + T_STEP]:
        code = 6
    return 1, code


@njit(parallel=True, cache=True)
def _batch(g0, t0, t_s, u, x, p1, p2, bad, res, stat, zout, alarm, iso, status, fsm):
    k, n = u.shape
    for i in prange(k):
        g = g0.copy()
        tb = t0.copy()
        st_buf = np.full(N_TEST + 1, np.nan)
        st = ST_OK
        gj = 0
        hold_a = 0
        hold_i = -1
        lu = 0.0
        lx = 0.0
        l1 = 0.0
        l2 = 0.0
        for j in range(n):
            if bad[i, j]:
                # as the stream: the generator, once started, steps on the last good sample
                if gj > 0 and st == ST_OK:
                    st = bank_sample(g, 0, gj, lu, lx, l1, l2)
                    gj += 1
                for c in range(N_RES):
                    res[i, j, c] = np.nan
                for c in range(N_TEST + 1):
                    stat[i, j, c] = st_buf[c]
                zout[i, j] = st_buf[N_TEST]
                alarm[i, j] = hold_a if st == ST_OK else 0
                iso[i, j] = hold_i if st == ST_OK else -1
                continue
            uj = float(u[i, j])
            xj = float(x[i, j])
            a1 = float(p1[i, j])
            a2 = float(p2[i, j])
            lu, lx, l1, l2 = uj, xj, a1, a2
            if st == ST_OK:
                st = bank_sample(g, 0, gj, uj, xj, a1, a2)
                gj += 1
            for c in range(N_RES):
                res[i, j, c] = g[G_OUT + c]
            dp = a1 - a2
            sgn = 1.0 if dp > 0.0 else (-1.0 if dp < 0.0 else 0.0)
            al, code = test_sample(tb, 0, t_s[j], g[G_OUT:G_OUT + N_RES + N_SENS], sgn, st_buf,
                                   fsm)
            if st != ST_OK:
                al, code = 0, -1
            hold_a, hold_i = al, code
            for c in range(N_TEST + 1):
                stat[i, j, c] = st_buf[c]
            zout[i, j] = st_buf[N_TEST]
            alarm[i, j] = al
            iso[i, j] = code
        status[i] = st


def bank_batch(gen_state, test_state, t_s, u_v, x_m, p1_pa, p2_pa, bad):
    """Generator and test over k trials of n samples (each measured array (k, n), ``bad``
    (k, n) the samples to skip as the stream skips them). Returns residual (k, n, 4) float32
    (L/min, NaN at skipped samples), statistic (k, n, 9) float32 (the eight levels and z, as
    float32 copies of the float64 numbers the decision used; the last good sample's at
    skipped ones), z (k, n) float64, alarm (k, n) bool, isolated (k, n) int8 and status (k,)
    int8 codes of `methods.stream_common`."""
    k, n = np.shape(u_v)
    res = np.empty((k, n, N_RES), np.float32)
    stat = np.empty((k, n, N_TEST + 1), np.float32)
    z = np.empty((k, n))
    alarm = np.zeros((k, n), np.bool_)
    iso = np.full((k, n), -1, np.int8)
    status = np.zeros(k, np.int8)
    _batch(np.ascontiguousarray(gen_state, np.float64),
           np.ascontiguousarray(test_state, np.float64),
           np.ascontiguousarray(t_s, np.float64), np.ascontiguousarray(u_v),
           np.ascontiguousarray(x_m), np.ascontiguousarray(p1_pa), np.ascontiguousarray(p2_pa),
           np.ascontiguousarray(bad, np.bool_), res, stat, z, alarm, iso, status, FSM)
    return res, stat, z, alarm, iso, status
