"""Validate a composed Hydra config once, at the boundary, into typed objects.

Everything below `benchmark/` works on a `Job`; no other module reads the raw config. Every
error is a `ConfigError` naming the key and value.
"""
from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from datasets.conditions import Conditions
from datasets.errors import ConfigError
from datasets.faults_config import leaks_from_config, level_name
from datasets.plant import PlantParams, load_plant
from datasets.scenario import Noise, Scenario, Variability

TOP_KEYS = {"plant", "scenario", "fault", "signal", "noise", "variability", "method", "decision",
            "metrics", "task", "sweep", "seed", "trials", "calibration_trials", "out",
            "cache_dir", "progress", "figures",
            # issue 11: recordings, a plant file, identification and on-line monitoring
            "data", "calibration_data", "plant_file", "detector", "follow",
            # issue 10: operating conditions (datasets.conditions)
            "load", "control", "drift", "confounder", "calibration_conditions"}
TASKS = ("evaluate", "export", "identify", "monitor", "structure")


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
    method: dict | None
    decision: dict | None
    metrics: dict
    variability_name: str
    raw: dict
    data: tuple = ()                # issue 11: recording files to evaluate on (empty: simulate)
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


def _conditions(raw: dict, fault: dict):
    """The load/control/drift/confounder groups as `Conditions` (absent groups: off); a
    confounder's onset_s null takes fault.onset_s, else 18 s; a confounder needs fault=none."""
    from datasets.conditions import conditions_from_config
    from datasets.simulator import CONFOUNDER_DEFAULT_ONSET_S

    cond = conditions_from_config(raw)
    cf = cond.confounder
    if cf.kind != "none":
        if fault.get("kind", "none") != "none":
            raise ConfigError("confounder", cf.kind, "is used with fault=none (a trial has one fault)")
        if cf.onset_s is None:
            onset = fault.get("onset_s", CONFOUNDER_DEFAULT_ONSET_S)
            cond = dataclasses.replace(cond, confounder=dataclasses.replace(cf, onset_s=onset))
    return cond


def plant_from_config(cfg_plant) -> PlantParams:
    data = dict(cfg_plant)
    if set(data) == {"path"}:
        return load_plant(data["path"])
    return PlantParams.from_mapping(data)


def build_job(cfg: DictConfig, choices: dict | None = None) -> Job:
    raw = OmegaConf.to_container(cfg, resolve=True)
    raw.pop("hydra", None)
    for k in raw:
        if k not in TOP_KEYS:
            raise ConfigError(k, raw[k], "unknown top-level key")
    _check_finite(raw)
    task = (raw.get("task") or {}).get("name")
    if task not in TASKS:
        raise ConfigError("task", task, f"must be one of {', '.join(TASKS)}")
    plant_label = None
    if raw.get("plant_file"):  # plant=PATH: a plant YAML outside conf/plant (issue 11)
        pf = str(raw["plant_file"])
        if not Path(pf).is_file():
            raise ConfigError("plant_file", pf, "no such file")
        plant = load_plant(pf)
        plant_label = Path(pf).stem
    else:
        plant = plant_from_config(raw["plant"])
    sc = dict(raw["scenario"])
    for k in sc:
        if k not in ("duration_s", "sample_rate_hz", "substep_s", "x0_m"):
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
    healthy = Scenario(plant=plant, signal_kind=kind, signal_params=tuple(signal.items()),
                       noise=noise, variability=var, conditions=conditions.without_confounder(), **sc)
    from datasets.signals import make_input
    import numpy as np
    make_input(kind, signal, np.arange(4) * healthy.dt_s, np.random.default_rng(0))  # validates keys
    scenario = Scenario(plant=plant, signal_kind=kind, signal_params=tuple(signal.items()),
                        noise=noise, variability=var, leaks=leaks, conditions=conditions, **sc)
    # issue 10: robustness judges a detector on conditions it was not tuned on
    cal_cond = raw.get("calibration_conditions", "same")
    if cal_cond not in ("same", "nominal"):
        raise ConfigError("calibration_conditions", cal_cond, "must be same or nominal")
    calibration = healthy if cal_cond == "same" else dataclasses.replace(healthy, conditions=Conditions())
    trials = _int("trials", raw.get("trials"), 1)
    cal = _int("calibration_trials", raw.get("calibration_trials"), 1)
    seed = _int("seed", raw.get("seed"), 0)
    out = raw.get("out")
    if task == "export":
        if not out:
            raise ConfigError("out", out, "export needs out=FILE.parquet (or .csv)")
        out = Path(out)
        if out.suffix not in (".parquet", ".csv"):
            raise ConfigError("out", str(out), "must end in .parquet or .csv")
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir():
            raise ConfigError("out", str(out), f"directory {parent} does not exist")
        import tempfile
        try:  # root passes os.access everywhere: try the real thing
            with tempfile.TemporaryFile(dir=parent):
                pass
        except OSError:
            raise ConfigError("out", str(out), f"directory {parent} is not writable") from None
    elif task == "identify":  # issue 11: a healthy recording in, a plant YAML out
        if not raw.get("data"):
            raise ConfigError("data", raw.get("data"), "identify needs data=PATH (a healthy recording)")
        if not out or Path(out).suffix not in (".yaml", ".yml"):
            raise ConfigError("out", out, "identify needs out=PLANT.yaml")
        out = Path(out)
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir():
            raise ConfigError("out", str(out), f"directory {parent} does not exist")
    elif task == "monitor":  # issue 11: a fitted detector on a stream
        det_path = raw.get("detector")
        if not det_path or not Path(str(det_path)).is_file() or Path(str(det_path)).suffix != ".npz":
            raise ConfigError("detector", det_path, "monitor needs detector=FITTED.npz (an existing file)")
        if not Path(str(det_path)).with_suffix(".json").is_file():
            raise ConfigError("detector", str(det_path), "needs the detector.json beside it (task=evaluate writes both)")
        if raw.get("follow") and not Path(str(raw["follow"])).is_file():
            raise ConfigError("follow", raw["follow"], "no such file")
        out = Path(out) if out else None
    else:
        out = Path(out) if out else None
    decision = raw.get("decision")
    if decision is not None and task == "evaluate":
        ref = decision.get("reference_s")
        if ref is not None:
            for lk in leaks:
                if lk.onset_s < ref[1]:
                    raise ConfigError("fault.onset_s", lk.onset_s,
                                      f"must be >= the end of decision.reference_s={ref}")
        for lk in leaks:
            if lk.onset_s + raw["metrics"].get("settle_s", 4.0) >= scenario.duration_s:
                raise ConfigError("fault.onset_s", lk.onset_s,
                                  "leaves no after-window before scenario.duration_s")
        cf = conditions.confounder
        if cf.kind != "none":
            if ref is not None and cf.onset_s < ref[1]:
                raise ConfigError("confounder.onset_s", cf.onset_s,
                                  f"must be >= the end of decision.reference_s={ref}")
            if cf.onset_s + raw["metrics"].get("settle_s", 4.0) >= scenario.duration_s:
                raise ConfigError("confounder.onset_s", cf.onset_s,
                                  "leaves no after-window before scenario.duration_s")
    data = _paths("data", raw.get("data"))
    calibration_data = _paths("calibration_data", raw.get("calibration_data"))
    if calibration_data and not data and task == "evaluate":
        raise ConfigError("calibration_data", ",".join(map(str, calibration_data)),
                          "needs data=PATH (the recordings to evaluate)")
    if data and task in ("evaluate", "identify"):  # bad recordings exit 2 before Hydra writes anything
        from datasets.recordings import load_recordings

        from benchmark.protocol import decision_windows

        min_s = decision_windows(decision)[3]
        for key, paths in (("data", data), ("calibration_data", calibration_data)):
            if paths:
                load_recordings(list(paths), plant, healthy.sample_rate_hz, min_s, key=key)
    var_name = (choices or {}).get("variability", "custom")
    return Job(task=task, plant=plant, scenario=scenario, healthy=healthy, fault=fault,
               level=level_name(fault), seed=seed, trials=trials, calibration_trials=cal,
               out=out, cache_dir=raw.get("cache_dir"), progress=bool(raw.get("progress", True)),
               method=raw.get("method"), decision=decision, metrics=raw["metrics"],
               variability_name=var_name, raw=raw, data=data,
               calibration_data=calibration_data, plant_label=plant_label, calibration=calibration)
