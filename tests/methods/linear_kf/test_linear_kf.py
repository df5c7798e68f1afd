"""The linear Kalman filter: its linearisation (python-control) against finite differences and the
EKF's analytic Jacobian, its vectorised filter against filterpy's KalmanFilter, its stability."""
import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from datasets.errors import ConfigError
from datasets.plant import load_plant
from datasets.scenario import Scenario
from datasets.simulator import simulate
from methods.ekf import kernel as ek
from methods.linear_kf import LinearKFDetector
from methods.linear_kf import model as lk

DT = 1e-3
X_OP, U_OP, V_S = 0.303, 6.0 / math.pi, 1e-3
Q = [1e-14, 1e-8, 1e9, 1e9, 1e-10, 1e-5, 1e3]
R = [1e-10, 4e8, 4e8]
P0 = [1e-8, 1e-4, 1e12, 1e12, 1e-4, 1e-2, 1e7]


@pytest.fixture(scope="module")
def plant():
    return load_plant("paper_stable")


@pytest.fixture(scope="module")
def model(plant):
    return lk.linear_model(plant, DT, X_OP, U_OP, V_S)


@pytest.fixture(scope="module")
def data(plant):
    sc = Scenario(plant=plant, duration_s=3.0, substep_s=2.5e-4)
    return simulate(sc, 0, 1, range(2)).measurements()


def central_jacobian(plant, x, u):
    """Central differences of the SI right-hand side with per-state relative steps."""
    steps = np.array([1e-7, 1e-5, 1e2, 1e2, 1e-5, 1e-5])
    J = np.empty((6, 6))
    for j in range(6):
        d = np.zeros(6)
        d[j] = steps[j]
        J[:, j] = (lk.rhs_si(x + d, u, plant, V_S) - lk.rhs_si(x - d, u, plant, V_S)) / (2 * steps[j])
    du = 1e-3
    B = (lk.rhs_si(x, u + du, plant, V_S) - lk.rhs_si(x, u - du, plant, V_S)) / (2 * du)
    return J, B


def test_linearisation_matches_finite_differences(plant, model):
    x_eq = model["x_eq"]
    J, B = central_jacobian(plant, x_eq, model["u_eq"])
    sc = lk.PLANT_SCALE
    A_si = model["A6"] * sc[:, None] / sc[None, :]  # scaled -> SI Jacobian
    B_si = model["B6"][:, 0] * sc
    scale = np.maximum(np.abs(J), np.abs(J).max(axis=1, keepdims=True) * 1e-9)
    assert np.all(np.abs(A_si - J) <= 1e-5 * scale + 1e-12), np.abs(A_si - J) / scale
    np.testing.assert_allclose(B_si, B, rtol=1e-6)


def test_linearisation_has_the_textbook_valve_coefficients(plant, model):
    kq, kc = lk.valve_coefficients(plant, U_OP)
    sc = lk.PLANT_SCALE
    A_si = model["A6"] * sc[:, None] / sc[None, :]
    V1 = plant.v1_0_m3 + plant.area_m2 * (X_OP - plant.x_min_m)
    V2 = plant.v2_0_m3 + plant.area_m2 * (plant.x_max_m - X_OP)
    np.testing.assert_allclose(A_si[2, 0], plant.beta_pa / V1 * kq, rtol=1e-6)
    np.testing.assert_allclose(A_si[3, 0], -plant.beta_pa / V2 * kq, rtol=1e-6)
    np.testing.assert_allclose(A_si[2, 2], -plant.beta_pa / V1 * kc, rtol=1e-4)
    np.testing.assert_allclose(A_si[3, 3], -plant.beta_pa / V2 * kc, rtol=1e-4)
    np.testing.assert_allclose(A_si[2, 5], -plant.beta_pa / V1 * plant.area_m2, rtol=1e-6)
    # no volume term, since q1 = A v there (off the point it would be beta A^2 v / V1^2)
    v_op = model["x_eq"][5]
    assert abs(A_si[2, 4]) < 1e-6 * plant.beta_pa * plant.area_m2 ** 2 * v_op / V1 ** 2


def test_linearisation_matches_the_ekf_jacobian(plant, model):
    """The EKF's analytic Jacobian (independent code) at the same state: (F - I)/T = A_c."""
    x_eq = model["x_eq"]
    perm = [0, 2, 3, 4, 5, 1]  # EKF state i is linear state perm[i]
    F = ek.jacobian(x_eq[perm], model["u_eq"], ek.pack_plant(plant), DT, 1e-3, 1e4)
    Ac_ekf = (F - np.eye(6)) / DT
    sc = lk.PLANT_SCALE
    A_si = (model["A6"] * sc[:, None] / sc[None, :])[np.ix_(perm, perm)]
    np.testing.assert_allclose(A_si, Ac_ekf, rtol=1e-5, atol=1e-6 * np.abs(Ac_ekf).max())


def test_discretisation_is_zoh(model):
    from scipy.linalg import expm

    n = model["Ac"].shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = model["Ac"]
    M[:n, n:] = model["Bc"]
    E = expm(M * DT)
    np.testing.assert_allclose(model["Ad"], E[:n, :n], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(model["Bd"], E[:n, n:], rtol=1e-9, atol=1e-15)
    # the ram position and the force state are integrators of the linear model
    assert np.sum(np.isclose(np.abs(np.linalg.eigvals(model["Ad"])), 1.0, atol=1e-9)) == 2


def _detector(plant):
    det = LinearKFDetector(Q, R, P0, X_OP, U_OP, V_S)
    det.plant_ = plant
    return det


def test_vectorised_filter_equals_filterpy(plant, model, data):
    det = _detector(plant)
    residual, est, status = det.residuals(data)
    assert list(status) == ["ok", "ok"]
    Qs, Rs, P0s = lk.scaled_noise(Q, R, P0)
    c = model["centre"]
    for i in range(data.n_trials):
        kf = KalmanFilter(dim_x=lk.N_X, dim_z=3, dim_u=1)
        kf.F, kf.B, kf.H = model["Ad"], model["Bd"], model["H"]
        kf.Q, kf.R, kf.P = Qs, Rs, P0s.copy()
        z = np.stack([(data.x_m[i] - c[4]) / lk.SCALE[4], (data.p1_pa[i] - c[2]) / lk.SCALE[2],
                      (data.p2_pa[i] - c[3]) / lk.SCALE[3]], axis=1)
        x = np.zeros(lk.N_X)
        x[[4, 2, 3]] = z[0]
        kf.x = x
        innov = np.empty((data.n_samples, 3))
        S = np.empty((data.n_samples, 3, 3))
        for j in range(data.n_samples):
            kf.update(z[j])
            innov[j] = kf.y
            S[j] = kf.S
            kf.predict(u=np.array([data.u_v[i, j]]))
        ref = innov[:, 1:] * lk.SCALE[2]
        scale = np.abs(ref).max()
        np.testing.assert_allclose(residual[i], ref, rtol=1e-8, atol=1e-8 * scale)
        S_si = det.innovation_covariance(data.n_samples, data.dt_s)
        np.testing.assert_allclose(S_si, S * np.outer(lk.MEAS_SCALE, lk.MEAS_SCALE), rtol=1e-8)
        p1_hat = est["p1_hat_pa"][i].astype(np.float64)
        np.testing.assert_allclose(p1_hat, data.p1_pa[i] - residual[i, :, 0], rtol=1e-6)


def test_filter_is_stable_and_tracks(plant, model, data):
    det = _detector(plant)
    K, _ = det.gains(5000, DT)
    # the gains have converged: the steady-state filter's error dynamics are stable
    np.testing.assert_allclose(K[-1], K[-2], rtol=1e-9, atol=1e-12)
    E = model["Ad"] @ (np.eye(lk.N_X) - K[-1] @ model["H"])
    assert np.abs(np.linalg.eigvals(E)).max() < 1.0
    residual, _, _ = det.residuals(data)
    tail = residual[:, 1000:]
    # innovations of the order of the sensor noise (2e4 Pa) on healthy data, no drift
    assert np.abs(tail).mean() < 5e4
    assert np.abs(tail.mean(axis=1)).max() < 1e4


def test_bad_operating_point_is_a_config_error(plant):
    with pytest.raises(ConfigError, match="x_op_m"):
        lk.linear_model(plant, DT, 0.7, U_OP, V_S)
    with pytest.raises(ConfigError, match="q_diag"):
        lk.scaled_noise([1.0] * 6, R, P0)


@pytest.mark.parametrize("name", ["paper_stable", "paper"])
def test_steady_state_filter_is_stable_on_both_plants(name):
    """On `plant=paper` the linearised friction slope is negative and the linear model itself
    is unstable; the filter's error dynamics are stable on both."""
    plant = load_plant(name)
    det = _detector(plant)
    model = det.model(DT)
    K, _ = det.gains(5000, DT)
    E = model["Ad"] @ (np.eye(lk.N_X) - K[-1] @ model["H"])
    assert np.abs(np.linalg.eigvals(E)).max() < 1.0
    open_loop = np.abs(np.linalg.eigvals(model["Ad"])).max()
    assert (open_loop > 1.0 + 1e-6) == (name == "paper")  # 1 for the integrators x, fd



def test_nis_context_equals_filterpy(plant, model, data):
    """context['nis'] = y^T S^-1 y with filterpy's innovation y and covariance S (float32)."""
    det = _detector(plant)
    _, _, _, context = det.residuals_with_context(data, needs=("nis",))
    assert det.residuals_with_context(data)[3] == {}
    nis = context["nis"]
    assert nis.shape == (data.n_trials, data.n_samples) and nis.dtype == np.float32
    Qs, Rs, P0s = lk.scaled_noise(Q, R, P0)
    c = model["centre"]
    kf = KalmanFilter(dim_x=lk.N_X, dim_z=3, dim_u=1)
    kf.F, kf.B, kf.H = model["Ad"], model["Bd"], model["H"]
    kf.Q, kf.R, kf.P = Qs, Rs, P0s.copy()
    z = np.stack([(data.x_m[0] - c[4]) / lk.SCALE[4], (data.p1_pa[0] - c[2]) / lk.SCALE[2],
                  (data.p2_pa[0] - c[3]) / lk.SCALE[3]], axis=1)
    x = np.zeros(lk.N_X)
    x[[4, 2, 3]] = z[0]
    kf.x = x
    ref = np.empty(data.n_samples)
    for j in range(data.n_samples):
        kf.update(z[j])
        ref[j] = kf.y @ kf.SI @ kf.y
        kf.predict(u=np.array([data.u_v[0, j]]))
    np.testing.assert_allclose(nis[0], ref, rtol=1e-5, atol=1e-6)
    # healthy data: of the order of a chi-square with 3 degrees of freedom (mean 3)
    assert 1.0 < float(np.mean(nis[:, 500:])) < 30.0
