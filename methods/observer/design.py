"""The observer's constant gain (`design_gain`): the steady-state Kalman gain of the linearised
plant (design: the module doc of `methods.observer.detector`)."""
from __future__ import annotations

import numpy as np

from datasets.errors import ConfigError
from datasets.plant import PlantParams
from methods.ekf.kernel import variances
from methods.linear_kf import model as lk

__all__ = ["PERM", "design_gain"]

# EKF state i is linear_kf plant state PERM[i] ([xsp, p1, p2, x, v, xsp'] <- [xsp, xsp', p1, p2, x, v]).
PERM = np.array([0, 2, 3, 4, 5, 1])


def design_gain(plant: PlantParams, dt_s: float, q_diag, r_diag, x_op_m: float, u_op_v: float,
                v_smooth_mps: float) -> dict:
    """The constant gain of the module doc of `methods.observer.detector`.

    q_diag (6, EKF order, SI per step), r_diag (3, [x, p1, p2], SI). Returns a dict:
    K (6, 3) SI in the EKF's state order; and, in linear_kf's scaled units and plant-state order,
    Ad, Bd (c2d zoh), C (3, 6), Ks (filter gain), L (dlqe's predictor gain), P (a-priori Riccati
    solution), poles (eigenvalues of Ad - L C).
    """
    import control  # imported on use: python-control takes a while to import

    q = variances("q_diag", q_diag, 6)
    r = variances("r_diag", r_diag, 3)
    if np.any(r <= 0):
        raise ConfigError("method.r_diag", r.tolist(), "must be > 0")
    model = lk.linear_model(plant, dt_s, float(x_op_m), float(u_op_v), float(v_smooth_mps))
    C = model["H"][:, :6]
    disc = control.c2d(control.ss(model["A6"], model["B6"], C, np.zeros((3, 1))), dt_s, method="zoh")
    Ad, Bd = np.asarray(disc.A), np.asarray(disc.B)
    sc = lk.PLANT_SCALE
    q_lin = np.empty(6)
    q_lin[PERM] = q  # EKF order -> linear order
    Q = np.diag(q_lin / sc ** 2)
    R = np.diag(r / lk.MEAS_SCALE ** 2)
    L, P, poles = control.dlqe(Ad, np.eye(6), C, Q, R)
    L, P = np.asarray(L), np.asarray(P)
    Ks = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    K_si = (Ks * sc[:, None] / lk.MEAS_SCALE[None, :])[PERM]
    return {"K": np.ascontiguousarray(K_si), "Ad": Ad, "Bd": Bd, "C": C, "Ks": Ks, "L": L, "P": P,
            "poles": np.asarray(poles)}
