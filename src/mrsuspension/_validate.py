"""Small argument checks shared by every public boundary.

Each raises :class:`~mrsuspension.errors.ParameterError` (a ``ValueError``)
or :class:`~mrsuspension.errors.ParameterTypeError` (also a ``TypeError``)
with one line naming the parameter and the fix.
"""
from __future__ import annotations

import math
import re

import numpy as np

from .errors import ParameterError, ParameterTypeError


def positive(name: str, value: float, unit: str = "") -> float:
    """Return ``value`` as float, or raise if it is not a finite positive number."""
    v = finite(name, value, unit)
    if v <= 0.0:
        raise ParameterError(f"`{name}` must be positive (got {v:g}{' ' + unit if unit else ''})")
    return v


def nonnegative(name: str, value: float, unit: str = "") -> float:
    """Return ``value`` as float, or raise if it is negative or not finite."""
    v = finite(name, value, unit)
    if v < 0.0:
        raise ParameterError(f"`{name}` must be non-negative (got {v:g}{' ' + unit if unit else ''})")
    return v


def finite(name: str, value: float, unit: str = "") -> float:
    """Return ``value`` as float, or raise if it is NaN, infinite or not a number
    (a boolean is not a number: ``true`` is refused, not read as 1.0)."""
    if isinstance(value, (bool, np.bool_)):
        raise ParameterTypeError(f"`{name}` must be a real number, not a boolean (got {value!r})")
    if isinstance(value, np.ndarray) and value.dtype.kind not in "iuf":
        # float(np.array(True)) or float(np.array("320")) would succeed
        raise ParameterTypeError(f"`{name}` must be a real number (got {value!r})")
    if isinstance(value, (str, bytes)):
        # float("320") would succeed and leave a string in a frozen dataclass
        raise ParameterTypeError(f"`{name}` must be a real number, not a string (got {value!r}); "
                                 f"write {name}=320.0, not {name}=\"320\"")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterTypeError(f"`{name}` must be a real number (got {value!r})") from None
    if not math.isfinite(v):
        raise ParameterError(f"`{name}` must be finite (got {v}{' ' + unit if unit else ''})")
    return v


def numbers_as_float(obj) -> None:
    """Store each numpy number among the fields of the dataclass ``obj`` (a numpy scalar
    or a 0-d numeric array such as ``np.array(320.0)``) as the Python float of the same
    value, in place (a frozen dataclass too); the field checks then see floats. Booleans,
    strings and arrays of more than one element are left for the checks to refuse."""
    import dataclasses
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, (np.generic, np.ndarray)) and np.ndim(v) == 0 and np.asarray(v).dtype.kind in "iuf":
            object.__setattr__(obj, f.name, float(v))


def flag(name: str, value) -> bool:
    """Return ``value`` as bool, or raise unless it is True or False (a string such as
    ``"no"`` or a number would otherwise be read by its truth value)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterTypeError(f"`{name}` must be True or False (got {value!r})")
    return bool(value)


def positive_int(name: str, value) -> int:
    """Return ``value`` as int, or raise unless it is a whole number >= 1 (an int or a
    numpy integer; a boolean or a float such as 2.5 is refused, not truncated)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterTypeError(f"`{name}` must be a positive integer (got {value!r})")
    if value < 1:
        raise ParameterError(f"`{name}` must be a positive integer (got {value!r})")
    return int(value)


def batch(scenarios, kind: type) -> tuple:
    """Return the scenarios of a batch as a tuple: one ``kind`` is a batch of one, else a
    non-empty sequence of ``kind`` (an empty batch has no result to give, so it is
    refused, as is anything that is not a scenario)."""
    name = kind.__name__
    if isinstance(scenarios, kind):
        return (scenarios,)
    if scenarios is None or isinstance(scenarios, (str, bytes, dict)) or not hasattr(scenarios, "__iter__"):
        raise ParameterTypeError(f"`scenarios` must be a {name} or a sequence of them "
                                 f"(got {type(scenarios).__name__})")
    scs = tuple(scenarios)
    if not scs:
        raise ParameterError(f"`scenarios` is empty; give at least one {name}")
    for i, sc in enumerate(scs):
        if not isinstance(sc, kind):
            raise ParameterTypeError(f"`scenarios[{i}]` must be a {name} (got {type(sc).__name__})")
    return scs


def run_arguments(scenarios, kind: type, *, record, record_every, progress, **flags) -> tuple:
    """The checks every batched run (the quarter car, the sensed loop, the vehicles)
    makes before any work: ``scenarios`` (:func:`batch`, returned as a tuple),
    ``record`` and each of ``flags`` True or False, ``record_every`` a positive
    integer, ``progress`` None or a callable."""
    scs = batch(scenarios, kind)
    for k, v in {"record": record, **flags}.items():
        flag(k, v)
    positive_int("record_every", record_every)
    if progress is not None and not callable(progress):
        raise ParameterTypeError(f"`progress` must be None or a callable taking the completed fraction "
                                 f"(got {progress!r})")
    return scs


def finite_array(name: str, value, shape: tuple | None = None) -> np.ndarray:
    """Return ``value`` as a float array; raise on NaN/inf or a wrong shape."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterTypeError(f"`{name}` must be an array of real numbers (got {value!r})") from None
    if shape is not None and a.shape != shape:
        raise ParameterError(f"`{name}` must have shape {shape} (got {a.shape})")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"`{name}` must contain only finite numbers (found NaN or inf)")
    return a


#: Fastest plausible road speed [m/s] (400 km/h); a larger value is a unit slip.
MAX_PLAUSIBLE_SPEED = 400.0 / 3.6
#: Slowest plausible road speed [m/s] (1 mm/s).
MIN_PLAUSIBLE_SPEED = 1e-3

#: The one table of plausible road-vehicle quantities, used by ``simulate``, the
#: vehicle files, the study files and ``bound``/``runtime``/``export``:
#: kind -> (low, high, unit, low inclusive, hint). Beyond these a value is a unit
#: slip or a typo (the limits are generous: a 1 kg lab rig to a 100 t truck).
PLAUSIBLE: dict[str, tuple[float, float, str, bool, str]] = {
    # 1 mm/s: below any road or rig test (a 10 cm bump then takes 100 s), the floor of the
    # observer's road model too; a smaller value never lets a road arrive within a run.
    "speed": (MIN_PLAUSIBLE_SPEED, MAX_PLAUSIBLE_SPEED, "m/s", True, "give metres per second, e.g. 20 for 72 km/h"),
    "sprung_mass": (0.0, 1e5, "kg", False, "give kilograms, e.g. 1500 for a car body"),
    "unsprung_mass": (0.0, 1e4, "kg", False, "give kilograms, e.g. 40 for a wheel"),
    "inertia": (0.0, 1e7, "kg m^2", False, "give kg m^2, e.g. 2500 for a car's pitch inertia"),
    "stiffness": (0.0, 1e9, "N/m", False, "give newtons per metre, e.g. 20000 for a spring"),
    "damping": (0.0, 1e7, "N s/m", True, "give N s/m, e.g. 1300"),
    "length": (0.0, 50.0, "m", False, "give metres, e.g. 1.3 for an axle-to-CG distance"),
    "position": (-50.0, 50.0, "m", True, "give metres from the centre of gravity, e.g. 0.3"),
    "delay": (0.0, 1.0, "s", True, "give seconds, e.g. 0.028 for 28 ms"),
    "delay_ms": (0.0, 1000.0, "ms", True, "give milliseconds, e.g. 28"),
    # The car's sensors and the road it reads.
    "road_height": (-1.0, 1.0, "m", True, "give metres, e.g. 0.001 for 1 mm"),
    "scan_period": (0.0, 2.0, "s", False, "give seconds, e.g. 0.001"),
    "noise_density": (0.0, 10.0, "unit/sqrt(Hz)", True, "an accelerometer's is about 1e-4 (m/s^2)/sqrt(Hz), "
                      "a stroke sensor's about 1e-6 m/sqrt(Hz)"),
    "sensor_bias": (-1e3, 1e3, "(m/s^2 or m)", True, "give the channel's unit, m/s^2 or m"),
    "road_velocity": (0.0, 10.0, "m/s", False, "the frequency benchmark's is 0.05 m/s"),
    # The controller's sample time (its observer's too). A law must sample the body mode
    # (about 1-2 Hz) above its Nyquist rate: 0.25 s at 2 Hz. Faster than 10 kHz no MR damper
    # gains anything (its current rises in milliseconds), and the observer's Riccati equation
    # loses its precision (its slowest modes move by under 1e-6 per sample; it fails near 1e-5 s).
    "sample_time": (1e-4, 0.25, "s", True, "give seconds, e.g. 0.001 for 1 kHz"),
    # The observer's ISO 8608 road model is of a moving car; its road pole 2 pi n00 v vanishes
    # with v (the Riccati equation fails near 1e-8 m/s), so 1 mm/s, a parked car, is the floor.
    "road_model_speed": (MIN_PLAUSIBLE_SPEED, MAX_PLAUSIBLE_SPEED, "m/s", True,
                         "give the car's speed in metres per second, e.g. 20 for 72 km/h"),
}


def plausible(name: str, value: float, kind: str) -> float:
    """Return ``value`` as float, or raise unless it lies in the :data:`PLAUSIBLE` range of ``kind``."""
    lo, hi, unit, lo_ok, hint = PLAUSIBLE[kind]
    v = finite(name, value, unit)
    if lo < 0 and v < lo:   # a signed quantity: its low limit is a plausibility limit too
        raise ParameterError(f"`{name}` = {v:g} {unit} is implausible for a road vehicle "
                             f"(limit {lo:.4g} {unit}); {hint}")
    if lo > 0 and 0 < v < lo:   # a positive floor: below it is a unit slip too
        raise ParameterError(f"`{name}` = {v:g} {unit} is implausible for a road vehicle "
                             f"(limit {lo:.4g} {unit}); {hint}")
    if lo > 0 and v <= 0:
        raise ParameterError(f"`{name}` must be positive (above 0 {unit}; got {v:g}); {hint}")
    if v < lo or (v == lo and not lo_ok):
        raise ParameterError(f"`{name}` must be {'at least' if lo_ok else 'above'} {lo:g} {unit} "
                             f"(got {v:g})")
    if v > hi:
        extra = f" ({3.6 * v:.4g} km/h)" if kind == "speed" else ""
        raise ParameterError(f"`{name}` = {v:g} {unit}{extra} is implausible for a road vehicle "
                             f"(limit {hi:.4g} {unit}); {hint}")
    return v


def plausible_speed(name: str, value: float) -> float:
    """Return a vehicle speed [m/s], or raise if it is below 1 mm/s or beyond 400 km/h."""
    return plausible(name, value, "speed")


def renamed(message: str, names: dict[str, str]) -> str:
    """``message`` with each backticked parameter name (```dt```) that ``names`` maps
    replaced by what the caller calls it (```--dt``` on the CLI, ```study.dt``` in a
    study file): a library check's message in the words of its caller."""
    return re.sub(r"`(\w+)`", lambda m: f"`{names[m[1]]}`" if m[1] in names else m[0], message)
