"""Turn a fault config mapping (conf/fault/<kind>.yaml) into `Leak` and `NonLeakFault` records."""
from __future__ import annotations

import math

from .errors import ConfigError
from .faults import ALL_KINDS, NONLEAK_KINDS, SIZE_KEYS, Leak, NonLeakFault
from .plant import PlantParams

LEAK_KEYS = {"kind", "coefficient", "level", "levels", "onset_s", "profile", "ramp_s", "law",
             "orifice_dp_pa", "with_internal"}
NONLEAK_KEYS = {"kind", "onset_s", "profile", "ramp_s"}  # plus the kind's size key (SIZE_KEYS)
FAULT_KEYS = LEAK_KEYS | NONLEAK_KEYS | {key for key, _ in SIZE_KEYS.values()}


def _kind(fault: dict) -> str:
    kind = fault.get("kind", "none")
    if kind not in ALL_KINDS:
        raise ConfigError("fault", kind, f"unknown fault kind (one of {', '.join(ALL_KINDS)})")
    return kind


def _check_keys(fault: dict, kind: str) -> None:
    """Every key is one of the kind's: a leak's size key on a bias (or the reverse) is named."""
    allowed = NONLEAK_KEYS | {SIZE_KEYS[kind][0]} if kind in NONLEAK_KINDS else LEAK_KEYS
    for k in fault:
        if k not in FAULT_KEYS:
            raise ConfigError(f"fault.{k}", fault[k], "unknown fault key")
        if k not in allowed and kind != "none":
            raise ConfigError(f"fault.{k}", fault[k], f"not a key of fault={kind} "
                                                      f"(one of {', '.join(sorted(allowed))})")


def faults_from_config(fault: dict, plant: PlantParams) -> tuple[tuple, tuple]:
    """(leaks, non-leak faults) of a fault config: ((), ()) for kind 'none'; one `Leak` (two
    with `with_internal`) for a leak kind; one `NonLeakFault` for a non-leak kind."""
    fault = dict(fault)
    kind = _kind(fault)
    _check_keys(fault, kind)
    if kind == "none":
        return (), ()
    if kind in NONLEAK_KINDS:
        size_key = SIZE_KEYS[kind][0]
        if fault.get(size_key) is None:
            raise ConfigError(f"fault.{size_key}", fault.get(size_key), f"fault={kind} needs its size")
        return (), (NonLeakFault(kind=kind, size=fault[size_key], onset_s=fault.get("onset_s", 18.0),
                                 profile=fault.get("profile", "step"),
                                 ramp_s=fault.get("ramp_s", 10.0)),)
    return leaks_from_config(fault, plant), ()


def _with_internal(fault: dict, kind: str):
    """fault.with_internal: null (no second leak) or the coefficient (m^3/(s Pa)) of an internal
    leak beside the configured external one."""
    k = fault.get("with_internal")
    if k is None:
        return None
    if kind == "internal":
        raise ConfigError("fault.with_internal", k, "is for an external leak (fault=internal is one already)")
    if isinstance(k, bool) or not isinstance(k, (int, float)) or not math.isfinite(k) or k < 0:
        raise ConfigError("fault.with_internal", k, "must be null or a coefficient >= 0 (m^3/(s Pa))")
    return float(k)


def leaks_from_config(fault: dict, plant: PlantParams) -> tuple:
    """The leaks of a leak fault config: () for kind 'none', else one `Leak`, plus an internal
    leak with `with_internal` (simultaneous leaks: the same onset, profile, ramp and law, so a
    range gives both one draw, `datasets.simulator.trial_leaks`).

    coefficient null takes `levels[level]` (Table 2); orifice_dp_pa null takes ps/2 for an
    external leak and ps/4 for the internal one (the typical drop across each leak path).
    """
    fault = dict(fault)
    kind = _kind(fault)
    _check_keys(fault, kind)
    if kind == "none":
        return ()
    if kind in NONLEAK_KINDS:
        raise ConfigError("fault", kind, "is not a leak")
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
    common = dict(onset_s=fault.get("onset_s", 18.0), profile=fault.get("profile", "step"),
                  ramp_s=fault.get("ramp_s", 10.0), law=fault.get("law", "laminar"))
    leaks = (Leak(kind=kind, coefficient_m3pspa=coefficient,
                  orifice_dp_pa=plant.ps_pa / (4.0 if kind == "internal" else 2.0) if dp is None else dp,
                  **common),)
    k_internal = _with_internal(fault, kind)
    if k_internal is not None:
        # orifice_dp_pa sizes the configured leak; the internal one takes its own path's drop
        leaks += (Leak(kind="internal", coefficient_m3pspa=k_internal, orifice_dp_pa=plant.ps_pa / 4.0,
                       **common),)
    return leaks


def level_name(fault: dict) -> str:
    """The `level` column: low|high from Table 2, custom for a given coefficient or a non-leak
    fault (its size is its own key, not a Table 2 level), none if healthy."""
    kind = fault.get("kind", "none")
    if kind == "none":
        return "none"
    if kind in NONLEAK_KINDS:
        return "custom"
    return "custom" if fault.get("coefficient") is not None else str(fault.get("level", "low"))
