"""The `python -m benchmark` command line: validate every override up front, then hand over to Hydra.

Hydra writes its job directory before the task function runs, so a bad key or value must be
caught before Hydra starts: each override (and each value of a sweep, including the grids of a
named `sweep=`) is composed and validated with the same `benchmark.config.build_job` the job
uses. Errors print one line, `error: KEY=VALUE: why`, and exit with status 2.
"""
from __future__ import annotations

import sys
from pathlib import Path

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
HYDRA_FLAGS_WITH_VALUE = {"--config-path", "-cp", "--config-name", "-cn", "--config-dir", "-cd",
                          "--experimental-rerun", "--info", "-i"}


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
    d = CONF_DIR / group
    return sorted(p.stem for p in d.glob("*.yaml")) if d.is_dir() else None


def _explain(override: str, exc: Exception) -> str:
    """One line for a composition failure of `override`."""
    key, _, value = override.lstrip("+~").partition("=")
    options = _group_options(key)
    if options is not None and "/" not in key:
        return f"{key}={value}: unknown {key} (one of: {', '.join(options)})"
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if "not in struct" in str(exc) or "Could not override" in str(exc) or "Key '" in str(exc):
        return f"{key}={value}: unknown key"
    return f"{key}={value}: {msg}"


def validate(argv) -> None:
    """Compose and validate every value of every override; raise ConfigError/UsageError."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    from benchmark.config import build_job
    from benchmark.sweep_grid import sweep_axes, sweep_values as _sweep_values
    from datasets.errors import ConfigError

    overrides, _ = _split_argv(argv)
    parser = OverridesParser.create()
    try:
        parsed = parser.parse_overrides(overrides)
    except Exception as e:  # noqa: BLE001
        raise UsageError(str(e).strip().splitlines()[0]) from None
    hydra_free = [o for o in parsed if not o.get_key_element().startswith("hydra")]
    choices = _sweep_values(hydra_free)

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        base = [c[0] for c in choices]

        def check(ovs):
            try:
                cfg = compose("config", overrides=ovs, return_hydra_config=True)
            except Exception:  # noqa: BLE001
                for o in ovs:  # pinpoint the composition error to one override
                    try:
                        compose("config", overrides=[o])
                    except Exception as e:  # noqa: BLE001
                        k, rest = _explain(o, e).split("=", 1)
                        v, why = rest.split(": ", 1)
                        raise ConfigError(k, v, why) from None
                raise
            HydraConfig.instance().set_config(cfg)
            choice_map = OmegaConf.to_container(cfg.hydra.runtime.choices)
            sweeper = OmegaConf.to_container(cfg.hydra.sweeper)
            job = build_job(_without_hydra(cfg), choice_map)
            if job.task == "evaluate" and job.method is not None:
                from benchmark.fitted import build_detector

                build_detector(job.method, job.decision)  # a bad method/rule pair exits 2 here
                if job.method.get("training"):
                    from benchmark.training import training_config

                    training_config(job)  # a supervised method's training keys, likewise
            return sweeper, choice_map.get("sweep")

        sweeper, sweep_name = check(base)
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


def _without_hydra(cfg):
    from omegaconf import OmegaConf, open_dict

    c = cfg.copy()
    with open_dict(c):
        c.pop("hydra", None)
    return c


def main(argv=None) -> None:
    from datasets.errors import ConfigError

    argv = list(sys.argv[1:] if argv is None else argv)
    # `plant=PATH`: a YAML file outside conf/plant/ is the `plant_file` key (a group option
    # can only name a file inside the group)
    argv = [f"plant_file={a.split('=', 1)[1]}"
            if a.startswith("plant=") and (a.endswith((".yaml", ".yml")) or "/" in a) else a
            for a in argv]
    if not any(a in ("--help", "-h", "--hydra-help", "--cfg", "-c", "--info", "-i") for a in argv):
        try:
            validate(argv)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)
        except UsageError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)
    from benchmark.app import hydra_entry

    sys.argv = [sys.argv[0]] + argv
    hydra_entry()
