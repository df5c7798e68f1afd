"""The constant-gain nonlinear observer: the gain design, its stability, convergence on
noise-free data, the kernel against a plain-Python reference, divergence."""
import math

import numpy as np
import pytest

from datasets.plant import load_plant
from datasets.scenario import Noise, Scenario, Variability
from datasets.simulator import simulate
from methods.ekf import kernel as ek
from methods.observer import ObserverDetector
from methods.observer import kernel as ob_kernel

DT = 1e-3
PARAMS = dict(q_diag=[1e-14, 1e9, 1e9, 1e-10, 1e-4, 1e-8], r_diag=[1e-10, 4e8, 4e8],
              x0=[0.0, None, None, None, 0.0, 0.0], x_op_m=0.303, u_op_v=6.0 / math.pi,
              v_smooth_mps=1e-3, v0_mps=1e-3, end_stops=True)
SIGMA_PA = 2e4  # the default sensor noise, the scale residuals are judged against


@pytest.fixture(scope="module", params=["paper_stable", "paper"])
def plant(request):
    return load_plant(request.param)


def detector(plant, **kw):
    det = ObserverDetector(**{**PARAMS, **kw})
    det.plant_ = plant
    return det


def test_linear_error_dynamics_are_stable(plant):
    d = detector(plant).design(DT)
    E = d["Ad"] - d["L"] @ d["C"]
    np.testing.assert_allclose(E, d["Ad"] @ (np.eye(6) - d["Ks"] @ d["C"]), atol=1e-9)
    rho = np.abs(np.linalg.eigvals(E)).max()
    assert rho < 1.0
    np.testing.assert_allclose(np.sort(np.abs(d["poles"])), np.sort(np.abs(np.linalg.eigvals(E))),
                               rtol=1e-6)
    # L from dlqe is the predictor form of the filter gain used by the observer
    np.testing.assert_allclose(d["L"], d["Ad"] @ d["Ks"], rtol=1e-6, atol=1e-12)


def test_frozen_jacobian_error_dynamics_are_stable_over_the_stroke(plant):
    """F(x) (I - K H) for the Euler model's Jacobian at states across the stroke, both spool
    signs, +-3.5 MPa load and every friction mode: spectral radius < 1 (0.72 at most)."""
    K = detector(plant).design(DT)["K"]
    H = np.zeros((3, 6))
    H[0, 3] = H[1, 1] = H[2, 2] = 1.0
    prm = ek.pack_plant(plant)
    worst = 0.0
    for x in np.linspace(0.02, 0.58, 8):
        for xsp in (-1.2e-4, 5e-5):
            for load in (-3.5e6, 0.0, 3.5e6):
                for v in (-0.25, 0.0, 0.05):
                    st = np.array([xsp, plant.ps_pa / 2 + load / 2, plant.ps_pa / 2 - load / 2, x, v, 0.0])
                    F = ek.jacobian(st, 0.0, prm, DT, 1e-3, 1e4)
                    worst = max(worst, np.abs(np.linalg.eigvals(F @ (np.eye(6) - K @ H))).max())
    assert worst < 0.8


def test_estimates_converge_on_noise_free_data():
    plant = load_plant("paper_stable")
    sc = Scenario(plant=plant, duration_s=6.0, substep_s=2.5e-4, noise=Noise(0.0, 0.0),
                  variability=Variability(0.0, 0.0, 0.0, 0.0))
    batch = simulate(sc, 0, 1, range(2), truth=True)
    residual, est, status = detector(plant).residuals(batch.measurements())
    assert list(status) == ["ok", "ok"]
    after = slice(1000, None)  # after the first second
    assert np.abs(residual[:, after]).mean() < 0.15 * SIGMA_PA
    for name in ("p1", "p2"):
        err = np.abs(est[f"{name}_hat_pa"][:, after] - batch.truth[f"{name}_true_pa"][:, after])
        # tens of Pa while the ram slips; the mean is set by short transients at the stroke
        # reversals (stick/slip, which the Euler model places within a sample)
        assert np.median(err) < 0.01 * SIGMA_PA
        assert err.mean() < 0.15 * SIGMA_PA


def reference_observer(plant, K, u, zx, zp1, zp2, x0, v0, end_stops):
    """The observer of the module doc in plain Python with `methods.ekf.kernel.f_model`."""
    prm = ek.pack_plant(plant)
    x = x0.copy()
    out = np.empty((u.size, 2))
    for j in range(u.size):
        e = np.array([zx[j] - x[3], zp1[j] - x[1], zp2[j] - x[2]])
        out[j] = e[1:]
        x = ek.f_model(x + K @ e, u[j], prm, DT, v0)
        if end_stops:
            ek.end_stop_project(x, prm)
    return out


def test_kernel_equals_reference():
    plant = load_plant("paper_stable")
    sc = Scenario(plant=plant, duration_s=1.5, substep_s=2.5e-4)
    data = simulate(sc, 0, 1, range(2)).measurements()
    det = detector(plant)
    residual, _, _ = det.residuals(data)
    K = det.design(DT)["K"]
    x0 = det.initial_states(data)
    for i in range(2):
        ref = reference_observer(plant, K, data.u_v[i], data.x_m[i], data.p1_pa[i], data.p2_pa[i],
                                 x0[i], 1e-3, True)
        np.testing.assert_allclose(residual[i], ref, rtol=1e-9, atol=1e-6)


def test_divergence_is_reported():
    """An over-correcting gain (3 on each pressure: the error is multiplied by -2 per sample)."""
    plant = load_plant("paper_stable")
    sc = Scenario(plant=plant, duration_s=3.0, substep_s=2.5e-4)
    data = simulate(sc, 0, 1, range(1)).measurements()
    det = detector(plant)
    k, n = 1, data.n_samples
    res = np.empty((k, n, 2))
    est = np.empty((k, n, 2))
    status = np.empty(k, dtype=np.int8)
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (data.u_v, data.x_m, data.p1_pa, data.p2_pa)]
    K = np.zeros((6, 3))
    K[1, 1] = K[2, 2] = 3.0
    ob_kernel.observer_batch_kernel(ek.pack_plant(plant), *arrays, DT, K,
                             det.initial_states(data), 1e-3, False, res, est, status)
    assert status[0] == ek.STATUS_DIVERGED
    first_nan = np.argmax(np.isnan(res[0, :, 0]))
    assert first_nan > 0 and np.isnan(res[0, first_nan:]).all()
