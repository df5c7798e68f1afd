"""Contract tests of every registered method (every `conf/method/*.yaml`), in the spirit of
scikit-learn's check_estimator: a method added as one module and one YAML is tested here the
moment it exists.

Each method is composed with Hydra exactly as `python -m benchmark method=<name>` would, on a
short default scenario (14 s; reference window [4, 8) s; internal leak at 9 s), calibrated on 8
healthy trials (a supervised method also gets 8 training and 4 validation trials through
`benchmark.training`), and checked for: explicit constructor keywords stored unchanged; `fit`
returning self without touching them; the `Detections` shapes and dtypes; no NaN in rows with
status ok; determinism; per-trial independence (a trial's output does not depend on the other
trials of the batch); fitting only on calibration/training/validation roles, with measurements
only; and `state()` as arrays and scalars that survive the fit cache's `.npz` (no pickle) and
give back identical `run()` output through `from_state`.
"""
from __future__ import annotations

import inspect
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmark.compose import compose_job
from benchmark.fitted import _save_state, build_detector, fitted_detector, load_state
from benchmark.protocol import ROLE_CALIBRATION, ROLE_EVAL_FAULTY, ROLE_EVAL_HEALTHY
from datasets import simulator
from datasets.batch import Measurements, TrialBatch
from datasets.cache import TrialCache
from methods.base import Detections

CONF = Path(__file__).resolve().parents[2] / "conf"
METHODS = sorted(p.stem for p in (CONF / "method").glob("*.yaml"))
N_CAL, N_EVAL = 8, 3
OVERRIDES = ["scenario.duration_s=14", "decision.reference_s=[4.0,8.0]", "fault=internal",
             "fault.onset_s=9.0", f"calibration_trials={N_CAL}", f"trials={N_EVAL}",
             "progress=false"]
# a supervised method's `training:` keys (benchmark/training.py), kept small
TRAINING_OVERRIDES = ["method.training.trials=8", "method.training.validation_trials=4",
                      "method.training.onset_range_s=[8.5,10.0]"]
FIT_ROLES = {1, 3, 4}  # calibration, training, validation (benchmark/protocol.py)
STATUS = {"ok", "diverged", "error"}


def compose(name, cache_dir=None):
    import yaml

    raw = yaml.safe_load((CONF / "method" / f"{name}.yaml").read_text()) or {}
    overrides = [f"method={name}", *OVERRIDES]
    if "training" in raw:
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
        from benchmark.training import training_specs

        training, validation = training_specs(job, TrialCache(cache_root))
    try:
        out = detector.fit(cal, job.plant, training=training, validation=validation)
    except ImportError as e:  # e.g. torch absent from this environment
        pytest.skip(f"{detector.name}: cannot fit here ({e})")
    return out


def evaluation_data(job) -> Measurements:
    faulty = simulated(job.scenario, ROLE_EVAL_FAULTY, N_EVAL)
    healthy = simulated(job.healthy, ROLE_EVAL_HEALTHY, N_EVAL)
    return TrialBatch.concat([faulty, healthy]).measurements()


class Fitted:
    def __init__(self, job, detector, returned, data, det_out):
        self.job, self.detector, self.returned, self.data, self.out = job, detector, returned, data, det_out


@pytest.fixture(scope="module", params=METHODS)
def fitted(request, tmp_path_factory):
    name = request.param
    root = tmp_path_factory.mktemp(f"fit_{name}")
    job = compose(name, root)
    detector = build_detector(job.method, job.decision)
    returned = fit(job, detector, root)
    data = evaluation_data(job)
    return Fitted(job, detector, returned, data, detector.run(data))


ARRAYS = ("residual", "statistic", "alarm", "isolated", "fault_size_indicator", "status", "score")


def assert_same_detections(a: Detections, b: Detections, rows=None):
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
            continue
        x = np.asarray(x) if rows is None else np.asarray(x)[rows]
        np.testing.assert_array_equal(x, np.asarray(y), err_msg=name)


# ------------------------------------------------------------------------------ construction

@pytest.mark.parametrize("name", METHODS)
def test_constructor_keywords_are_explicit_and_stored_unchanged(name):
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
    assert isinstance(det.supervised, bool)
    # cloning from get_params gives the same keywords (scikit-learn's clone)
    clone = cls(**params)
    assert clone.get_params().keys() == params.keys()


def test_fit_returns_self_and_leaves_keywords(fitted):
    assert fitted.returned is fitted.detector
    job = fitted.job
    params = fitted.detector.get_params()
    for key, value in job.method.items():
        if key not in ("_target_", "training", "tags"):
            assert params[key] == value, key


# ------------------------------------------------------------------------------ output

def test_detections_shapes_and_dtypes(fitted):
    out, data = fitted.out, fitted.data
    k, n = data.n_trials, data.n_samples
    assert isinstance(out, Detections)
    assert out.residual.ndim == 3 and out.residual.shape[:2] == (k, n)
    c = out.residual.shape[2]
    assert c >= 1
    assert out.statistic.shape == (k, n, out.statistic.shape[2]) and out.statistic.shape[2] >= 1
    for name in ("residual", "statistic"):
        assert np.issubdtype(getattr(out, name).dtype, np.floating), name
    assert out.alarm.shape == (k, n) and out.alarm.dtype == np.bool_
    assert out.isolated.shape == (k, n) and out.isolated.dtype == np.int8
    assert set(np.unique(out.isolated)) <= {-1, 0, 1, 2, 3}
    assert np.all(out.isolated[~out.alarm] == -1), "isolated must be -1 where there is no alarm"
    assert np.shape(out.fault_size_indicator) == (k,)
    assert np.shape(out.status) == (k,) and set(out.status) <= STATUS
    if out.score is not None:
        assert np.shape(out.score) == (k,)
    for key, value in out.estimates.items():
        assert isinstance(key, str) and np.shape(value) == (k, n), key


def test_no_nan_in_rows_with_status_ok(fitted):
    out = fitted.out
    ok = np.asarray(out.status) == "ok"
    assert ok.any(), "no trial with status ok on the default scenario"
    assert np.isfinite(out.residual[ok]).all()
    assert np.isfinite(out.statistic[ok]).all()
    assert np.isfinite(np.asarray(out.fault_size_indicator, dtype=float)[ok]).all()


def test_same_seed_same_output(fitted, tmp_path):
    job = fitted.job
    other = build_detector(job.method, job.decision)
    fit(job, other, tmp_path)
    assert_same_detections(other.run(fitted.data), fitted.out)
    assert_same_detections(fitted.detector.run(fitted.data), fitted.out)  # run is pure


def test_trials_are_independent(fitted):
    """A trial's output does not depend on the other trials in the batch (order or subset)."""
    data = fitted.data
    perm = np.random.default_rng(0).permutation(data.n_trials)
    assert_same_detections(fitted.out, fitted.detector.run(data.select(perm)), rows=perm)
    sub = np.array([data.n_trials - 1, 0])
    assert_same_detections(fitted.out, fitted.detector.run(data.select(sub)), rows=sub)


# ------------------------------------------------------------------------------ what fit sees

def test_fit_sees_only_calibration_and_training_roles(monkeypatch, tmp_path):
    """Spy on the simulator during `fitted_detector`: every batch simulated while fitting comes
    from role 1 (calibration) or 3/4 (a supervised method's training/validation), and `fit`
    gets `Measurements` (no labels, truth or trial table) as its calibration argument."""
    for name in METHODS:
        job = compose(name, tmp_path / name)
        roles, calls = [], []
        real = simulator.simulate

        def spy(scenario, seed, role, indices, *args, **kwargs):
            roles.append(int(role))
            return real(scenario, seed, role, indices, *args, **kwargs)

        with monkeypatch.context() as m:
            for mod in list(sys.modules.values()):
                if getattr(mod, "__name__", "").split(".")[0] in ("benchmark", "datasets", "methods") \
                        and getattr(mod, "simulate", None) is real:
                    m.setattr(mod, "simulate", spy)
            cls = type(build_detector(job.method, job.decision))
            real_fit = cls.fit

            def fit_spy(self, calibration, plant, training=None, validation=None):
                calls.append((calibration, training, validation))
                return real_fit(self, calibration, plant, training=training, validation=validation)

            m.setattr(cls, "fit", fit_spy)
            try:
                det, _, from_cache, _ = fitted_detector(job, TrialCache(tmp_path / name))
            except ImportError as e:
                pytest.skip(f"{name}: cannot fit here ({e})")
        assert not from_cache and len(calls) == 1, name
        assert roles and set(roles) <= FIT_ROLES, f"{name} fit simulated roles {sorted(set(roles))}"
        assert ROLE_CALIBRATION in roles
        calibration, training, validation = calls[0]
        assert type(calibration) is Measurements, name
        for attr in ("label", "truth", "trials", "onset_s"):
            assert not hasattr(calibration, attr), f"{name}: calibration exposes {attr}"
        if not det.supervised:
            assert training is None and validation is None, name
        else:
            for split, role in ((training, 3), (validation, 4)):
                assert split is not None and set(split.trials["role"]) == {role}, name


# ------------------------------------------------------------------------------ state

def test_state_is_arrays_and_scalars_and_round_trips(fitted, tmp_path):
    det = fitted.detector
    state = det.state()
    assert isinstance(state, dict) and state
    for key, value in state.items():
        assert isinstance(key, str)
        assert isinstance(value, (np.ndarray, np.generic, int, float, bool, str)), \
            f"state[{key!r}] is a {type(value).__name__}"
        assert np.asarray(value).dtype != object, f"state[{key!r}] needs pickle"
    path = tmp_path / "state.npz"
    _save_state(path, state)  # what the fit cache stores (np.savez, loaded without pickle)
    restored = type(det).from_state(det.get_params(), load_state(path))
    assert_same_detections(restored.run(fitted.data), fitted.out)
