"""Build a detector from its config, and fit it once: fitted state is cached by a hash of the
method's parameters and of the data it was fitted on, as `.npz` of `state()` (no pickle).

The calibration trials reach the detector as `benchmark.chunked_trials.ChunkedMeasurements`:
simulated (or loaded from the trial cache) a chunk at a time as the detector walks over them, so
a calibration's memory does not grow with its number of trials."""
from __future__ import annotations

import hashlib
import inspect
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from hydra.utils import get_class, instantiate

from benchmark.chunked_trials import ChunkedMeasurements
from benchmark.digests import methods_digest
from benchmark.protocol import ROLE_CALIBRATION
from benchmark.training import table2_low_levels
from benchmark.training import training_specs as default_training_specs
from datasets.errors import ConfigError

__all__ = ["FIT_VERSION", "NOT_KEYED", "build_detector", "decision_key", "fitted_detector", "load_state",
           "save_state", "takes_decision"]

FIT_VERSION = "1"


def build_detector(method_cfg: dict, decision_cfg: dict | None):
    """Instantiate `conf/method/<name>.yaml` (its `_target_`), handing it the decision rule of
    the `decision` group when its class takes one (`decision_rule`)."""
    method_cfg = dict(method_cfg)
    target = method_cfg.get("_target_")
    try:
        cls = get_class(target)
    except Exception as e:  # noqa: BLE001
        raise ConfigError("method._target_", target, f"cannot import: {e}") from None
    params = inspect.signature(cls.__init__).parameters
    cfg = {k: v for k, v in method_cfg.items() if k not in ("training", "tags")}
    if "decision" in params and decision_cfg is not None:
        cfg["decision"] = decision_rule(cls, decision_cfg)
    try:
        return instantiate(cfg, _convert_="all")
    except Exception as e:  # noqa: BLE001
        cause = e.__cause__ if e.__cause__ is not None else e
        if isinstance(cause, ConfigError):
            raise cause from None
        # chained: the boundary (benchmark.detector_config) names the parameter from the cause
        raise ConfigError("method", method_cfg.get("name", target), str(cause).splitlines()[0]) from cause


def decision_rule(cls, decision_cfg: dict):
    """The rule a detector class takes from the `decision` group: the group's rule, or, for a
    class that calibrates its own score (its ``score_rule``), that rule built from the group's
    calibration keys. A rule names a bad keyword by itself (``window_s``); here it becomes
    ``decision.window_s``, the key the user sets."""
    cfg = {k: v for k, v in decision_cfg.items() if k != "tags"}  # registry data, not keywords
    score_rule = getattr(cls, "score_rule", None)
    rule_name = cfg.get("_target_", "").rsplit(".", 1)[-1]
    accepted = getattr(cls, "decision_rules", None)
    if score_rule is None and accepted is not None and rule_name not in accepted:
        raise ConfigError("decision", rule_name, f"not usable by {cls.__name__} (one of {', '.join(accepted)})")
    try:
        return score_rule.from_config(cfg) if score_rule is not None else instantiate(cfg)
    except Exception as e:  # noqa: BLE001
        cause = e.__cause__ if e.__cause__ is not None else e
        if isinstance(cause, ConfigError):
            key = cause.key if "." in cause.key or cause.key == "decision" else f"decision.{cause.key}"
            raise ConfigError(key, cause.value, cause.why) from None
        raise


NOT_KEYED = ("verbose", "progress")  # presentation only: never changes a fit


def _fit_key(job, detector) -> str:
    h = hashlib.sha256()
    h.update(FIT_VERSION.encode())
    h.update(methods_digest().encode())
    method = {k: v for k, v in job.method.items() if k not in NOT_KEYED}
    # job.method holds a supervised method's `training:` keys, so they key its fit too
    h.update(json.dumps({"method": method, "decision": decision_key(job, detector)},
                        sort_keys=True, default=repr).encode())
    # the split keys the fit like the trial cache does: not at all for dev (its fits of before
    # splits existed stay valid), by name otherwise
    extra = () if job.split == "dev" else (job.split,)
    h.update(job.calibration.key(job.seed, ROLE_CALIBRATION, job.calibration_trials, *extra).encode())
    if detector.supervised:
        h.update(json.dumps(table2_low_levels(), sort_keys=True, default=repr).encode())
    return h.hexdigest()


def takes_decision(detector) -> bool:
    """True for a detector that takes a rule of the `decision` group (a residual method);
    False for one that calibrates its own score (``score_rule``) or takes no rule."""
    return ("decision" in inspect.signature(type(detector).__init__).parameters
            and getattr(type(detector), "score_rule", None) is None)


def decision_key(job, detector):
    """What of the decision config a fit depends on: the whole group for a detector that takes
    its rule, the calibration keywords of a score rule, nothing otherwise."""
    if takes_decision(detector):
        return job.decision
    if getattr(type(detector), "score_rule", None) is not None:
        return detector.decision.get_params()
    return None


def save_state(path: Path, state: dict) -> None:
    """Write `state` (arrays and scalars) to `path` as `.npz`, atomically (a temporary file,
    then a rename), never with pickle."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **{k: np.asarray(v) for k, v in state.items()})
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_state(path) -> dict:
    """The arrays of a `.npz` written by `save_state` (loaded without pickle)."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def fitted_detector(job, cache, training_specs=None):
    """(detector, fit_s, from_cache): fitted on role-1 healthy calibration trials (and, for a
    supervised method, on its training/validation specs), or loaded from the fit cache."""
    detector = build_detector(job.method, job.decision)
    key = _fit_key(job, detector)
    path = cache.root / "detectors" / f"{key}.npz"
    if path.exists():
        try:
            det = type(detector).from_state(detector.get_params(), load_state(path))
            return det, 0.0, True, path
        except Exception:  # noqa: BLE001 - a bad file is refitted, never used
            path.unlink(missing_ok=True)
    log = (lambda m: print(m, file=sys.stderr, flush=True)) if job.progress else (lambda m: None)
    training = validation = None
    if detector.supervised:  # first: a bad `training:` key fails before any calibration work
        # the default: the method YAML's `training:` keys
        training, validation = (training_specs or default_training_specs)(job, cache)
    log(f"calibrating {detector.name} on {job.calibration_trials} healthy trials "
        f"({job.calibration_trials * job.calibration.duration_s / 3600:.2f} h)")
    t0 = time.perf_counter()
    cal = ChunkedMeasurements(job.calibration, job.seed, ROLE_CALIBRATION, job.calibration_trials,
                              cache=cache, progress=job.progress, desc="calibration trials",
                              split=job.split)
    try:
        detector.fit(cal, job.plant, training=training, validation=validation)
    finally:
        cal.close()
    fit_s = time.perf_counter() - t0 - cal.source_s  # the fit's own time, not the simulation's
    try:
        save_state(path, detector.state())
    except OSError:  # a read-only cache: the job still needs the file (detector.npz)
        path = Path(tempfile.mkdtemp(prefix="leakbench-fit-")) / path.name
        save_state(path, detector.state())
    return detector, fit_s, False, path
