"""Leak faults: their kinds, label codes and the `Leak` record.

Leak flows (m^3/s), with activation a(t) in [0, 1] (0 before onset; a step jumps to 1 at onset,
a ramp grows linearly to 1 over `ramp_s`):

- laminar (the paper's Eq. 15): q = a(t) * k * dp
- orifice: q = a(t) * k * sqrt(dp_nom) * ssqrt(dp), the same flow as laminar at dp = dp_nom

with dp = p1 - pe (external_1), p2 - pe (external_2), p1 - p2 (internal, positive from chamber 1
into chamber 2) and ssqrt(y) = sign(y) sqrt(|y|).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from .errors import ConfigError

KINDS = ("none", "external_1", "external_2", "internal")
CODES = {k: i for i, k in enumerate(KINDS)}
# Faults that are not leaks (datasets.conditions.Confounder): codes after the leak codes; they
# never count as a detection or a correct isolation (benchmark.metrics: codes >= 4).
CONFOUNDER_KINDS = ("sensor_bias", "supply_drop")
ALL_KINDS = KINDS + CONFOUNDER_KINDS
CODES.update({k: len(KINDS) + i for i, k in enumerate(CONFOUNDER_KINDS)})
PROFILES = ("step", "ramp")
LAWS = ("laminar", "orifice")


ONSET_WHY = "must be a time >= 0 or a range [lo, hi] with 0 <= lo <= hi (s)"


def _onset(value):
    """A leak's onset as a float (s) or a (lo, hi) tuple of floats (s); ConfigError otherwise."""
    def num(v):
        return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and v >= 0
    if isinstance(value, (list, tuple)):
        if len(value) != 2 or not all(num(v) for v in value) or value[0] > value[1]:
            raise ConfigError("fault.onset_s", list(value), ONSET_WHY)
        return (float(value[0]), float(value[1]))
    if not num(value):
        raise ConfigError("fault.onset_s", value, ONSET_WHY)
    return float(value)


# the largest leak coefficient (m^3/(s Pa)) a trial may carry: three times the largest of
# sweep=levels (3e-11), and at supply pressure about twice the valve's full-open flow; beyond it
# the ram stalls and nothing is left to detect
MAX_COEFFICIENT = 1e-10

@dataclass(frozen=True)
class Leak:
    """One leak: kind, coefficient k (m^3/(s Pa)), onset (s), profile, ramp time (s), law.

    onset_s is a time (s) or a range (lo, hi) (s, 0 <= lo <= hi): each trial then draws its
    onset uniformly from it, from the trial's own draw stream (`datasets.simulator.trial_leaks`).
    orifice_dp_pa is the pressure drop at which an orifice leak matches the laminar flow k*dp;
    it is required for law='orifice' and ignored for 'laminar'.
    """

    kind: str
    coefficient_m3pspa: float
    onset_s: float | tuple = 18.0
    profile: str = "step"
    ramp_s: float = 10.0
    law: str = "laminar"
    orifice_dp_pa: float = 0.0

    def __post_init__(self):
        if self.kind not in KINDS[1:]:
            raise ConfigError("fault.kind", self.kind, f"must be one of {', '.join(KINDS)}")
        object.__setattr__(self, "onset_s", _onset(self.onset_s))
        for key in ("coefficient_m3pspa", "ramp_s", "orifice_dp_pa"):
            v = getattr(self, key)
            cfg_key = "fault.coefficient" if key == "coefficient_m3pspa" else f"fault.{key}"
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(cfg_key, v, "must be a finite number")
            if v < 0:
                raise ConfigError(cfg_key, v, "must be >= 0")
            if key == "coefficient_m3pspa" and v > MAX_COEFFICIENT:
                raise ConfigError(cfg_key, v, f"must be <= {MAX_COEFFICIENT:g} m^3/(s Pa): at the "
                                              f"paper's 13.79 MPa supply that is 83 L/min, twice "
                                              f"the servovalve's full-open flow")
            object.__setattr__(self, key, float(v))
        if self.profile not in PROFILES:
            raise ConfigError("fault.profile", self.profile, f"must be one of {', '.join(PROFILES)}")
        if self.law not in LAWS:
            raise ConfigError("fault.law", self.law, f"must be one of {', '.join(LAWS)}")
        if self.profile == "ramp" and self.ramp_s <= 0:
            raise ConfigError("fault.ramp_s", self.ramp_s, "must be > 0 for a ramp")
        if self.law == "orifice" and self.orifice_dp_pa <= 0:
            raise ConfigError("fault.orifice_dp_pa", self.orifice_dp_pa, "must be > 0 for an orifice leak")

    @property
    def code(self) -> int:
        return CODES[self.kind]

    @property
    def onset_range_s(self) -> tuple[float, float]:
        """(lo, hi) onset bounds (s); lo == hi for a fixed onset."""
        return self.onset_s if isinstance(self.onset_s, tuple) else (self.onset_s, self.onset_s)

    @property
    def drawn(self) -> bool:
        """True when each trial draws its onset from a range."""
        return isinstance(self.onset_s, tuple)

    def at(self, onset_s: float) -> "Leak":
        """This leak with the fixed onset `onset_s` (s): one trial's draw of a range."""
        return replace(self, onset_s=float(onset_s))

    def to_dict(self) -> dict:
        return asdict(self)
