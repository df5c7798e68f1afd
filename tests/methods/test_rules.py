"""The CUSUM, GLR and chi-square decision rules (methods.decision) on synthetic residuals, the
context they need, and `MovingAverage` unchanged by the context machinery."""
import numpy as np
import pytest
from scipy import stats

from benchmark import metrics
from datasets.batch import Measurements
from datasets.errors import ConfigError
from datasets.faults import CODES
from methods import decision as D
from methods.base import ResidualDetector
from methods.decision import GLR, Chi2, Cusum, DecisionOutput, MovingAverage

# Short trials: 3 s at 100 Hz, reference [0.5, 1.0) s, monitored from 1.0 s (200 samples).
DT = 0.01
T = np.arange(300) * DT
SHORT = dict(warmup_s=0.5, reference_s=(0.5, 1.0), hold_s=0.05)
MONITORED_H = 2.0 / 3600
SIGMA = 2e4
RULE_KW = {"cusum": dict(drift=0.2, mean_window_s=0.4),
           "glr": dict(window_s=0.5, grid_s=0.05, mean_window_s=0.4),
           "chi2": dict(window_s=0.2, mean_window_s=0.4)}
NEW_RULES = ("cusum", "glr", "chi2")


def rate_for(p):
    """target_fa_per_h whose per-trial probability on the short trials is p."""
    return -np.log1p(-p) / MONITORED_H


def square_sign(k, n=T.size, period_s=0.5, seed=0):
    """dp_sign (k, n) int8: a square wave of the given period with a random phase per trial."""
    phase = np.random.default_rng(seed).uniform(0, period_s, (k, 1))
    return np.where(((T[None, :n] + phase) % period_s) < period_s / 2, 1, -1).astype(np.int8)


def healthy(k, seed, n=T.size):
    """(residual (k, n, 2), context): white Gaussian residuals, a square-wave dp_sign and
    chi-square(3) NIS, all independent."""
    rng = np.random.default_rng(seed)
    res = rng.normal(0.0, SIGMA, (k, n, 2))
    ctx = {"dp_sign": square_sign(k, n, seed=seed + 1000), "nis": rng.chisquare(3, (k, n))}
    return res, ctx


def make(name, **kw):
    return D.RULES[name](**{**SHORT, **RULE_KW.get(name, {}), **kw})


def fitted(name, seed=0, k=400, **kw):
    return make(name, **kw).fit(*healthy(k, seed)[:1], T, context=healthy(k, seed)[1])


def leak(kind, size=3.0, at_s=2.0, seed=5, k=1):
    """Healthy trials plus the signed pattern of a leak from at_s on (size in noise sigmas):
    external_i lowers e_i; internal lowers e1 and raises e2 along sign(p1 - p2). The NIS
    rises by (size)^2 on the leaking channels (the energy of the shift)."""
    res, ctx = healthy(k, seed)
    on = T >= at_s
    sgn = ctx["dp_sign"].astype(np.float64)
    if kind == "external_1":
        res[:, on, 0] -= size * SIGMA
    elif kind == "external_2":
        res[:, on, 1] -= size * SIGMA
    else:
        res[:, on, 0] -= size * SIGMA * sgn[:, on]
        res[:, on, 1] += size * SIGMA * sgn[:, on]
    ctx["nis"][:, on] += size ** 2 * (2 if kind == "internal" else 1)
    return res, ctx


# ------------------------------------------------------------------- hand-computed statistics
def test_cusum_against_hand_computed_sequence():
    # reference [0, 0.4) s = 4 samples of e1 = +-1: mean 0, std 1, so z = e1 (and s1 = e1 sgn)
    t = np.arange(9) * 0.1
    e1 = np.array([1, -1, 1, -1, 0.5, 2.0, -1.0, 3.0, 0.0])
    sgn = np.array([1, 1, 1, 1, 1, -1, 1, -1, 1], dtype=np.int8)
    res = np.stack([e1, np.zeros(9)], axis=-1)[None]
    rule = Cusum(drift=0.5, warmup_s=0.0, reference_s=(0.0, 0.4), hold_s=0.0)
    stat = rule.statistic(res, t, context={"dp_sign": sgn[None]})[0]
    # e1 from t_mon (sample 4): S+ = 0, 1.5, 0, 2.5, 2.0; S- = 0, 0, 0.5, 0, 0
    np.testing.assert_allclose(stat[:, 0], [0, 0, 0, 0, 0, 1.5, 0.5, 2.5, 2.0])
    # s1 = e1 * sgn = 0.5, -2, -1, -3, 0: S+ = 0 throughout; S- = 0, 1.5, 2.0, 4.5, 4.0
    np.testing.assert_allclose(stat[:, 2], [0, 0, 0, 0, 0, 1.5, 2.0, 4.5, 4.0])
    np.testing.assert_array_equal(stat[:, 1], 0.0)  # e2 is constant: z = 0
    np.testing.assert_array_equal(stat[:, 3], 0.0)
    np.testing.assert_allclose(stat[:, 4], [0, 0, 0, 0, 0, 1.5, 2.0, 4.5, 4.0])


def test_cusum_matches_naive_loop():
    z = np.random.default_rng(3).normal(size=(3, 50, 4))
    z[2, 30, 1] = np.nan
    comb, per, iso = D.cusum_statistic(z, 0.3, i_mon=5)
    for i in range(3):
        sp, sm = np.zeros(4), np.zeros(4)
        for j in range(50):
            if j < 5:
                assert comb[i, j] == 0
                continue
            sp = np.maximum(0, sp + z[i, j] - 0.3)
            sm = np.maximum(0, sm - z[i, j] - 0.3)
            sp[np.isnan(z[i, j])] = sm[np.isnan(z[i, j])] = np.nan
            if i == 2 and j >= 30:
                assert np.isnan(comb[i, j])  # NaN propagates
                continue
            np.testing.assert_allclose(per[i, j], np.maximum(sp, sm), rtol=1e-6)
            assert comb[i, j] == pytest.approx(np.maximum(sp, sm).max())
            ev = [sm[0] - sp[3], sm[1] - sm[2], min(sm[2], sp[3])]
            assert iso[i, j] == np.argmax(ev) + 1


def test_glr_against_hand_computed_sequence():
    # one active channel, Sigma_L = I / L (white noise of unit variance): g_L = (L/2) m_L^2
    z = np.zeros((1, 3, 4))
    z[0, :, 0] = [1.0, 1.0, 3.0]
    lengths = np.array([1, 2, 3])
    sigma = np.stack([np.eye(4) / L for L in lengths])
    comb, per, iso = D.glr_statistic(z, lengths, sigma)
    # t=0: L=1 -> 0.5; t=1: L=2 -> (2/2)*1^2 = 1.0; t=2: L=1 -> 4.5, L=2 -> 4, L=3 -> 25/6
    np.testing.assert_allclose(comb[0], [0.5, 1.0, 4.5])
    np.testing.assert_allclose(per[0, :, 0], [0.5, 1.0, 4.5], rtol=1e-6)
    np.testing.assert_array_equal(per[0, :, 1:], 0.0)
    assert (iso[0] == CODES["external_2"]).all()  # e1 rose: the least-negative evidence is e2's
    # a correlated pair: g = 0.5 d^T (Sigma/L)^-1 d / L^2 with the full covariance
    z = np.zeros((1, 2, 4))
    z[0, :, :2] = [[1.0, 2.0], [0.0, 1.0]]
    cov = np.eye(4)
    cov[0, 1] = cov[1, 0] = 0.5
    lengths = np.array([2])
    comb, _, _ = D.glr_statistic(z, lengths, (cov / 2)[None])
    m = np.array([0.5, 1.5])
    expect = 0.5 * m @ np.linalg.inv(cov[:2, :2] / 2) @ m
    np.testing.assert_allclose(comb[0], [0.0, expect])  # L = 2 fits from the second sample


def test_glr_matches_brute_force():
    rng = np.random.default_rng(4)
    z = rng.normal(size=(2, 40, 4))
    lengths = np.array([3, 6, 9, 10])
    a = rng.normal(size=(len(lengths), 4, 4))
    sigma = np.einsum("lij,lkj->lik", a, a) + np.eye(4)
    comb, per, iso = D.glr_statistic(z, lengths, sigma, i_mon=4)
    for i in range(2):
        for j in range(40):
            best, arg = 0.0, None
            for li, L in enumerate(lengths):
                if j - 4 + 1 >= L:
                    m = z[i, j - L + 1:j + 1].mean(axis=0)
                    g = 0.5 * m @ np.linalg.inv(sigma[li]) @ m
                    if g > best:
                        best, arg = g, (li, m)
            assert comb[i, j] == pytest.approx(best, rel=1e-9, abs=1e-12)
            if arg is not None:
                li, m = arg
                np.testing.assert_allclose(per[i, j], 0.5 * m ** 2 / np.diag(sigma[li]), rtol=1e-5)
                assert iso[i, j] == D.isolate_signed(m)


def test_signed_channels_and_normalisation_kernel_match_numpy():
    res, ctx = healthy(3, 1)
    res[1, :, 1] = 7.0  # a constant channel: std 0 -> unit scale, z = 0
    win = make("cusum").windows(T)
    x = D.signed_channels(res, ctx["dp_sign"])
    z_ref, mean_ref, std_ref = D.reference_normalise(x, win.reference)
    blk = make("cusum")._block(res, ctx, slice(0, 3), win)
    np.testing.assert_allclose(blk["z"], z_ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(blk["mean"], mean_ref, rtol=1e-12)
    np.testing.assert_allclose(blk["std"], std_ref, rtol=1e-9)
    assert blk["std"][1, 1] == 1.0 and (blk["z"][1, :, 1] == 0).all()


def test_signed_isolation_rule():
    # [e1, e2, s1, s2] changes: e1 falls; e2 falls; s1 falls and s2 rises; the internal pattern
    # where sign(p1 - p2) stayed +1 (e1 falls too, but s2 rises: internal); no pattern fits
    # (least negative evidence); external_1 where the sign stayed +1 (s1 falls with e1)
    d = np.array([[-3.0, -1.0, 0.1, 0.0], [-1.0, -3.0, 0.0, 0.2], [0.3, 0.0, -2.0, 2.5],
                  [-2.0, 2.0, -2.0, 2.0], [0.0, 0.0, 1.0, 1.0], [-3.0, -1.0, -3.0, -1.0]])
    np.testing.assert_array_equal(D.isolate_signed(d), [1, 2, 3, 3, 2, 1])
    np.testing.assert_allclose(D.signed_evidence(d[2]), [-2.8, -2.0, 2.0])
    np.testing.assert_allclose(D.signed_evidence(d[3]), [0.0, -4.0, 2.0])


# ------------------------------------------------------------------ silent, step, isolation
@pytest.mark.parametrize("name", NEW_RULES)
def test_constant_residual_gives_no_alarm(name):
    rule = fitted(name)
    res = np.full((1, T.size, 2), 5e4)
    ctx = {"dp_sign": square_sign(1), "nis": np.full((1, T.size), 3.0)}
    out = rule.apply(res, T, context=ctx)
    assert rule.threshold_ > 0
    assert not out.alarm.any() and (out.isolated == -1).all()
    assert (out.score < 1).all()


@pytest.mark.parametrize("name", NEW_RULES)
@pytest.mark.parametrize("kind", ["external_1", "external_2", "internal"])
def test_step_alarms_and_isolates(name, kind):
    rule = fitted(name)
    # 4 sigmas: on these 400 short calibration trials the target (1 per hour) lies far beyond
    # the sample, where the fitted GEV tail (heavy for the CUSUM, with 1.5 runs per alarmed
    # trial) puts the CUSUM's threshold about 4x above the largest calibration maximum
    size = 4.0
    out = rule.apply(*leak(kind, size=size)[:1], T, context=leak(kind, size=size)[1])
    alarmed = out.alarm[0]
    assert alarmed.any() and not alarmed[T < 2.0].any()
    first = metrics.first_alarm_time(out.alarm, T, SHORT["hold_s"], t_from=2.0)[0]
    assert 2.0 + SHORT["hold_s"] <= first < 3.0  # confirmed after the hold, within a second
    decided = out.isolated[0, T >= first]  # what the monitor reports once it has confirmed
    assert (decided[decided >= 0] == CODES[kind]).mean() > 0.9
    assert out.score[0] > 1
    assert out.fault_size_indicator[0] == pytest.approx(size * SIGMA, rel=0.3)
    healthy_out = rule.apply(*healthy(1, 5)[:1], T, context=healthy(1, 5)[1])
    assert out.fault_size_indicator[0] > 3 * abs(healthy_out.fault_size_indicator[0])


@pytest.mark.parametrize("name", ["cusum", "glr"])
def test_ratio_isolation_option(name):
    rule = fitted(name, isolation="ratio")
    out = rule.apply(*leak("external_2")[:1], T, context=leak("external_2")[1])
    # a 3-sigma shift of e2 raises the moving average of |e2| only: the ratio rule's external_2
    assert out.alarm.any()
    decided = out.isolated[0, T >= 2.5]
    assert (decided[decided >= 0] == CODES["external_2"]).mean() > 0.9


@pytest.mark.parametrize("name", NEW_RULES)
def test_output_shapes_and_fields(name):
    rule = fitted(name)
    res, ctx = healthy(5, 9)
    out = rule.apply(res, T, context=ctx)
    assert isinstance(out, DecisionOutput)
    assert out.statistic.shape == (5, T.size, 5) and out.alarm.shape == (5, T.size)
    assert out.alarm.dtype == bool and out.isolated.dtype == np.int8
    assert out.fault_size_indicator.shape == out.score.shape == (5,)
    assert out.reference.shape == (5, 5) and out.threshold.shape == (5,)
    assert out.threshold[4] == rule.threshold_
    assert not out.alarm[:, T < 1.0].any()
    assert ((out.isolated == -1) == ~out.alarm).all()
    np.testing.assert_allclose(out.statistic, rule.statistic(res, T, context=ctx), rtol=1e-6)


# ----------------------------------------------------------------------------- calibration
@pytest.mark.parametrize("name", NEW_RULES)
def test_false_alarm_rate_on_fresh_sequences(name):
    """Calibrated on 10000 short healthy sequences (empirical count), 4000 fresh ones carry
    the target's counted runs per trial (mu) within a 99.9% normal interval of their own spread
    (a CUSUM re-alarms: the count, not the alarmed fraction, is what the metrics report)."""
    mu = -np.log1p(-0.05)
    res, ctx = healthy(10000, 20)
    rule = make(name, target_fa_per_h=rate_for(0.05)).fit(res, T, context=ctx)
    assert rule.calibration_method_ == "empirical" and rule.n_calibration_ == 10000
    assert rule.target_probability_ == pytest.approx(mu / rule.runs_per_alarm_)
    n_fresh = 4000
    out = rule.apply(*healthy(n_fresh, 21)[:1], T, context=healthy(n_fresh, 21)[1])
    first = metrics.first_alarm_time(out.alarm, T, SHORT["hold_s"], t_from=SHORT["warmup_s"])
    np.testing.assert_array_equal(np.isfinite(first), out.score > 1)
    runs = metrics.counted_runs(out.alarm, T, SHORT["hold_s"], SHORT["warmup_s"]).confirmed.sum(1)
    assert abs(runs.mean() - mu) <= 3.3 * runs.std() / np.sqrt(n_fresh)


@pytest.mark.parametrize("name", NEW_RULES)
def test_tiny_target_extrapolates_and_nan_trials(name):
    res, ctx = healthy(300, 12)
    res[3] = np.nan
    res[7, 250:] = np.nan
    rule = make(name, target_fa_per_h=rate_for(1e-4)).fit(res, T, context=ctx)
    assert rule.calibration_method_ == rule.tail and rule.n_calibration_ == 298
    assert np.isfinite(rule.threshold_)
    r, c = leak("external_1", size=4.0, k=3)
    r[1] = np.nan
    r[2, 150:] = np.nan
    out = rule.apply(r, T, context=c)
    assert out.alarm[0].any() and not out.alarm[1:].any()
    assert np.isnan(out.score[1:]).all() and np.isfinite(out.score[0])


@pytest.mark.parametrize("name", NEW_RULES)
def test_state_round_trip(name):
    rule = fitted(name)
    state = rule.state()
    assert all(isinstance(v, np.ndarray) and v.dtype.kind in "fiub" for v in state.values())
    again = type(rule).from_state(rule.get_params(), state)
    r, c = leak("internal", k=3)
    a, b = rule.apply(r, T, context=c), again.apply(r, T, context=c)
    for field in DecisionOutput.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_glr_per_sample_covariance_is_the_textbook_statistic():
    """covariance='per_sample': Sigma_L = Sigma_1 / L, i.e. g = (L/2) m^T Sigma^-1 m."""
    res, ctx = healthy(50, 2)
    rule = make("glr", covariance="per_sample").fit(res, T, context=ctx)
    inv1 = rule.glr_quad_[0] * rule.lengths_[0]  # quad = (Sigma_1 / L)^+ / L^2 = Sigma_1^-1 / L
    for l, L in enumerate(rule.lengths_):
        np.testing.assert_allclose(rule.glr_quad_[l] * L, inv1, rtol=1e-9)
    # per_length also sees the error of each trial's reference mean (50 samples), common to
    # every window: Var(m_L) = 1/L + 1/50 instead of 1/L, half the information at L = 50
    pl = make("glr").fit(res, T, context=ctx)
    ratio = np.trace(pl.glr_quad_[-1]) / np.trace(rule.glr_quad_[-1])
    assert 0.35 < ratio < 0.7


@pytest.mark.parametrize("name, key, value", [
    ("cusum", "drift", -0.1), ("cusum", "isolation", "default"), ("cusum", "mean_window_s", 0.0),
    ("glr", "window_s", 0.0), ("glr", "grid_s", 5.0), ("glr", "covariance", "full"),
    ("chi2", "window_s", -1.0), ("chi2", "relative", "yes"), ("chi2", "target_fa_per_h", 0.0),
    ("glr", "reference_s", (10.0, 4.0)), ("cusum", "tail", "weibull"),
    ("chi2", "isolation_ratio", 0.5), ("cusum", "hold_s", -1.0),
])
def test_bad_keywords_raise_config_error(name, key, value):
    with pytest.raises(ConfigError) as err:
        D.RULES[name](**{key: value})
    assert err.value.key == key


@pytest.mark.parametrize("name", NEW_RULES)
def test_missing_context_is_a_config_error(name):
    res, _ = healthy(20, 0)
    with pytest.raises(ConfigError, match="needs context"):
        make(name).fit(res, T)


# ------------------------------------------------------------- MovingAverage stays the same
def ma_case():
    rng = np.random.default_rng(2024)
    cal = rng.normal(0.0, 2e4, (300, 300, 2)).astype(np.float32)
    rule = MovingAverage(window_s=0.1, **SHORT).fit(cal, T)
    x = rng.normal(0.0, 2e4, (6, 300, 2))
    x[0, 200:, 0] += 4e4
    x[1, 200:, 1] += 4e4
    x[2, 200:, :] += 3e4
    x[3, 150:, :] -= 3e4
    return rule, cal, x


def test_moving_average_unchanged():
    """Values computed with MovingAverage before the signed-channel rules were added, the
    threshold re-pinned at benchmark version 3 (a counted run holds ceil(hold/dt) + 1 samples;
    the GEV tail; the target is the counted runs, 1.22 per alarmed trial here): the context
    machinery and the rules beside it change none of its numbers."""
    rule, _, x = ma_case()
    assert rule.threshold_ == pytest.approx(1.7340546614982517, rel=1e-12)
    np.testing.assert_allclose(rule.scale_, [10591.758294464107, 10765.997608520509], rtol=1e-12)
    out = rule.apply(x, T)
    assert float(out.statistic.astype(np.float64).sum()) == pytest.approx(68130958.4799958,
                                                                          rel=1e-12)
    assert out.alarm.sum(axis=1).tolist() == [78, 68, 47, 84, 0, 0]  # pinned at version 3
    assert [np.bincount(out.isolated[i] + 1, minlength=5).tolist() for i in range(6)] == [
        [222, 0, 75, 0, 3], [232, 0, 0, 63, 5], [253, 0, 2, 0, 45], [216, 0, 4, 0, 80],
        [300, 0, 0, 0, 0], [300, 0, 0, 0, 0]]
    np.testing.assert_allclose(out.score, [1.4607350637299568, 1.497614895049197,
                                           1.2728223257721503, 1.4694990655319948,
                                           0.6040515802330212, 0.4969513106323308], rtol=1e-12)
    np.testing.assert_allclose(out.fault_size_indicator,
                               [29097.093036799648, 18345.59176882627, 14338.268651595834,
                                17694.36262988323, -3.878187674945366, -548.5851004846045],
                               rtol=1e-9)


def test_moving_average_ignores_context():
    rule, cal, x = ma_case()
    ctx_cal = {"dp_sign": square_sign(cal.shape[0]), "nis": np.ones(cal.shape[:2])}
    again = MovingAverage(window_s=0.1, **SHORT).fit(cal, T, context=ctx_cal)
    for k, v in rule.state().items():
        np.testing.assert_array_equal(v, again.state()[k])
    ctx = {"dp_sign": square_sign(x.shape[0]), "nis": np.ones(x.shape[:2])}
    a, b = rule.apply(x, T), again.apply(x, T, context=ctx)
    for field in DecisionOutput.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert MovingAverage.needs == ()


# --------------------------------------------------------------------- context from methods
class _Echo(ResidualDetector):
    """A residual 'generator' that returns the measured pressures minus a constant."""

    name = "echo"

    def __init__(self, decision=None):
        self.decision = decision

    def residuals(self, data):
        res = np.stack([data.p1_pa - 7e6, data.p2_pa - 7e6], axis=-1).astype(np.float64)
        return res, {}, np.array(["ok"] * data.n_trials, dtype=object)


def _measurements(k, seed):
    res, ctx = healthy(k, seed)
    sgn = ctx["dp_sign"].astype(np.float64)
    p1 = 7e6 + res[:, :, 0] + 1e5 * sgn
    p2 = 7e6 + res[:, :, 1] - 1e5 * sgn
    z = np.zeros_like(p1)
    return Measurements(T, DT, z, z, p1, p2), np.sign(p1 - p2).astype(np.int8)


def test_a_rule_needing_what_a_method_lacks_is_refused_at_build_time():
    with pytest.raises(ConfigError) as err:
        _Echo(make("chi2"))
    assert err.value.key == "decision" and err.value.value == "chi2"
    assert "needs nis" in str(err.value)
    _Echo(make("cusum"))  # dp_sign: every residual method gives it


def test_residual_detector_hands_dp_sign_to_the_rule():
    det = _Echo(make("cusum"))
    cal, _ = _measurements(200, 0)
    det.fit(cal, plant=None)
    data, sgn = _measurements(3, 50)
    out = det.run(data)
    res = det.residuals(data)[0]
    direct = det.decision_.apply(res, T, context={"dp_sign": sgn})
    np.testing.assert_array_equal(out.alarm, direct.alarm)
    np.testing.assert_array_equal(out.statistic, direct.statistic)
    # MovingAverage through the same detector: exactly the rule applied without a context
    ma = _Echo(MovingAverage(window_s=0.1, **SHORT))
    ma.fit(cal, plant=None)
    np.testing.assert_array_equal(ma.run(data).statistic, ma.decision_.apply(res, T).statistic)


def test_ekf_gives_nis_to_chi2_and_refuses_nothing():
    from datasets.plant import load_plant
    from methods.ekf import EKFDetector
    from methods.ekf.kernel import TUNING_B_Q, WORKING_P0, WORKING_R, ekf_batch, working_x0

    assert set(Chi2.needs) <= set(EKFDetector.context_provided)
    plant = load_plant("paper_stable")
    det = EKFDetector(TUNING_B_Q, WORKING_R, WORKING_P0, working_x0(plant).tolist(),
                      end_stops=True, decision=make("chi2"))
    det.plant_ = plant
    rng = np.random.default_rng(0)
    n = 200
    u = 3 * np.sin(np.pi * np.arange(n) * 1e-3)[None].repeat(2, 0)
    p = plant.ps_pa / 2 + 2e4 * rng.standard_normal((2, n))
    data = Measurements(np.arange(n) * 1e-3, 1e-3, u, np.full((2, n), 0.21), p, p[::-1].copy())
    res, est, status, ctx = det.residuals_with_context(data, ("nis",))
    x0 = working_x0(plant)
    x0[3] = 0.21
    r, _, _, nis = ekf_batch(plant, u, data.x_m, data.p1_pa, data.p2_pa, 1e-3, TUNING_B_Q,
                             WORKING_R, WORKING_P0, x0, end_stops=True, return_nis=True)
    np.testing.assert_allclose(ctx["nis"], nis.astype(np.float32))
    np.testing.assert_array_equal(res, r[:, :, 1:3])
    assert det.residuals_with_context(data)[3] == {}


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")
def test_ekf_nis_matches_filterpy_and_changes_nothing_else():
    """The kernel's NIS is filterpy's y^T S^-1 y; asking for it leaves the residuals unchanged."""
    from filterpy.kalman import ExtendedKalmanFilter

    from benchmark.perf.ekf import ekf_data as _data
    from datasets.plant import load_plant
    from methods.ekf import kernel as ek

    plant = load_plant("paper_stable")
    prm = ek.pack_plant(plant)
    n = 600
    u, zx, zp1, zp2 = _data(plant, prm, 1, n)
    x0 = ek.working_x0(plant)
    x0[3] = zx[0, 0]
    args = (plant, u, zx, zp1, zp2, 1e-3, ek.TUNING_B_Q, ek.WORKING_R, ek.WORKING_P0, x0)
    res, est, status, nis = ek.ekf_batch(*args, return_nis=True)
    res0, est0, _ = ek.ekf_batch(*args)
    np.testing.assert_array_equal(res, res0)
    np.testing.assert_array_equal(est, est0)

    class EKF(ExtendedKalmanFilter):
        def predict_x(self, uu=0):
            self.x = ek.f_model(self.x, uu, prm, 1e-3, 1e-3)

    f = EKF(dim_x=6, dim_z=3)
    f.x, f.P = x0.copy(), np.diag(ek.WORKING_P0)
    f.Q, f.R = np.diag(ek.TUNING_B_Q), np.diag(ek.WORKING_R)
    H = np.zeros((3, 6))
    H[0, 3] = H[1, 1] = H[2, 2] = 1.0
    ref = np.empty(n)
    for j in range(n):
        f.update(np.array([zx[0, j], zp1[0, j], zp2[0, j]]), HJacobian=lambda s: H,
                 Hx=lambda s: H @ s)
        ref[j] = f.y @ np.linalg.solve(f.S, f.y)
        f.F = ek.jacobian(f.x, u[0, j], prm, 1e-3, 1e-3, 1e4)
        f.predict(u[0, j])
    np.testing.assert_allclose(nis[0], ref, rtol=1e-5)
    assert 0.5 < nis[0, 100:].mean() < 100


def test_chi2_absolute_level():
    """relative=false: the windowed NIS itself (about 3 on consistent healthy data) is tested."""
    rule = fitted("chi2", relative=False)
    assert 3.0 < rule.threshold_ < 12.0
    out = rule.apply(*leak("external_1")[:1], T, context=leak("external_1")[1])
    assert out.alarm[0].any() and not out.alarm[0, T < 2.0].any()
    assert (out.reference[:, 4] == 0).all()


# ----------------------------------------------------------------- streams: one sample at a time
def stream_through(rule, res, ctx, i):
    """Trial i sample by sample through the rule's own stream step: (alarm, isolated, stat)."""
    state, n_stat = rule.stream_state(DT)
    buf = np.concatenate([state, np.zeros(n_stat)])
    o, so = 0, state.size
    n = res.shape[1]
    alarm, iso, stat = np.zeros(n, bool), np.zeros(n, np.int8), np.zeros((n, n_stat))
    for j in range(n):
        a, iso[j] = type(rule).stream_step(buf, o, float(T[j]), float(res[i, j, 0]),
                                           float(res[i, j, 1]), float(ctx["dp_sign"][i, j]),
                                           float(ctx["nis"][i, j]), so)
        alarm[j] = a == 1
        stat[j] = buf[so:]
    return alarm, iso, stat


STREAM_CASES = [("ma", {}), ("ma", {"isolation": "paper"}), ("ma", {"two_sided": False}),
                ("cusum", {}), ("cusum", {"isolation": "ratio"}), ("glr", {}),
                ("glr", {"covariance": "per_sample", "isolation": "ratio"}), ("chi2", {}),
                ("chi2", {"relative": False, "isolation": "ratio"})]


@pytest.mark.parametrize("name, kw", STREAM_CASES,
                         ids=[f"{n}-{'-'.join(map(str, kw.values())) or 'default'}"
                              for n, kw in STREAM_CASES])
def test_each_rule_streams_its_apply_bit_for_bit(name, kw):
    extra = {"window_s": 0.1} if name == "ma" else {}
    rule = make(name, **extra, **kw)
    res, ctx = healthy(200, 0)
    ctx["nis"] = ctx["nis"].astype(np.float32)  # the context's dtype from the filters
    rule.fit(res.astype(np.float32), T, context=ctx)
    trials = [leak(kind, seed=s) for s, kind in enumerate(["external_1", "internal", "external_2"])]
    res = np.concatenate([r for r, _ in trials])
    ctx = {k: np.concatenate([c[k] for _, c in trials]) for k in ("dp_sign", "nis")}
    ctx["nis"] = ctx["nis"].astype(np.float32)
    out = rule.apply(res, T, context=ctx)
    assert out.alarm.any(axis=1).all()  # every leaking trial alarms: the check is not vacuous
    mon = T >= rule.reference_window[1]
    for i in range(3):
        alarm, iso, stat = stream_through(rule, res, ctx, i)
        np.testing.assert_array_equal(alarm, out.alarm[i])
        np.testing.assert_array_equal(iso, out.isolated[i])
        if name == "ma":  # the moving averages: the same float64 numbers
            np.testing.assert_array_equal(stat, out.statistic[i])
        else:  # from the reference end on: combined float64, per-channel float32 as the batch
            np.testing.assert_array_equal(stat[mon, 4], out.statistic[i, mon, 4])
            np.testing.assert_array_equal(stat[mon, :4].astype(np.float32),
                                          out.statistic[i, mon, :4].astype(np.float32))


def test_isolation_rules_per_sample_equal_their_array_forms():
    from methods.decision.isolation import paper_code, ratio_code, signed_code

    d = np.random.default_rng(4).normal(size=(500, 4))
    d[:50, 1] = d[:50, 0]  # ties
    np.testing.assert_array_equal([ratio_code(a, b, 3.0) for a, b in d[:, :2]],
                                  D.isolate_ratio(d, 3.0))
    np.testing.assert_array_equal([paper_code(a, b, 0.5, -0.2) for a, b in d[:, :2]],
                                  D.isolate_paper(d, [0.5, -0.2]))
    np.testing.assert_array_equal([signed_code(-a, -b, -c, e) for a, b, c, e in d],
                                  D.isolate_signed(d))


def test_decision_yaml_tags_name_each_rules_needs():
    import yaml
    from pathlib import Path

    conf = Path(__file__).resolve().parents[2] / "conf" / "decision"
    names = sorted(p.stem for p in conf.glob("*.yaml"))
    assert names == sorted(D.RULES)
    for name in names:
        tags = yaml.safe_load((conf / f"{name}.yaml").read_text())["tags"]
        assert tuple(tags["needs"]) == D.RULES[name].needs
