"""Which measured samples are physically impossible: the bounds of a *bad sample*.

A sample (one time step of u_v, x_m, p1_pa, p2_pa) is bad when any of its values is not finite
or lies outside what the plant can produce:

- a chamber pressure (gauge) outside [P_MIN_PA, P_MAX_SUPPLY x ps] = [-1e5 Pa, 1.5 ps]:
  -1e5 Pa gauge is absolute vacuum, and a chamber fed from the supply cannot reach 1.5 ps
  (the benchmark's 2e4 Pa sensor noise takes a sample at true tank pressure below -1e5 Pa
  with probability 3e-7);
- a ram position outside the stroke [x_min, x_max] by more than POSITION_MARGIN (10 %) of the
  stroke (the encoder's offset and noise are far smaller);
- a valve input |u| above (1 + INPUT_MARGIN) x U_LIMIT_V = 11 V, beyond the servo amplifier's
  +-10 V range.

The bounds depend only on the nominal plant (`PlantParams`): the detector that monitors the
samples uses its own nominal plant (`methods.bad_samples`), and the recording loader the job's
plant, so both mark the same samples. What a detector does with a bad sample is
`methods.bad_samples`' policy (skip it: predict through, hold the decision).
"""
from __future__ import annotations

import numpy as np

from .plant import PlantParams
from .signals import U_LIMIT_V

__all__ = ["BOUND_NAMES", "INPUT_MARGIN", "POSITION_MARGIN", "P_MAX_SUPPLY", "P_MIN_PA",
           "bad_sample_mask", "sample_bounds", "why_bad"]

P_MIN_PA = -1.0e5       # lowest chamber pressure a sample may show (Pa)
P_MAX_SUPPLY = 1.5      # highest chamber pressure, as a multiple of the supply pressure ps
POSITION_MARGIN = 0.10  # fraction of the stroke a position may lie outside [x_min, x_max]
INPUT_MARGIN = 0.10     # fraction of the amplifier's range U_LIMIT_V an input may exceed it by
BOUND_NAMES = ("p_lo_pa", "p_hi_pa", "x_lo_m", "x_hi_m", "u_max_v")


def sample_bounds(plant: PlantParams) -> np.ndarray:
    """(5,) float64 [p_lo (Pa), p_hi (Pa), x_lo (m), x_hi (m), u_max (V)] of `plant` (module
    doc): a good sample has p_lo <= p1, p2 <= p_hi, x_lo <= x <= x_hi and |u| <= u_max.
    Without a plant (a detector fitted on data alone) only non-finite samples are bad."""
    if plant is None:
        return np.array([-np.inf, np.inf, -np.inf, np.inf, np.inf])
    stroke = plant.x_max_m - plant.x_min_m
    return np.array([P_MIN_PA, P_MAX_SUPPLY * plant.ps_pa,
                     plant.x_min_m - POSITION_MARGIN * stroke,
                     plant.x_max_m + POSITION_MARGIN * stroke,
                     (1.0 + INPUT_MARGIN) * U_LIMIT_V])


def bad_sample_mask(bounds, u_v, x_m, p1_pa, p2_pa) -> np.ndarray:
    """bool array of the signals' shape: True at a bad sample (a value not finite or outside
    ``bounds``, `sample_bounds`). NaN compares False, so the negated in-range tests catch it."""
    p_lo, p_hi, x_lo, x_hi, u_max = (float(b) for b in bounds)
    u, x, p1, p2 = (np.asarray(a) for a in (u_v, x_m, p1_pa, p2_pa))
    good = (np.abs(u) <= u_max) & (x >= x_lo) & (x <= x_hi)
    good &= (p1 >= p_lo) & (p1 <= p_hi) & (p2 >= p_lo) & (p2 <= p_hi)
    return ~good


def why_bad(bounds, u_v, x_m, p1_pa, p2_pa) -> str:
    """The reason of one bad sample, naming the first offending value, e.g.
    ``p1_pa=1e+12 outside [-100000, 2.0685e+07]``; '' for a good sample."""
    p_lo, p_hi, x_lo, x_hi, u_max = (float(b) for b in bounds)
    for name, v, lo, hi in (("u_v", u_v, -u_max, u_max), ("x_m", x_m, x_lo, x_hi),
                            ("p1_pa", p1_pa, p_lo, p_hi), ("p2_pa", p2_pa, p_lo, p_hi)):
        v = float(v)
        if not np.isfinite(v):
            return f"{name}={v!r} not finite"
        if not lo <= v <= hi:
            return f"{name}={v:g} outside [{lo:g}, {hi:g}]"
    return ""
