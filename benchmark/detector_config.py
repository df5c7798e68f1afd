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
"""
from __future__ import annotations

import re

from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from benchmark import registry
from benchmark.fitted import build_detector
from benchmark.training import training_config
from datasets.errors import ConfigError

__all__ = ["check_detector", "check_pair", "param_error"]

# a message that names its parameter first: "KEY=VALUE: why" or "KEY: why"
_NAMED = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(?:=\s*(.*?))?\s*:\s*(.+)$", re.S)
_SOURCE = re.compile(r"^\$\{([A-Za-z_][\w.]*)\}$")
# errors that already name a key of another group (e.g. calibration_trials, scenario.duration_s)
_OTHER_GROUPS = ("plant", "scenario", "fault", "signal", "noise", "variability", "metrics", "seed",
                 "trials", "calibration_trials", "load", "control", "drift", "confounder")


def check_pair(method: str | None, rule: str | None) -> None:
    """ConfigError unless the registered method `method` can take the rule `rule`."""
    entry = registry.methods(include_plugins=True).get(method) if method else None
    known = registry.rules()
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
            return ConfigError(group, name, msg)
        key, value, why = m.group(1), m.group(2), m.group(3).strip()
    if key.split(".")[0] in _OTHER_GROUPS:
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
    name = job.method.get("name", method)
    if job.decision is not None and (entry is None or entry.kind == "residual"):
        try:
            instantiate(job.decision, _convert_="all")
        except Exception as e:  # noqa: BLE001 - Hydra wraps the rule's own error
            cause = e.__cause__ if e.__cause__ is not None else e
            if not isinstance(cause, (ValueError, TypeError)):
                raise
            raise _as_config_error(cause, "decision", rule or "decision", job.decision,
                                   decision_node) from None
    try:
        build_detector(job.method, job.decision)
    except ValueError as e:
        cause = e.__cause__ if isinstance(e.__cause__, (ValueError, TypeError)) else e
        raise _as_config_error(cause, "method", name, job.method, method_node) from None
    if (entry.supervised if entry is not None else bool(job.method.get("training"))):
        training_config(job)  # a supervised method's training keys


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
