"""Operating conditions of a trial beyond the paper's test: three scenario axes.

- `load`: an external load on the ram the detectors do not know: `spring` (F = -k (x - x0) - F0),
  `mass` (an added moving mass) or `force` (a band-limited random force);
- `control`: `open` (the paper's open-loop input) or `position` (a P/PI loop on the measured
  position, run at the sample rate inside the kernel, output saturated at +-u_limit_v; the
  detectors see its output as u_v);
- `drift`: `thermal`: bulk modulus and supply pressure drift linearly within the trial.

Faults that are not leaks (sensor biases, a supply drop) are faults, not conditions:
`datasets.faults.NonLeakFault`, held by the scenario beside its leaks.

Every default is "off" and leaves a trial bit-identical to the simulator without conditions: the
simulator takes its original path, and the scenario's cache key is unchanged. Values given as a
two-element range [lo, hi] are drawn per trial, uniformly, from the trial's fourth stream
(`simulator.condition_stream`), so the three original streams (deviations, input, noise) are
untouched.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from .errors import ConfigError

LOADS = ("none", "spring", "mass", "force")
CONTROLS = ("open", "position")
DRIFTS = ("none", "thermal")
REFERENCES = ("sine", "steps", "random")


def _num(key, v, nonneg=False, positive=False, allow_range=False):
    """A finite number, or (allow_range) a [lo, hi] range of them, as float / (float, float)."""
    if allow_range and isinstance(v, (list, tuple)):
        if len(v) != 2:
            raise ConfigError(key, v, "a range is [lo, hi]")
        lo, hi = (_num(key, x, nonneg, positive) for x in v)
        if hi < lo:
            raise ConfigError(key, v, "range needs lo <= hi")
        return (lo, hi)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(key, v, "must be a finite number" + (" or [lo, hi]" if allow_range else ""))
    if nonneg and v < 0:
        raise ConfigError(key, v, "must be >= 0")
    if positive and v <= 0:
        raise ConfigError(key, v, "must be > 0")
    return float(v)


def _kind(key, v, allowed):
    if v not in allowed:
        raise ConfigError(key, v, f"must be one of {', '.join(allowed)}")
    return v


@dataclass(frozen=True)
class Load:
    """kind none|spring|mass|force. spring: stiffness_npm k (N/m), preload_n F0 (N) at x0_m (m;
    null: the scenario's x0_m), F = -k (x - x0) - F0; mass: mass_kg added to the ram's; force:
    a Gaussian force of rms force_rms_n (N), white noise through a 4th-order Butterworth low-pass
    at bandwidth_hz. stiffness_npm, preload_n, mass_kg and force_rms_n may be [lo, hi] ranges."""

    kind: str = "none"
    stiffness_npm: object = 0.0
    preload_n: object = 0.0
    x0_m: float | None = None
    mass_kg: object = 0.0
    force_rms_n: object = 0.0
    bandwidth_hz: float = 1.0

    def __post_init__(self):
        _kind("load.kind", self.kind, LOADS)
        for k in ("stiffness_npm", "mass_kg", "force_rms_n"):
            object.__setattr__(self, k, _num(f"load.{k}", getattr(self, k), nonneg=True, allow_range=True))
        object.__setattr__(self, "preload_n", _num("load.preload_n", self.preload_n, allow_range=True))
        if self.x0_m is not None:
            object.__setattr__(self, "x0_m", _num("load.x0_m", self.x0_m))
        object.__setattr__(self, "bandwidth_hz", _num("load.bandwidth_hz", self.bandwidth_hz, positive=True))


@dataclass(frozen=True)
class Control:
    """kind open|position. position: u = clip(kp_vpm e + ki_vpms int e dt, +-u_limit_v) with
    e = r - x_m (the encoder-quantised position), tracking the reference (m) of kind
    sine (amplitude_m, frequency_hz), steps (a square wave +-amplitude_m of period_s) or random
    (band-limited Gaussian of rms amplitude_m, bandwidth_hz, from the trial's fourth stream),
    about center_m (null: the scenario's nominal start x0_m)."""

    kind: str = "open"
    kp_vpm: float = 100.0
    ki_vpms: float = 0.0
    u_limit_v: float = 10.0
    reference: str = "sine"
    amplitude_m: float = 0.05
    frequency_hz: float = 0.5
    period_s: float = 8.0
    bandwidth_hz: float = 0.5
    center_m: float | None = None

    def __post_init__(self):
        _kind("control.kind", self.kind, CONTROLS)
        _kind("control.reference", self.reference, REFERENCES)
        object.__setattr__(self, "kp_vpm", _num("control.kp_vpm", self.kp_vpm, nonneg=True))
        object.__setattr__(self, "ki_vpms", _num("control.ki_vpms", self.ki_vpms, nonneg=True))
        for k in ("u_limit_v", "frequency_hz", "period_s", "bandwidth_hz"):
            object.__setattr__(self, k, _num(f"control.{k}", getattr(self, k), positive=True))
        object.__setattr__(self, "amplitude_m", _num("control.amplitude_m", self.amplitude_m, nonneg=True))
        if self.center_m is not None:
            object.__setattr__(self, "center_m", _num("control.center_m", self.center_m))
        if self.kind == "position" and self.kp_vpm == 0 and self.ki_vpms == 0:
            raise ConfigError("control.kp_vpm", self.kp_vpm, "a position loop needs kp_vpm or ki_vpms > 0")


@dataclass(frozen=True)
class Drift:
    """kind none|thermal: beta(t) = beta (1 + beta_rel_per_s t), ps(t) = ps (1 + ps_rel_per_s t)
    from the trial's drawn beta and ps (1/s; -1.25e-3 is -5 % over 40 s)."""

    kind: str = "none"
    beta_rel_per_s: float = -1.25e-3
    ps_rel_per_s: float = -2.5e-4

    def __post_init__(self):
        _kind("drift.kind", self.kind, DRIFTS)
        for k in ("beta_rel_per_s", "ps_rel_per_s"):
            object.__setattr__(self, k, _num(f"drift.{k}", getattr(self, k)))


@dataclass(frozen=True)
class Conditions:
    load: Load = Load()
    control: Control = Control()
    drift: Drift = Drift()

    @property
    def is_default(self) -> bool:
        return self.load.kind == "none" and self.control.kind == "open" and self.drift.kind == "none"

    @property
    def label(self) -> str:
        """The `conditions` column: 'default', or the operating axes in use, e.g.
        'load=spring,control=position'."""
        parts = []
        if self.load.kind != "none":
            parts.append(f"load={self.load.kind}")
        if self.control.kind != "open":
            parts.append(f"control={self.control.kind}")
        if self.drift.kind != "none":
            parts.append(f"drift={self.drift.kind}")
        return ",".join(parts) or "default"

    def to_dict(self) -> dict:
        return asdict(self)


AXES = {"load": Load, "control": Control, "drift": Drift}


def conditions_from_config(raw: dict) -> Conditions:
    """Conditions from the composed config's load/control/drift groups (absent: off)."""
    parts = {}
    for axis, cls in AXES.items():
        data = dict(raw.get(axis) or {})
        names = {f.name for f in fields(cls)}
        for k in data:
            if k not in names:
                raise ConfigError(f"{axis}.{k}", data[k], f"unknown {axis} key (one of {', '.join(sorted(names))})")
        parts[axis] = cls(**data)
    return Conditions(**parts)


# ---------------------------------------------------------------------------------------------
# Per-trial realisation (called by datasets.simulator for a scenario whose conditions are on).

def _draw(v, rng):
    """A drawn value: a range is uniform on [lo, hi] (one draw from rng), a number is itself."""
    if isinstance(v, tuple):
        return float(rng.uniform(v[0], v[1]))
    return float(v)


def _bandlimited(rng, n, fs, bandwidth_hz, rms):
    from scipy.signal import butter, sosfiltfilt

    white = rng.standard_normal(n)
    sos = butter(4, min(bandwidth_hz, 0.45 * fs), fs=fs, output="sos")
    x = sosfiltfilt(sos, white)
    return x * (rms / max(float(np.std(x)), 1e-300))


def reference_m(control: Control, t_s, center_m: float, rng) -> np.ndarray:
    """The position reference (m) of a position loop at the sample times."""
    a = control.amplitude_m
    if control.reference == "sine":
        r = a * np.sin(2.0 * np.pi * control.frequency_hz * t_s)
    elif control.reference == "steps":
        r = np.where(np.mod(t_s, control.period_s) / control.period_s < 0.5, a, -a)
    else:
        fs = 1.0 / (t_s[1] - t_s[0])
        r = _bandlimited(rng, t_s.shape[0], fs, control.bandwidth_hz, a)
    return center_m + r


def realise(cond: Conditions, scenario, dev: dict, P: np.ndarray, t_s: np.ndarray, rng):
    """One trial's realisation: modifies P (load stiffness, spring origin, added mass) in place
    and returns (ref (n,), ctrl (N_CTRL,), sched (3, n), row) where row holds the drawn values
    for the trials table. rng is the trial's fourth stream; it is drawn from in a fixed order
    (load values, load force, reference) so each is reproducible."""
    from . import kernel as K

    n = t_s.shape[0]
    fs = scenario.sample_rate_hz
    load = cond.load
    row = {}
    fext = np.zeros(n)
    if load.kind == "spring":
        k = _draw(load.stiffness_npm, rng)
        f0 = _draw(load.preload_n, rng)
        x0 = scenario.x0_m if load.x0_m is None else load.x0_m
        P[K.P_KL] = k
        P[K.P_XL0] = x0
        fext[:] = -f0
        row.update(load_stiffness_npm=k, load_preload_n=f0)
    elif load.kind == "mass":
        madd = _draw(load.mass_kg, rng)
        P[K.P_M] = P[K.P_M] + madd
        row.update(load_mass_kg=madd)
    elif load.kind == "force":
        rms = _draw(load.force_rms_n, rng)
        fext = _bandlimited(rng, n, fs, load.bandwidth_hz, rms)
        row.update(load_force_rms_n=rms)

    ps = np.full(n, dev["ps_pa"])
    beta = np.full(n, dev["beta_pa"])
    if cond.drift.kind == "thermal":
        ps = ps * (1.0 + cond.drift.ps_rel_per_s * t_s)
        beta = beta * (1.0 + cond.drift.beta_rel_per_s * t_s)
        row.update(ps_end_pa=float(ps[-1]), beta_end_pa=float(beta[-1]))
    sched = np.empty((3, n))
    sched[K.S_FEXT] = fext
    sched[K.S_PS] = ps
    sched[K.S_BETA] = beta

    ctrl = np.zeros(K.N_CTRL)
    ref = np.zeros(n)
    c = cond.control
    if c.kind == "position":
        center = scenario.x0_m if c.center_m is None else c.center_m
        ref = reference_m(c, t_s, center, rng)
        ctrl[K.C_ON] = 1.0
        ctrl[K.C_KP] = c.kp_vpm
        ctrl[K.C_KI] = c.ki_vpms
        ctrl[K.C_ULIM] = c.u_limit_v
        ctrl[K.C_ENC] = scenario.noise.encoder_step_m
    return ref, ctrl, sched, row


def velocity_gain_mps_per_v(plant, ps_pa=None) -> float:
    """Open-loop no-load velocity per volt of the valve, k_v = K_v k_sp sqrt(ps/2) / A (m/(s V)):
    with a P loop of gain kp the position loop is first order with bandwidth kp k_v (rad/s)."""
    ps = plant.ps_pa if ps_pa is None else ps_pa
    return plant.valve_coeff * plant.valve_gain_mpv * math.sqrt((ps - plant.pe_pa) / 2.0) / plant.area_m2


def hydraulic_stiffness_npm(plant, x_m: float, beta_pa=None) -> float:
    """k_h = beta A^2 (1/V1 + 1/V2) at ram position x (N/m)."""
    beta = plant.beta_pa if beta_pa is None else beta_pa
    A = plant.area_m2
    v1 = plant.v1_0_m3 + A * (x_m - plant.x_min_m)
    v2 = plant.v2_0_m3 + A * (plant.x_max_m - x_m)
    return beta * A * A * (1.0 / v1 + 1.0 / v2)
