"""Batch extended Kalman filter of An & Sepehri (2005), Eq. 7-14 with the print's errors corrected.

State (SI), 0-based index:
    0 xsp   spool position (m)
    1 p1    chamber-1 pressure (Pa)
    2 p2    chamber-2 pressure (Pa)
    3 x     ram position (m)
    4 v     ram velocity (m/s)
    5 xspd  spool velocity (m/s)
Measurement z = [x, p1, p2] (m, Pa, Pa). Forward Euler with T = dt_s, prediction with u(t_k).

Per sample k = 0..n-1, given the prior x_k^-, P_k^- (x_0^- = x0, P_0^- = P0):
    e_k = z_k - H x_k^-                                  (a-priori residual, returned in SI)
    K_k = P_k^- H^T (H P_k^- H^T + R)^-1,  x_k^+ = x_k^- + K_k e_k
    P_k^+ = (I - K_k H) P_k^- (I - K_k H)^T + K_k R K_k^T     (Joseph form, kept symmetric)
    x_{k+1}^- = f(x_k^+, u_k),  P_{k+1}^- = F_k P_k^+ F_k^T + Q,  F_k = df/dx at (x_k^+, u_k)

The states and the model stay in SI; the covariances are propagated in scaled units (spool, ram
position and the velocities in mm and mm/s, pressures in MPa). In SI the innovation covariance
mixes 1e-10 m^2 with 4e8 Pa^2 (reciprocal condition ~1e-21); scaled, its
entries are within a few decades of each other. A Kalman filter is invariant under a diagonal
change of units, so this changes rounding only, never the estimates.

Corrections of the printed equations, each noted where it is coded: the flow terms -A v and
+A v belong inside the T beta/V bracket of Eq. 7; the spool row has -wn^2 xsp; the friction rows
of the Jacobian (Eq. 14) carry -T A/m on p2 and, slipping, T/m and the Stribeck sign on v; the
stick conditions of Eq. 6 and 8 compare |f_a| with f_st, break-away friction is f_st sign(f_a);
the square root of the pressure drop is signed, and its derivative is floored in the Jacobian.

Public entry points: `ekf_batch` (the numba kernel behind a validating wrapper),
`ekf_measurements` (the same on a `Measurements`), `ekf_sample` (one sample of the filter, the
step of the batch kernel and of the stream), the single-step njit functions `model_step`,
`f_model`, `jacobian`, `end_stop_project`, `innovation_inverse`, `pack_plant`, the input checks
`check_inputs` and `variances` (shared with the observer and the leak-augmented EKF), and
`simulate_euler` (the filter's own model run open loop, for tests and timing only; it is not the
benchmark's simulator).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from datasets.errors import ConfigError
from datasets.plant import PlantParams
from methods.ekf.covariance import predict_sparse, update_joseph

__all__ = ["I_A", "I_M", "I_XMIN", "I_XMAX", "I_D", "I_FSL", "I_FST", "I_STRIB", "I_KSP", "I_WN",
           "I_DM", "I_V10", "I_V20", "I_PS", "I_PE", "I_BETA", "I_VC", "N_PRM", "SCALE",
           "STATUS_OK", "STATUS_DIVERGED", "STATUS_NAMES", "JAC_NZ", "JAC_NNZ", "PAPER_Q", "PAPER_R", "PAPER_P0",
           "PAPER_X0", "WORKING_R", "WORKING_P0", "TUNING_A_Q", "TUNING_B_Q", "working_x0",
           "pack_plant", "model_step", "f_model", "jacobian", "end_stop_project",
           "simulate_euler", "innovation_inverse", "SAMPLE_OK", "SAMPLE_SINGULAR",
           "SAMPLE_DIVERGED", "ekf_sample", "variances", "check_inputs", "ekf_batch",
           "ekf_measurements"]

# Indices into the packed plant array (see `pack_plant`). Module-level ints are compile-time
# constants for numba.
I_A, I_M, I_XMIN, I_XMAX, I_D, I_FSL, I_FST, I_STRIB = 0, 1, 2, 3, 4, 5, 6, 7
I_KSP, I_WN, I_DM, I_V10, I_V20, I_PS, I_PE, I_BETA = 8, 9, 10, 11, 12, 13, 14, 15
I_VC = 16  # Cd*w*sqrt(2/rho): flow per metre of spool per sqrt(Pa)
N_PRM = 17

# Units of the scaled covariance (value in SI of one scaled unit), per state.
SCALE = (1e-3, 1e6, 1e6, 1e-3, 1e-3, 1e-3)
_S0, _S1, _S2, _S3, _S4, _S5 = SCALE
_SC_ARRAY = np.array(SCALE)  # a global array: frozen by numba as a constant
# Structural non-zeros of the 6 x 6 Jacobian F of `model_step`, per row (padded with -1): the
# covariance prediction multiplies only these. A skipped entry is an exact zero, so the prior
# covariance is the dense F P F^T + Q to the bit wherever it is finite.
JAC_NZ = np.array([
    [0, 5, -1, -1],
    [0, 1, 3, 4],
    [0, 2, 3, 4],
    [3, 4, -1, -1],
    [1, 2, 4, -1],
    [0, 5, -1, -1],
], dtype=np.int64)
JAC_NNZ = (JAC_NZ >= 0).sum(axis=1).astype(np.int64)

STATUS_OK, STATUS_DIVERGED = 0, 1
STATUS_NAMES = ("ok", "diverged")  # status code -> name used by `methods.base.Detections`

# Tunings (SI variances). `PAPER_*` is the printed tuning verbatim (it does not work: the
# position estimate drifts away and the healthy residuals are 1e6-3e6 Pa);
# the working tuning starts at the measured position (NaN entry of x0, see `ekf_batch`).
PAPER_Q = (1e-10, 1e2, 1e2, 1e-3, 1e-2, 1e-10)
PAPER_R = (1e-2, 1e3, 1e3)
PAPER_P0 = (1e4,) * 6
PAPER_X0 = (0.0, 6.8e6, 6.8e6, 0.0, 0.0, 0.0)
WORKING_R = (1e-10, 2e4 ** 2, 2e4 ** 2)
WORKING_P0 = (1e-8, 1e12, 1e12, 1e-4, 1e-2, 1e-4)
TUNING_A_Q = (1e-14, 1e7, 1e7, 1e-10, 1e-2, 1e-8)
TUNING_B_Q = (1e-14, 1e9, 1e9, 1e-10, 1e-4, 1e-8)


def working_x0(plant: PlantParams) -> np.ndarray:
    """x0 of the working tuning: [0, ps/2, ps/2, NaN (first measured position), 0, 0]."""
    return np.array([0.0, plant.ps_pa / 2, plant.ps_pa / 2, np.nan, 0.0, 0.0])


def pack_plant(plant: PlantParams) -> np.ndarray:
    """The fields the model needs, as a float64 array indexed by the `I_*` constants."""
    prm = np.empty(N_PRM)
    prm[I_A] = plant.area_m2
    prm[I_M] = plant.mass_kg
    prm[I_XMIN] = plant.x_min_m
    prm[I_XMAX] = plant.x_max_m
    prm[I_D] = plant.viscous_nspm
    prm[I_FSL] = plant.f_slip_n
    prm[I_FST] = plant.f_stick_n
    prm[I_STRIB] = plant.stribeck_mps
    prm[I_KSP] = plant.valve_gain_mpv
    prm[I_WN] = plant.wn_radps
    prm[I_DM] = plant.damping
    prm[I_V10] = plant.v1_0_m3
    prm[I_V20] = plant.v2_0_m3
    prm[I_PS] = plant.ps_pa
    prm[I_PE] = plant.pe_pa
    prm[I_BETA] = plant.beta_pa
    prm[I_VC] = plant.valve_coeff
    return prm


@njit(cache=True, inline="always")
def _ssqrt(y):
    """Signed square root: a drop outside [pe, ps] reverses the flow instead of giving NaN."""
    return math.copysign(math.sqrt(abs(y)), y)


@njit(cache=True)
def model_step(x, u, prm, dt, v0, dp_floor, xn, F, want_jac):
    """One Euler step x -> xn (SI) and, if want_jac, its Jacobian into F (SI). No allocation."""
    xsp, p1, p2, pos, v, xspd = x[0], x[1], x[2], x[3], x[4], x[5]
    A = prm[I_A]
    m = prm[I_M]
    beta = prm[I_BETA]
    ps = prm[I_PS]
    pe = prm[I_PE]
    vc = prm[I_VC]
    wn = prm[I_WN]
    dm = prm[I_DM]
    fst = prm[I_FST]
    fsl = prm[I_FSL]
    a = prm[I_STRIB]
    d = prm[I_D]

    # Eq. 1: the valve edge that is open depends on the sign of the spool.
    if xsp >= 0.0:
        dp1 = ps - p1
        dp2 = p2 - pe
        sg1 = -1.0  # d(dp1)/d(p1)
        sg2 = 1.0   # d(dp2)/d(p2)
    else:
        dp1 = p1 - pe
        dp2 = ps - p2
        sg1 = 1.0
        sg2 = -1.0
    r1 = _ssqrt(dp1)
    r2 = _ssqrt(dp2)
    q1 = vc * xsp * r1
    q2 = vc * xsp * r2
    V1 = prm[I_V10] + A * (pos - prm[I_XMIN])
    V2 = prm[I_V20] + A * (prm[I_XMAX] - pos)
    g1 = dt * beta / V1
    g2 = dt * beta / V2
    b1 = q1 - A * v
    b2 = A * v - q2

    # Eq. 8, its conditions comparing |f_a| with f_st (corrected): the mode is decided on the
    # current estimate.
    fa = A * (p1 - p2)
    av = abs(v)
    if av > v0:
        mode = 0  # slipping
        ex = math.exp(-av / a)
        fc = (fsl + (fst - fsl) * ex) * math.copysign(1.0, v) + d * v
    elif abs(fa) < fst:
        mode = 1  # stuck: friction balances the pressure force exactly
        ex = 0.0
        fc = fa
    else:
        mode = 2  # break-away
        ex = 0.0
        fc = fst * math.copysign(1.0, fa)
    wn2 = wn * wn

    xn[0] = xsp + dt * xspd
    xn[1] = p1 + g1 * b1
    xn[2] = p2 + g2 * b2
    xn[3] = pos + dt * v
    xn[4] = v + dt / m * (fa - fc)
    xn[5] = xspd + dt * (-2.0 * dm * wn * xspd - wn2 * xsp + prm[I_KSP] * wn2 * u)

    if not want_jac:
        return
    for i in range(6):
        for j in range(6):
            F[i, j] = 0.0
    # d ssqrt(y)/dy = 1/(2 sqrt|y|) is singular at a zero drop (end stops, valve at a rail):
    # floor |y| in the Jacobian only, the prediction keeps the exact flow.
    h1 = 0.5 / math.sqrt(max(abs(dp1), dp_floor))
    h2 = 0.5 / math.sqrt(max(abs(dp2), dp_floor))
    F[0, 0] = 1.0
    F[0, 5] = dt
    F[1, 0] = g1 * vc * r1
    F[1, 1] = 1.0 + g1 * vc * xsp * sg1 * h1
    F[1, 3] = -g1 * A / V1 * b1  # d(beta/V1)/dx = -beta*A/V1^2
    F[1, 4] = -g1 * A
    F[2, 0] = -g2 * vc * r2
    F[2, 2] = 1.0 - g2 * vc * xsp * sg2 * h2
    F[2, 3] = g2 * A / V2 * b2   # d(beta/V2)/dx = +beta*A/V2^2
    F[2, 4] = g2 * A
    F[3, 3] = 1.0
    F[3, 4] = dt
    F[4, 4] = 1.0
    if mode == 0:  # slipping: p2 entry -T*A/m, v entry with T/m and the Stribeck sign (corrected)
        F[4, 1] = dt * A / m
        F[4, 2] = -dt * A / m
        F[4, 4] = 1.0 - dt / m * (d - (fst - fsl) / a * ex)
    elif mode == 2:  # break-away: p2 entry -T*A/m (corrected); stuck: the v row is [0 0 0 0 1 0]
        F[4, 1] = dt * A / m
        F[4, 2] = -dt * A / m
    F[5, 0] = -dt * wn2
    F[5, 5] = 1.0 - 2.0 * dt * dm * wn


@njit(cache=True)
def f_model(x, u, prm, dt_s, v0_mps):
    """Euler prediction f(x, u) of Eq. 7 (corrected), SI state (6,), input u (V) -> new (6,)."""
    xn = np.empty(6)
    F = np.empty((1, 1))
    model_step(x, u, prm, dt_s, v0_mps, 0.0, xn, F, False)
    return xn


@njit(cache=True)
def jacobian(x, u, prm, dt_s, v0_mps, dp_floor_pa):
    """Analytic Jacobian df/dx of Eq. 14 (corrected) at (x, u), SI, (6, 6)."""
    xn = np.empty(6)
    F = np.empty((6, 6))
    model_step(x, u, prm, dt_s, v0_mps, dp_floor_pa, xn, F, True)
    return F


@njit(cache=True)
def end_stop_project(x, prm):
    """Inelastic end stops, in place: clamp x into [x_min, x_max], zero v if it points into the stop.

    Returns True if the position was clamped. A projection of the estimate only: the Jacobian
    and the covariance are those of the unconstrained Euler step.
    """
    if x[3] < prm[I_XMIN]:
        x[3] = prm[I_XMIN]
        if x[4] < 0.0:
            x[4] = 0.0
        return True
    if x[3] > prm[I_XMAX]:
        x[3] = prm[I_XMAX]
        if x[4] > 0.0:
            x[4] = 0.0
        return True
    return False


@njit(parallel=True, cache=True)
def simulate_euler(u, x_init, prm, dt_s, substeps, v0_mps):
    """The EKF's own model run open loop with `substeps` Euler sub-steps per sample and end stops.

    u (k, n) V, x_init (k, 6) SI -> states (k, n, 6) SI, state i at sample i (before input i).
    For tests and timing only: a made-up but plausible plant, not the benchmark's simulator.
    """
    k, n = u.shape
    out = np.empty((k, n, 6))
    h = dt_s / substeps
    for i in prange(k):
        x = x_init[i].copy()
        xn = np.empty(6)
        F = np.empty((1, 1))
        for j in range(n):
            out[i, j, :] = x
            for _ in range(substeps):
                model_step(x, u[i, j], prm, h, v0_mps, 0.0, xn, F, False)
                end_stop_project(xn, prm)
                x[:] = xn
    return out


@njit(cache=True, inline="always")
def innovation_inverse(P, rs, PH):
    """PH = P H^T and the inverse of the innovation covariance S = H P H^T + R by cofactors,
    for a filter of any state size whose H picks states 3, 1, 2 (x, p1, p2) and whose R is
    diagonal (rs, scaled units). Returns (ok, i00, i01, i02, i11, i12, i22), the upper triangle
    of S^-1. Only an exactly singular or non-finite S is not ok: with the printed tuning
    (P0 = 1e4 on every state) rounding can make det(S) slightly negative while the state is
    still finite; filterpy's LU inverse carries on there, and so do we. Shared by `ekf_sample`
    and `methods.ekf_aug.kernel.ekf_aug_sample`."""
    for a in range(P.shape[0]):
        PH[a, 0] = P[a, 3]
        PH[a, 1] = P[a, 1]
        PH[a, 2] = P[a, 2]
    s00 = PH[3, 0] + rs[0]
    s01 = PH[1, 0]
    s02 = PH[2, 0]
    s11 = PH[1, 1] + rs[1]
    s12 = PH[2, 1]
    s22 = PH[2, 2] + rs[2]
    c00 = s11 * s22 - s12 * s12
    c01 = s02 * s12 - s01 * s22
    c02 = s01 * s12 - s02 * s11
    det = s00 * c00 + s01 * c01 + s02 * c02
    if det == 0.0 or not math.isfinite(det):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    idet = 1.0 / det
    return (True, c00 * idet, c01 * idet, c02 * idet, (s00 * s22 - s02 * s02) * idet,
            (s01 * s02 - s00 * s12) * idet, (s00 * s11 - s01 * s01) * idet)


# Codes of `ekf_sample`.
SAMPLE_OK, SAMPLE_SINGULAR, SAMPLE_DIVERGED = 0, 1, 2


@njit(cache=True, inline="always")
def ekf_sample(prm, qs, rs, dt, v0, dp_floor, end_stops, pmax, x, P, xn, F, W, PH, K,
               u, zx, zp1, zp2, want_nis, out):
    """One sample of the filter, in place: the update with z = [zx, zp1, zp2] (m, Pa, Pa) and
    the prediction with u (V). The one per-sample step of the batch kernel (`_ekf_kernel`) and
    of the stream (`methods.ekf.stream.ekf_step`), so the two are the same arithmetic.

    x (6,) SI prior state in, next prior out; P (6, 6) scaled prior covariance likewise; xn,
    F, W, PH (6, 3), K (6, 3) scratch. prm the packed plant, qs, rs the scaled process and
    measurement variances, dt (s) the Euler step, pmax (Pa) the divergence bound on |p1|, |p2|.
    out[0:3] = the a-priori residual e = z - H x^- (m, Pa, Pa); out[3] = the normalised
    innovation squared e^T S^-1 e if want_nis (NaN when S is singular).
    A NaN in zx, zp1 or zp2 marks a skipped sample (`methods.bad_samples`): no update, out
    NaN, and the prior is predicted through it with u.
    Returns SAMPLE_OK; SAMPLE_SINGULAR (S exactly singular or non-finite: x, P untouched);
    SAMPLE_DIVERGED (the new prior is non-finite or |p| > pmax).
    """
    if math.isnan(zx) or math.isnan(zp1) or math.isnan(zp2):
        # a skipped (bad) sample: no update, the prior is predicted through
        out[0] = np.nan
        out[1] = np.nan
        out[2] = np.nan
        if want_nis:
            out[3] = np.nan
    else:
        e0 = zx - x[3]
        e1 = zp1 - x[1]
        e2 = zp2 - x[2]
        out[0] = e0
        out[1] = e1
        out[2] = e2

        # ---- update (scaled units; H picks states 3, 1, 2) ----
        ok, i00, i01, i02, i11, i12, i22 = innovation_inverse(P, rs, PH)
        if not ok:
            if want_nis:
                out[3] = np.nan
            return SAMPLE_SINGULAR
        es0 = e0 / _S3
        es1 = e1 / _S1
        es2 = e2 / _S2
        if want_nis:
            # e^T S^-1 e in scaled units equals it in SI (a change of units cancels)
            out[3] = (es0 * (i00 * es0 + i01 * es1 + i02 * es2)
                      + es1 * (i01 * es0 + i11 * es1 + i12 * es2)
                      + es2 * (i02 * es0 + i12 * es1 + i22 * es2))
        update_joseph(x, P, PH, K, W, _SC_ARRAY, rs, es0, es1, es2, i00, i01, i02, i11, i12, i22)

    # ---- predict with u_k ----
    model_step(x, u, prm, dt, v0, dp_floor, xn, F, True)
    if end_stops:
        end_stop_project(xn, prm)
    if not predict_sparse(x, xn, P, F, W, qs, _SC_ARRAY, JAC_NZ, JAC_NNZ, pmax):
        return SAMPLE_DIVERGED
    return SAMPLE_OK


@njit(parallel=True, cache=True)
def _ekf_kernel(prm, u, zx, zp1, zp2, dt, qs, rs, p0s, x0, v0, dp_floor, end_stops,
                res, est, status, nis):
    """The batch filter; arguments as `ekf_batch`, covariances already scaled (see SCALE).

    est is (k, n, 6) for every prior state or (k, n, 2) for the prior pressures only.
    nis is (k, n) for the normalised innovation squared e^T S^-1 e of the full innovation
    [x, p1, p2], or (k, 0) when not wanted (then nothing more is computed).
    Each sample is one `ekf_sample`; a trial stops at its first singular S or divergence.
    """
    k, n = u.shape
    nest = est.shape[2]
    want_nis = nis.shape[1] > 0
    pmax = 1e3 * prm[I_PS]
    nan = np.nan
    for i in prange(k):
        x = np.empty(6)
        xn = np.empty(6)
        F = np.empty((6, 6))
        P = np.empty((6, 6))
        W = np.empty((6, 6))   # F P, then (I - K H) P
        PH = np.empty((6, 3))  # P H^T
        K = np.empty((6, 3))
        out = np.empty(4)
        for a in range(6):
            x[a] = x0[i, a]
            for b in range(6):
                P[a, b] = 0.0
            P[a, a] = p0s[a]
        st = STATUS_OK
        last = n  # first sample whose outputs are NaN
        for j in range(n):
            if nest == 6:
                for a in range(6):
                    est[i, j, a] = x[a]
            else:
                est[i, j, 0] = x[1]
                est[i, j, 1] = x[2]
            code = ekf_sample(prm, qs, rs, dt, v0, dp_floor, end_stops, pmax, x, P, xn, F, W,
                              PH, K, u[i, j], zx[i, j], zp1[i, j], zp2[i, j], want_nis, out)
            res[i, j, 0] = out[0]
            res[i, j, 1] = out[1]
            res[i, j, 2] = out[2]
            if want_nis:
                nis[i, j] = out[3]
            if code != SAMPLE_OK:
                st = STATUS_DIVERGED
                last = j + 1
                break
        for j in range(last, n):
            for c in range(3):
                res[i, j, c] = nan
            for c in range(nest):
                est[i, j, c] = nan
            if want_nis:
                nis[i, j] = nan
        status[i] = st


def variances(name, values, size):
    """``values`` as a float64 array of ``size`` finite variances >= 0; ConfigError naming
    ``method.<name>`` otherwise (the key the user sets, whichever method it is)."""
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.shape != (size,):
        raise ConfigError(f"method.{name}", np.atleast_1d(values).tolist(), f"must have {size} entries")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigError(f"method.{name}", arr.tolist(), "variances must be finite and >= 0")
    return arr


def check_inputs(u_v, x_m, p1_pa, p2_pa, dt_s, v0_mps, dp_floor_pa):
    """The four measured signals as C-contiguous float64 (k, n) arrays, after checking their
    shapes and the filter's dt_s (s) > 0 (ValueError: arguments, not configuration),
    v0_mps (m/s) >= 0 and dp_floor_pa (Pa) > 0 (ConfigError naming ``method.<key>``). Shared
    by `ekf_batch` and `methods.ekf_aug.kernel.ekf_aug_batch`."""
    arrays = [np.ascontiguousarray(np.asarray(a, dtype=np.float64)) for a in (u_v, x_m, p1_pa, p2_pa)]
    u, zx, zp1, zp2 = [np.atleast_2d(a) for a in arrays]
    if not (u.ndim == 2 and u.shape == zx.shape == zp1.shape == zp2.shape):
        raise ValueError(f"u_v, x_m, p1_pa, p2_pa must be (k, n) arrays of one shape, not "
                         f"{[a.shape for a in (u, zx, zp1, zp2)]}")
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be > 0, not {dt_s!r}")
    if not (np.isfinite(v0_mps) and v0_mps >= 0):
        raise ConfigError("method.v0_mps", v0_mps, "must be >= 0")
    if not (np.isfinite(dp_floor_pa) and dp_floor_pa > 0):
        raise ConfigError("method.dp_floor_pa", dp_floor_pa, "must be > 0")
    return u, zx, zp1, zp2


def ekf_batch(plant: PlantParams, u_v, x_m, p1_pa, p2_pa, dt_s, q_diag, r_diag, p0_diag, x0,
              v0_mps=1e-3, dp_floor_pa=1e4, end_stops=False, return_states=False,
              return_nis=False):
    """Run the corrected EKF of An & Sepehri on k trials at once (numba, parallel over trials).

    Parameters
    ----------
    plant : PlantParams
        The nominal model.
    u_v, x_m, p1_pa, p2_pa : (k, n) arrays
        Valve input (V), measured ram position (m) and chamber pressures (Pa), sampled at dt_s.
    dt_s : float
        Sample period, also the Euler step T (s).
    q_diag, r_diag, p0_diag : 6, 3, 6 variances
        Diagonals of Q (per step), R and P0, SI: state order [xsp, p1, p2, x, v, xspd]
        (m^2, Pa^2, Pa^2, m^2, m^2/s^2, m^2/s^2); R order [x, p1, p2].
    x0 : (6,) or (k, 6)
        Initial prior x_0^- (SI). A NaN entry for x, p1 or p2 takes that trial's first
        measurement of the channel (the working tuning starts at the measured position).
    v0_mps : float
        Half-width of the stick window of Eq. 8: slipping if |v| > v0 (m/s).
    dp_floor_pa : float
        Floor on |pressure drop| in the derivative of the signed square root, Jacobian only (Pa).
    end_stops : bool
        If True, each predicted state is projected onto the stroke (x clamped into
        [x_min, x_max], v zeroed when it points into the stop), as the truth plant's inelastic
        stops do; P is not changed by the projection. The paper's EKF has no stops (False).
    return_states : bool
        If True return all six prior states, else only the prior pressures.
    return_nis : bool
        If True also return the normalised innovation squared (a few flops per step more;
        nothing is computed when False).

    Returns
    -------
    residual : (k, n, 3) float64
        a-priori residuals e_k = z_k - H x_k^-, channels [x (m), p1 (Pa), p2 (Pa)].
    xhat : (k, n, 6) float64 prior states x_k^- (SI) if return_states, else (k, n, 2) prior
        [p1, p2] (Pa).
    status : (k,) int8
        0 ok, 1 diverged (state or P non-finite, |p| > 1e3*ps, or an exactly singular
        innovation covariance); a diverged trial's outputs are NaN from the sample after it happened.
    nis : (k, n) float64, only if return_nis
        normalised innovation squared e_k^T S_k^-1 e_k of the full innovation [x, p1, p2] with
        the filter's own innovation covariance S_k = H P_k^- H^T + R (chi-square with 3 degrees
        of freedom for a consistent filter). NaN where the residual is NaN.
    """
    u, zx, zp1, zp2 = check_inputs(u_v, x_m, p1_pa, p2_pa, dt_s, v0_mps, dp_floor_pa)
    k, n = u.shape
    sc = np.array(SCALE)
    qs = variances("q_diag", q_diag, 6) / sc ** 2
    p0s = variances("p0_diag", p0_diag, 6) / sc ** 2
    rs = variances("r_diag", r_diag, 3) / sc[[3, 1, 2]] ** 2
    x0a = np.asarray(x0, dtype=np.float64)
    if x0a.shape == (6,):
        x0a = np.broadcast_to(x0a, (k, 6))
    if x0a.shape != (k, 6):
        raise ConfigError("method.x0", x0a.shape, f"must be (6,) or ({k}, 6)")
    x0a = np.array(x0a)
    if n > 0:
        for col, z in ((3, zx), (1, zp1), (2, zp2)):
            bad = np.isnan(x0a[:, col])
            x0a[bad, col] = z[bad, 0]
    res = np.empty((k, n, 3))
    est = np.empty((k, n, 6 if return_states else 2))
    status = np.zeros(k, dtype=np.int8)
    nis = np.empty((k, n) if return_nis else (k, 0))
    _ekf_kernel(pack_plant(plant), u, zx, zp1, zp2, float(dt_s), qs, rs, p0s, x0a,
                float(v0_mps), float(dp_floor_pa), bool(end_stops), res, est, status, nis)
    if return_nis:
        return res, est, status, nis
    return res, est, status


def ekf_measurements(plant: PlantParams, data, q_diag=TUNING_B_Q, r_diag=WORKING_R,
                     p0_diag=WORKING_P0, x0=None, **kwargs):
    """`ekf_batch` on a `datasets.batch.Measurements`; tuning B and the working x0 by default."""
    if x0 is None:
        x0 = working_x0(plant)
    return ekf_batch(plant, data.u_v, data.x_m, data.p1_pa, data.p2_pa, data.dt_s,
                     q_diag, r_diag, p0_diag, x0, **kwargs)
