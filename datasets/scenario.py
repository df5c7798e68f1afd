"""A `Scenario`: everything that defines a population of trials except the trial seeds.

It is frozen and hashable; its canonical JSON (sorted keys, repr-exact floats) together with
`SIMULATOR_VERSION`, the seed, the role and the trial indices keys the cache.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field

from .conditions import Conditions
from .errors import ConfigError
from .faults import Leak, NonLeakFault
from .plant import PlantParams

SIMULATOR_VERSION = "2"  # 2: a leak switches on at its onset exactly (no early RK4 stage)


def _finite(key, v, positive=False, nonneg=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(key, v, "must be a finite number")
    if positive and v <= 0:
        raise ConfigError(key, v, "must be > 0")
    if nonneg and v < 0:
        raise ConfigError(key, v, "must be >= 0")
    return float(v)


MAX_PRESSURE_SIGMA_PA = 1.379e6  # a tenth of the paper's 13.79 MPa supply
MAX_ENCODER_STEP_M = 6.06e-3     # a hundredth of the paper's 0.606 m stroke

@dataclass(frozen=True)
class Noise:
    """Sensor models: pressure noise std (Pa) and encoder quantisation step (m); 0 turns off."""

    pressure_sigma_pa: float = 2.0e4
    encoder_step_m: float = 3.0e-5

    def __post_init__(self):
        object.__setattr__(self, "pressure_sigma_pa", _finite("noise.pressure_sigma_pa", self.pressure_sigma_pa, nonneg=True))
        object.__setattr__(self, "encoder_step_m", _finite("noise.encoder_step_m", self.encoder_step_m, nonneg=True))
        # a noise std past these buries the signal it is added to: every filter diverges
        if self.pressure_sigma_pa > MAX_PRESSURE_SIGMA_PA:
            raise ConfigError("noise.pressure_sigma_pa", self.pressure_sigma_pa,
                              f"must be <= {MAX_PRESSURE_SIGMA_PA:g} Pa (a tenth of the paper's "
                              f"supply pressure)")
        if self.encoder_step_m > MAX_ENCODER_STEP_M:
            raise ConfigError("noise.encoder_step_m", self.encoder_step_m,
                              f"must be <= {MAX_ENCODER_STEP_M:g} m (a hundredth of the stroke)")


@dataclass(frozen=True)
class Variability:
    """Uniform trial-to-trial spreads of the plant: start position +-x0_m (m); bulk modulus,
    friction (one factor on f_sl, f_st and d together) and supply pressure +- a fraction."""

    x0_m: float = 0.01
    beta_rel: float = 0.01
    friction_rel: float = 0.02
    ps_rel: float = 0.002

    def __post_init__(self):
        for k in ("x0_m", "beta_rel", "friction_rel", "ps_rel"):
            v = _finite(f"variability.{k}", getattr(self, k), nonneg=True)
            if k != "x0_m" and v >= 1:
                raise ConfigError(f"variability.{k}", v, "must be < 1")
            object.__setattr__(self, k, v)


@dataclass(frozen=True)
class Scenario:
    """The plant, timing, start, input, sensors, variability and leaks of a population of trials.

    duration_s, sample_rate_hz: the trial length (s) and sampling (Hz); substep_s: the
    integrator's largest sub-step (s); x0_m: nominal start position (m); signal: the input's
    kind and parameters (a tuple of (name, value) pairs, so the scenario is hashable);
    conditions: the operating-condition axes (datasets.conditions; default: all off);
    leaks: `Leak` records; nonleak_faults: at most one `NonLeakFault` (a sensor bias or a supply
    drop), never beside a leak: a trial's label names one kind; supply_pressure_sensor: whether
    the trials also measure the supply pressure (`TrialBatch.ps_pa`).
    """

    plant: PlantParams
    duration_s: float = 40.0
    sample_rate_hz: float = 1000.0
    substep_s: float = 2.5e-4  # the defaults are conf/scenario/paper.yaml's (a test holds them equal)
    x0_m: float = 0.21
    signal_kind: str = "sine"
    signal_params: tuple = (("amplitude_v", 3.0), ("frequency_hz", 0.5), ("phase_rad", 0.0))
    noise: Noise = field(default_factory=Noise)
    variability: Variability = field(default_factory=Variability)
    leaks: tuple = ()
    conditions: Conditions = field(default_factory=Conditions)
    nonleak_faults: tuple = ()
    supply_pressure_sensor: bool = False

    def __post_init__(self):
        object.__setattr__(self, "duration_s", _finite("scenario.duration_s", self.duration_s, positive=True))
        object.__setattr__(self, "sample_rate_hz", _finite("scenario.sample_rate_hz", self.sample_rate_hz, positive=True))
        object.__setattr__(self, "substep_s", _finite("scenario.substep_s", self.substep_s, positive=True))
        object.__setattr__(self, "x0_m", _finite("scenario.x0_m", self.x0_m))
        if self.substep_s > 1.0 / self.sample_rate_hz:
            raise ConfigError("scenario.substep_s", self.substep_s,
                              f"must be <= the sample period 1/scenario.sample_rate_hz = "
                              f"{1.0 / self.sample_rate_hz:g} s")
        if not (self.plant.x_min_m < self.x0_m < self.plant.x_max_m):
            raise ConfigError("scenario.x0_m", self.x0_m, f"must lie inside ({self.plant.x_min_m}, {self.plant.x_max_m})")
        if self.n_samples < 2:
            raise ConfigError("scenario.duration_s", self.duration_s, "gives fewer than 2 samples")
        leaks = tuple(self.leaks)
        nonleak = tuple(self.nonleak_faults)
        for lk in leaks:
            if not isinstance(lk, Leak):
                raise TypeError("Scenario.leaks holds Leak records")
        for f in nonleak:
            if not isinstance(f, NonLeakFault):
                raise TypeError("Scenario.nonleak_faults holds NonLeakFault records")
        if len(nonleak) > 1 or (nonleak and leaks):
            raise ConfigError("fault", nonleak[0].kind, "a trial holds leaks or one non-leak fault")
        for f in leaks + nonleak:
            if f.onset_range_s[1] >= self.duration_s:  # a range's every draw must fall inside
                raise ConfigError("fault.onset_s", list(f.onset_s) if f.drawn else f.onset_s,
                                  f"must be < scenario.duration_s={self.duration_s:g}")
        object.__setattr__(self, "leaks", leaks)
        object.__setattr__(self, "nonleak_faults", nonleak)
        if not isinstance(self.conditions, Conditions):
            raise TypeError("Scenario.conditions is a datasets.conditions.Conditions")
        object.__setattr__(self, "signal_params", tuple(sorted((str(k), float(v)) for k, v in dict(self.signal_params).items())))

    @property
    def n_samples(self) -> int:
        return int(round(self.duration_s * self.sample_rate_hz))

    @property
    def dt_s(self) -> float:
        return 1.0 / self.sample_rate_hz

    def to_dict(self) -> dict:
        d = asdict(self)
        d["signal_params"] = dict(self.signal_params)
        if self.conditions.is_default:
            # the default conditions leave trials bit-identical: keep the cache key unchanged
            del d["conditions"]
        if not self.nonleak_faults:  # likewise: a scenario without one keeps its key
            del d["nonleak_faults"]
        if not self.supply_pressure_sensor:  # and one with the paper's three sensors
            del d["supply_pressure_sensor"]
        return d

    def canonical_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), default=repr)

    def key(self, *extra) -> str:
        """sha256 of the canonical JSON, the simulator version and `extra` (seeds, role, indices)."""
        h = hashlib.sha256()
        h.update(SIMULATOR_VERSION.encode())
        h.update(self.canonical_json().encode())
        h.update(json.dumps(extra, default=repr).encode())
        return h.hexdigest()
