"""The EKF kernel: Jacobian against finite differences, filter against filterpy, failure, determinism.

The measurements are made up: the filter's own model run open loop with 0.1 ms Euler sub-steps
(`simulate_euler`) from mid-stroke under u = 3 sin(pi t) V, plus Gaussian sensor noise (2e4 Pa,
1e-5 m), because the benchmark's simulator is written elsewhere.
"""
import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from datasets.plant import load_plant
from methods.ekf import kernel as ek

DT = 1e-3
V0 = 1e-3
FLOOR = 1e4


@pytest.fixture(scope="module")
def plant():
    return load_plant("paper_stable")


@pytest.fixture(scope="module")
def prm(plant):
    return ek.pack_plant(plant)


def make_data(plant, prm, n, k=1, seed=0, x_start=0.21):
    t = np.arange(n) * DT
    u = np.tile(3.0 * np.sin(np.pi * t), (k, 1))
    xi = np.tile([0.0, plant.ps_pa / 2, plant.ps_pa / 2, x_start, 0.0, 0.0], (k, 1))
    truth = ek.simulate_euler(u, xi, prm, DT, 10, V0)
    rng = np.random.default_rng(seed)
    zx = truth[:, :, 3] + 1e-5 * rng.standard_normal((k, n))
    zp1 = truth[:, :, 1] + 2e4 * rng.standard_normal((k, n))
    zp2 = truth[:, :, 2] + 2e4 * rng.standard_normal((k, n))
    return u, zx, zp1, zp2


def working_x0(plant, x_start=0.21):
    return np.array([0.0, plant.ps_pa / 2, plant.ps_pa / 2, x_start, 0.0, 0.0])


# ---------------------------------------------------------------- Jacobian vs finite differences

# Steps well inside each branch (no mode switch, no spool sign change, |dp| > floor in the stencil).
STEPS = np.array([1e-7, 1e3, 1e3, 1e-5, 1e-5, 1e-5])

BRANCHES = {
    # name: (state [xsp, p1, p2, x, v, xspd], u, expected friction mode)
    "spool+ slip+": ([6e-5, 8.0e6, 5.0e6, 0.25, 0.12, 2e-4], 1.5, "slip"),
    "spool- slip-": ([-6e-5, 5.5e6, 7.5e6, 0.33, -0.15, -1e-4], -2.0, "slip"),
    "spool+ slip-": ([4e-5, 9.0e6, 4.0e6, 0.10, -0.05, 0.0], 0.5, "slip"),
    "spool- slip+": ([-4e-5, 4.0e6, 9.0e6, 0.50, 0.05, 3e-4], -0.5, "slip"),
    "spool+ stuck": ([5e-5, 7.5e6, 5.0e6, 0.21, 2e-4, 1e-4], 1.0, "stuck"),
    "spool- stuck": ([-5e-5, 5.0e6, 7.0e6, 0.30, -3e-4, -1e-4], -1.0, "stuck"),
    "spool+ break-away": ([5e-5, 1.0e7, 3.0e6, 0.21, 0.0, 0.0], 1.0, "break"),
    "spool- break-away": ([-5e-5, 3.0e6, 1.0e7, 0.40, 5e-4, 0.0], -1.0, "break"),
}


def fd_jacobian(prm, x, u):
    """Central differences of f with one Richardson step (error O(h^4))."""
    J = np.empty((6, 6))
    for j in range(6):
        def d(h):
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            return (ek.f_model(xp, u, prm, DT, V0) - ek.f_model(xm, u, prm, DT, V0)) / (2 * h)
        h = STEPS[j]
        J[:, j] = (4 * d(h / 2) - d(h)) / 3
    return J


@pytest.mark.parametrize("name", list(BRANCHES))
def test_jacobian_matches_finite_differences(plant, prm, name):
    state, u, mode = BRANCHES[name]
    x = np.array(state, dtype=float)
    fa = plant.area_m2 * (x[1] - x[2])
    if mode == "slip":
        assert abs(x[4]) > V0 + 2 * STEPS[4]
    else:
        assert abs(x[4]) + STEPS[4] < V0
        assert (abs(fa) < plant.f_stick_n) == (mode == "stuck")
    J = ek.jacobian(x, u, prm, DT, V0, FLOOR)
    Jfd = fd_jacobian(prm, x, u)
    # Compare the increment f(x) - x, whose derivative J - I is not swamped by the identity,
    # in scaled units so that entries of different physical units are comparable.
    s = np.array(ek.SCALE)
    G = (J - np.eye(6)) * s[None, :] / s[:, None]
    Gfd = (Jfd - np.eye(6)) * s[None, :] / s[:, None]
    tol = 1e-6 * np.abs(G) + 1e-9 * np.abs(G).max()
    assert np.all(np.abs(G - Gfd) <= tol), np.abs(G - Gfd) / np.maximum(np.abs(G), 1e-300)
    # The friction row of the branch (corrections 4, 5).
    TAm = DT * plant.area_m2 / plant.mass_kg
    if mode == "stuck":
        np.testing.assert_array_equal(J[4], [0, 0, 0, 0, 1, 0])
    else:
        assert J[4, 1] == pytest.approx(TAm, rel=1e-12)
        assert J[4, 2] == pytest.approx(-TAm, rel=1e-12)
    # the covariance prediction multiplies F's structural non-zeros only: it covers them all
    nz = np.zeros((6, 6), bool)
    for a in range(6):
        nz[a, ek.JAC_NZ[a, :ek.JAC_NNZ[a]]] = True
    assert (J[~nz] == 0).all()


def test_the_sparse_prediction_is_the_dense_product(plant, prm):
    """One sample's prior covariance F P F^T + Q: the kernel's sparse product against numpy's
    dense one (to rounding: numpy sums in another order), on a random symmetric P, with each
    friction mode's Jacobian."""
    from methods.ekf.covariance import predict_sparse

    rng = np.random.default_rng(3)
    s = np.array(ek.SCALE)
    for name, (state, u, _) in BRANCHES.items():
        x = np.array(state, dtype=float)
        F = ek.jacobian(x, u, prm, DT, V0, FLOOR)
        A = rng.standard_normal((6, 6))
        P = A @ A.T
        qs = rng.random(6)
        Fs = F * s[None, :] / s[:, None]
        dense = Fs @ P @ Fs.T + np.diag(qs)
        Pk, Fk, W, xk = P.copy(), F.copy(), np.empty((6, 6)), np.empty(6)
        ok = predict_sparse(xk, ek.f_model(x, u, prm, DT, V0), Pk, Fk, W, qs, s, ek.JAC_NZ,
                            ek.JAC_NNZ, 1e9)
        assert ok, name
        np.testing.assert_allclose(Pk, dense, rtol=1e-12, atol=1e-12 * np.abs(dense).max())


def test_jacobian_regularised_at_zero_drop(prm, plant):
    # At p1 = ps with the spool open towards chamber 1 the exact derivative is infinite.
    x = np.array([6e-5, plant.ps_pa, 5e6, 0.25, 0.1, 0.0])
    J = ek.jacobian(x, 1.0, prm, DT, V0, FLOOR)
    assert np.all(np.isfinite(J))
    V1 = plant.v1_0_m3 + plant.area_m2 * (x[3] - plant.x_min_m)
    expect = 1.0 - DT * plant.beta_pa / V1 * plant.valve_coeff * x[0] * 0.5 / np.sqrt(FLOOR)
    assert J[1, 1] == pytest.approx(expect, rel=1e-12)


def test_end_stop_projection(prm, plant):
    x = np.array([0.0, 7e6, 7e6, plant.x_max_m + 1e-3, 0.2, 0.0])
    assert ek.end_stop_project(x, prm)
    assert x[3] == plant.x_max_m and x[4] == 0.0
    x = np.array([0.0, 7e6, 7e6, plant.x_min_m - 1e-3, 0.2, 0.0])  # leaving the stop: keep v
    assert ek.end_stop_project(x, prm)
    assert x[3] == plant.x_min_m and x[4] == 0.2
    x = np.array([0.0, 7e6, 7e6, 0.3, -0.2, 0.0])
    assert not ek.end_stop_project(x, prm)
    assert x[3] == 0.3 and x[4] == -0.2


# ---------------------------------------------------------------- against filterpy

def filterpy_residuals(plant, prm, u, zx, zp1, zp2, q, r, p0, x0):
    """filterpy's EKF in SI, predict_x overridden with f_model and F set to the Jacobian."""

    class EKF(ExtendedKalmanFilter):
        def predict_x(self, uu=0):
            self.x = ek.f_model(self.x, uu, prm, DT, V0)

    f = EKF(dim_x=6, dim_z=3)
    f.x = np.array(x0, dtype=float)
    f.P = np.diag(p0).astype(float)
    f.Q = np.diag(q).astype(float)
    f.R = np.diag(r).astype(float)
    H = np.zeros((3, 6))
    H[0, 3] = H[1, 1] = H[2, 2] = 1.0
    n = u.shape[0]
    res = np.empty((n, 3))
    prior = np.empty((n, 6))
    for j in range(n):
        prior[j] = f.x
        f.update(np.array([zx[j], zp1[j], zp2[j]]), HJacobian=lambda s: H, Hx=lambda s: H @ s)
        res[j] = f.y
        f.F = ek.jacobian(f.x, u[j], prm, DT, V0, FLOOR)
        f.predict(u[j])
    return res, prior


def moving_average(a, w=100):
    c = np.cumsum(np.insert(a, 0, 0.0))
    return (c[w:] - c[:-w]) / w


# filterpy inverts the SI innovation covariance (rcond ~1e-19: 1e-10 m^2 beside 4e8 Pa^2) and scipy warns; with
# LU and partial pivoting on this nearly diagonal matrix the result is still accurate: the SI
# filterpy run agrees with the scaled kernel to ~1e-12, so no scaled filterpy run is needed.
@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")
def test_matches_filterpy(plant, prm):
    n = 1500
    u, zx, zp1, zp2 = make_data(plant, prm, n)
    q, r, p0, x0 = ek.TUNING_B_Q, ek.WORKING_R, ek.WORKING_P0, working_x0(plant)
    res, est, status = ek.ekf_batch(plant, u, zx, zp1, zp2, DT, q, r, p0, x0,
                                    v0_mps=V0, dp_floor_pa=FLOOR, return_states=True)
    assert status.tolist() == [0]
    ref, prior = filterpy_residuals(plant, prm, u[0], zx[0], zp1[0], zp2[0], q, r, p0, x0)
    for c in range(3):
        scale = np.sqrt(np.mean(ref[:, c] ** 2))
        np.testing.assert_allclose(res[0, :, c], ref[:, c], rtol=1e-6, atol=1e-6 * scale)
    s = np.array(ek.SCALE)
    np.testing.assert_allclose(est[0] / s, prior / s, rtol=1e-6, atol=1e-6)
    for c in (1, 2):
        ma, ma_ref = moving_average(np.abs(res[0, :, c])), moving_average(np.abs(ref[:, c]))
        np.testing.assert_allclose(ma, ma_ref, rtol=1e-6)
    # The pressure residuals are of the size the feasibility study found (~4.5e4 Pa).
    assert 2e4 < np.mean(np.abs(res[0, 500:, 1:])) < 2e5


def test_pressure_only_estimates_and_nan_start(plant, prm):
    n = 300
    u, zx, zp1, zp2 = make_data(plant, prm, n, k=2, seed=3)
    q, r, p0 = ek.TUNING_B_Q, ek.WORKING_R, ek.WORKING_P0
    x0_explicit = np.stack([working_x0(plant, zx[0, 0]), working_x0(plant, zx[1, 0])])
    full, est6, _ = ek.ekf_batch(plant, u, zx, zp1, zp2, DT, q, r, p0, x0_explicit,
                                 return_states=True)
    res, est2, status = ek.ekf_batch(plant, u, zx, zp1, zp2, DT, q, r, p0, ek.working_x0(plant))
    assert est2.shape == (2, n, 2) and est6.shape == (2, n, 6) and res.shape == (2, n, 3)
    np.testing.assert_array_equal(res, full)
    np.testing.assert_array_equal(est2, est6[:, :, 1:3])
    assert est6[0, 0, 3] == zx[0, 0] and est6[1, 0, 3] == zx[1, 0]


# ---------------------------------------------------------------- failure and determinism

def test_divergence_is_per_trial(plant, prm):
    n = 400
    u, zx, zp1, zp2 = make_data(plant, prm, n, k=4, seed=1)
    u, zp1, zx = u.copy(), zp1.copy(), zx.copy()
    u[1, 150] = np.inf         # a non-finite input: the state leaves every bound
    zx[2, 200] = 1e12          # a huge jump
    zp1[3, 100] = np.nan       # a measurement NaN: a skipped sample, not a divergence
    q, r, p0, x0 = ek.TUNING_B_Q, ek.WORKING_R, ek.WORKING_P0, working_x0(plant)
    res, est, status = ek.ekf_batch(plant, u, zx, zp1, zp2, DT, q, r, p0, x0)
    assert status.tolist() == [0, 1, 1, 0]
    assert np.all(np.isfinite(res[0])) and np.all(np.isfinite(est[[0, 3]]))
    assert np.all(np.isnan(res[3, 100])) and np.isfinite(np.delete(res[3], 100, axis=0)).all()
    assert np.all(np.isnan(res[1, 151:])) and np.all(np.isfinite(res[1, :150]))
    assert np.all(np.isnan(res[2, 201:])) and np.all(np.isfinite(res[2, :201]))
    # The healthy trials are exactly what they give alone.
    alone, _, st = ek.ekf_batch(plant, u[[0, 3]], zx[[0, 3]], zp1[[0, 3]], zp2[[0, 3]], DT,
                                q, r, p0, x0)
    assert st.tolist() == [0, 0]
    np.testing.assert_array_equal(alone, res[[0, 3]])


def test_absurd_process_noise_diverges(plant, prm):
    n = 300
    u, zx, zp1, zp2 = make_data(plant, prm, n, k=2, seed=2)
    x0 = working_x0(plant)
    x0s = np.stack([x0, x0])
    x0s[1, 4] = 1e150  # an absurd start velocity: the pressures leave every bound
    res, _, status = ek.ekf_batch(plant, u, zx, zp1, zp2, DT, (1e300,) * 6, ek.WORKING_R,
                                  ek.WORKING_P0, x0)
    assert status.tolist() == [1, 1]
    res, _, status = ek.ekf_batch(plant, u, zx, zp1, zp2, DT, ek.TUNING_B_Q, ek.WORKING_R,
                                  ek.WORKING_P0, x0s)
    assert status.tolist() == [0, 1]
    assert np.all(np.isfinite(res[0])) and np.isnan(res[1, -1]).all()


def test_deterministic(plant, prm):
    n = 500
    u, zx, zp1, zp2 = make_data(plant, prm, n, k=5, seed=4)
    args = (plant, u, zx, zp1, zp2, DT, ek.TUNING_B_Q, ek.WORKING_R, ek.WORKING_P0,
            ek.working_x0(plant))
    a = ek.ekf_batch(*args, return_states=True)
    b = ek.ekf_batch(*args, return_states=True)
    for x, y in zip(a, b):
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)
    # A trial's result does not depend on the batch it runs in.
    c = ek.ekf_batch(plant, u[2:3], zx[2:3], zp1[2:3], zp2[2:3], *args[5:], return_states=True)
    np.testing.assert_array_equal(c[0][0], a[0][2])


def test_end_stops_keep_the_estimate_on_the_stroke(plant, prm):
    n = 400
    u, zx, zp1, zp2 = make_data(plant, prm, n, k=1, seed=5)
    # Measurements pinned past x_max: the projected prior never leaves the stroke.
    zx = np.full_like(zx, plant.x_max_m + 0.01)
    x0 = working_x0(plant, plant.x_max_m)
    _, est, status = ek.ekf_batch(plant, u, zx, zp1, zp2, DT, ek.TUNING_B_Q, ek.WORKING_R,
                                  ek.WORKING_P0, x0, end_stops=True, return_states=True)
    assert status.tolist() == [0]
    assert est[0, :, 3].max() <= plant.x_max_m


def test_measurements_wrapper(plant, prm):
    from datasets.batch import Measurements

    n = 200
    u, zx, zp1, zp2 = make_data(plant, prm, n, k=2, seed=6)
    data = Measurements(np.arange(n) * DT, DT, u.astype(np.float32), zx.astype(np.float32),
                        zp1.astype(np.float32), zp2.astype(np.float32))
    res, est, status = ek.ekf_measurements(plant, data)
    ref = ek.ekf_batch(plant, data.u_v, data.x_m, data.p1_pa, data.p2_pa, DT, ek.TUNING_B_Q,
                       ek.WORKING_R, ek.WORKING_P0, ek.working_x0(plant))
    assert res.dtype == np.float64 and status.dtype == np.int8
    np.testing.assert_array_equal(res, ref[0])
    with pytest.raises(ValueError):
        ek.ekf_batch(plant, u, zx, zp1, zp2, DT, (1.0,) * 5, ek.WORKING_R, ek.WORKING_P0,
                     ek.working_x0(plant))
