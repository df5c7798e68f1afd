"""The linear model of the actuator about one operating point (python-control), for
`methods.linear_kf` and the observer's gain design (`methods.observer.design`).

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
whose linear model is then unstable (Table 1's friction slope makes that plant oscillate in a limit
cycle; the filter is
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
"""
from __future__ import annotations

import math

import numpy as np

from datasets.errors import ConfigError
from datasets.plant import PlantParams

__all__ = ["PLANT_STATES", "STATE_NAMES", "N_X", "SCALE", "PLANT_SCALE", "MEAS_STATE", "MEAS_SCALE",
           "rhs_si", "plant_nlsys", "operating_point", "valve_coefficients", "linear_model", "scaled_noise"]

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


def rhs_si(x, u, plant: PlantParams, v_smooth_mps: float) -> np.ndarray:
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
    import control  # imported on use: python-control takes a while to import

    def updfcn(t, s, u, params):
        x = np.asarray(s, dtype=float) * PLANT_SCALE
        return rhs_si(x, float(np.atleast_1d(u)[0]), plant, v_smooth_mps) / PLANT_SCALE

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
    import control  # imported on use: python-control takes a while to import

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


def scaled_noise(q_diag, r_diag, p0_diag, key="method"):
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
