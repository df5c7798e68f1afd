"""Plant parameters of the servovalve-driven double-rod cylinder (Table 1 of An & Sepehri, SI).

A `PlantParams` is loaded from `conf/plant/<name>.yaml` (or any YAML path with the same keys) and
validated field by field; it is frozen so it can key caches and be shared between trials.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path

from .errors import ConfigError

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


@dataclass(frozen=True)
class PlantParams:
    """Table 1 in SI units.

    area_m2          piston annulus area A (m^2), equal on both sides (double rod)
    mass_kg          moving mass m (kg)
    x_min_m, x_max_m end stops of the ram position x (m)
    viscous_nspm     viscous friction d (N s/m)
    f_slip_n         Coulomb (slip) friction f_sl (N)
    f_stick_n        static (stick) friction f_st (N)
    stribeck_mps     Stribeck velocity a (m/s)
    valve_gain_mpv   spool position per volt k_sp (m/V)
    wn_radps         servovalve natural frequency omega_n (rad/s)
    damping          servovalve damping ratio d_m (-)
    v1_0_m3, v2_0_m3 chamber volumes at x = x_min and x = x_max respectively (m^3)
    ps_pa, pe_pa     supply and return (tank) pressure (Pa)
    beta_pa          effective bulk modulus of the oil (Pa)
    rho_kgpm3        oil density (kg/m^3)
    cd               valve discharge coefficient (-)
    w_m              valve orifice area gradient w (m^2/m)
    """

    name: str
    area_m2: float
    mass_kg: float
    x_min_m: float
    x_max_m: float
    viscous_nspm: float
    f_slip_n: float
    f_stick_n: float
    stribeck_mps: float
    valve_gain_mpv: float
    wn_radps: float
    damping: float
    v1_0_m3: float
    v2_0_m3: float
    ps_pa: float
    pe_pa: float
    beta_pa: float
    rho_kgpm3: float
    cd: float
    w_m: float

    # Fields that may be zero (the rest must be strictly positive).
    _NON_NEGATIVE = ("x_min_m", "pe_pa", "viscous_nspm")

    def __post_init__(self):
        for f in fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            key = f"plant.{f.name}"
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(key, value, "must be a number")
            if not math.isfinite(value):
                raise ConfigError(key, value, "must be finite")
            if f.name in self._NON_NEGATIVE:
                if value < 0:
                    raise ConfigError(key, value, "must be >= 0")
            elif value <= 0:
                raise ConfigError(key, value, "must be > 0")
            object.__setattr__(self, f.name, float(value))
        if self.x_max_m <= self.x_min_m:
            raise ConfigError("plant.x_max_m", self.x_max_m, f"must be > x_min_m={self.x_min_m}")
        if self.f_stick_n < self.f_slip_n:
            raise ConfigError("plant.f_stick_n", self.f_stick_n, f"must be >= f_slip_n={self.f_slip_n}")
        if self.ps_pa <= self.pe_pa:
            raise ConfigError("plant.ps_pa", self.ps_pa, f"must be > pe_pa={self.pe_pa}")

    @classmethod
    def from_mapping(cls, mapping, key="plant") -> "PlantParams":
        """Build from a dict of the field names (unknown or missing keys are config errors)."""
        names = [f.name for f in fields(cls)]
        data = dict(mapping)
        for k in data:
            if k not in names:
                raise ConfigError(f"{key}.{k}", data[k], "unknown plant parameter")
        for k in names:
            if k not in data:
                raise ConfigError(f"{key}.{k}", None, "missing plant parameter")
        return cls(**{k: data[k] for k in names})

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def replace(self, **changes) -> "PlantParams":
        return dataclasses.replace(self, **changes)

    # Derived quantities used by every model of the plant.
    @property
    def valve_coeff(self) -> float:
        """Cd*w*sqrt(2/rho): flow (m^3/s) per metre of spool per sqrt(Pa)."""
        return self.cd * self.w_m * math.sqrt(2.0 / self.rho_kgpm3)


def plant_yaml_loader():
    """A safe YAML loader for plant files that reads ``1e30`` as a number (YAML 1.1 wants a dot,
    ``1.0e30``; OmegaConf, which reads the config groups, takes both) and refuses a key given
    twice (a YAML error at its line) instead of keeping the last."""
    import re

    import yaml

    class PlantLoader(yaml.SafeLoader):
        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=deep)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        problem=f"{key} given twice", problem_mark=key_node.start_mark)
                seen.add(key)
            return super().construct_mapping(node, deep=deep)

    PlantLoader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
        list("-+0123456789."))
    return PlantLoader


def load_plant(name_or_path: str) -> PlantParams:
    """Load `conf/plant/<name>.yaml`, or a YAML file at a path, into a validated `PlantParams`."""
    import yaml

    path = Path(name_or_path)
    if not (path.suffix in (".yaml", ".yml") and path.exists()):
        path = CONF_DIR / "plant" / f"{name_or_path}.yaml"
    if not path.exists():
        raise ConfigError("plant", name_or_path, "no such plant (conf/plant/*.yaml or a YAML path)")
    with open(path) as fh:
        data = yaml.load(fh, Loader=plant_yaml_loader())
    if not isinstance(data, dict):
        raise ConfigError("plant", str(name_or_path), "plant file must hold a mapping")
    data.setdefault("name", path.stem)
    return PlantParams.from_mapping(data)
