"""The registry of methods and decision rules, read from their YAML files alone.

A method is registered by its file `conf/method/<name>.yaml`; its `tags:` mapping declares
what it can do, so the registry never imports a method (nor torch):

    tags:
      kind: residual        # residual: decided by a rule of the `decision` group
                            # scorer: decides on its own score (calibrated like a rule)
      channels: [e1, e2]    # the residual or score channels it gives
      context: [dp_sign]    # the per-sample context keys it provides to a rule
      streams: true         # it has a per-sample streaming form
      supervised: false     # it trains on labelled trials (roles 3 and 4)
      estimates_leak: false # it estimates the leak coefficient itself

A rule is registered by `conf/decision/<rule>.yaml`, whose `tags: {needs: [...]}` lists the
context keys it needs. A residual method and a rule make a valid pair when the rule's needs
are within the method's context; a scorer takes no rule and is paired with the default rule
of `conf/config.yaml` only (whose windows and target rate its own calibration reads).

Installed packages add methods through the entry-point group `leakbench.methods`: the entry
point's name is the method's name, its value `package:relative/dir` names a directory of the
package laid out like `conf/` (it holds `method/<name>.yaml`), or `package:relative/file.yaml`
that YAML itself (inside a `method/` directory). The package is located, not imported. The
Hydra search-path plugin `hydra_plugins/leakbench/searchpath.py` adds those directories to
Hydra's search path, so `method=<name>` composes like a method of the repository.

`register_resolvers()` makes the registry available to the configs as OmegaConf resolvers
(the named sweeps derive their method lists and method x rule pairs from it):

    ${leakbench.methods:INCLUDE_PLUGINS}                the method names, comma-separated
    ${leakbench.cases:INCLUDE_PLUGINS,BLOCK,...}        zipped sweep columns (`cases`)
"""
from __future__ import annotations

import functools
import importlib.util
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import yaml
from omegaconf import OmegaConf

__all__ = ["CONF_DIR", "ENTRY_POINT_GROUP", "KINDS", "MethodEntry", "RegistryError", "RuleEntry",
           "cases", "default_rule", "methods", "parameters", "plugin_config_dirs", "refresh",
           "register_resolvers", "rules", "valid_pairs"]

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
ENTRY_POINT_GROUP = "leakbench.methods"
KINDS = ("residual", "scorer")
# tag -> (type, default); a tag without a default must be given
METHOD_TAGS = {"kind": (str, None), "channels": (list, None), "context": (list, ()),
               "streams": (bool, False), "supervised": (bool, False),
               "estimates_leak": (bool, False)}


class RegistryError(ValueError):
    """A method or rule YAML whose tags are missing or wrong, or a broken plugin entry point."""


@dataclass(frozen=True)
class MethodEntry:
    """One registered method: its YAML, its `_target_` (a dotted class path, not imported) and
    its tags. `plugin` is the distribution that registered it (None: this repository);
    `config_dir` is the directory Hydra composes it from (its YAML is `method/<name>.yaml`)."""

    name: str
    path: Path
    config_dir: Path
    target: str
    kind: str
    channels: tuple
    context: tuple
    streams: bool
    supervised: bool
    estimates_leak: bool
    plugin: str | None = None

    def tags(self) -> dict:
        """The tags as a plain mapping (e.g. to filter with `cases`' `methods:`)."""
        return {"kind": self.kind, "channels": list(self.channels), "context": list(self.context),
                "streams": self.streams, "supervised": self.supervised,
                "estimates_leak": self.estimates_leak}


@dataclass(frozen=True)
class RuleEntry:
    """One registered decision rule: its YAML, its `_target_` and the context keys it needs."""

    name: str
    path: Path
    target: str
    needs: tuple


def _read(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise RegistryError(f"{path}: cannot read: {e}") from None
    if not isinstance(data, dict):
        raise RegistryError(f"{path}: not a mapping")
    return data


def _method_entry(name: str, path: Path, config_dir: Path, plugin: str | None) -> MethodEntry:
    data = _read(path)
    tags = data.get("tags")
    if not isinstance(tags, dict):
        raise RegistryError(f"{path}: tags: missing (a mapping with kind and channels, see "
                            f"benchmark/registry.py)")
    unknown = set(tags) - set(METHOD_TAGS)
    if unknown:
        raise RegistryError(f"{path}: tags.{sorted(unknown)[0]}: unknown tag "
                            f"(one of {', '.join(METHOD_TAGS)})")
    got = {}
    for key, (typ, default) in METHOD_TAGS.items():
        value = tags.get(key, default)
        if value is None:
            raise RegistryError(f"{path}: tags.{key}: missing")
        if typ is list:
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise RegistryError(f"{path}: tags.{key}={value!r}: must be a list of names")
            value = tuple(value)
        elif not isinstance(value, typ):
            raise RegistryError(f"{path}: tags.{key}={value!r}: must be a {typ.__name__}")
        got[key] = value
    if got["kind"] not in KINDS:
        raise RegistryError(f"{path}: tags.kind={got['kind']}: must be one of {', '.join(KINDS)}")
    target = data.get("_target_")
    if not isinstance(target, str) or not target:
        raise RegistryError(f"{path}: _target_: missing")
    return MethodEntry(name=name, path=path, config_dir=config_dir, target=target,
                       plugin=plugin, **got)


def _entry_point_path(ep) -> Path:
    """The directory or YAML an entry point names (`package:relative/path`), found without
    importing the package."""
    module, _, rel = ep.value.partition(":")
    module = module.strip()
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError) as e:
        raise RegistryError(f"entry point {ep.name}={ep.value}: {e}") from None
    if spec is None:
        raise RegistryError(f"entry point {ep.name}={ep.value}: no module {module}")
    base = (Path(next(iter(spec.submodule_search_locations))) if spec.submodule_search_locations
            else Path(spec.origin).parent)
    return base / rel.strip() if rel.strip() else base


def _plugin_entries() -> list[tuple[str, Path, Path, str]]:
    """(name, yaml, config dir, distribution) of every `leakbench.methods` entry point."""
    out = []
    for ep in sorted(metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        where = _entry_point_path(ep)
        if where.suffix in (".yaml", ".yml"):
            if where.parent.name != "method":
                raise RegistryError(f"entry point {ep.name}={ep.value}: {where} must be in a "
                                    f"directory named method/")
            path, config_dir = where, where.parent.parent
        else:
            path, config_dir = where / "method" / f"{ep.name}.yaml", where
        if not path.is_file():
            raise RegistryError(f"entry point {ep.name}={ep.value}: no file {path}")
        dist = getattr(getattr(ep, "dist", None), "name", None) or ep.value.partition(":")[0]
        out.append((path.stem, path, config_dir, dist))
    return out


@functools.lru_cache(maxsize=None)
def _methods(include_plugins: bool) -> dict:
    out = {p.stem: _method_entry(p.stem, p, CONF_DIR, None)
           for p in sorted((CONF_DIR / "method").glob("*.yaml"))}
    if include_plugins:
        for name, path, config_dir, dist in _plugin_entries():
            if name in out:
                raise RegistryError(f"entry point {name} ({dist}): a method of that name is "
                                    f"already registered ({out[name].path})")
            out[name] = _method_entry(name, path, config_dir, dist)
    return dict(sorted(out.items()))


def methods(include_plugins: bool = False) -> dict[str, MethodEntry]:
    """Every registered method by name (sorted): the repository's `conf/method/*.yaml`, and with
    `include_plugins` those of installed packages (entry-point group `leakbench.methods`)."""
    return dict(_methods(bool(include_plugins)))


@functools.lru_cache(maxsize=None)
def _rules() -> dict:
    out = {}
    for p in sorted((CONF_DIR / "decision").glob("*.yaml")):
        data = _read(p)
        tags = data.get("tags")
        if not isinstance(tags, dict) or not isinstance(tags.get("needs"), list):
            raise RegistryError(f"{p}: tags.needs: missing (a list of context keys, [] for none)")
        out[p.stem] = RuleEntry(name=p.stem, path=p, target=str(data.get("_target_", "")),
                                needs=tuple(tags["needs"]))
    return out


def rules() -> dict[str, RuleEntry]:
    """Every decision rule by name (sorted): `conf/decision/*.yaml`."""
    return dict(_rules())


@functools.lru_cache(maxsize=None)
def default_rule() -> str:
    """The decision rule `conf/config.yaml` composes by default (its `decision:` default)."""
    for item in _read(CONF_DIR / "config.yaml").get("defaults", []):
        if isinstance(item, dict) and "decision" in item:
            return str(item["decision"])
    raise RegistryError(f"{CONF_DIR / 'config.yaml'}: defaults: no decision group")


def parameters(entry) -> dict:
    """The parameters a registered method's or rule's YAML gives (`entry.path`): its keys but
    `_target_` and `tags`, each with its value as written (an interpolation as its `${...}`
    text). A method's or rule's config holds these keys and no other."""
    return {k: v for k, v in _read(entry.path).items() if k not in ("_target_", "tags")}


def refresh() -> None:
    """Forget what was read: the next call reads the YAMLs and entry points again (after a
    package was installed into the running process's path)."""
    for f in (_methods, _rules, default_rule):
        f.cache_clear()


def plugin_config_dirs() -> list[Path]:
    """The config directories of the installed plugin methods that resolve (for Hydra's search
    path; a broken entry point is reported by `methods(include_plugins=True)`, not here)."""
    out = []
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            where = _entry_point_path(ep)
        except RegistryError:
            continue
        d = where.parent.parent if where.suffix in (".yaml", ".yml") else where
        if d.is_dir() and d not in out:
            out.append(d)
    return out


def _matches(entry: MethodEntry, where: dict | None) -> bool:
    tags = entry.tags()
    return all(tags.get(k) == v for k, v in (where or {}).items())


def valid_pairs(rule_names=None, include_plugins: bool = False, where: dict | None = None) \
        -> list[tuple[str, str]]:
    """The (method, rule) pairs a sweep can run, methods in name order, each method's rules in
    the order of `rule_names` (default: every rule, the default rule first).

    A residual method pairs with each rule whose needs are within its context; a scorer pairs
    only with the default rule, and only when `rule_names` holds it. `where` keeps the methods
    whose tags equal the given values (e.g. {"estimates_leak": True})."""
    known = rules()
    default = default_rule()
    names = list(rule_names) if rule_names is not None else \
        [default] + [r for r in known if r != default]
    for r in names:
        if r not in known:
            raise RegistryError(f"rule {r}: unknown (one of {', '.join(known)})")
    for k in (where or {}):
        if k not in METHOD_TAGS:
            raise RegistryError(f"methods.{k}: unknown tag (one of {', '.join(METHOD_TAGS)})")
    out = []
    for name, m in methods(include_plugins).items():
        if not _matches(m, where):
            continue
        if m.kind == "scorer":
            out += [(name, default)] if default in names else []
        else:
            out += [(name, r) for r in names if set(known[r].needs) <= set(m.context)]
    return out


def cases(include_plugins: bool, *blocks) -> dict[str, str]:
    """Zipped sweep columns (hydra-list-sweeper `list_params`) from blocks of cases.

    Each block is a mapping: `rules` (a list; default: the default rule) and `methods` (tags a
    method must have; default: every method) choose its (method, rule) pairs by
    `valid_pairs`; every other key is an override given to each of its jobs. The result maps
    `method`, `decision` and those keys to comma-separated values, one per job, block after
    block; every block must set the same keys."""
    columns: dict[str, list] = {}
    keys = None
    for block in blocks:
        block = dict(block)
        rule_names = block.pop("rules", [default_rule()])
        where = block.pop("methods", None)
        pairs = valid_pairs(list(rule_names), include_plugins, dict(where) if where else None)
        if keys is None:
            keys = sorted(block)
            columns = {"method": [], "decision": [], **{k: [] for k in block}}
        elif sorted(block) != keys:
            raise RegistryError(f"cases: every block must set the same keys ({', '.join(keys)}), "
                                f"not {', '.join(sorted(block))}")
        for m, r in pairs:
            columns["method"].append(m)
            columns["decision"].append(r)
            for k, v in block.items():
                columns[k].append(v)
    if not columns or not columns["method"]:
        raise RegistryError("cases: no (method, rule) pair")
    return {k: ",".join(_override_value(v) for v in vals) for k, vals in columns.items()}


def _override_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def _flag(v) -> bool:
    if isinstance(v, str) and v.strip().lower() in ("true", "false"):
        return v.strip().lower() == "true"
    if isinstance(v, bool):
        return v
    raise RegistryError(f"include_plugins={v}: must be true or false")


def _methods_resolver(include_plugins=False) -> str:
    return ",".join(methods(_flag(include_plugins)))


def _cases_resolver(include_plugins, *blocks):
    plain = [OmegaConf.to_container(b) if OmegaConf.is_config(b) else b for b in blocks]
    return cases(_flag(include_plugins), *plain)


def register_resolvers() -> None:
    """Register `leakbench.methods`, `leakbench.cases` (and `leakbench.dirname`,
    `benchmark.dirnames`) with OmegaConf (idempotent): call it
    before composing a config that uses them (the CLI, the Hydra app, `compose_job`, the sweep
    enumerator and the leaderboard do)."""
    for name, fn in (("leakbench.methods", _methods_resolver), ("leakbench.cases", _cases_resolver)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)
    from benchmark.dirnames import register_dirname_resolver  # the run directories' names

    register_dirname_resolver()
