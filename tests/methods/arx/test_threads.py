"""An ARX fit gives the same bits whatever the BLAS thread count: a joblib sweep and a serial
one (and any machine) fill the fit cache with the same coefficients."""
import numpy as np
from threadpoolctl import threadpool_limits

from datasets.batch import Measurements
from methods.arx import ARXDetector

DT = 1e-3


def calibration(k=8, n=20000, seed=3) -> Measurements:
    """Signals long enough that the QR of the regression is split over BLAS threads."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((k, n))
    x = 0.21 + 1e-3 * np.cumsum(rng.standard_normal((k, n)), axis=1) * 0.01
    p1 = 6.9e6 + 1e5 * np.cumsum(rng.standard_normal((k, n)), axis=1) / np.sqrt(n)
    p2 = 6.9e6 - 1e5 * np.cumsum(rng.standard_normal((k, n)), axis=1) / np.sqrt(n)
    return Measurements(np.arange(n) * DT, DT, u, x, p1, p2)


def fit_state(data, threads: int) -> dict:
    det = ARXDetector(na_grid=[1, 2, 4], nb_grid=[1, 2, 4], validation_fraction=0.3,
                      max_fit_trials=64, rmse_tolerance=1e-3)
    with threadpool_limits(limits=threads, user_api="blas"):
        det._fit_generator(data)
    return det._generator_state()


def test_fit_is_bit_identical_with_one_and_two_blas_threads():
    data = calibration()
    one, two = fit_state(data, 1), fit_state(data, 2)
    assert one.keys() == two.keys()
    for k in one:
        a, b = np.asarray(one[k]), np.asarray(two[k])
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes(), k
