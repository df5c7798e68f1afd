"""The method and decision groups at the boundary, checked by building the detector.

`check_detector(job, cfg, method, rule)`:

1. the (method, rule) pair by the registry's tags (`benchmark.registry`): a residual method
   takes a rule whose needs are within its context; a method that decides on its own score
   (kind scorer) takes no rule, so the decision group only feeds its calibration;
2. the rule's parameters, by building the rule alone, then the method's, by building the
   detector (`benchmark.fitted.build_detector`); a supervised method's `training:` keys;
3. methods and rules raise `ValueError` (or its subclass `ConfigError`) for a bad parameter,
   naming it first (`q_diag: must have 6 entries`, `ConfigError("ekf.q_diag", ...)`); that
   becomes `ConfigError("method.q_diag", <value>, why)`, or `decision.KEY` for a rule, and a
   method parameter that the YAML takes from another group (`warmup_s: ${decision.warmup_s}`)
   is named by that group's key, the one the user set.

A detector file (`detector.npz` with `detector.json` beside it, written by task=evaluate) is
data: `read_detector_file` accepts a JSON object whose `method` names a registered method (by
its registry `_target_`, or `method_name`; its `name`, when given, must be that method's) and
whose `decision` names a registered rule, with plain parameter values (numbers, strings,
booleans, null, lists and mappings of them). Any other `_target_`, any other key that Hydra
would read as an instruction (`_args_`, `_partial_`, ...), an interpolation (`${...}`) or an
unknown top-level key is refused with one line, before anything is built. Each parameter must
be one the registered method's (or rule's) YAML gives (`registry.parameters`), of the kind of
its value there (a number, a string, a boolean, a list or a mapping of the same keys; null is
left to the method's own check, as is a key the YAML interpolates); `plant` must be a valid
plant and `sample_rate_hz` a finite number > 0.

`load_detector_file` then builds the detector from the registry's own targets (never from the
file's), a method's or rule's own error named `method.KEY` or `decision.KEY`, and loads its
fitted state (no pickle): numbers only (the `plant.*` entries a valid plant, whose name is
text); a non-finite threshold or sample period is refused (a NaN threshold never alarms); the
entries must be exactly those the fitted detector's `state()` gives (none missing, none
unknown). `check_detector_file`, called at validation (before Hydra writes a job directory),
is that whole load.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from benchmark import registry
from benchmark.fitted import build_detector, load_state
from benchmark.training import training_config
from datasets.errors import ConfigError
from datasets.plant import PlantParams

__all__ = ["DETECTOR_FILE_KEYS", "check_detector", "check_detector_file", "check_pair",
           "load_detector_file", "param_error", "read_detector_file"]

# the top-level keys of a detector.json (task=evaluate writes the first four)
DETECTOR_FILE_KEYS = ("method", "decision", "plant", "sample_rate_hz", "method_name", "rule")

# a message that names its parameter first: "KEY=VALUE: why" or "KEY: why"
_NAMED = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(?:=\s*(.*?))?\s*:\s*(.+)$", re.S)
_SOURCE = re.compile(r"^\$\{([A-Za-z_][\w.]*)\}$")
# errors that already name a key of another group (e.g. calibration_trials, scenario.duration_s)
_OTHER_GROUPS = ("plant", "scenario", "fault", "signal", "noise", "variability", "metrics", "seed", "split",
                 "trials", "calibration_trials", "load", "control", "drift")


def check_pair(method: str | None, rule: str | None) -> None:
    """ConfigError unless the registered method `method` can take the rule `rule`."""
    entry = registry.methods(include_plugins=True).get(method) if method else None
    known = registry.rules()
    if entry is not None and entry.kind == "scorer" and rule is not None:
        default = registry.default_rule()
        if rule != default:
            raise ConfigError("decision", rule,
                              f"method={method} decides on its own score and takes no rule; its "
                              f"calibration reads the keys of decision={default} (leave decision "
                              f"at {default})")
        return
    if entry is None or entry.kind != "residual" or rule not in known:
        return
    missing = [k for k in known[rule].needs if k not in entry.context]
    if missing:
        raise ConfigError("decision", rule,
                          f"needs {', '.join(missing)}, which method={method} does not provide "
                          f"(it provides {', '.join(entry.context) or 'nothing'})")


def _lookup(params: dict, dotted: str):
    node = params
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(dotted)
        node = node[part]
    return node


def _source(group_node, dotted: str) -> str | None:
    """The key a parameter is interpolated from (`${decision.warmup_s}` -> decision.warmup_s)."""
    if not isinstance(group_node, DictConfig):
        return None
    try:
        raw = _lookup(OmegaConf.to_container(group_node, resolve=False), dotted)
    except KeyError:
        return None
    m = _SOURCE.match(raw) if isinstance(raw, str) else None
    return m.group(1) if m else None


_NOT_A_NUMBER = re.compile(r"could not convert string to float: '(.*)'")


def _key_holding(params: dict, match):
    """(dotted key, value) of the first parameter whose value is, or holds, the string that a
    failed float conversion quoted (``match`` of `_NOT_A_NUMBER`); None if none does."""
    if match is None:
        return None
    text = match.group(1)

    def walk(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                found = walk(v, f"{prefix}.{k}" if prefix else str(k))
                if found is not None:
                    return found
        elif isinstance(node, (list, tuple)):
            if any(isinstance(v, str) and v == text for v in node):
                return prefix, list(node)
        elif isinstance(node, str) and node == text:
            return prefix, node
        return None

    return walk(params, "")


def param_error(exc: ValueError, group: str, name: str, params: dict, group_node=None) -> ConfigError:
    """`exc`, raised by a method (group 'method') or a rule ('decision') built from `params`,
    as a ConfigError naming `group.KEY` (or the key the parameter is taken from) and the
    user's value; `name` is the method or rule when no parameter is named."""
    if isinstance(exc, ConfigError):
        key, value, why = str(exc.key), exc.value, str(exc.why)
    else:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        m = _NAMED.match(msg)
        if not m:
            held = _key_holding(params, _NOT_A_NUMBER.search(msg))
            if held is not None:  # numpy's "could not convert string to float: 'abc'"
                return ConfigError(f"{group}.{held[0]}", held[1], "must be a number")
            return ConfigError(group, name, msg)
        key, value, why = m.group(1), m.group(2), m.group(3).strip()
    if "." in key and key.split(".")[0] in _OTHER_GROUPS:
        return ConfigError(key, value, why)
    parts = key.split(".")
    for i in range(len(parts)):  # the longest tail of the key that is a parameter
        dotted = ".".join(parts[i:])
        try:
            user_value = _lookup(params, dotted)
        except KeyError:
            continue
        source = _source(group_node, dotted)
        return ConfigError(source or f"{group}.{dotted}", user_value, why)
    return ConfigError(group, name, f"{key}={value}: {why}" if value is not None else f"{key}: {why}")


def check_detector(job, cfg, method: str | None, rule: str | None) -> None:
    """Build the job's detector as a job would (see the module doc); ConfigError if it cannot."""
    check_pair(method, rule)
    entry = registry.methods(include_plugins=True).get(method) if method else None
    method_node = OmegaConf.select(cfg, "method") if isinstance(cfg, DictConfig) else None
    decision_node = OmegaConf.select(cfg, "decision") if isinstance(cfg, DictConfig) else None
    _built(job.method, job.decision, entry, method, rule, method_node, decision_node)
    if (entry.supervised if entry is not None else bool(job.method.get("training"))):
        training_config(job)  # a supervised method's training keys


def _built(method: dict, decision: dict | None, entry, method_name, rule, method_node=None,
           decision_node=None):
    """The detector of the `method` and `decision` parameters (the rule built alone first, so
    that its errors are named by its group); ConfigError naming `method.KEY` or `decision.KEY`
    (or, through the nodes, the key a parameter is interpolated from) if it cannot be built."""
    name = method.get("name", method_name)
    if decision is not None and (entry is None or entry.kind == "residual"):
        try:
            instantiate(decision, _convert_="all")
        except Exception as e:  # noqa: BLE001 - Hydra wraps the rule's own error
            cause = e.__cause__ if e.__cause__ is not None else e
            if not isinstance(cause, (ValueError, TypeError)):
                raise
            raise _as_config_error(cause, "decision", rule or "decision", decision,
                                   decision_node) from None
    try:
        return build_detector(method, decision)
    except ValueError as e:
        cause = e.__cause__ if isinstance(e.__cause__, (ValueError, TypeError)) else e
        raise _as_config_error(cause, "method", name, method, method_node) from None


_UNEXPECTED = re.compile(r"unexpected keyword argument '(\w+)'")


def _as_config_error(e, group, name, params, node) -> ConfigError:
    if isinstance(e, TypeError):
        m = _UNEXPECTED.search(str(e))
        if m:
            return ConfigError(f"{group}.{m.group(1)}", params.get(m.group(1)), "unknown key")
        return ConfigError(group, name, str(e).splitlines()[0])
    if isinstance(e, ConfigError) and (e.key in (group, "method", "decision")
                                       or str(e.key).startswith("decision.")):
        # already names the group (an unusable rule), or the decision key a scorer's own
        # rule was built from
        return e
    return param_error(e, group, name, params, node)


def _refuse(side: Path, where: str, why: str) -> ConfigError:
    return ConfigError("detector", str(side.with_suffix(".npz")), f"{side.name}: {where}: {why}")


def _plain(side: Path, value, where: str, top: bool = False) -> None:
    """ConfigError unless `value` is plain data: no key Hydra would read as an instruction
    (one beginning with `_`; a `_target_` only at the top of a group, checked by the caller)
    and no interpolation."""
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise _refuse(side, f"{where}.{k}", "keys must be names")
            if k.startswith("_") and not (top and k == "_target_"):
                raise _refuse(side, f"{where}.{k}" if where else k,
                              "a detector file holds data only (no _target_ or other Hydra keys "
                              "below a method or rule)")
            _plain(side, v, f"{where}.{k}" if where else k)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _plain(side, v, f"{where}[{i}]")
    elif isinstance(value, str):
        if "${" in value:
            raise _refuse(side, where, f"{value[:60]!r}: interpolations are not data")
    elif value is not None and not isinstance(value, (bool, int, float)):
        raise _refuse(side, where, f"{type(value).__name__} is not a plain value")


def _registered(side: Path, group: dict, name: str | None, entries: dict, what: str):
    """The registry entry a file's method or decision group names (by `name`, or by its
    `_target_`, which must then be that entry's); a group's own `name` (a method's) must be
    that entry's, and among methods of one `_target_` (ekf, ekf_paper) it picks the entry."""
    target = group.get("_target_")
    own = group.get("name")
    if name is not None:
        if name not in entries:
            raise _refuse(side, f"{what}_name" if what == "method" else "rule", f"{name!r}: not a "
                          f"registered {what} (one of {', '.join(entries)})")
        entry = entries[name]
        if target is not None and target != entry.target:
            raise _refuse(side, f"{what}._target_", f"{target!r} is not {what} {name}'s")
        matches = [entry]
    else:
        matches = [e for e in entries.values() if e.target == target]
    if not matches:
        raise _refuse(side, f"{what}._target_", f"{target!r}: not a registered {what} (a detector "
                      f"file names one of {', '.join(entries)})")
    if own is None:
        return matches[0]
    named = [e for e in matches if e.name == own]
    if not named:
        raise _refuse(side, f"{what}.name", f"{own!r} is not the {what} these parameters are "
                      f"for (_target_ {matches[0].target} is registered as "
                      f"{' or '.join(e.name for e in matches)})")
    return named[0]


def _kind(value) -> str:
    """The JSON kind of a plain value: number, boolean, string, list, mapping or null."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)):
        return "number"
    return {str: "string", list: "list", dict: "mapping"}.get(type(value), type(value).__name__)


def _conforms(side: Path, value, default, where: str, owner: str) -> None:
    """ConfigError unless `value` (a file's parameter at `where`) has the kind of `default`, its
    value in the YAML of `owner` (module doc): a mapping only the YAML's keys, a list entries
    of its entries' kinds. Null, and a key the YAML interpolates (`${metrics.hold_s}`), are the
    method's to check: a user may set them so on the command line."""
    if value is None or default is None or (isinstance(default, str) and "${" in default):
        return
    want, got = _kind(default), _kind(value)
    if want != got:
        raise _refuse(side, where, f"{value!r} is a {got}; {owner} takes a {want}")
    if want == "mapping":
        sub = where.partition(".")[2]
        label = f"{owner}'s {sub}" if sub else owner
        for k, v in value.items():
            if k not in default:
                raise _refuse(side, f"{where}.{k}", f"unknown key ({label} takes "
                              f"{', '.join(map(str, default)) or 'none'})")
            _conforms(side, v, default[k], f"{where}.{k}", owner)
    elif want == "list":
        kinds = {_kind(d) for d in default} - {"null"}
        for i, v in enumerate(value):
            if kinds and v is not None and _kind(v) not in kinds:
                raise _refuse(side, f"{where}[{i}]", f"{v!r} is a {_kind(v)}; {owner} takes "
                              f"{' or '.join(sorted(kinds))} entries")


def _check_params(side: Path, group: dict, entry, what: str) -> None:
    """The parameters of a file's method or decision group against the registered entry's
    YAML (`_conforms`): an unknown key (one the method or rule would refuse as a keyword, or
    silently ignore) is refused before anything is built."""
    owner = f"{what}={entry.name}"
    params = {k: v for k, v in group.items() if k != "_target_"}
    _conforms(side, params, registry.parameters(entry), what, owner)


def _check_plant_and_rate(side: Path, meta: dict) -> None:
    """A file's `plant` (when given) a valid plant, its `sample_rate_hz` a finite number > 0."""
    plant = meta.get("plant")
    if plant is not None:
        if not isinstance(plant, dict):
            raise _refuse(side, "plant", "must be a mapping of the plant's parameters")
        try:
            PlantParams.from_mapping(plant)
        except ConfigError as e:
            raise _refuse(side, str(e.key), f"{e.value!r}: {e.why}") from None
    rate = meta.get("sample_rate_hz")
    if rate is not None and not (_kind(rate) == "number" and math.isfinite(rate) and rate > 0):
        raise _refuse(side, "sample_rate_hz", f"{rate!r}: must be a finite number > 0 (Hz)")


def read_detector_file(npz) -> dict:
    """The detector config of `detector.npz` (its `detector.json`), checked as data (module
    doc): {"method": params with the registry's `_target_`, "decision": likewise or None,
    "method_name", "rule", "plant", "sample_rate_hz"}. ConfigError (key `detector`) otherwise."""
    npz = Path(str(npz))
    side = npz.with_suffix(".json")
    if not side.is_file():
        raise ConfigError("detector", str(npz), f"needs {side.name} beside it (written by task=evaluate)")
    try:
        meta = json.loads(side.read_text())
    except UnicodeDecodeError:
        raise _refuse(side, "line 1", "not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise _refuse(side, f"line {e.lineno}", f"not valid JSON ({e.msg})") from None
    except OSError as e:
        raise _refuse(side, "file", f"cannot read: {e.strerror or e}") from None
    if not isinstance(meta, dict):
        raise _refuse(side, "top level", "must be a JSON object")
    for k in meta:
        if k not in DETECTOR_FILE_KEYS:
            raise _refuse(side, str(k), f"unknown key (one of {', '.join(DETECTOR_FILE_KEYS)})")
    method, decision = meta.get("method"), meta.get("decision")
    if not isinstance(method, dict):
        raise _refuse(side, "method", "must be a mapping of the method's parameters")
    if decision is not None and not isinstance(decision, dict):
        raise _refuse(side, "decision", "must be a mapping of the rule's parameters or null")
    for group_name, group in (("method", method), ("decision", decision or {})):
        _plain(side, group, group_name, top=True)
        if "_target_" in group and not isinstance(group["_target_"], str):
            raise _refuse(side, f"{group_name}._target_", "must be a name")
    for k in ("plant", "sample_rate_hz", "method_name", "rule"):
        _plain(side, meta.get(k), k)
    for k in ("method_name", "rule"):
        if meta.get(k) is not None and not isinstance(meta[k], str):
            raise _refuse(side, k, "must be a name")
    entry = _registered(side, method, meta.get("method_name"), registry.methods(include_plugins=True),
                        "method")
    _check_params(side, method, entry, "method")
    rule = None
    if decision is not None:
        rule_entry = _registered(side, decision, meta.get("rule"), registry.rules(), "rule")
        _check_params(side, decision, rule_entry, "decision")
        rule = rule_entry.name
    _check_plant_and_rate(side, meta)
    try:
        check_pair(entry.name, rule)
    except ConfigError as e:
        raise _refuse(side, "decision", str(e)) from None
    return {"method": {**method, "_target_": entry.target},
            "decision": None if decision is None else {**decision, "_target_": registry.rules()[rule].target},
            "method_name": entry.name, "rule": rule, "plant": meta.get("plant"),
            "sample_rate_hz": meta.get("sample_rate_hz")}


def _must_be_finite(name: str) -> bool:
    """True for a fitted entry that a fit never leaves NaN or infinite: a rule's thresholds
    (calibration refuses a non-finite statistic) and its sample period. Other entries may hold
    NaN or infinity by design (a trial left out, an unreached excursion)."""
    last = name.rsplit(".", 1)[-1]
    return last.endswith("threshold_") or last == "dt_s_"


def _bad_entry(npz: Path, name: str, why: str) -> ConfigError:
    return ConfigError("detector", str(npz), f"{npz.name}: {name}: {why}")


def _state(npz: Path) -> dict:
    """The fitted state of `npz`, checked as data (module doc): loaded without pickle, numbers
    only but the plant's (a valid plant), thresholds and the period finite."""
    try:
        state = load_state(npz)
    except Exception as e:  # noqa: BLE001 - any unreadable file: zip, npy or pickled content
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ConfigError("detector", str(npz), f"cannot load its fitted state: {msg}") from None
    for name, a in state.items():
        if not name.startswith("plant.") and a.dtype.kind not in "biuf":
            # text or bytes where the fitted numbers belong: what a method would compute with
            raise _bad_entry(npz, name, f"holds {a.dtype} values (a fitted state holds numbers)")
        if _must_be_finite(name) and a.dtype.kind in "fc" and not np.isfinite(a).all():
            # a NaN threshold is never exceeded: the detector would silently never alarm
            bad = a.ravel()[~np.isfinite(a.ravel())][0]
            raise _bad_entry(npz, name, f"{bad:g} is not finite (a fitted threshold or period "
                             "must be a finite number)")
    _state_plant(npz, state)
    return state


def _state_plant(npz: Path, state: dict) -> None:
    """The `plant.*` entries of a fitted state (the detector's nominal plant), when it has
    them, a valid plant: its name text, every other field a number."""
    part = {k[len("plant."):]: a for k, a in state.items() if k.startswith("plant.")}
    if not part:
        return
    plant = {}
    for k, a in part.items():
        text = k == "name"
        if a.ndim != 0 or a.dtype.kind not in ("U" if text else "biuf"):
            raise _bad_entry(npz, f"plant.{k}", f"holds {a.dtype} of shape {a.shape} (the plant's "
                             f"{'name' if text else 'parameter'}: one {'text' if text else 'number'})")
        plant[k] = str(a.item()) if text else float(a.item())
    try:
        PlantParams.from_mapping(plant)
    except ConfigError as e:
        raise _bad_entry(npz, str(e.key), f"{e.value!r}: {e.why}") from None


def _restored(npz: Path, det, state: dict):
    """`det` (built, unfitted) with the fitted `state`, whose entries must be exactly those its
    `state()` gives: one missing cannot be loaded, one unknown is not what the detector was."""
    try:
        fitted = type(det).from_state(det.get_params(), state)
        expected = fitted.state()
    except KeyError as e:  # the method names the entry it reads, without its prefix
        missing = e.args[0] if e.args else "an entry"
        raise _bad_entry(npz, "state", f"lacks {missing} (a fitted entry of {det.name})") from None
    except Exception as e:  # noqa: BLE001 - an entry of the wrong shape, met by the method
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ConfigError("detector", str(npz), f"cannot load its fitted state: {msg}") from None
    unknown = sorted(set(state) - set(expected))
    if unknown:
        raise _bad_entry(npz, unknown[0], f"unknown entry (not in the fitted state of {det.name})")
    return fitted


def check_detector_file(npz) -> dict:
    """`load_detector_file` at validation (before any work, and before Hydra writes a job
    directory): every check a job would meet loading the file; returns the config."""
    return load_detector_file(npz)[1]


def load_detector_file(npz):
    """(fitted detector, its config) of `detector.npz`: built from the registry's method and
    rule with the file's plain parameters (`read_detector_file`), its state loaded from the
    `.npz` without pickle and checked (`_state`, `_restored`)."""
    npz = Path(str(npz))
    side = npz.with_suffix(".json")
    meta = read_detector_file(npz)
    state = _state(npz)
    entry = registry.methods(include_plugins=True)[meta["method_name"]]
    try:
        det = _built(meta["method"], meta["decision"], entry, meta["method_name"], meta["rule"])
    except ConfigError as e:
        shown = e.value if isinstance(e.value, str) else repr(e.value)
        raise _refuse(side, str(e.key), f"{shown}: {e.why}") from None
    return _restored(npz, det, state), meta
