"""A linear Kalman filter on the actuator linearised about one operating point (python-control).

The model
---------
`plant_nlsys` is the continuous nonlinear plant of Eq. 1-6 (no leak) as a `control.nlsys` with
one input (valve voltage u, V), three outputs (ram position, p1, p2) and six states, in scaled
units so that python-control's finite-difference linearisation is well conditioned:

    state  [xsp, xsp', p1, p2, x, v]   in  [mm, mm/s, MPa, MPa, mm, mm/s]
    xsp''  = wn^2 (k_sp u - xsp) - 2 d_m wn xsp'                      (Eq. 4)
    p1'    = beta/V1(x) (q1 - A v),   p2' = beta/V2(x) (A v - q2)     (Eq. 1-3, signed sqrt)
    x'     = v,   m v' = A (p1 - p2) - Fc(v)                          (Eq. 5)
    Fc(v)  = (f_sl + (f_st - f_sl) exp(-|v|/a)) tanh(v / v_s) + d v   (Eq. 6, slipping branch,
                                                                        smoothed at v = 0)

Stick/slip is a discrete mode that no linear model holds; its slipping branch with the sign
function smoothed by tanh(v / v_s) is the friction a linearisation can see.

The operating point (`operating_point`) is steady motion at a documented spool opening:
    xsp = xsp_op = k_sp * u_op (u_op = `u_op_v`; 6/pi V = the mean |u| of the 3 V sine),
    xsp' = 0, p1 = p2 = ps/2 (no load pressure: the mean of the forward and reverse strokes),
    x = `x_op_m` (0.303 m = mid-stroke, where V1 = V2), v = v_op = Kq xsp_op / A (so p1' = p2' = 0).
`control.linearize(sys, xeq, ueq)` there gives the textbook valve coefficients
    Kq = Cd w sqrt(2/rho) sqrt(ps/2)                  (flow gain, m^2/s)
    Kc = Cd w sqrt(2/rho) xsp_op / (2 sqrt(ps/2))     (flow-pressure coefficient, m^3/(s Pa))
(1.589 m^2/s and 8.9e-12 m^3/(s Pa) on Table 1 with the default u_op = 6/pi V, v_op = 0.195 m/s),
no volume-change terms (q1 = A v there) and the friction slope d - (f_st - f_sl)/a exp(-v_op/a)
(tanh(v_op / v_s) is saturated): +173 N s/m on the default plant, -976 N s/m on `plant=paper`,
whose linear model is then unstable (the limit cycle of PAPER_NOTES finding 2; the filter is
still stable, the measurements hold it). At the centred spool Kc would be zero (a critically lapped
valve has no pressure sensitivity at null), which is why the Jacobian is taken at an opening.
The linear model is this Jacobian about the centre c = [0, 0, ps/2, ps/2, x_op, 0], u = 0, an
equilibrium of the linear model, augmented with one state: a force disturbance fd (kN scaled)
that the ram's force balance subtracts, m v' = A (p1 - p2) - (linearised friction) - fd, and
that is a random walk (fd' = 0, driven by its entry of Q):

    s' = A_c (s - c) + B_c u,   s = [xsp, xsp', p1, p2, x, v, fd]

Why the force state: the friction of the default plant is about f_st = 2.2 kN whatever the
speed (a = 6 m/s), sign(v) times that in every stroke, i.e. a load pressure of about 3.5 MPa.
A linear model without it predicts 220 m/s^2 of acceleration that is not there; over one 1 ms
step that is 0.2 m/s of velocity and, through A*v in the chamber equations, 2e5 Pa of pressure
error from the true state, and the six-state filter then holds both pressure estimates 0.4-0.8
MPa off the measurements (healthy innovations of 4e5-7e5 Pa, whatever the velocity noise).
With fd the filter estimates the friction's offset (and each trial's friction deviation) as a
slowly varying load and its healthy innovations are about 3e4 Pa (the EKF's: 4.5e4 Pa).
It is discretised with `control.c2d(..., dt, method='zoh')`. The ram position is a pure
integrator (an eigenvalue 1 of A_d, as is fd); the model drifts from the truth (Kq and the
chamber volumes change along the stroke, the friction is not linear), and the position and
pressure measurements keep the filter on it.

The filter
----------
A standard linear Kalman filter on the deviations from c, a-priori form per sample k
(P_0^- = P0, s_0^- = [0, 0, z_p1[0], z_p2[0], z_x[0], 0, 0] - c, i.e. the first measurements):
    e_k = z_k - H s_k^-;  S_k = H P_k^- H^T + R;  K_k = P_k^- H^T S_k^-1
    s_k^+ = s_k^- + K_k e_k;  P_k^+ = (I - K_k H) P_k^- (I - K_k H)^T + K_k R K_k^T  (Joseph)
    s_{k+1}^- = A_d s_k^+ + B_d u_k;  P_{k+1}^- = A_d P_k^+ A_d^T + Q
The covariances and gains do not depend on the data, so they are computed once per trial length
(`gain_sequence`, serial numba, in the scaled units) and shared by the batch; `lkf_batch` is a
numba kernel parallel over trials. Residuals: the a-priori innovations of p1 and p2 (Pa), no
leak model (a leak shows as a persistent innovation). `innovation_covariance` gives S_k (SI),
and a rule that needs the context ``nis`` (`methods.decision.Chi2`) gets e_k^T S_k^-1 e_k of the
full innovation [x, p1, p2], as from the EKF. Nothing is learned from data: `fit` only calibrates the decision rule.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from datasets.batch import Measurements
from datasets.errors import ConfigError
from datasets.plant import PlantParams
from methods.base import ResidualDetector

PLANT_STATES = ("xsp", "xspd", "p1", "p2", "x", "v")
STATE_NAMES = PLANT_STATES + ("fd",)
N_X = len(STATE_NAMES)
# SI value of one scaled unit per state: mm, mm/s, MPa, MPa, mm, mm/s, kN.
SCALE = np.array([1e-3, 1e-3, 1e6, 1e6, 1e-3, 1e-3, 1e3])
PLANT_SCALE = SCALE[:6]
MEAS_STATE = (4, 2, 3)  # z = [x, p1, p2] picks these states
MEAS_SCALE = SCALE[list(MEAS_STATE)]


# --------------------------------------------------------------------------- nonlinear plant

def _ssqrt(y):
    return math.copysign(math.sqrt(abs(y)), y)


def _rhs_si(x, u, plant: PlantParams, v_smooth_mps: float) -> np.ndarray:
    """Continuous right-hand side of Eq. 1-6 (no leak, slipping friction smoothed), SI."""
    xsp, xspd, p1, p2, pos, v = x
    A = plant.area_m2
    vc = plant.valve_coeff
    if xsp >= 0.0:
        q1 = vc * xsp * _ssqrt(plant.ps_pa - p1)
        q2 = vc * xsp * _ssqrt(p2 - plant.pe_pa)
    else:
        q1 = vc * xsp * _ssqrt(p1 - plant.pe_pa)
        q2 = vc * xsp * _ssqrt(plant.ps_pa - p2)
    V1 = plant.v1_0_m3 + A * (pos - plant.x_min_m)
    V2 = plant.v2_0_m3 + A * (plant.x_max_m - pos)
    fc = ((plant.f_slip_n + (plant.f_stick_n - plant.f_slip_n) * math.exp(-abs(v) / plant.stribeck_mps))
          * math.tanh(v / v_smooth_mps) + plant.viscous_nspm * v)
    wn = plant.wn_radps
    return np.array([
        xspd,
        wn * wn * (plant.valve_gain_mpv * u - xsp) - 2.0 * plant.damping * wn * xspd,
        plant.beta_pa / V1 * (q1 - A * v),
        plant.beta_pa / V2 * (A * v - q2),
        v,
        (A * (p1 - p2) - fc) / plant.mass_kg,
    ])


def plant_nlsys(plant: PlantParams, v_smooth_mps: float):
    """The continuous nonlinear plant as a `control.nlsys` in scaled units (see module doc)."""
    import control

    def updfcn(t, s, u, params):
        x = np.asarray(s, dtype=float) * PLANT_SCALE
        return _rhs_si(x, float(np.atleast_1d(u)[0]), plant, v_smooth_mps) / PLANT_SCALE

    def outfcn(t, s, u, params):
        return np.asarray(s, dtype=float)[list(MEAS_STATE)]

    return control.nlsys(updfcn, outfcn, inputs=["u_v"], outputs=["x_mm", "p1_mpa", "p2_mpa"],
                         states=list(PLANT_STATES), name="actuator")


def operating_point(plant: PlantParams, x_op_m: float, u_op_v: float):
    """(x_eq SI (6,), u_eq V, centre SI (6,)) of the module doc: steady motion at xsp = k_sp u_op."""
    xsp = plant.valve_gain_mpv * u_op_v
    p_mid = 0.5 * (plant.ps_pa + plant.pe_pa)
    kq = plant.valve_coeff * math.sqrt(p_mid - plant.pe_pa)
    v_op = kq * xsp / plant.area_m2
    x_eq = np.array([xsp, 0.0, p_mid, p_mid, x_op_m, v_op])
    centre = np.array([0.0, 0.0, p_mid, p_mid, x_op_m, 0.0])
    return x_eq, u_op_v, centre


def valve_coefficients(plant: PlantParams, u_op_v: float) -> tuple[float, float]:
    """(Kq m^2/s, Kc m^3/(s Pa)) at the operating point, in closed form (for tests and docs)."""
    dp = 0.5 * (plant.ps_pa - plant.pe_pa)
    kq = plant.valve_coeff * math.sqrt(dp)
    kc = plant.valve_coeff * plant.valve_gain_mpv * abs(u_op_v) / (2.0 * math.sqrt(dp))
    return kq, kc


def _check_op(plant, x_op_m, u_op_v, v_smooth_mps):
    if not (math.isfinite(x_op_m) and plant.x_min_m < x_op_m < plant.x_max_m):
        raise ConfigError("method.x_op_m", x_op_m,
                          f"must lie inside the stroke ({plant.x_min_m}, {plant.x_max_m}) m")
    if not (math.isfinite(u_op_v) and u_op_v > 0):
        raise ConfigError("method.u_op_v", u_op_v, "must be > 0 (the spool opening of Kc)")
    if not (math.isfinite(v_smooth_mps) and v_smooth_mps > 0):
        raise ConfigError("method.v_smooth_mps", v_smooth_mps, "must be > 0")


def linear_model(plant: PlantParams, dt_s: float, x_op_m: float, u_op_v: float,
                 v_smooth_mps: float) -> dict:
    """The linearisation, its disturbance augmentation and its ZOH discretisation.

    Scaled units, state order `STATE_NAMES`. Returns a dict: A6, B6 (the continuous Jacobian of
    `plant_nlsys` from `control.linearize`), Ac, Bc (augmented with the force state), Ad, Bd
    (`control.c2d` 'zoh' at dt_s), H (3, 7), centre (SI, (7,)), x_eq (SI, (6,)), u_eq (V).
    """
    import control

    _check_op(plant, x_op_m, u_op_v, v_smooth_mps)
    x_eq, u_eq, centre = operating_point(plant, x_op_m, u_op_v)
    sys = plant_nlsys(plant, v_smooth_mps)
    lin = control.linearize(sys, x_eq / PLANT_SCALE, [u_eq])
    A6, B6 = np.asarray(lin.A), np.asarray(lin.B)
    # The linear model is this Jacobian about the centre (an equilibrium of it), plus the force
    # state: m v' = ... - fd, fd' = 0 (a random walk through Q).
    Ac = np.zeros((N_X, N_X))
    Ac[:6, :6] = A6
    Ac[5, 6] = -(SCALE[6] / SCALE[5]) / plant.mass_kg
    Bc = np.zeros((N_X, 1))
    Bc[:6] = B6
    H = np.zeros((3, N_X))
    for row, col in enumerate(MEAS_STATE):
        H[row, col] = 1.0
    disc = control.c2d(control.ss(Ac, Bc, H, np.zeros((3, 1))), dt_s, method="zoh")
    return {"A6": A6, "B6": B6, "Ac": Ac, "Bc": Bc, "Ad": np.asarray(disc.A),
            "Bd": np.asarray(disc.B), "H": H, "centre": np.append(centre, 0.0), "x_eq": x_eq,
            "u_eq": u_eq}


def scaled_noise(q_diag, r_diag, p0_diag, key="linear_kf"):
    """Q, R, P0 (SI variances, state order `STATE_NAMES`, R order [x, p1, p2]) in scaled units."""
    out = []
    for name, values, size, scale in (("q_diag", q_diag, N_X, SCALE),
                                      ("r_diag", r_diag, 3, MEAS_SCALE),
                                      ("p0_diag", p0_diag, N_X, SCALE)):
        arr = np.asarray(values, dtype=np.float64).reshape(-1)
        if arr.shape != (size,):
            raise ConfigError(f"{key}.{name}", list(np.atleast_1d(values)), f"must have {size} entries")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise ConfigError(f"{key}.{name}", arr.tolist(), "variances must be finite and >= 0")
        out.append(np.diag(arr / scale ** 2))
    if np.any(np.diag(out[1]) <= 0):
        raise ConfigError(f"{key}.r_diag", list(r_diag), "must be > 0")
    return tuple(out)


# --------------------------------------------------------------------------- the filter

@njit(cache=True)
def riccati_step(P, Ad, H, Q, R, eye):
    """(K, S, P_next): the gain K (6, 3) and innovation covariance S (3, 3) at the prior P, and
    the next prior covariance (Joseph-form update, then Ad P^+ Ad^T + Q, symmetrised); scaled
    units. The one step of `gain_sequence` and of `gain_table`."""
    PHt = P @ H.T
    Sj = H @ PHt + R
    Kj = PHt @ np.linalg.inv(Sj)
    IKH = eye - Kj @ H
    P = IKH @ P @ IKH.T + Kj @ R @ Kj.T
    P = Ad @ P @ Ad.T + Q
    P = 0.5 * (P + P.T)
    return Kj, Sj, P


@njit(cache=True)
def gain_steps(Ad, H, Q, R, P0, n, K, S, Ps):
    """`riccati_step` n times from P0 into K (n, 6, 3), S (n, 3, 3) and, if Ps has n rows,
    the priors Ps (n, 7, 7)."""
    nx = Ad.shape[0]
    P = P0.copy()
    eye = np.eye(nx)
    keep = Ps.shape[0] >= n
    for j in range(n):
        if keep:
            Ps[j] = P
        Kj, Sj, P = riccati_step(P, Ad, H, Q, R, eye)
        K[j] = Kj
        S[j] = Sj


def gain_sequence(Ad, H, Q, R, P0, n):
    """Kalman gains K (n, 6, 3) and innovation covariances S (n, 3, 3) of the a-priori filter.

    Joseph-form update, then P^- = Ad P^+ Ad^T + Q; scaled units. Identical for every trial.
    """
    nx, nz = Ad.shape[0], H.shape[0]
    K = np.empty((n, nx, nz))
    S = np.empty((n, nz, nz))
    gain_steps(Ad, H, Q, R, P0, n, K, S, np.empty((0, nx, nx)))
    return K, S


def gain_table(Ad, H, Q, R, P0, max_n: int = 1 << 20):
    """(K (m, 6, 3), S (m, 3, 3), start, period): the gain sequence of `gain_sequence` up to
    the first prior covariance that repeats one before it bit for bit, P_m == P_start. From
    there the recursion repeats itself exactly, so gain j >= m is K[start + (j - start) %
    period] with period = m - start (in floating point the Riccati recursion ends in a short
    cycle, e.g. P_79 == P_65 on the default tuning). A constant-size table of the whole
    infinite sequence, for the stream. RuntimeError if no repeat comes within max_n."""
    n = 256
    nx, nz = Ad.shape[0], H.shape[0]
    while n <= max_n:
        K = np.empty((n, nx, nz))
        S = np.empty((n, nz, nz))
        Ps = np.empty((n, nx, nx))
        gain_steps(Ad, H, Q, R, P0, n, K, S, Ps)
        seen = {}
        for j in range(n):
            key = Ps[j].tobytes()
            if key in seen:
                return K[:j].copy(), S[:j].copy(), seen[key], j - seen[key]
            seen[key] = j
        n *= 4
    raise RuntimeError(f"the Riccati recursion did not repeat within {max_n} steps")


@njit(cache=True, inline="always")
def lkf_sample(Ad, Bd, K, s, sn, zx, zp1, zp2, u, out):
    """One sample of the filter on scaled deviations, in place: out[0:3] = the a-priori
    innovation [x, p1, p2] (scaled), then s^+ = s^- + K e and s^- <- Ad s^+ + Bd u (sn scratch).
    The one per-sample step of `lkf_batch` and of the stream."""
    nx = Ad.shape[0]
    e0 = zx - s[4]
    e1 = zp1 - s[2]
    e2 = zp2 - s[3]
    out[0] = e0
    out[1] = e1
    out[2] = e2
    for a in range(nx):
        s[a] += K[a, 0] * e0 + K[a, 1] * e1 + K[a, 2] * e2
    for a in range(nx):
        acc = Bd[a, 0] * u
        for b in range(nx):
            acc += Ad[a, b] * s[b]
        sn[a] = acc
    for a in range(nx):
        s[a] = sn[a]


@njit(cache=True)
def nis_scaled(e, Sinv):
    """e^T Sinv e summed as numpy's einsum('c,cd,d->') does: over c, then d, each term
    (e_c Sinv_cd) e_d (the order of `LinearKFDetector`'s batch NIS)."""
    acc = 0.0
    for c in range(3):
        for d in range(3):
            acc += e[c] * Sinv[c, d] * e[d]
    return acc


@njit(parallel=True, cache=True)
def lkf_batch(Ad, Bd, K, zx, zp1, zp2, u, s0, res, est):
    """The filter on k trials (scaled deviations): res (k, n, 3) a-priori innovations and est
    (k, n, 2) prior [p1, p2], both scaled; s0 (k, 6) the initial priors. Parallel over trials;
    each sample is one `lkf_sample`."""
    k, n = u.shape
    nx = Ad.shape[0]
    for i in prange(k):
        s = s0[i].copy()
        sn = np.empty(nx)
        out = np.empty(3)
        for j in range(n):
            est[i, j, 0] = s[2]
            est[i, j, 1] = s[3]
            lkf_sample(Ad, Bd, K[j], s, sn, zx[i, j], zp1[i, j], zp2[i, j], u[i, j], out)
            res[i, j, 0] = out[0]
            res[i, j, 1] = out[1]
            res[i, j, 2] = out[2]


class LinearKFDetector(ResidualDetector):
    """Linear Kalman filter residuals (model of the module doc) + a shared decision rule.

    Parameters (stored unchanged; SI variances; state order [xsp, xsp', p1, p2, x, v, fd])
    ----------
    q_diag : 7 floats   process noise per step (m^2, m^2/s^2, Pa^2, Pa^2, m^2, m^2/s^2, N^2)
    r_diag : 3 floats   measurement noise, [x, p1, p2] (m^2, Pa^2, Pa^2)
    p0_diag : 7 floats  initial covariance
    x_op_m : float      ram position of the operating point (m)
    u_op_v : float      input whose spool opening k_sp*u_op sets Kc (V)
    v_smooth_mps : float  velocity of the tanh smoothing of the friction sign (m/s)
    decision : rule     a `methods.decision` rule (the `decision=` config group)
    name : str          the name in tables
    """

    supervised = False
    context_provided = ("dp_sign", "nis")

    def __init__(self, q_diag, r_diag, p0_diag, x_op_m, u_op_v, v_smooth_mps, decision=None,
                 name="linear_kf"):
        self.q_diag = q_diag
        self.r_diag = r_diag
        self.p0_diag = p0_diag
        self.x_op_m = x_op_m
        self.u_op_v = u_op_v
        self.v_smooth_mps = v_smooth_mps
        self.decision = decision
        self.name = name

    # the model and the gains are functions of the plant, the parameters and (n, dt): derived,
    # not learned, so `state()` holds nothing of them and they are rebuilt on demand
    def _model(self, dt_s: float) -> dict:
        key = (float(dt_s), self.plant_)
        cached = getattr(self, "_model_cache", None)
        if cached is None or cached[0] != key:
            model = linear_model(self.plant_, dt_s, float(self.x_op_m), float(self.u_op_v),
                                 float(self.v_smooth_mps))
            Q, R, P0 = scaled_noise(self.q_diag, self.r_diag, self.p0_diag)
            model.update(Q=Q, R=R, P0=P0)
            self._model_cache = (key, model)
            self._gain_cache = None
        return self._model_cache[1]

    def _gains(self, n: int, dt_s: float):
        model = self._model(dt_s)
        cached = getattr(self, "_gain_cache", None)
        if cached is None or cached[0] < n:
            K, S = gain_sequence(model["Ad"], model["H"], model["Q"], model["R"], model["P0"], n)
            self._gain_cache = (n, K, S)
        _, K, S = self._gain_cache
        return K[:n], S[:n]

    def innovation_covariance(self, n_samples: int, dt_s: float) -> np.ndarray:
        """S_k (n, 3, 3) in SI ([x, p1, p2]: m^2, Pa^2), the same for every trial."""
        _, S = self._gains(n_samples, dt_s)
        return S * np.outer(MEAS_SCALE, MEAS_SCALE)

    def residuals(self, data: Measurements):
        return self.residuals_with_context(data)[:3]

    def residuals_with_context(self, data: Measurements, needs=()):
        """(residual (k, n, 2) Pa, estimates, status, context): context['nis'] (k, n) float32,
        the normalised innovation squared e_k^T S_k^-1 e_k of the full innovation [x, p1, p2]
        with the filter's own S_k, if ``needs`` holds 'nis' (as the EKF's)."""
        model = self._model(data.dt_s)
        k, n = data.n_trials, data.n_samples
        K, _ = self._gains(n, data.dt_s)
        c = model["centre"]
        zx = (np.asarray(data.x_m, dtype=np.float64) - c[4]) / SCALE[4]
        zp1 = (np.asarray(data.p1_pa, dtype=np.float64) - c[2]) / SCALE[2]
        zp2 = (np.asarray(data.p2_pa, dtype=np.float64) - c[3]) / SCALE[3]
        u = np.ascontiguousarray(data.u_v, dtype=np.float64)
        s0 = np.zeros((k, N_X))
        if n > 0:
            s0[:, 4], s0[:, 2], s0[:, 3] = zx[:, 0], zp1[:, 0], zp2[:, 0]
        res = np.empty((k, n, 3))
        est = np.empty((k, n, 2))
        lkf_batch(model["Ad"], model["Bd"], np.ascontiguousarray(K), zx, zp1, zp2, u, s0, res, est)
        residual = res[:, :, 1:3] * SCALE[2]
        finite = np.isfinite(residual).all(axis=(1, 2))
        status = np.where(finite, "ok", "diverged").astype(object)
        estimates = {"p1_hat_pa": (est[:, :, 0] * SCALE[2] + c[2]).astype(np.float32),
                     "p2_hat_pa": (est[:, :, 1] * SCALE[3] + c[3]).astype(np.float32)}
        context = {}
        if "nis" in needs:
            _, S = self._gains(n, data.dt_s)
            Sinv = np.linalg.inv(S)  # scaled units, like res
            context["nis"] = np.einsum("knc,ncd,knd->kn", res, Sinv, res).astype(np.float32)
        return residual, estimates, status, context
