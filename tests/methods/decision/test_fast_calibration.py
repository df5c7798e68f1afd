"""The calibration's fast paths give the floats of the straightforward ones: the GEV fit is
scipy's `genextreme.fit` to the last bit, and the held excursions from the series' peaks are
those of the barrier passes over every sample."""
import numpy as np
import pytest
from scipy import stats

from methods.decision import held_excursions
from methods.decision.gev import genextreme_fit, genextreme_nnlf


def samples():
    """Maxima of several laws and sizes: GEV of both shape signs, Gumbel, Gaussian maxima (a
    light tail), Pareto (a heavy one), and rounded values (ties)."""
    rng = np.random.default_rng(11)
    yield stats.genextreme.rvs(0.3, loc=2.0, scale=0.5, size=64, random_state=rng)
    yield stats.genextreme.rvs(-0.4, loc=-1.0, scale=3.0, size=200, random_state=rng)
    yield rng.gumbel(5.0, 0.2, 30)
    yield np.maximum.reduce(rng.standard_normal((100, 64)))
    yield rng.pareto(2.0, 120) + 1.0
    yield np.round(rng.normal(10.0, 1.0, 80), 1)
    yield 1e4 + rng.exponential(1e-3, 15)


@pytest.mark.parametrize("x", list(samples()))
def test_gev_fit_is_scipys_to_the_last_bit(x):
    ours, ref = genextreme_fit(x), stats.genextreme.fit(x)
    assert np.array(ours).tobytes() == np.array(ref).tobytes()


def test_gev_objective_is_scipys_inside_outside_the_support_and_at_shape_zero():
    rng = np.random.default_rng(2)
    x = np.maximum.reduce(rng.standard_normal((50, 64)))
    m, s = x.mean(), x.std()
    points = [(0.0, m, s), (0.3, m, s), (-0.3, m, s), (0.2, m, -1.0), (np.nan, m, s),
              (5.0, m, s), (-5.0, m, s), (1.0, m, s), (0.1, np.inf, s)]  # 5, -5: points outside
    points += [(rng.normal(0, 0.5), m + rng.normal(0, s), abs(rng.normal(s, s)))
               for _ in range(50)]
    for theta in points:
        theta = np.array(theta)
        ours = genextreme_nnlf(theta, x)
        ref = stats.genextreme._penalized_nnlf(theta, x)
        assert np.float64(ours).tobytes() == np.float64(ref).tobytes(), theta
    one = np.array([5.0])  # outside the support at c = 0.5: scipy keeps a lone point whole
    theta = np.array([0.5, 0.0, 1.0])
    assert genextreme_nnlf(theta, one) == stats.genextreme._penalized_nnlf(theta, one)


def test_gev_fit_refuses_a_non_finite_sample():
    with pytest.raises(ValueError):
        genextreme_fit([1.0, np.nan, 2.0])


@pytest.mark.parametrize("kind", ["walk", "ties", "zeros", "cusum", "holes"])
def test_excursions_from_the_peaks_are_those_of_every_sample(kind):
    """Birth, death and floor arrays bit for bit (the sign of a zero included), on series with
    ties, both zeros, flat stretches at 0 and NaN / infinite samples, for several holds, kept
    counts and monitoring starts."""
    rng = np.random.default_rng(["walk", "ties", "zeros", "cusum", "holes"].index(kind))
    for case in range(40):
        k, n = int(rng.integers(1, 5)), int(rng.choice([1, 2, 3, 9, 300, 2000]))
        w = rng.standard_normal((k, n))
        z = {"walk": np.cumsum(w, axis=1), "ties": np.round(np.cumsum(w, axis=1)),
             "zeros": np.round(w) * rng.choice([-1.0, 1.0], (k, n)),
             "cusum": np.maximum(0.0, np.cumsum(w - 0.3, axis=1)), "holes": w.copy()}[kind]
        if kind == "holes":
            z[rng.random((k, n)) < 0.05] = np.nan
            z[rng.random((k, n)) < 0.02] = np.inf
            z[rng.random((k, n)) < 0.02] = -np.inf
        mon = np.arange(n) >= rng.integers(0, n + 1)
        if case % 3 == 0:
            mon = rng.random(n) < 0.9
        hold, keep = int(rng.choice([1, 2, 5, 40])), int(rng.choice([1, 3, 64]))
        fast = held_excursions(z, mon, hold, keep)
        full = held_excursions(z, mon, hold, keep, every_sample=True)
        for a, b in ((fast.birth, full.birth), (fast.death, full.death), (fast.floor, full.floor)):
            assert a.tobytes() == b.tobytes(), (case, k, n, hold, keep)
