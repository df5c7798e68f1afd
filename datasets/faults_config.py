"""Turn a fault config mapping (conf/fault/<kind>.yaml) into `Leak` records."""
from __future__ import annotations

import math

from .errors import ConfigError
from .faults import KINDS, Leak
from .plant import PlantParams

FAULT_KEYS = {"kind", "coefficient", "level", "levels", "onset_s", "profile", "ramp_s", "law",
              "orifice_dp_pa"}


def leaks_from_config(fault: dict, plant: PlantParams) -> tuple:
    """The leaks of a fault config: () for kind 'none', else one `Leak`.

    coefficient null takes `levels[level]` (Table 2); orifice_dp_pa null takes ps/2 for an
    external leak and ps/4 for the internal one (the typical drop across each leak path).
    """
    fault = dict(fault)
    for k in fault:
        if k not in FAULT_KEYS:
            raise ConfigError(f"fault.{k}", fault[k], "unknown fault key")
    kind = fault.get("kind", "none")
    if kind not in KINDS:
        raise ConfigError("fault", kind, f"unknown fault kind (one of {', '.join(KINDS)})")
    if kind == "none":
        return ()
    coefficient = fault.get("coefficient")
    level = fault.get("level", "low")
    if coefficient is None:
        levels = fault.get("levels") or {}
        if level not in levels:
            raise ConfigError("fault.level", level, f"must be one of {', '.join(levels)}")
        coefficient = levels[level]
        if isinstance(coefficient, bool) or not isinstance(coefficient, (int, float)) \
                or not math.isfinite(coefficient) or coefficient < 0:
            raise ConfigError(f"fault.levels.{level}", coefficient, "must be a finite number >= 0")
    dp = fault.get("orifice_dp_pa")
    if dp is None:
        dp = plant.ps_pa / (4.0 if kind == "internal" else 2.0)
    return (Leak(kind=kind, coefficient_m3pspa=coefficient, onset_s=fault.get("onset_s", 18.0),
                 profile=fault.get("profile", "step"), ramp_s=fault.get("ramp_s", 10.0),
                 law=fault.get("law", "laminar"), orifice_dp_pa=dp),)


def level_name(fault: dict) -> str:
    """The `level` column: low|high from Table 2, custom for a given coefficient, none if healthy."""
    if fault.get("kind", "none") == "none":
        return "none"
    return "custom" if fault.get("coefficient") is not None else str(fault.get("level", "low"))
