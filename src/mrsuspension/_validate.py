"""Small argument checks shared by every public boundary."""
from __future__ import annotations

import math

import numpy as np


def positive(name: str, value: float, unit: str = "") -> float:
    """Return ``value`` as float, or raise if it is not a finite positive number."""
    v = finite(name, value, unit)
    if v <= 0.0:
        raise ValueError(f"`{name}` must be positive (got {v:g}{' ' + unit if unit else ''})")
    return v


def nonnegative(name: str, value: float, unit: str = "") -> float:
    """Return ``value`` as float, or raise if it is negative or not finite."""
    v = finite(name, value, unit)
    if v < 0.0:
        raise ValueError(f"`{name}` must be non-negative (got {v:g}{' ' + unit if unit else ''})")
    return v


def finite(name: str, value: float, unit: str = "") -> float:
    """Return ``value`` as float, or raise if it is NaN, infinite or not a number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be a real number (got {value!r})") from None
    if not math.isfinite(v):
        raise ValueError(f"`{name}` must be finite (got {v}{' ' + unit if unit else ''})")
    return v


def finite_array(name: str, value, shape: tuple | None = None) -> np.ndarray:
    """Return ``value`` as a float array; raise on NaN/inf or a wrong shape."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be an array of real numbers (got {value!r})") from None
    if shape is not None and a.shape != shape:
        raise ValueError(f"`{name}` must have shape {shape} (got {a.shape})")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"`{name}` must contain only finite numbers (found NaN or inf)")
    return a
