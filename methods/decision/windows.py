"""Time on a uniform sample grid: sample counts, the windows every rule shares, moving means.

Timing conventions shared with `benchmark.metrics`: a duration ``T`` in seconds is
``samples_in(T, dt) = max(1, round(T / dt))`` samples, and an alarm is counted once it has held
for ``hold_s``, i.e. for ``held_samples(hold_s, dt)`` consecutive samples.

The causal moving mean is computed the same way by a rule's batch kernel and by its stream:
`moving_mean_step` is its one per-sample step (a running float64 total and a ring of the last
n_w totals, so that the window sum is total(j) - total(j - n_w), divided by min(j + 1, n_w)),
which equals `moving_average`'s difference of numpy cumulative sums bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from datasets.errors import ConfigError

__all__ = ["BLOCK_ELEMENTS", "held_samples", "MonitorWindows", "monitor_windows", "moving_average",
           "moving_mean_step", "reference_level", "sample_period", "samples_in", "trial_blocks"]

# Elements per (trials, samples, channels) block processed at once: bounds the memory of the
# float64 temporaries on long calibrations (about 50 trials of 40 s at 1 kHz, 2 channels).
BLOCK_ELEMENTS = 1 << 22


def samples_in(duration_s: float, dt_s: float) -> int:
    """Number of samples that a duration (s) spans at period dt (s): max(1, round(T / dt))."""
    return max(1, int(round(float(duration_s) / float(dt_s))))


def held_samples(hold_s: float, dt_s: float) -> int:
    """The raw alarm samples a counted run has held when it is confirmed (>= 1).

    A run that begins at sample i is confirmed at the first sample j with t_j - t_i >= hold_s,
    so j = i + ceil(hold_s / dt) (to within a millionth of a sample: 0.5 s at 1 kHz is 500
    samples after i, not 501 by rounding) and the run has held j - i + 1 samples. This is the
    one definition the metrics (`benchmark.metrics.counted_runs`) and every calibration
    (`calibration.held_peak`) share, so a calibrated rate is the rate the metrics count.
    """
    hold_s = float(hold_s)
    if not hold_s > 0:
        return 1
    return int(np.ceil(hold_s / float(dt_s) - 1e-6)) + 1


def sample_period(t_s, grid_dt_s: float | None = None) -> float:
    """The sample period dt = t[1] - t[0] (s) of uniform sample times; ValueError otherwise.

    With ``grid_dt_s`` (a fitted rule's period), times that skip samples of that grid (every
    step a whole number of periods, and at least one step of one period: the good samples of a
    trial with bad samples, `methods.bad_samples`) are accepted too, and their period is
    ``grid_dt_s``. Times on a coarser grid (no step of one period) are refused: a rule's
    per-sample constants would be wrong on them."""
    t_s = np.asarray(t_s, dtype=np.float64)
    if t_s.ndim != 1 or t_s.size < 2:
        raise ValueError(f"t_s must be a 1-d array of >= 2 sample times, got shape {t_s.shape}")
    dt = float(t_s[1] - t_s[0])
    steps = np.diff(t_s)
    # float32-stored times drift by ~1e-7 relative; anything beyond that is a non-uniform grid
    uniform = dt > 0 and np.allclose(steps, dt, rtol=1e-5, atol=0.0)
    if uniform and (grid_dt_s is None or np.isclose(dt, grid_dt_s, rtol=1e-5, atol=0.0)):
        return dt
    if grid_dt_s is not None:
        periods = steps / float(grid_dt_s)
        if ((periods > 0.5).all() and np.allclose(periods, np.round(periods), rtol=0.0, atol=1e-4)
                and abs(periods.min() - 1.0) < 1e-4):
            return float(grid_dt_s)
    if grid_dt_s is not None and uniform:  # uniform, at another period than the rule's
        raise ValueError(f"sample period {dt:g} s differs from the fitted rule's {grid_dt_s:g} s")
    raise ValueError("t_s must be increasing and uniformly sampled")


def trial_blocks(k: int, n: int, c: int) -> list:
    """Slices over k trials so that each block of (trials, n, c) holds about BLOCK_ELEMENTS."""
    step = max(1, BLOCK_ELEMENTS // max(1, n * c))
    return [slice(i, min(i + step, k)) for i in range(0, k, step)]


@dataclass(frozen=True)
class MonitorWindows:
    """The windows a decision rule uses on trials sampled at ``t_s``.

    dt_s         sample period (s)
    reference    (n,) bool: samples in the reference window [r0, r1), where each trial's own
                 healthy level is taken
    monitored    (n,) bool: samples t >= t_monitor_s, where alarms are possible
    t_monitor_s  max(warmup_s, r1) (s): the first time an alarm is possible; the reference
                 must be complete before the trial is compared with it
    """

    dt_s: float
    reference: np.ndarray
    monitored: np.ndarray
    t_monitor_s: float

    @property
    def monitored_h(self) -> float:
        """Monitored length of one trial (h): number of monitored samples times dt."""
        return float(self.monitored.sum()) * self.dt_s / 3600.0

    @property
    def i_monitor(self) -> int:
        """Index of the first monitored sample."""
        return int(np.argmax(self.monitored))


def monitor_windows(t_s, reference_s, warmup_s: float, hold_s: float,
                    grid_dt_s: float | None = None) -> MonitorWindows:
    """The reference and monitored windows of trials sampled at ``t_s`` (s) (which may skip
    samples of the grid of period ``grid_dt_s``, `sample_period`).

    Raises `ConfigError` (``reference_s``, a ValueError) when the reference window holds no
    sample, and `ConfigError` (``scenario.duration_s``) when the trial is shorter than
    t_monitor + hold_s, so that no alarm could ever be counted.
    """
    t_s = np.asarray(t_s, dtype=np.float64)
    dt = sample_period(t_s, grid_dt_s)
    r0, r1 = (float(v) for v in reference_s)
    reference = (t_s >= r0) & (t_s < r1)
    if not reference.any():
        raise ConfigError("reference_s", [r0, r1],
                          f"holds no sample of the trial ({t_s[0]:g} to {t_s[-1]:g} s)")
    t_mon = max(float(warmup_s), r1)
    monitored = t_s >= t_mon
    if monitored.sum() < held_samples(hold_s, dt):
        duration = float(t_s[-1] - t_s[0] + dt)
        raise ConfigError("scenario.duration_s", duration,
                          f"must be at least t_monitor + hold = {t_mon:g} + {float(hold_s):g} s "
                          f"(max(warmup_s, reference end) + hold_s)")
    return MonitorWindows(dt, reference, monitored, t_mon)


def moving_average(x, n_window: int) -> np.ndarray:
    """Causal moving average along axis 1 of ``x (k, n, ...)`` over the last ``n_window`` samples.

    out[:, i] = mean(x[:, max(0, i - n_window + 1) : i + 1]): the first samples average over
    what is available. float64 cumulative sums (float32 would lose ~1 Pa on 40 s at 1 kHz).
    A NaN propagates to every later sample of its trial (a diverged trial stays NaN).
    """
    x = np.asarray(x)
    n = x.shape[1]
    csum = np.cumsum(x, axis=1, dtype=np.float64)
    out = csum.copy()
    if n_window < n:
        out[:, n_window:] -= csum[:, :-n_window]
    count = np.minimum(np.arange(1, n + 1), n_window).astype(np.float64)
    return out / count.reshape((1, n) + (1,) * (x.ndim - 2))


@njit(cache=True, inline="always")
def moving_mean_step(buf, i_total, i_slot, full, count, a):
    """One sample of a causal moving mean: the running total buf[i_total] += a; the window sum
    is the new total minus the total n_w samples back (buf[i_slot], if ``full``: at least n_w
    samples seen), and the slot then keeps the new total. Returns the sum / ``count``
    (min(j + 1, n_w), float). NaN propagates as in `moving_average`."""
    total = buf[i_total] + a
    out = total - buf[i_slot] if full else total
    buf[i_slot] = total
    buf[i_total] = total
    return out / count


def reference_level(statistic, reference) -> np.ndarray:
    """Per-trial reference level (k, c): mean of ``statistic (k, n, c)`` over reference samples."""
    return statistic[:, reference, :].mean(axis=1)
