"""Checks of a method's scalar parameters, raising `ConfigError` with the key the user sets."""
from __future__ import annotations

import math
from numbers import Real

import numpy as np

from datasets.errors import ConfigError

__all__ = ["check_number"]


def check_number(key, value, why, ok) -> float:
    """float(value) if it is a real, finite number satisfying ``ok``; ConfigError(key, value,
    why) otherwise ("must be a number" for a non-number)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.number)):
        raise ConfigError(key, value, "must be a number")
    value = float(value)
    if not math.isfinite(value) or not ok(value):
        raise ConfigError(key, value, why)
    return value
