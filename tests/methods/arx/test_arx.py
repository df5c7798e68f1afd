"""ARX identification on synthetic data of known structure: coefficients, order selection, the
exactness of the QR shortcut, residuals."""
import numpy as np
import pytest

from datasets.batch import Measurements
from datasets.errors import ConfigError
from methods.arx import ARXDetector
from methods.arx import identify as arx

DT = 1e-3
# chamber 1: (na, nb) = (2, 2); chamber 2: (1, 4). Columns as arx.column_names(na, nb).
TRUE = {
    0: (2, 2, np.array([1.5, -0.6, 0.3, 0.2, 0.5, -0.3, 0.1, 0.2])),
    1: (1, 4, np.array([0.9, 0.2, -0.1, 0.15, 0.05, -0.4, 0.2, 0.1, -0.05, 0.02, 0.5])),
}
NOISE_MPA = 0.01


def synthetic(k=12, n=3000, seed=0) -> Measurements:
    """Signals that follow the TRUE equation-error ARX models exactly (MPa, V, mm -> SI)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((k, n))
    x = np.cumsum(0.1 * rng.standard_normal((k, n)), axis=1) + 300.0
    ps = []
    for ch in (0, 1):
        na, nb, th = TRUE[ch]
        p = np.full((k, n), 5.0)
        w = NOISE_MPA * rng.standard_normal((k, n))
        for t in range(max(na, nb), n):
            reg = np.concatenate([p[:, t - na:t][:, ::-1], u[:, t - nb:t][:, ::-1],
                                  x[:, t - nb:t + 1][:, ::-1], np.ones((k, 1))], axis=1)
            p[:, t] = reg @ th + w[:, t]
        ps.append(p)
    t_s = np.arange(n) * DT
    return Measurements(t_s, DT, u, x * arx.MM, ps[0] * arx.MPA, ps[1] * arx.MPA)


@pytest.fixture(scope="module")
def data():
    return synthetic()


def fitted(data, **kw):
    params = dict(na_grid=[1, 2, 4], nb_grid=[1, 2, 4], validation_fraction=0.3,
                  max_fit_trials=64, rmse_tolerance=1e-3)
    params.update(kw)
    det = ARXDetector(**params)
    det._fit_generator(data)
    return det


def test_order_selection_picks_the_true_orders(data):
    det = fitted(data)
    assert det.orders_.tolist() == [[2, 2], [1, 4]]
    # models missing a true lag are clearly worse on validation
    rmse = det.validation_rmse_pa_
    assert rmse[0, 0, :].min() > 1.5 * rmse[0, 1, 1]   # na = 1 for chamber 1
    assert rmse[1, :, 0].min() > 1.05 * rmse[1, 0, 2]  # nb = 1 for chamber 2


def test_least_squares_recovers_the_coefficients(data):
    det = fitted(data)
    for ch, theta in enumerate((det.theta_p1_, det.theta_p2_)):
        na, nb, true = TRUE[ch]
        assert theta.shape == true.shape
        np.testing.assert_allclose(theta, true, atol=0.02)


def test_qr_shortcut_equals_explicit_least_squares(data):
    """The sub-model solved on R of the largest regression equals lstsq on its own columns."""
    u, x, ps = arx.signals(data)
    X, y = arx.regressors(ps[1], u, x, 4, 4, 4)
    Xy = np.column_stack([X, y])
    R = arx.tsqr([Xy[i:i + 5000] for i in range(0, len(Xy), 5000)])
    for na, nb in [(1, 1), (2, 4), (4, 2)]:
        cols = arx.subset(na, nb, 4, 4)
        Xs, ys = arx.regressors(ps[1], u, x, na, nb, 4)
        ref, res, *_ = np.linalg.lstsq(Xs, ys, rcond=None)
        theta = arx.solve_subset(R, cols)
        np.testing.assert_allclose(theta, ref, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(arx.sse_subset(R, cols, theta), res[0], rtol=1e-7)


def test_tsqr_factorises_the_stacked_blocks_as_a_plain_stack_would(data):
    """[R; B] assembled in Fortran order gives the R of the same LAPACK calls on the vstack of
    R and B, bit for bit, with design blocks (Fortran order) and C-order blocks alike."""
    import scipy.linalg.lapack

    u, x, ps = arx.signals(data)
    Xy = arx.design(ps[0], u, x, 4, 4, 4)
    for blocks in ([Xy[i:i + 7000] for i in range(0, len(Xy), 7000)],
                   [np.ascontiguousarray(Xy[i:i + 4000]) for i in range(0, len(Xy), 4000)]):
        R = None
        for B in blocks:
            qr, *_ = scipy.linalg.lapack.dgeqrf(np.asfortranarray(B if R is None
                                                                  else np.vstack([R, B])))
            R = np.triu(qr[:min(qr.shape)])
        assert arx.tsqr(blocks).tobytes() == R.tobytes()


def test_residuals_are_the_one_step_errors(data):
    det = fitted(data)
    residual, est, status = det.residuals(data)
    assert residual.shape == (data.n_trials, data.n_samples, 2)
    assert list(status) == ["ok"] * data.n_trials
    assert np.all(residual[:, :2, 0] == 0) and np.all(residual[:, :4, 1] == 0)
    # white equation error of NOISE_MPA: the one-step error is that noise
    std = residual[:, 10:].std(axis=(0, 1)) / arx.MPA
    np.testing.assert_allclose(std, NOISE_MPA, rtol=0.05)
    np.testing.assert_allclose(est["p1_hat_pa"][:, 10:], data.p1_pa[:, 10:] - residual[:, 10:, 0],
                               rtol=1e-6)


def test_fit_uses_at_most_max_fit_trials(data):
    det = fitted(data, max_fit_trials=5)
    assert det.n_fit_trials_ == 5
    state = det._generator_state()
    other = ARXDetector([1, 2, 4], [1, 2, 4], 0.3, 5, 1e-3)
    other._set_generator_state(state)
    np.testing.assert_array_equal(other.residuals(data)[0], det.residuals(data)[0])


@pytest.mark.parametrize("key,value", [("na_grid", []), ("nb_grid", [0]),
                                       ("validation_fraction", 1.0), ("max_fit_trials", 1),
                                       ("rmse_tolerance", -0.1)])
def test_bad_keywords_are_config_errors(data, key, value):
    with pytest.raises(ConfigError, match=key):
        fitted(data, **{key: value})
