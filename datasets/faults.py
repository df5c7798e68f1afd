"""Faults: their kinds, label codes, the `Leak` record and the `NonLeakFault` record.

Kinds and label codes (int8, in this order): 0 none (healthy, or before onset), 1 external_1,
2 external_2, 3 internal (the leaks), then the faults that are not leaks: 4 bias_p1, 5 bias_p2
(a pressure transducer reads `offset_pa` high), 6 bias_x (the position sensor reads `offset_m`
high), 7 supply_drop (the supply pressure falls by the fraction `drop_rel`). A non-leak fault is
never a leak detection, and a leak isolated on it is a false isolation (benchmark.metrics).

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

KINDS = ("none", "external_1", "external_2", "internal")  # healthy and the leaks
LEAK_KINDS = KINDS[1:]
# after the leak codes, so every detector's leak codes 1-3 keep their meaning
NONLEAK_KINDS = ("bias_p1", "bias_p2", "bias_x", "supply_drop")
ALL_KINDS = KINDS + NONLEAK_KINDS
CODES = {k: i for i, k in enumerate(ALL_KINDS)}
# a non-leak fault's size: its config key (fault.<key>) and unit (the `fault_size_unit` column)
SIZE_KEYS = {"bias_p1": ("offset_pa", "Pa"), "bias_p2": ("offset_pa", "Pa"),
             "bias_x": ("offset_m", "m"), "supply_drop": ("drop_rel", "1")}
LEAK_SIZE_UNIT = "L/min"  # a leak's fault_size is its mean leak flow after onset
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

class _Onset:
    """What a fault record (`Leak`, `NonLeakFault`) derives from its `onset_s`: a time (s), or a
    (lo, hi) range each trial draws its onset from."""

    @property
    def onset_range_s(self) -> tuple[float, float]:
        """(lo, hi) onset bounds (s); lo == hi for a fixed onset."""
        return self.onset_s if isinstance(self.onset_s, tuple) else (self.onset_s, self.onset_s)

    @property
    def drawn(self) -> bool:
        """True when each trial draws its onset from a range."""
        return isinstance(self.onset_s, tuple)

    def at(self, onset_s: float):
        """This fault with the fixed onset `onset_s` (s): one trial's draw of a range."""
        return replace(self, onset_s=float(onset_s))

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Leak(_Onset):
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
        if self.kind not in LEAK_KINDS:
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



def _ramp(profile, ramp_s):
    """(profile, ramp_s) checked as a fault's: step|ramp, ramp_s finite and > 0 for a ramp (s)."""
    if profile not in PROFILES:
        raise ConfigError("fault.profile", profile, f"must be one of {', '.join(PROFILES)}")
    if isinstance(ramp_s, bool) or not isinstance(ramp_s, (int, float)) or not math.isfinite(ramp_s):
        raise ConfigError("fault.ramp_s", ramp_s, "must be a finite number")
    if ramp_s < 0:
        raise ConfigError("fault.ramp_s", ramp_s, "must be >= 0")
    if profile == "ramp" and ramp_s == 0:
        raise ConfigError("fault.ramp_s", ramp_s, "must be > 0 for a ramp")
    return profile, float(ramp_s)


@dataclass(frozen=True)
class NonLeakFault(_Onset):
    """A fault that is not a leak: kind (`NONLEAK_KINDS`), size, onset (s), profile, ramp time (s).

    size is in the kind's unit (`SIZE_KEYS`): bias_p1 / bias_p2, Pa added to the measured
    pressure of chamber 1 / 2 (the true pressure is unchanged); bias_x, m added to the measured
    position (the true position is unchanged); supply_drop, the fraction (0 <= drop_rel < 1) by
    which the supply pressure falls. The fault acts as size * a(t), a(t) as for a leak: 0 before
    onset, 1 from onset on (step) or rising linearly to 1 over ramp_s (ramp). onset_s is a time
    or a range (lo, hi) drawn per trial, as for a leak (`datasets.simulator.trial_faults`).
    """

    kind: str
    size: float
    onset_s: float | tuple = 18.0
    profile: str = "step"
    ramp_s: float = 10.0

    def __post_init__(self):
        if self.kind not in NONLEAK_KINDS:
            raise ConfigError("fault.kind", self.kind, f"must be one of {', '.join(NONLEAK_KINDS)}")
        object.__setattr__(self, "onset_s", _onset(self.onset_s))
        key = f"fault.{self.size_key}"
        v = self.size
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(key, v, "must be a finite number")
        # a size, like a leak coefficient: the fault's direction is fixed (reads high, ps falls)
        if v < 0:
            raise ConfigError(key, v, "must be >= 0")
        if self.kind == "supply_drop" and v >= 1:
            raise ConfigError(key, v, "must be < 1 (a fraction of the supply pressure)")
        object.__setattr__(self, "size", float(v))
        object.__setattr__(self, "ramp_s", _ramp(self.profile, self.ramp_s)[1])

    @property
    def code(self) -> int:
        return CODES[self.kind]

    @property
    def size_key(self) -> str:
        """The config key of the size: offset_pa, offset_m or drop_rel."""
        return SIZE_KEYS[self.kind][0]

    @property
    def unit(self) -> str:
        """The size's unit: Pa, m or 1 (a fraction)."""
        return SIZE_KEYS[self.kind][1]

