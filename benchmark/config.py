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
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from benchmark.detector_config import check_detector
from benchmark.protocol import decision_windows
from datasets.conditions import Conditions, conditions_from_config
from datasets.errors import ConfigError
from datasets.faults_config import leaks_from_config, level_name
from datasets.plant import PlantParams, load_plant
from datasets.recordings import load_recordings
from datasets.scenario import Noise, Scenario, Variability
from datasets.signals import make_input
from datasets.simulator import CONFOUNDER_DEFAULT_ONSET_S

__all__ = ["Job", "TASKS", "TOP_KEYS", "plant_from_config", "recording_mode", "validate"]

TOP_KEYS = {"plant", "scenario", "fault", "signal", "noise", "variability", "method", "decision",
            "metrics", "task", "sweep", "seed", "trials", "calibration_trials", "out",
            "cache_dir", "progress", "figures", "include_plugins",
            # recordings from the user's rig, a plant file, identification, on-line monitoring
            "data", "calibration_data", "plant_file", "detector", "follow",
            # operating conditions (datasets.conditions)
            "load", "control", "drift", "confounder", "calibration_conditions"}
TASKS = ("evaluate", "export", "identify", "monitor", "structure")
SCENARIO_KEYS = ("duration_s", "sample_rate_hz", "substep_s", "x0_m")
# registry data (benchmark.registry), not parameters: the method and rule are built without them
REGISTRY_KEYS = ("tags",)


@dataclass(frozen=True)
class Job:
    task: str
    plant: PlantParams
    scenario: Scenario            # with the configured fault's leaks
    healthy: Scenario             # the same with no leak (the healthy evaluation trials)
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

    def __post_init__(self):
        if self.calibration is None:  # frozen: the one place it is set after construction
            object.__setattr__(self, "calibration", self.healthy)


def _paths(key, v) -> tuple:
    """A path, a comma-separated string of paths or a list of paths; each must exist."""
    if v is None or v == "":
        return ()
    items = v if isinstance(v, (list, tuple)) else str(v).split(",")
    out = []
    for p in items:
        p = Path(str(p).strip())
        if not p.is_file():
            raise ConfigError(key, str(p), "no such file")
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
    return raw


def plant_from_config(cfg_plant) -> PlantParams:
    data = dict(cfg_plant)
    if set(data) == {"path"}:
        return load_plant(data["path"])
    return PlantParams.from_mapping(data)


def _plant(raw: dict) -> tuple[PlantParams, str | None]:
    """(plant, its label when it came from plant_file=PATH, a YAML outside conf/plant)."""
    if raw.get("plant_file"):
        pf = str(raw["plant_file"])
        if not Path(pf).is_file():
            raise ConfigError("plant_file", pf, "no such file")
        return load_plant(pf), Path(pf).stem
    return plant_from_config(raw["plant"]), None


def _conditions(raw: dict, fault: dict) -> Conditions:
    """The load/control/drift/confounder groups as `Conditions` (absent groups: off); a
    confounder's onset_s null takes fault.onset_s, else 18 s; a confounder needs fault=none."""
    cond = conditions_from_config(raw)
    cf = cond.confounder
    if cf.kind != "none":
        if fault.get("kind", "none") != "none":
            raise ConfigError("confounder", cf.kind, "is used with fault=none (a trial has one fault)")
        if cf.onset_s is None:
            onset = fault.get("onset_s", CONFOUNDER_DEFAULT_ONSET_S)
            cond = dataclasses.replace(cond, confounder=dataclasses.replace(cf, onset_s=onset))
    return cond


def _scenarios(raw: dict, plant: PlantParams):
    """(scenario with the fault, healthy scenario, calibration scenario, fault dict, leaks)."""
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
    leaks = leaks_from_config(fault, plant)
    conditions = _conditions(raw, fault)
    common = dict(plant=plant, signal_kind=kind, signal_params=tuple(signal.items()), noise=noise,
                  variability=var, **sc)
    healthy = Scenario(conditions=conditions.without_confounder(), **common)
    make_input(kind, signal, np.arange(4) * healthy.dt_s, np.random.default_rng(0))  # validates keys
    scenario = Scenario(leaks=leaks, conditions=conditions, **common)
    # calibration_conditions: nominal judges a detector on conditions it was not tuned on
    cal_cond = raw.get("calibration_conditions", "same")
    if cal_cond not in ("same", "nominal"):
        raise ConfigError("calibration_conditions", cal_cond, "must be same or nominal")
    calibration = healthy if cal_cond == "same" else dataclasses.replace(healthy, conditions=Conditions())
    return scenario, healthy, calibration, fault, leaks


def _writable_dir(out: Path) -> None:
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError("out", str(out), f"directory {parent} does not exist")
    try:  # root passes os.access everywhere: try the real thing
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError:
        raise ConfigError("out", str(out), f"directory {parent} is not writable") from None


def _output(task: str, raw: dict) -> Path | None:
    """The task's `out` (and, for monitor, its detector and followed file) checked."""
    out = raw.get("out")
    if task == "export":
        if not out:
            raise ConfigError("out", out, "export needs out=FILE.parquet (or .csv)")
        out = Path(out)
        if out.suffix not in (".parquet", ".csv"):
            raise ConfigError("out", str(out), "must end in .parquet or .csv")
        _writable_dir(out)
        return out
    if task == "identify":  # a healthy recording in, a plant YAML out
        if not raw.get("data"):
            raise ConfigError("data", raw.get("data"), "identify needs data=PATH (a healthy recording)")
        if not out or Path(out).suffix not in (".yaml", ".yml"):
            raise ConfigError("out", out, "identify needs out=PLANT.yaml")
        out = Path(out)
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir():
            raise ConfigError("out", str(out), f"directory {parent} does not exist")
        return out
    if task == "monitor":  # a fitted detector on a stream
        det = raw.get("detector")
        if str(det) == "latest":  # the newest job directory's (benchmark.tasks.monitor)
            from benchmark.tasks.monitor import latest_detector

            det = latest_detector()
        if not det or not Path(str(det)).is_file() or Path(str(det)).suffix != ".npz":
            raise ConfigError("detector", det, "monitor needs detector=FITTED.npz (an existing file)")
        if not Path(str(det)).with_suffix(".json").is_file():
            raise ConfigError("detector", str(det), "needs the detector.json beside it (task=evaluate writes both)")
        if raw.get("follow") and not Path(str(raw["follow"])).is_file():
            raise ConfigError("follow", raw["follow"], "no such file")
    return Path(out) if out else None


def _check_onsets(decision: dict, metrics: dict, leaks, conditions, duration_s: float) -> None:
    """Every fault (and confounder) starts after the reference window and leaves an
    after-window of metrics.settle_s before the end of the trial."""
    ref = decision.get("reference_s")
    settle = metrics.get("settle_s", 4.0)
    onsets = [("fault.onset_s", lk.onset_s) for lk in leaks]
    if conditions.confounder.kind != "none":
        onsets.append(("confounder.onset_s", conditions.confounder.onset_s))
    for key, onset in onsets:
        if ref is not None and onset < ref[1]:
            raise ConfigError(key, onset, f"must be >= the end of decision.reference_s={ref}")
        if onset + settle >= duration_s:
            raise ConfigError(key, onset, "leaves no after-window before scenario.duration_s")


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
                load_recordings(list(paths), plant, sample_rate_hz, min_s, key=key,
                                bad_samples=recording_mode(task, key))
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
    scenario, healthy, calibration, fault, leaks = _scenarios(raw, plant)
    trials = _int("trials", raw.get("trials"), 1)
    cal = _int("calibration_trials", raw.get("calibration_trials"), 1)
    seed = _int("seed", raw.get("seed"), 0)
    out = _output(task, raw)
    decision = _params(raw.get("decision"))
    if decision is not None and task == "evaluate":
        _check_onsets(decision, raw["metrics"], leaks, scenario.conditions, scenario.duration_s)
    data, calibration_data = _recordings(task, raw, decision, plant, healthy.sample_rate_hz)
    job = Job(task=task, plant=plant, scenario=scenario, healthy=healthy, fault=fault,
              level=level_name(fault), seed=seed, trials=trials, calibration_trials=cal,
              out=out, cache_dir=raw.get("cache_dir"), progress=bool(raw.get("progress", True)),
              method=_params(raw.get("method")), decision=decision, metrics=raw["metrics"],
              variability_name=(choices or {}).get("variability", "custom"), raw=raw, data=data,
              calibration_data=calibration_data, plant_label=plant_label, calibration=calibration)
    if task == "evaluate" and job.method is not None:
        check_detector(job, cfg, (choices or {}).get("method"), (choices or {}).get("decision"))
    return job
