"""The one validator at the boundary: a composed Hydra config into a typed `Job`.

`validate(cfg, choices)` is what the command line (`benchmark.cli`, before Hydra writes
anything), the Hydra task (`benchmark.app`), `benchmark.compose.compose_job` (tests, tables,
perf) and the named sweeps (each value of each axis, through the command line's check) call.
Everything below `benchmark/` works on a `Job`; no other module reads the raw config. Every
error is a `ConfigError` naming the key and the value, e.g. `fault.coefficient=-1e-12: must be
>= 0`; a method's or a rule's own parameter errors are named by the group the user set
(`benchmark.detector_config`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from benchmark.detector_config import check_detector, check_detector_file
from benchmark.io_checks import (check_dir, check_input_file, check_output, check_text_file,
                                 is_writable)
from benchmark.protocol import decision_windows
from benchmark.setup_checks import calibration_warning, check_memory, check_windows
from datasets.conditions import Conditions, conditions_from_config
from datasets.errors import ConfigError
from datasets.faults_config import faults_from_config, level_name
from datasets.cache import default_dir
from datasets.plant import PlantParams, load_plant, plant_yaml_loader
from datasets.recordings import load_recordings, require_healthy
from methods.checks import check_number
from datasets.scenario import Noise, Scenario, Variability
from datasets.signals import make_input
from datasets.simulator import SPLITS

__all__ = ["Job", "TASKS", "TOP_KEYS", "plant_from_config", "recording_mode", "validate"]

TOP_KEYS = {"plant", "scenario", "fault", "signal", "noise", "sensors", "variability", "method", "decision",
            "metrics", "task", "sweep", "seed", "split", "trials", "calibration_trials", "out",
            "cache_dir", "progress", "figures", "include_plugins", "overwrite",
            # recordings from the user's rig, a plant file, identification, on-line monitoring
            "data", "calibration_data", "plant_file", "detector", "follow",
            # operating conditions (datasets.conditions)
            "load", "control", "drift", "calibration_conditions"}
TASKS = ("evaluate", "export", "identify", "monitor", "structure")
SCENARIO_KEYS = ("duration_s", "sample_rate_hz", "substep_s", "x0_m")
# registry data (benchmark.registry), not parameters: the method and rule are built without them
REGISTRY_KEYS = ("tags",)
FLAGS = ("progress", "figures", "overwrite")  # top-level keys that are true or false
TASKS_WITH_OUT = ("export", "identify", "structure")


@dataclass(frozen=True)
class Job:
    task: str
    plant: PlantParams
    scenario: Scenario            # with the configured fault (its leaks or its non-leak fault)
    healthy: Scenario             # the same with no fault (the healthy evaluation trials)
    fault: dict
    level: str
    seed: int
    trials: int
    calibration_trials: int
    out: Path | None
    cache_dir: str | None
    progress: bool
    method: dict | None           # the method group's parameters (without its tags)
    decision: dict | None         # the decision group's parameters (without its tags)
    metrics: dict
    variability_name: str
    raw: dict                     # the resolved config (the job's identity, summary.json)
    data: tuple = ()                # recording files to evaluate on (empty: simulate)
    calibration_data: tuple = ()    # healthy recordings to calibrate on (empty: simulate)
    plant_label: str | None = None  # the plant's name when it came from plant_file=PATH
    calibration: Scenario | None = None  # calibration and training trials (see calibration_conditions)
    warnings: tuple = ()            # degenerate but valid setups, printed when the job starts
    split: str = "dev"              # the seed namespace (datasets.simulator.SPLITS); validate sets
                                    # it from the config, whose default is test

    def __post_init__(self):
        if self.calibration is None:  # frozen: the one place it is set after construction
            object.__setattr__(self, "calibration", self.healthy)


def _paths(key, v) -> tuple:
    """A path, a comma-separated string of paths or a non-empty list of paths; each must be an
    existing file (`check_input_file`)."""
    if v is None or v == "":
        return ()
    if isinstance(v, (list, tuple)) and not v:  # data=[] is not "no data": it simulates
        raise ConfigError(key, "[]", "names no file")
    items = v if isinstance(v, (list, tuple)) else str(v).split(",")
    out = []
    for p in items:
        p = check_input_file(key, str(p).strip())
        if p.suffix not in (".csv", ".parquet"):
            raise ConfigError(key, str(p), "must end in .csv or .parquet")
        out.append(p)
    return tuple(out)


def _int(key, v, minimum):
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(key, v, "must be an integer")
    if v < minimum:
        raise ConfigError(key, v, f"must be >= {minimum}")
    return v


def _check_finite(tree, prefix=""):
    """Every float anywhere in the config is finite (nan/inf are config errors)."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            _check_finite(v, f"{prefix}{k}.")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            _check_finite(v, f"{prefix}{i}.")
    elif isinstance(tree, float) and not math.isfinite(tree):
        raise ConfigError(prefix.rstrip("."), tree, "must be finite")


def _top_level(cfg: DictConfig) -> dict:
    """The resolved config without Hydra's node; unknown keys, non-finite numbers and a
    non-boolean include_plugins are errors. include_plugins is dropped: it shapes a named
    sweep's grid, not a job (a job's identity does not depend on it)."""
    raw = OmegaConf.to_container(cfg, resolve=True)
    raw.pop("hydra", None)
    for k in raw:
        if k not in TOP_KEYS:
            raise ConfigError(k, raw[k], "unknown top-level key")
    _check_finite(raw)
    if not isinstance(raw.pop("include_plugins", False), bool):
        raise ConfigError("include_plugins", OmegaConf.select(cfg, "include_plugins"), "must be true or false")
    for k in FLAGS:
        if k in raw and not isinstance(raw[k], bool):
            raise ConfigError(k, raw[k], "must be true or false")
    return raw


def plant_from_config(cfg_plant) -> PlantParams:
    data = dict(cfg_plant)
    if set(data) == {"path"}:
        return load_plant(data["path"])
    return PlantParams.from_mapping(data)


def _key_line(text: str, key: str) -> int | None:
    """The 1-based line of a YAML file's top-level `key:`, or None."""
    for i, line in enumerate(text.splitlines(), 1):
        if line.split("#", 1)[0].strip().startswith(f"{key}:") and not line[:1].isspace():
            return i
    return None


def load_plant_file(pf: str) -> PlantParams:
    """The plant of the YAML file `pf` (`plant_file=`); a ConfigError names the file, the line
    and the key of the first problem (YAML syntax, an unknown, missing or invalid parameter)."""
    import yaml

    path = check_input_file("plant_file", pf)
    if path.suffix not in (".yaml", ".yml"):
        raise ConfigError("plant_file", pf, "must end in .yaml or .yml")
    try:
        text = path.read_text()
        data = yaml.load(text, Loader=plant_yaml_loader())
    except UnicodeDecodeError:
        raise ConfigError("plant_file", pf, "not UTF-8 text (a binary file?)") from None
    except OSError as e:
        raise ConfigError("plant_file", pf, f"cannot read: {e.strerror or e}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        why = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ConfigError("plant_file", pf, f"{where}not valid YAML ({why})") from None
    if not isinstance(data, dict):
        raise ConfigError("plant_file", pf, "must hold a mapping of plant parameters")
    try:
        return load_plant(pf)
    except ConfigError as e:
        key = str(e.key).split(".", 1)[-1]
        line = _key_line(text, key)
        shown = e.value if isinstance(e.value, str) else repr(e.value)
        where = f"line {line}: " if line else ""
        raise ConfigError("plant_file", pf, f"{where}{key}={shown}: {e.why}") from None
    except (TypeError, ValueError) as e:
        raise ConfigError("plant_file", pf, str(e).splitlines()[0]) from None


def _plant(raw: dict) -> tuple[PlantParams, str | None]:
    """(plant, its label when it came from plant_file=PATH, a YAML outside conf/plant). The
    file's plant replaces the `plant` group in `raw`, so the job's config (summary.json, its
    hash) records the plant it ran."""
    if raw.get("plant_file"):
        pf = str(raw["plant_file"])
        plant = load_plant_file(pf)
        label = Path(pf).stem
        raw["plant"] = {**plant.to_dict(), "name": label}
        return plant, label
    return plant_from_config(raw["plant"]), None


def _scenarios(raw: dict, plant: PlantParams):
    """(scenario with the fault, healthy scenario, calibration scenario, fault dict, faults):
    faults are the scenario's leaks and non-leak faults, with their onsets as configured."""
    sc = dict(raw["scenario"])
    for k in sc:
        if k not in SCENARIO_KEYS:
            raise ConfigError(f"scenario.{k}", sc[k], "unknown scenario key")
    signal = dict(raw["signal"])
    kind = signal.pop("kind", "sine")
    try:
        noise = Noise(**raw["noise"])
    except TypeError as e:
        raise ConfigError("noise", raw["noise"], str(e)) from None
    try:
        var = Variability(**raw["variability"])
    except TypeError as e:
        raise ConfigError("variability", raw["variability"], str(e)) from None
    fault = dict(raw["fault"])
    leaks, nonleak = faults_from_config(fault, plant)
    conditions = conditions_from_config(raw)
    common = dict(plant=plant, signal_kind=kind, signal_params=tuple(signal.items()), noise=noise,
                  variability=var, supply_pressure_sensor=_supply_sensor(raw), **sc)
    healthy = Scenario(conditions=conditions, **common)
    # validates the keys (256 samples: a filtered input needs more than its filter's padding)
    make_input(kind, signal, np.arange(256) * healthy.dt_s, np.random.default_rng(0))
    scenario = Scenario(leaks=leaks, nonleak_faults=nonleak, conditions=conditions, **common)
    # calibration_conditions: nominal judges a detector on conditions it was not tuned on
    cal_cond = raw.get("calibration_conditions", "same")
    if cal_cond not in ("same", "nominal"):
        raise ConfigError("calibration_conditions", cal_cond, "must be same or nominal")
    calibration = healthy if cal_cond == "same" else dataclasses.replace(healthy, conditions=Conditions())
    return scenario, healthy, calibration, fault, leaks + nonleak


def _supply_sensor(raw: dict) -> bool:
    """sensors.supply_pressure (conf/sensors/): whether the trials carry a measured ps_pa."""
    sensors = dict(raw.get("sensors") or {})
    for k in sensors:
        if k != "supply_pressure":
            raise ConfigError(f"sensors.{k}", sensors[k], "unknown sensors key (supply_pressure)")
    value = sensors.get("supply_pressure", False)
    if not isinstance(value, bool):
        raise ConfigError("sensors.supply_pressure", value, "must be true or false")
    return value


# the path keys a task reads; given to another task they would be ignored without a word
TASK_KEYS = {"data": ("evaluate", "identify"), "calibration_data": ("evaluate",),
             "detector": ("monitor",), "follow": ("monitor",)}
# metrics keys (conf/metrics/default.yaml) and what each must be
METRIC_CHECKS = {
    "hold_s": ("must be >= 0", lambda v: v >= 0),
    "mdl_within_s": ("must be > 0", lambda v: v > 0),
    "mdl_rate": ("must be a fraction in (0, 1]", lambda v: 0 < v <= 1),
    "settle_s": ("must be >= 0", lambda v: v >= 0),
    "before_s": ("must be > 0", lambda v: v > 0),
}


def _check_task_keys(task: str, raw: dict) -> None:
    """ConfigError for a path key the task does not read (`TASK_KEYS`)."""
    for key, tasks in TASK_KEYS.items():
        value = raw.get(key)
        if value not in (None, "", []) and task not in tasks:
            raise ConfigError(key, value if isinstance(value, str) else str(value),
                              f"task={task} does not read it (it is for task="
                              f"{', task='.join(tasks)})")


def _check_metrics(metrics: dict) -> None:
    """ConfigError naming `metrics.KEY` for a value outside its range (`METRIC_CHECKS`)."""
    for key, (why, ok) in METRIC_CHECKS.items():
        if key in metrics:
            check_number(f"metrics.{key}", metrics[key], why, ok)


def _output(task: str, raw: dict) -> Path | None:
    """The task's `out` (and, for monitor, its detector and followed file) checked."""
    out = raw.get("out")
    if out is not None and not isinstance(out, str):
        raise ConfigError("out", out, "must be a path")
    if out and task not in TASKS_WITH_OUT:
        raise ConfigError("out", out, f"task={task} writes into its job directory (out= is for "
                                      f"task={', task='.join(TASKS_WITH_OUT)})")
    if task == "export":
        if not out:
            raise ConfigError("out", out, "export needs out=FILE.parquet (or .csv)")
        out = Path(out)
        if out.suffix not in (".parquet", ".csv"):
            raise ConfigError("out", str(out), "must end in .parquet or .csv")
        overwrite = bool(raw.get("overwrite", False))
        check_output("out", out, overwrite)
        png = out.with_suffix(".png")
        if png.exists() and not overwrite:
            raise ConfigError("out", str(out), f"{png} beside it exists (add overwrite=true to replace both)")
        return out
    if task == "identify":  # a healthy recording in, a plant YAML out
        if not raw.get("data"):
            raise ConfigError("data", raw.get("data"), "identify needs data=PATH (a healthy recording)")
        if not out or Path(out).suffix not in (".yaml", ".yml"):
            raise ConfigError("out", out, "identify needs out=PLANT.yaml")
        overwrite = bool(raw.get("overwrite", False))
        out = check_output("out", out, overwrite)
        side = out.with_suffix(".identify.json")
        if side.exists() and not overwrite:
            raise ConfigError("out", str(out), f"{side} beside it exists (add overwrite=true to "
                                               f"replace both)")
        check_output("out", side)
        return out
    if task == "monitor":  # a fitted detector on a stream
        det = raw.get("detector")
        if str(det) == "latest":  # the newest job directory's (benchmark.tasks.monitor)
            from benchmark.tasks.monitor import latest_detector

            det = latest_detector()
        if not det or not Path(str(det)).is_file() or Path(str(det)).suffix != ".npz":
            raise ConfigError("detector", det, "monitor needs detector=FITTED.npz (an existing file)")
        if raw.get("follow"):
            check_text_file("follow", raw["follow"])
        check_detector_file(det)
    return Path(out) if out else None


def _cache_dir(task: str, raw: dict) -> list[str]:
    """Checks `cache_dir` (or $LEAKBENCH_CACHE) for a task that caches (evaluate); the
    warnings of a read-only cache (used as it is: what it lacks is computed, not stored)."""
    if task != "evaluate":
        return []
    given = raw.get("cache_dir")
    if given is not None and not isinstance(given, str):
        raise ConfigError("cache_dir", given, "must be a path")
    key = "cache_dir" if given else "cache_dir ($LEAKBENCH_CACHE)"
    d = check_dir(key, given or default_dir(), must_write=False)
    if d.is_dir() and not is_writable(d):
        return [f"{key}={d}: not writable; trials and fits it lacks are computed and not kept"]
    return []


def _onset_bounds(lk) -> tuple:
    """(value as the user wrote it, lo, hi) of a fault's onset (s): a time, or a range drawn per
    trial, whose every draw must pass the checks a fixed onset does."""
    lo, hi = lk.onset_range_s
    return (list(lk.onset_s) if lk.drawn else lk.onset_s), lo, hi


def _check_onsets(decision: dict, metrics: dict, faults, duration_s: float) -> None:
    """Every fault (a leak or not) starts after the reference window and leaves an
    after-window of metrics.settle_s before the end of the trial; for an onset range [lo, hi],
    lo is checked against the reference window and hi against the end."""
    ref = decision.get("reference_s")
    settle = metrics.get("settle_s", 4.0)
    onsets = [("fault.onset_s", *_onset_bounds(f)) for f in faults]
    for key, value, lo, hi in onsets:
        if hi >= duration_s:
            raise ConfigError(key, value, f"must be before the end of the trial (scenario.duration_s={duration_s:g})")
        if ref is not None and lo < ref[1]:
            raise ConfigError(key, value, f"must be >= the end of decision.reference_s={ref}")
        if hi + settle >= duration_s:
            raise ConfigError(key, value, "leaves no after-window before scenario.duration_s")


def _split(raw: dict) -> str:
    """The seed namespace (`split`, conf/config.yaml): dev or test."""
    split = raw.get("split")
    if split not in SPLITS:
        raise ConfigError("split", split, f"must be one of {', '.join(SPLITS)}")
    return split


def recording_mode(task: str, key: str) -> str:
    """How the recordings of config key ``key`` treat bad samples
    (`datasets.recordings.load_recordings`' ``bad_samples``): 'keep' for those task=evaluate
    monitors (``data``), for the detector to skip (`methods.bad_samples`); 'refuse' for
    calibration and identification recordings, which must be clean."""
    return "keep" if (task == "evaluate" and key == "data") else "refuse"


def _recordings(task: str, raw: dict, decision, plant, sample_rate_hz) -> tuple[tuple, tuple]:
    """(data, calibration_data) paths; recordings are loaded here so that a bad file exits 2
    before Hydra writes anything."""
    data = _paths("data", raw.get("data"))
    calibration_data = _paths("calibration_data", raw.get("calibration_data"))
    if calibration_data and not data and task == "evaluate":
        raise ConfigError("calibration_data", ",".join(map(str, calibration_data)),
                          "needs data=PATH (the recordings to evaluate)")
    if data and task in ("evaluate", "identify"):
        min_s = decision_windows(decision)[3]
        for key, paths in (("data", data), ("calibration_data", calibration_data)):
            if paths:
                batch = load_recordings(list(paths), plant, sample_rate_hz, min_s, key=key,
                                        bad_samples=recording_mode(task, key))
                if key == "calibration_data":
                    require_healthy(batch, key)
    return data, calibration_data


def _params(group: dict | None) -> dict | None:
    return None if group is None else {k: v for k, v in group.items() if k not in REGISTRY_KEYS}


def validate(cfg: DictConfig, choices: dict | None = None) -> Job:
    """The `Job` of a composed config (without or with its `hydra` node; `choices` are Hydra's
    runtime choices, for the group names). Raises `ConfigError` naming the key and value."""
    raw = _top_level(cfg)
    task = (raw.get("task") or {}).get("name")
    if task not in TASKS:
        raise ConfigError("task", task, f"must be one of {', '.join(TASKS)}")
    plant, plant_label = _plant(raw)
    scenario, healthy, calibration, fault, faults = _scenarios(raw, plant)
    trials = _int("trials", raw.get("trials"), 1)
    cal = _int("calibration_trials", raw.get("calibration_trials"), 1)
    seed = _int("seed", raw.get("seed"), 0)
    split = _split(raw)
    _check_task_keys(task, raw)
    _check_metrics(raw.get("metrics") or {})
    out = _output(task, raw)
    warnings = _cache_dir(task, raw)
    decision = _params(raw.get("decision"))
    if task == "evaluate":
        check_windows(decision, raw["metrics"], scenario.duration_s)
        _check_onsets(decision or {}, raw["metrics"], faults, scenario.duration_s)
    else:
        for lk in faults:
            value, _, hi = _onset_bounds(lk)
            if hi >= scenario.duration_s:
                raise ConfigError("fault.onset_s", value, "must be before the end of the trial "
                                  f"(scenario.duration_s={scenario.duration_s:g})")
    data, calibration_data = _recordings(task, raw, decision, plant, healthy.sample_rate_hz)
    job = Job(task=task, plant=plant, scenario=scenario, healthy=healthy, fault=fault,
              level=level_name(fault), seed=seed, trials=trials, calibration_trials=cal,
              out=out, cache_dir=raw.get("cache_dir"), progress=raw.get("progress", True),
              method=_params(raw.get("method")), decision=decision, metrics=raw["metrics"],
              variability_name=(choices or {}).get("variability", "custom"), raw=raw, data=data,
              calibration_data=calibration_data, plant_label=plant_label, calibration=calibration,
              split=split)
    if task == "evaluate" and job.method is not None:
        check_detector(job, cfg, (choices or {}).get("method"), (choices or {}).get("decision"))
    check_memory(job)
    warnings += [w for w in (calibration_warning(job),) if w]
    return dataclasses.replace(job, warnings=tuple(warnings)) if warnings else job
