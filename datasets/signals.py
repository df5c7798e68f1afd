"""Valve input signals u(t) in volts, sampled at the sample times and held over each period.

Each signal is a pure function of its parameters, the sample times and (for `random`) a numpy
Generator drawn from the trial's own seed.
"""
from __future__ import annotations

import numpy as np

from .errors import ConfigError

U_LIMIT_V = 10.0  # servo amplifier saturation


def sine(t_s, amplitude_v=3.0, frequency_hz=0.5, phase_rad=0.0, offset_v=0.0, rng=None):
    """u = offset + amplitude * sin(2 pi f t + phase) (V)."""
    return offset_v + amplitude_v * np.sin(2.0 * np.pi * frequency_hz * t_s + phase_rad)


def chirp(t_s, amplitude_v=3.0, f0_hz=0.5, f1_hz=2.0, rng=None):
    """Linear chirp from f0 to f1 over the trial: u = A sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T)))."""
    T = max(float(t_s[-1]), 1e-9)
    return amplitude_v * np.sin(2.0 * np.pi * (f0_hz * t_s + (f1_hz - f0_hz) * t_s ** 2 / (2.0 * T)))


def steps(t_s, amplitude_v=2.0, period_s=4.0, rng=None):
    """Square wave: +amplitude for the first half of each period, -amplitude for the second (V)."""
    phase = np.mod(t_s, period_s) / period_s
    return np.where(phase < 0.5, amplitude_v, -amplitude_v)


def random(t_s, amplitude_v=1.0, bandwidth_hz=1.0, low_hz=0.2, rng=None):
    """Band-limited Gaussian input (V): white noise whose spectrum is kept only between `low_hz`
    and `bandwidth_hz` (an ideal band-pass, by FFT over the trial), scaled to an rms of
    `amplitude_v`, clipped at +-10 V. The ram integrates the input, so content near 0 Hz would
    make its position a random walk into an end stop; without it the position stays within a
    few centimetres of its start (rms about 0.1 m/s/V * amplitude / (2 pi sqrt(low * band))).
    Drawn from the trial's input seed, so trial i has the same input whatever its fault."""
    n = t_s.shape[0]
    dt = float(t_s[1] - t_s[0])
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, dt)
    spectrum[(f < low_hz) | (f > bandwidth_hz) | (f == 0.0)] = 0.0
    x = np.fft.irfft(spectrum, n)
    x *= amplitude_v / max(float(np.std(x)), 1e-12)
    return np.clip(x, -U_LIMIT_V, U_LIMIT_V)


SIGNALS = {"sine": sine, "chirp": chirp, "steps": steps, "random": random}
# the signals drawn from the trial's input seed; every other signal is the same on every trial
# of a scenario, so a batch computes it once
RANDOM_SIGNALS = frozenset({"random"})


def make_input(kind: str, params: dict, t_s: np.ndarray, rng) -> np.ndarray:
    """The input of one trial (V) at the sample times."""
    if kind not in SIGNALS:
        raise ConfigError("signal.kind", kind, f"must be one of {', '.join(SIGNALS)}")
    import inspect

    allowed = set(inspect.signature(SIGNALS[kind]).parameters) - {"t_s", "rng"}
    for k, v in params.items():
        if k not in allowed:
            raise ConfigError(f"signal.{k}", v, f"not a parameter of signal {kind}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ConfigError(f"signal.{k}", v, "must be a finite number")
    for k in ("frequency_hz", "period_s", "bandwidth_hz", "f1_hz"):
        if k in params and params[k] <= 0:
            raise ConfigError(f"signal.{k}", params[k], "must be > 0")
    for k in ("amplitude_v", "f0_hz", "low_hz"):
        if k in params and params[k] < 0:
            raise ConfigError(f"signal.{k}", params[k], "must be >= 0")
    peak = params.get("amplitude_v", 0.0) + abs(params.get("offset_v", 0.0))
    if peak > U_LIMIT_V:
        key = "amplitude_v" if "amplitude_v" in params else "offset_v"
        raise ConfigError(f"signal.{key}", params[key],
                          f"amplitude + |offset| must be <= {U_LIMIT_V:g} V (the servo "
                          f"amplifier's saturation)")
    if params.get("low_hz", 0) >= params.get("bandwidth_hz", np.inf):
        raise ConfigError("signal.low_hz", params["low_hz"], "must be below signal.bandwidth_hz")
    if len(t_s) > 1:
        nyquist = 0.5 / float(t_s[1] - t_s[0])
        for k in ("frequency_hz", "f0_hz", "f1_hz", "bandwidth_hz"):
            if k in params and params[k] >= nyquist:
                raise ConfigError(f"signal.{k}", params[k],
                                  f"must be below the Nyquist frequency ({nyquist:g} Hz)")
    return np.asarray(SIGNALS[kind](t_s, rng=rng, **params), dtype=np.float64)
