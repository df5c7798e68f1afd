"""Contract checks of every registered method, yielded by its tags, in the manner of
scikit-learn's `parametrize_with_checks`: a method added as one module and one YAML (or
registered by an installed package) is checked here the moment it exists, and only for what its
tags say it can do (a method that does not stream gets no stream check, a method that is not
supervised no training check).

Each method is composed with Hydra as `python -m benchmark method=<name>` would, on a short
default scenario (14 s; reference window [4, 8) s; internal leak at 9 s), calibrated on 8
healthy trials (a supervised method also gets 8 training and 4 validation trials through
`benchmark.training`).

Every method: explicit constructor keywords stored unchanged; its tags agree with its class
(name, supervised, kind) and its residual has the channels its tags name; `fit` returns self
without touching the keywords; the `Detections` shapes and dtypes; no NaN in rows with status
ok; determinism; per-trial independence (a trial's output does not depend on the other trials
of the batch); `state()` as arrays and scalars that survive the fit cache's `.npz` (no
pickle) and give back identical `run()` output through `from_state`. Then by tag: fitting on
calibration measurements only, or, for a supervised method, on its labelled training and
validation splits too (never on evaluation trials); a residual
method's rules (those it can and cannot take) and the context it provides; a streaming method's
stream equal to its batch, a non-streaming method's refusal to stream; the leak estimate of a
method that estimates it, and its absence otherwise.
"""
from __future__ import annotations

import inspect
import sys

import numpy as np
import pytest

from benchmark import metrics as M
from benchmark import registry
from benchmark.compose import compose_job
from benchmark.fitted import build_detector, fitted_detector, load_state, save_state, takes_decision
from benchmark.protocol import ROLE_CALIBRATION, ROLE_EVAL_FAULTY, ROLE_EVAL_HEALTHY
from benchmark.training import training_specs
from datasets import simulator
from benchmark.chunked_trials import ChunkedMeasurements
from datasets.batch import Measurements, TrialBatch
from datasets.cache import TrialCache
from datasets.errors import ConfigError
from datasets.faults import CODES
from methods.base import Detections

ENTRIES = registry.methods(include_plugins=True)  # the repository's and installed packages'
N_CAL, N_EVAL = 8, 3
OVERRIDES = ["scenario.duration_s=14", "decision.reference_s=[4.0,8.0]", "fault=internal",
             "fault.onset_s=9.0", f"calibration_trials={N_CAL}", f"trials={N_EVAL}",
             "progress=false"]
# a supervised method's `training:` keys (benchmark/training.py), kept small
TRAINING_OVERRIDES = ["method.training.trials=8", "method.training.validation_trials=4",
                      "method.training.onset_range_s=[8.5,10.0]"]
FIT_ROLES = {1, 3, 4}  # calibration, training, validation (benchmark/protocol.py)
STATUS = {"ok", "diverged", "error"}
ARRAYS = ("residual", "statistic", "alarm", "isolated", "fault_size_indicator", "status", "score")


def compose(name, cache_dir=None, rule=None):
    overrides = [f"method={name}", *OVERRIDES] + ([f"decision={rule}"] if rule else [])
    if ENTRIES[name].supervised:
        overrides += TRAINING_OVERRIDES
    if cache_dir is not None:
        overrides.append(f"cache_dir={cache_dir}")
    job, _ = compose_job(overrides)
    return job


_SIMULATED = {}


def simulated(scenario, role, n) -> TrialBatch:
    key = (scenario, role, n)
    if key not in _SIMULATED:
        _SIMULATED[key] = simulator.simulate(scenario, 0, role, range(n))
    return _SIMULATED[key]


def fit(job, detector, cache_root):
    """Fit as `benchmark.fitted.fitted_detector` does (calibration, plus training splits)."""
    cal = simulated(job.healthy, ROLE_CALIBRATION, N_CAL).measurements()
    training = validation = None
    if detector.supervised:
        training, validation = training_specs(job, TrialCache(cache_root))
    try:
        return detector.fit(cal, job.plant, training=training, validation=validation)
    except ImportError as e:  # e.g. torch absent from this environment
        pytest.skip(f"{detector.name}: cannot fit here ({e})")


def evaluation_data(job) -> Measurements:
    faulty = simulated(job.scenario, ROLE_EVAL_FAULTY, N_EVAL)
    healthy = simulated(job.healthy, ROLE_EVAL_HEALTHY, N_EVAL)
    return TrialBatch.concat([faulty, healthy]).measurements()


class Fitted:
    def __init__(self, job, detector, returned, data, det_out):
        self.job, self.detector, self.returned, self.data, self.out = job, detector, returned, data, det_out


@pytest.fixture(scope="module")
def fitted_methods(tmp_path_factory):
    """name -> Fitted, each method fitted once per module, when a check first needs it."""
    done = {}

    def get(name):
        if name not in done:
            root = tmp_path_factory.mktemp(f"fit_{name}")
            job = compose(name, root)
            detector = build_detector(job.method, job.decision)
            returned = fit(job, detector, root)
            data = evaluation_data(job)
            done[name] = Fitted(job, detector, returned, data, detector.run(data))
        return done[name]
    return get


def assert_same_detections(a: Detections, b: Detections, rows=None):
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
            continue
        x = np.asarray(x) if rows is None else np.asarray(x)[rows]
        np.testing.assert_array_equal(x, np.asarray(y), err_msg=name)


# ------------------------------------------------------------------------------ every method

def check_constructor_keywords_are_explicit_and_stored_unchanged(name, ctx):
    job = compose(name)
    det = build_detector(job.method, job.decision)
    cls = type(det)
    sig = inspect.signature(cls.__init__)
    kinds = {p.kind for n, p in sig.parameters.items() if n != "self"}
    assert not kinds & {inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD}, \
        f"{cls.__name__}.__init__ must take explicit keywords only"
    params = det.get_params()
    assert set(params) == set(sig.parameters) - {"self"}
    for key, value in job.method.items():
        if key in ("_target_", "training", "tags"):
            continue
        assert key in params, f"YAML key {key} is not a constructor keyword"
        assert params[key] == value, f"{key}: stored {params[key]!r}, passed {value!r}"
    if "decision" in params and job.decision is not None:
        # the group's rule, or the class's own score rule built from the group's keys
        score_rule = getattr(cls, "score_rule", None)
        want = (score_rule.__name__ if score_rule is not None
                else job.decision["_target_"].rsplit(".", 1)[-1])
        assert type(params["decision"]).__name__ == want
    assert isinstance(det.name, str) and det.name
    clone = cls(**params)  # cloning from get_params gives the same keywords (scikit-learn's clone)
    assert clone.get_params().keys() == params.keys()


def check_tags_agree_with_the_class(name, ctx):
    entry = ENTRIES[name]
    job = compose(name)
    det = build_detector(job.method, job.decision)
    assert det.name == name, f"name {det.name!r} in tables, registered as {name!r}"
    assert det.supervised is entry.supervised, "tags.supervised"
    assert takes_decision(det) == (entry.kind == "residual"), \
        "tags.kind: a residual method takes the decision rule, a scorer does not"


def check_fit_returns_self_and_leaves_keywords(name, ctx):
    f = ctx(name)
    assert f.returned is f.detector
    params = f.detector.get_params()
    for key, value in f.job.method.items():
        if key not in ("_target_", "training", "tags"):
            assert params[key] == value, key


def check_detections_shapes_and_dtypes(name, ctx):
    f = ctx(name)
    out, data = f.out, f.data
    k, n = data.n_trials, data.n_samples
    assert isinstance(out, Detections)
    assert out.residual.ndim == 3 and out.residual.shape[:2] == (k, n)
    assert out.residual.shape[2] >= 1
    assert out.statistic.shape == (k, n, out.statistic.shape[2]) and out.statistic.shape[2] >= 1
    for arr in ("residual", "statistic"):
        assert np.issubdtype(getattr(out, arr).dtype, np.floating), arr
    assert out.alarm.shape == (k, n) and out.alarm.dtype == np.bool_
    assert out.isolated.shape == (k, n) and out.isolated.dtype == np.int8
    # label codes (datasets.faults.CODES): a method may also isolate the non-leak faults (4-7)
    assert set(np.unique(out.isolated)) <= {-1, *CODES.values()}
    assert np.all(out.isolated[~out.alarm] == -1), "isolated must be -1 where there is no alarm"
    assert np.shape(out.fault_size_indicator) == (k,)
    assert np.shape(out.status) == (k,) and set(out.status) <= STATUS
    if out.score is not None:
        assert np.shape(out.score) == (k,)
    for key, value in out.estimates.items():
        assert isinstance(key, str) and np.shape(value) == (k, n), key


def check_no_nan_in_rows_with_status_ok(name, ctx):
    out = ctx(name).out
    ok = np.asarray(out.status) == "ok"
    assert ok.any(), "no trial with status ok on the default scenario"
    assert np.isfinite(out.residual[ok]).all()
    assert np.isfinite(out.statistic[ok]).all()
    assert np.isfinite(np.asarray(out.fault_size_indicator, dtype=float)[ok]).all()


def check_same_seed_same_output(name, ctx, tmp_path):
    f = ctx(name)
    other = build_detector(f.job.method, f.job.decision)
    fit(f.job, other, tmp_path)
    assert_same_detections(other.run(f.data), f.out)
    assert_same_detections(f.detector.run(f.data), f.out)  # run is pure


def check_trials_are_independent(name, ctx):
    """A trial's output does not depend on the other trials in the batch (order or subset)."""
    f = ctx(name)
    data = f.data
    perm = np.random.default_rng(0).permutation(data.n_trials)
    assert_same_detections(f.out, f.detector.run(data.select(perm)), rows=perm)
    sub = np.array([data.n_trials - 1, 0])
    assert_same_detections(f.out, f.detector.run(data.select(sub)), rows=sub)


def fit_spied(name, tmp_path, monkeypatch):
    """(roles simulated, (calibration, training, validation) given to `fit`) while
    `fitted_detector` fits the method: the simulator and the class's `fit` spied on."""
    job = compose(name, tmp_path)
    roles, calls = [], []
    real = simulator.simulate

    def spy(scenario, seed, role, indices, *args, **kwargs):
        roles.append(int(role))
        return real(scenario, seed, role, indices, *args, **kwargs)

    for mod in list(sys.modules.values()):
        if getattr(mod, "__name__", "").split(".")[0] in ("benchmark", "datasets", "methods") \
                and getattr(mod, "simulate", None) is real:
            monkeypatch.setattr(mod, "simulate", spy)
    cls = type(build_detector(job.method, job.decision))
    real_fit = cls.fit

    def fit_spy(self, calibration, plant, training=None, validation=None):
        calls.append((calibration, training, validation))
        return real_fit(self, calibration, plant, training=training, validation=validation)

    monkeypatch.setattr(cls, "fit", fit_spy)
    try:
        _, _, from_cache, _ = fitted_detector(job, TrialCache(tmp_path))
    except ImportError as e:
        pytest.skip(f"{name}: cannot fit here ({e})")
    assert not from_cache and len(calls) == 1
    calibration = calls[0][0]
    # measurements only, whole or a chunk at a time: no labels, truth, trial table or scenario
    assert type(calibration) in (Measurements, ChunkedMeasurements)
    for attr in ("label", "truth", "trials", "onset_s", "scenario", "role"):
        assert not hasattr(calibration, attr), f"calibration exposes {attr}"
    return roles, calls[0]


def check_fit_sees_calibration_trials_only(name, ctx, tmp_path, monkeypatch):
    """An unsupervised method is fitted on calibration measurements (role 1) alone."""
    roles, (_, training, validation) = fit_spied(name, tmp_path, monkeypatch)
    assert roles and set(roles) == {ROLE_CALIBRATION}, f"fit simulated roles {sorted(set(roles))}"
    assert training is None and validation is None


def check_fit_sees_its_training_and_validation_splits(name, ctx, tmp_path, monkeypatch):
    """A supervised method is fitted on calibration measurements and on its labelled training
    (role 3) and validation (role 4) trials, never on evaluation trials."""
    roles, (_, training, validation) = fit_spied(name, tmp_path, monkeypatch)
    assert ROLE_CALIBRATION in roles and set(roles) <= FIT_ROLES, f"fit simulated roles {sorted(set(roles))}"
    for split, role in ((training, 3), (validation, 4)):
        assert split is not None and set(split.trials["role"]) == {role}


def check_state_is_arrays_and_scalars_and_round_trips(name, ctx, tmp_path):
    f = ctx(name)
    det = f.detector
    state = det.state()
    assert isinstance(state, dict) and state
    for key, value in state.items():
        assert isinstance(key, str)
        assert isinstance(value, (np.ndarray, np.generic, int, float, bool, str)), \
            f"state[{key!r}] is a {type(value).__name__}"
        assert np.asarray(value).dtype != object, f"state[{key!r}] needs pickle"
    path = tmp_path / "state.npz"
    save_state(path, state)  # what the fit cache stores (np.savez, loaded without pickle)
    restored = type(det).from_state(det.get_params(), load_state(path))
    assert_same_detections(restored.run(f.data), f.out)


# ------------------------------------------------------------------------------ by tag

def check_residual_has_one_channel_per_tag(name, ctx):
    """`Detections.residual` has the channels `tags.channels` names."""
    assert ctx(name).out.residual.shape[2] == len(ENTRIES[name].channels)


def check_takes_each_rule_it_can_use_and_refuses_the_others(name, ctx):
    """A residual method builds with every rule whose needs are within its context; a rule
    that needs more is refused at the boundary with one error naming the decision group."""
    usable = {r for m, r in registry.valid_pairs(include_plugins=True) if m == name}
    for rule in registry.rules():
        if rule in usable:
            job = compose(name, rule=rule)
            det = build_detector(job.method, job.decision)
            assert type(det.get_params()["decision"]).__name__ == job.decision["_target_"].rsplit(".", 1)[-1]
        else:
            with pytest.raises(ConfigError, match=f"^decision={rule}: needs"):
                compose(name, rule=rule)


def check_context_feeds_the_rules_that_need_it(name, ctx, tmp_path):
    """Each context key the method declares beyond dp_sign reaches a rule that needs it: the
    method fits and runs with that rule."""
    rules = registry.rules()
    extra = [k for k in ENTRIES[name].context if k != "dp_sign"]
    needing = [r for r in rules if set(rules[r].needs) & set(extra)]
    if not needing:
        pytest.skip(f"no registered rule needs {', '.join(extra)}")
    for rule in needing:
        job = compose(name, tmp_path, rule=rule)
        det = build_detector(job.method, job.decision)
        fit(job, det, tmp_path)
        out = det.run(ctx(name).data)
        assert (np.asarray(out.status) == "ok").any(), rule


def check_stream_gives_the_batch_alarms(name, ctx):
    """The stream of the fitted detector, fed one faulty and one healthy trial sample by
    sample, gives the batch run's alarms and isolated kinds on them, bit for bit."""
    from methods.streaming import start  # the numba steps of every stream: only here

    f = ctx(name)
    if getattr(type(f.detector), "stream_step", None) is not None:
        try:
            start(f.detector)
        except NotImplementedError as e:  # a generator's own step, before generic streaming
            pytest.skip(f"methods.streaming here composes only its own generators ({e})")
    compared = 0
    for i in (0, N_EVAL):  # the first faulty and the first healthy trial
        if f.out.status[i] != "ok":
            continue
        s = start(f.detector)
        t = np.asarray(f.data.t_s, np.float64).tolist()
        cols = [np.asarray(a[i], np.float64).tolist()
                for a in (f.data.u_v, f.data.x_m, f.data.p1_pa, f.data.p2_pa)]
        alarm = np.zeros(len(t), bool)
        iso = np.zeros(len(t), np.int8)
        for j, (u, x, p1, p2) in enumerate(zip(*cols)):
            alarm[j], iso[j], _ = s.step(t[j], u, x, p1, p2)
        np.testing.assert_array_equal(alarm, f.out.alarm[i])
        np.testing.assert_array_equal(iso, f.out.isolated[i])
        compared += 1
    assert compared, "no trial with status ok to compare"


def check_does_not_stream(name, ctx):
    from methods.streaming import start  # the numba steps of every stream: only here

    with pytest.raises(NotImplementedError):
        start(ctx(name).detector)


def check_estimates_the_leak_where_it_alarms(name, ctx):
    """Every ok trial with a counted alarm (one that holds metrics.hold_s) has a leak estimate
    (L/min, >= 0), and some trial of the leaking ones has one."""
    f = ctx(name)
    lpm = np.asarray(f.out.estimated_leak_lpm, dtype=float)
    assert lpm.shape == (f.data.n_trials,)
    counted = np.isfinite(M.first_alarm_time(f.out.alarm, f.data.t_s, f.job.metrics["hold_s"]))
    alarmed = counted & (np.asarray(f.out.status) == "ok")
    assert alarmed[:N_EVAL].any(), "no leaking trial alarmed: the check would be vacuous"
    assert np.all(np.isfinite(lpm[alarmed]) & (lpm[alarmed] >= 0))


def check_estimates_no_leak(name, ctx):
    lpm = ctx(name).out.estimated_leak_lpm
    assert lpm is None or np.isnan(np.asarray(lpm, dtype=float)).all()


EVERY_METHOD = (check_constructor_keywords_are_explicit_and_stored_unchanged,
                check_tags_agree_with_the_class, check_fit_returns_self_and_leaves_keywords,
                check_detections_shapes_and_dtypes, check_no_nan_in_rows_with_status_ok,
                check_same_seed_same_output, check_trials_are_independent,
                check_state_is_arrays_and_scalars_and_round_trips,
                check_residual_has_one_channel_per_tag)


def checks(entry):
    """The checks of a method, by its tags."""
    yield from EVERY_METHOD
    yield (check_fit_sees_its_training_and_validation_splits if entry.supervised
           else check_fit_sees_calibration_trials_only)
    if entry.kind == "residual":
        yield check_takes_each_rule_it_can_use_and_refuses_the_others
        if any(k != "dp_sign" for k in entry.context):
            yield check_context_feeds_the_rules_that_need_it
    yield check_stream_gives_the_batch_alarms if entry.streams else check_does_not_stream
    yield check_estimates_the_leak_where_it_alarms if entry.estimates_leak else check_estimates_no_leak


CASES = [(name, check) for name, entry in ENTRIES.items() for check in checks(entry)]


@pytest.mark.parametrize("name,check", CASES,
                         ids=[f"{n}-{c.__name__.removeprefix('check_')}" for n, c in CASES])
def test_method_contract(name, check, fitted_methods, request):
    wanted = inspect.signature(check).parameters
    extra = {k: request.getfixturevalue(k) for k in ("tmp_path", "monkeypatch") if k in wanted}
    check(name, fitted_methods, **extra)


def test_checks_follow_the_tags():
    """A method is enrolled in a capability's checks exactly when its tags say it has it."""
    for name, entry in ENTRIES.items():
        got = {c.__name__ for n, c in CASES if n == name}
        assert ("check_stream_gives_the_batch_alarms" in got) == entry.streams, name
        assert ("check_does_not_stream" in got) == (not entry.streams), name
        assert ("check_takes_each_rule_it_can_use_and_refuses_the_others" in got) == \
            (entry.kind == "residual"), name
        assert ("check_fit_sees_its_training_and_validation_splits" in got) == entry.supervised, name
        assert {c.__name__ for c in EVERY_METHOD} <= got, name
