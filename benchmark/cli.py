"""The `python -m benchmark` command line: validate every job up front, then hand over to Hydra.

Hydra writes its job directory before the task function runs, so a bad key or value must be
caught before Hydra starts: each override (and each value of a sweep, including the grids of a
named `sweep=`) is composed and checked by the one validator the job itself uses,
`benchmark.config.validate`, and the run (or sweep) directory Hydra will write is checked to be
creatable. Errors print one line, `error: KEY=VALUE: why`, and exit with status 2; Hydra's own
override and composition errors are caught and named the same way. A single run's config,
composed here once, is the one Hydra then runs (`benchmark.compose.reuse_composition`), and
each job of a multirun run in this process is composed once, not twice
(`benchmark.compose.compose_sweep_jobs_once`); the Hydra app (`benchmark.app`, which imports
the tasks) is imported once the command line is valid.
"""
from __future__ import annotations

import sys
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.types import RunMode
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from benchmark import registry
from benchmark.compose import (CONF_DIR, compose_sweep_jobs_once, composer, job_config,
                               reuse_composition)
from benchmark.config import validate
from benchmark.io_checks import check_dir
from benchmark.sweep_grid import sweeper_config, sweep_axes, sweep_values
from datasets.errors import ConfigError

__all__ = ["HYDRA_FLAGS_WITH_VALUE", "PATH_KEYS", "PATH_LIST_KEYS", "UsageError",
           "check_command_line", "grid_overrides", "main", "quote_paths"]

HYDRA_FLAGS_WITH_VALUE = {"--config-path", "-cp", "--config-name", "-cn", "--config-dir", "-cd",
                          "--experimental-rerun", "--info", "-i", "--cfg", "-c", "--package", "-p",
                          "--shell-completion", "-sc"}
# every flag Hydra's command line takes (`--hydra-help`); the values some of them allow
HYDRA_FLAGS = HYDRA_FLAGS_WITH_VALUE | {"--help", "-h", "--hydra-help", "--version", "--resolve",
                                        "--run", "-r", "--multirun", "-m"}
FLAG_CHOICES = {"--cfg": ("job", "hydra", "all"), "-c": ("job", "hydra", "all"),
                "--info": ("all", "config", "defaults", "defaults-tree", "plugins", "searchpath"),
                "-i": ("all", "config", "defaults", "defaults-tree", "plugins", "searchpath"),
                "--config-name": ("config",), "-cn": ("config",)}
OPTIONAL_VALUE = ("--info", "-i")  # a flag whose value may be left out
HELP_FLAGS = ("--help", "-h", "--hydra-help", "--version", "-sc", "--shell-completion")
# Hydra's modes, of which one command takes one (Hydra itself raises a traceback)
MODE_FLAGS = {"-m": "--multirun", "--multirun": "--multirun", "-r": "--run", "--run": "--run",
              "-c": "--cfg", "--cfg": "--cfg", "-i": "--info", "--info": "--info",
              "-sc": "--shell-completion", "--shell-completion": "--shell-completion"}


class UsageError(Exception):
    pass


def _split_argv(argv):
    """Overrides (key=value) and whether -m/--multirun was given; other Hydra flags pass through."""
    overrides, multirun, skip = [], False, False
    for a in argv:
        if skip:
            skip = False
            continue
        if a in ("-m", "--multirun"):
            multirun = True
        elif a in HYDRA_FLAGS_WITH_VALUE:
            skip = True
        elif a.startswith("-"):
            continue
        else:
            overrides.append(a)
    return overrides, multirun


def _group_options(group: str):
    """The options of config group `group` (the registry's for `method`), or None."""
    if group == "method":
        return list(registry.methods(include_plugins=True))
    d = CONF_DIR / group
    return sorted(p.stem for p in d.glob("*.yaml")) if d.is_dir() else None


def named_sweep_groups(name: str) -> set:
    """The config groups that named sweep ``name`` (conf/sweep/NAME.yaml) varies: the keys of
    its resolved sweeper's ``params``, ``grid_params``, ``list_params`` and ``ablative_params``
    that name a config group (``method``, ``fault``, ``load``, ...). Empty for a sweep that does
    not compose (its own check reports why)."""
    try:
        sw = sweeper_config(name)
    except Exception:  # noqa: BLE001 - an unknown or broken sweep is the check's to explain
        return set()
    nodes = [sw.get(n) for n in ("params", "grid_params", "list_params")]
    ablative = sw.get("ablative_params")
    nodes += ablative if isinstance(ablative, list) else []
    keys = {k for node in nodes if isinstance(node, dict) for k in node}
    return {k for k in keys if isinstance(k, str) and "." not in k and _group_options(k) is not None}


def _named_sweep_groups_of(parsed) -> set:
    """`named_sweep_groups` of the command line's named sweep (a plain ``sweep=NAME`` among the
    parsed overrides), looked up only when some override is a key inside a config group
    (``G.sub=VALUE``: the only kind `_force_in` changes); else empty."""
    dotted = any("." in o.get_key_element() and not o.input_line.startswith(("+", "~"))
                 and _group_options(o.get_key_element().split(".", 1)[0]) is not None
                 for o in parsed if not o.get_key_element().startswith("hydra"))
    names = [o.get_value_element_as_str() for o in parsed
             if o.get_key_element() == "sweep" and not o.is_sweep_override()]
    return named_sweep_groups(names[0]) if dotted and names else set()


def _force_in(groups: set, override: str) -> str:
    """``++KEY=VALUE`` for a plain ``G.sub=VALUE`` whose group G is in ``groups`` (a group a
    named sweep varies: the multirun's own config has G's default option, which may lack the
    key; every job has its own option, which validation checks for the key), else unchanged."""
    key = override.split("=", 1)[0]
    if "=" in override and not override.startswith(("+", "~")) and "." in key \
            and key.split(".", 1)[0] in groups:
        return "++" + override
    return override


def _first_line(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _explain(override: str, exc: Exception) -> ConfigError | UsageError:
    """The ConfigError of a composition failure of `override`."""
    key, _, value = override.lstrip("+~").partition("=")
    if not key:
        return UsageError(f"{override}: not an override (KEY=VALUE)")
    options = _group_options(key)
    if options is not None and "/" not in key:
        return ConfigError(key, value, f"unknown {key} (one of: {', '.join(options)})")
    text = str(exc).strip()
    if "not in struct" in text or "Could not override" in text or "Key '" in text:
        return ConfigError(key, value, "unknown key" + _options_with(key))
    return ConfigError(key, value, _first_line(exc))


_MISSING = object()


def _options_with(key: str) -> str:
    """For ``group.sub``: a hint naming the options of config group ``group`` whose YAML has the
    key path ``sub`` (``fault.level`` under the default fault=none), else ''."""
    group, _, sub = key.partition(".")
    path = sub.split(".")
    d = CONF_DIR / group
    if not sub or not d.is_dir():
        return ""
    import yaml

    having = []
    for p in sorted(d.glob("*.yaml")):
        try:
            data = yaml.safe_load(p.read_text())
        except (OSError, yaml.YAMLError):
            continue
        for part in path:  # the whole dotted path: `training.epochs`, not `training` alone
            data = data.get(part, _MISSING) if isinstance(data, dict) else _MISSING
        if data is not _MISSING:
            having.append(p.stem)
    if not having:
        return ""
    return f" of the chosen {group}; {group}={', '.join(having)} {'has' if len(having) == 1 else 'have'} it"


def _named_override(overrides, exc: Exception) -> str | None:
    """The override a composition error names (Hydra quotes the key, or the group option it
    could not find, or repeats the override), or None."""
    text = str(exc)
    for o in overrides:
        key, _, value = o.lstrip("+~").partition("=")
        if key and (f"'{key}'" in text or f"'{key}/{value}'" in text or o in text):
            return o
    return None


def _resolve_error(exc: Exception, written: dict) -> ConfigError:
    """An OmegaConf error met resolving a composed config (an interpolation, a type), named by
    its key and the value the command line gave it (`written`: key -> text)."""
    key = str(getattr(exc, "full_key", None) or "config")
    msg = getattr(exc, "msg", None) or _first_line(exc)
    value = written.get(key, getattr(exc, "value", None))
    return ConfigError(key, "?" if value is None else value, str(msg).strip().splitlines()[0])


def check_job_dir(cfg, multirun: bool) -> None:
    """The directory Hydra will write for `cfg` (`hydra.sweep.dir` in a multirun, else
    `hydra.run.dir`) can be created; ConfigError otherwise."""
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    try:
        d = OmegaConf.select(cfg, key)
    except OmegaConfBaseException:  # a directory from values only a job knows: Hydra's to check
        return
    if d:
        check_dir(key, str(d))


# the keys that name a config group's option (`fault.kind`, `method.name`): the option sets them
IDENTITY_KEYS = ("name", "kind")
# Hydra keys that place files: a value with a `..` component would write outside the job dir
PLACING_KEYS = ("hydra.job.name", "hydra.output_subdir")


def _check_written(parsed, written: dict) -> None:
    """ConfigError for what composition would accept but no job should run with: an override of
    a group option's own name or kind (the results would carry a label that is not the option
    run), a removed or re-added config group, an empty run or sweep directory, a Hydra key that
    would place files outside the job directory, and method or decision keys under task=monitor
    (the detector file decides those)."""
    for o in parsed:
        key = o.get_key_element()
        value = written.get(key, "")
        group, _, sub = key.partition(".")
        if sub in IDENTITY_KEYS and _group_options(group) is not None and "/" not in group:
            raise ConfigError(key, value, f"is set by the {group} option; choose "
                                          f"{group}=OPTION instead (one of: "
                                          f"{', '.join(_group_options(group))})")
        bare = o.key_or_group
        if "." not in bare and _group_options(bare) is not None and key[:1] in ("~", "+"):
            raise UsageError(f"{o.input_line}: " + ("a config group cannot be removed"
                                                    if key[0] == "~" else
                                                    f"{bare} is in the config already: write "
                                                    f"{bare}=OPTION"))
        if key in ("hydra.run.dir", "hydra.sweep.dir") and not str(value).strip("'\" "):
            raise ConfigError(key, value, "must name a directory (empty writes the job's files "
                                          "into the working directory)")
        if key in PLACING_KEYS and ".." in str(value).replace("\\", "/").split("/"):
            raise ConfigError(key, value, "must not contain a '..' component (it would place "
                                          "files outside the job directory)")
    if written.get("task") == "monitor":
        for key in written:
            if key.split(".")[0] in ("method", "decision"):
                raise ConfigError(key, written[key], "task=monitor runs the method and rule of "
                                                     "its detector= file; fit another with "
                                                     "task=evaluate")


def check_command_line(argv):
    """Compose and validate every job the command line would run (each value of each
    override, and each alternative of each axis of a named sweep); raise ConfigError or
    UsageError. Returns the composed config (with its `hydra` node) of a single run, composed
    from the overrides exactly as Hydra receives them, else None."""
    overrides, multirun = _split_argv(argv)
    parser = OverridesParser.create()
    try:
        parsed = parser.parse_overrides(overrides)
    except Exception as e:  # noqa: BLE001 - Hydra's grammar errors, named by their override
        for o in overrides:
            try:
                parser.parse_overrides([o])
            except Exception as one:  # noqa: BLE001
                key, _, value = o.partition("=")
                raise ConfigError(key, value, f"not an override Hydra can read "
                                              f"({_first_line(one)})") from None
        raise UsageError(_first_line(e)) from None

    hydra_free = [o for o in parsed if not o.get_key_element().startswith("hydra")]
    # Hydra's own settings (run and sweep directories, launcher) compose with every job, so
    # that the directory it will write is checked too; a sweep of them is Hydra's to expand
    hydra_own = [o.input_line for o in parsed if o.get_key_element().startswith("hydra")
                 and not o.is_sweep_override()]
    choices = sweep_values(hydra_free)
    # a named sweep's varied groups: a key inside one of them is forced (`_force_in`), as
    # `grid_overrides` forces it for Hydra; each job's check below still refuses a key its
    # option lacks
    varied = _named_sweep_groups_of(hydra_free)
    choices = [[_force_in(varied, v) for v in c] for c in choices]
    base = [c[0] for c in choices]
    written = {o.get_key_element(): o.input_line.split("=", 1)[-1] for o in parsed}
    _check_written(parsed, written)
    # one job (no -m, no sweep values, no named sweep) and no flag that changes which config
    # is composed: compose the overrides as Hydra will receive them
    single = (not multirun and not any(a.startswith("-") for a in argv)
              and not any(o.is_sweep_override() or o.get_key_element() in ("sweep", "hydra.mode")
                          for o in parsed))

    with composer() as compose:
        def check(ovs, exact=False):
            full = list(ovs) if exact else list(ovs) + hydra_own
            try:
                cfg = compose(full)
            except Exception as exc:  # noqa: BLE001
                named = _named_override(full, exc)
                if named is not None:
                    raise _explain(named, exc) from None
                for o in full:  # pinpoint the composition error to one override
                    try:
                        compose([o])
                    except Exception as e:  # noqa: BLE001
                        raise _explain(o, e) from None
                raise UsageError(_first_line(exc)) from None
            HydraConfig.instance().set_config(cfg)
            try:
                sweeper = OmegaConf.to_container(cfg.hydra.sweeper, resolve=True)
                job_cfg, choice_map = job_config(cfg)
                validate(job_cfg, choice_map)
                check_job_dir(cfg, multirun or cfg.hydra.mode == RunMode.MULTIRUN)
            except OmegaConfBaseException as e:
                raise _resolve_error(e, written) from None
            return sweeper, choice_map.get("sweep"), cfg.hydra.mode == RunMode.MULTIRUN, cfg

        try:
            # a forced key is checked with each job's own option (the axes below), not with
            # the multirun's own config, whose default option may lack it
            sweeper, sweep_name, sweep_mode, composed = (
                check(overrides, exact=True) if single
                else check([o for o in base if not o.startswith("++") or o in overrides]))
        except registry.RegistryError as e:  # a broken plugin or tag, met by a sweep's resolver
            raise UsageError(str(e)) from None
        for o in hydra_free:
            if o.is_sweep_override() and not (multirun or sweep_mode):
                raise ConfigError(o.get_key_element(), o.input_line.split("=", 1)[-1],
                                  "several values need -m (a multirun)")
        for i, vals in enumerate(choices):
            for v in vals[1:]:
                check(base[:i] + [v] + base[i + 1:])
        # the command line's keys, each with its value(s) as the user wrote them
        given = {o.get_key_element(): ",".join(v.split("=", 1)[1] for v in c)
                 for o, c in zip(hydra_free, choices)}
        axes = sweep_axes(sweeper, given, sweep_name)
        if axes:
            # A named sweep's grid: each alternative of each axis, the others at their first.
            first = [a[0] for a in axes]
            for i, alts in enumerate(axes):
                for alt in alts:
                    check(base + [o for j, f in enumerate(first) for o in (alt if j == i else f)])
        return composed if single and not axes and composed.hydra.mode is None else None


def grid_overrides(argv) -> list:
    """`argv` with each plain override of a key inside a swept config group (`fault.level=high`
    beside `fault=external_1,internal`, or `method.window_s=2` beside a named sweep that varies
    `method`) forced (`++fault.level=high`). Hydra composes a
    multirun's own config from the groups' defaults, without the swept values, and the default
    option (fault=none) lacks the key; each job has it, as the command line's check showed."""
    overrides, multirun = _split_argv(argv)
    if not multirun and not any(o.startswith("sweep=") for o in overrides):
        return list(argv)
    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except Exception:  # noqa: BLE001 - checked already
        return list(argv)
    swept = {o.get_key_element() for o in parsed
             if o.is_sweep_override() and _group_options(o.get_key_element()) is not None}
    swept |= _named_sweep_groups_of(parsed)  # and the groups a named sweep varies
    parser = OverridesParser.create()

    def plain(a):  # one value, a list such as [14.3,21.7] included; not a sweep
        try:
            return not parser.parse_overrides([a])[0].is_sweep_override()
        except Exception:  # noqa: BLE001 - not an override Hydra takes: left as it is
            return False

    return [_force_in(swept, a) if plain(a) else a for a in argv]


# keys whose value is one path, and those whose value lists paths separated by commas
PATH_KEYS = ("detector", "follow", "out", "plant_file", "cache_dir", "hydra.run.dir",
             "hydra.sweep.dir")
PATH_LIST_KEYS = ("data", "calibration_data")


def quote_paths(argv) -> list:
    """argv with each path value that Hydra's grammar would split or refuse quoted: a single
    path (`PATH_KEYS`) holding ``=``, ``,`` or white space, a path list (`PATH_LIST_KEYS`)
    holding ``=`` or white space (its commas still separate paths, unless the whole value is an
    existing file: then it is one path, commas and all). Hydra names run directories ``..._method=ekf,fault=internal``, so a job's own detector.npz has both."""
    out = []
    for a in argv:
        key, eq, value = a.partition("=")
        if not eq or value[:1] in ("'", '"', "[") or key not in PATH_KEYS + PATH_LIST_KEYS:
            out.append(a)
            continue
        if key in PATH_LIST_KEYS and not Path(value).is_file():
            parts = value.split(",")
            if len(parts) > 1 and any(_needs_quotes(p, "=") for p in parts):
                a = f"{key}=[" + ",".join(_quoted(p) for p in parts) + "]"
            elif _needs_quotes(value, "="):
                a = f"{key}={_quoted(value)}"
        elif key in PATH_LIST_KEYS and _needs_quotes(value, "=,"):  # an existing file: one path
            a = f"{key}=[{_quoted(value)}]"
        elif _needs_quotes(value, "=,"):
            a = f"{key}={_quoted(value)}"
        out.append(a)
    return out


def _needs_quotes(value: str, special: str) -> bool:
    return any(c in value for c in special) or any(c.isspace() for c in value)


def _quoted(value: str) -> str:
    return "'" + value.replace("'", "\\'") + "'"


def check_flags(argv) -> None:
    """UsageError for a flag Hydra does not take, a flag's value outside its choices
    (`FLAG_CHOICES`: one primary config, conf/config.yaml) or a flag without its value; Hydra's
    own argparse would print its usage text instead."""
    i = 0
    while i < len(argv):
        a = argv[i]
        flag, eq, inline = a.partition("=") if a.startswith("--") else (a, "", "")
        if not a.startswith("-") or a == "-":
            i += 1
            continue
        if flag not in HYDRA_FLAGS:
            raise UsageError(f"{a}: not a flag of python -m benchmark (see --help; "
                             f"--hydra-help lists Hydra's)")
        if flag in HYDRA_FLAGS_WITH_VALUE and not eq:
            nxt = argv[i + 1] if i + 1 < len(argv) else None
            if flag in OPTIONAL_VALUE and (nxt is None or "=" in nxt or nxt.startswith("-")):
                i += 1
                continue
            if nxt is None or nxt.startswith("-"):
                raise UsageError(f"{flag}: needs a value")
            inline, i = nxt, i + 1
        if flag in FLAG_CHOICES and inline not in FLAG_CHOICES[flag]:
            raise UsageError(f"{flag} {inline}: must be one of {', '.join(FLAG_CHOICES[flag])}")
        i += 1


def blame_written(e: ConfigError, argv) -> ConfigError:
    """`e` named by the key the user wrote: when a check between two keys names one the command
    line did not set (`scenario.duration_s` for `metrics.hold_s=39`) and its reason mentions
    exactly one key the command line did set, that key and its value lead the line."""
    written = {}
    for o in _split_argv(argv)[0]:  # the overrides alone, flags and their values left out
        key, eq, value = o.lstrip("+~").partition("=")
        if eq:
            written[key] = value
    if str(e.key) in written:
        return e
    hits = [k for k in written if k in str(e.why)]
    if len(hits) != 1:
        return e
    shown = e.value if isinstance(e.value, str) else repr(e.value)
    return ConfigError(hits[0], written[hits[0]], f"{e.key}={shown} {e.why}")


def main(argv=None) -> None:
    argv = quote_paths(list(sys.argv[1:] if argv is None else argv))
    # `plant=PATH`: a YAML file outside conf/plant/ is the `plant_file` key (a group option
    # can only name a file inside the group)
    as_file = [a.startswith("plant=") and (a.endswith((".yaml", ".yml")) or "/" in a)
               for a in argv]
    argv = [f"plant_file={a.split('=', 1)[1]}" if f else a for a, f in zip(argv, as_file)]
    modes = sorted({MODE_FLAGS[a] for a in argv if a in MODE_FLAGS})
    if len(modes) > 1:
        print(f"error: {' '.join(modes)}: only one of them can be given", file=sys.stderr)
        sys.exit(2)
    composed = None
    if not any(a in HELP_FLAGS for a in argv):
        try:
            check_flags(argv)
            composed = check_command_line(argv)
        except (ConfigError, UsageError, registry.RegistryError) as e:
            if isinstance(e, ConfigError) and e.key == "plant_file" and any(as_file):
                e = ConfigError("plant", e.value, e.why)  # the key as the user wrote it
            elif isinstance(e, ConfigError):
                e = blame_written(e, argv)
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)
        argv = grid_overrides(argv)
    sys.argv = [sys.argv[0]] + argv
    from benchmark.app import hydra_entry

    with reuse_composition(composed, _split_argv(argv)[0]), compose_sweep_jobs_once():
        hydra_entry()
