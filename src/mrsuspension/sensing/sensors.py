"""Sensor models: the production set of a semi-active car, read from a TOML file.

A semi-active corner usually carries a body (sprung-mass) accelerometer, a
wheel (unsprung-mass) accelerometer and a suspension stroke sensor. Each is
modelled as

    y_k = LPF(s)(t_k) + bias + v_k,    v_k ~ N(0, sigma^2) independent,

* ``s`` the true signal (body acceleration ddz_b [m/s^2], wheel acceleration
  ddz_t [m/s^2], suspension deflection z_b - z_t [m]), dynamic part about the
  static equilibrium (gravity and the static sag removed by calibration at
  rest; what is left of that calibration is ``bias``);
* ``LPF`` a first-order low-pass of corner ``bandwidth`` [Hz] integrated
  exactly at every plant step (0 = no filter);
* ``sigma = noise_density * sqrt(B)``, ``B`` the noise-equivalent bandwidth:
  ``pi/2 * bandwidth`` of the first-order filter, capped at the Nyquist
  frequency ``1 / (2 sample_time)`` (the whole band when there is no filter).
  Sampled noise through a first-order filter is correlated from sample to
  sample by ``exp(-2 pi bandwidth sample_time)`` (4 % at 500 Hz and 1 kHz); it
  is drawn white, as the observer assumes.

All three sensors are sampled at the controller sample time (single-rate).

Each channel also carries its plausibility limits (:mod:`.health`): the
physical range (a reading at or beyond full scale is saturated), an optional
rate-of-change limit and a stuck-reading time; the ``[health]`` table sets the
observer's health check and the law's fallback, and an optional ``[faults]``
table injects sensor faults into the simulated measurements (:mod:`.faults`).

References
----------
Analog Devices, ADXL356/ADXL357 data sheet, Rev. A (2020): noise spectral
density 75 ug/sqrt(Hz) on all axes, 0 g offset drift 0.75 mg/degC maximum,
measurement range selectable +-10 g, +-20 g or +-40 g (ADXL357), 20-bit ADC.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from .._validate import plausible
from ..errors import ParameterError
from .channels import SENSOR_CHANNELS

__all__ = ["Sensor", "SensorSet", "Health", "load_sensors", "SENSOR_CHANNELS", "ADXL357_NOISE_DENSITY",
           "DEFAULT_RANGES"]


#: ADXL357 noise spectral density, 75 ug/sqrt(Hz) (data sheet Rev. A), in
#: (m/s^2)/sqrt(Hz) with g = 9.80665 m/s^2.
ADXL357_NOISE_DENSITY = 75e-6 * 9.80665

#: Sensor seeds are below 2**24: the simulator keys corner k's noise stream by
#: ``k << 24`` plus the seed (``closed_loop.SENSOR_NOISE_KEY``), so a larger seed would
#: repeat another corner's noise.
SENSOR_SEED_LIMIT = 1 << 24

_UNITS = {"body_acc": "m/s^2", "wheel_acc": "m/s^2", "deflection": "m"}

_G = 9.80665
#: Default physical range per channel [unit]: the body accelerometer on the
#: ADXL357's +-10 g range (the body stays well inside it; finest resolution),
#: the wheel accelerometer on its +-40 g range (unsprung-mass peaks on rough
#: roads exceed 10 g), the stroke sensor over its 150 mm stroke (+-75 mm, ours).
DEFAULT_RANGES = {"body_acc": (-10 * _G, 10 * _G), "wheel_acc": (-40 * _G, 40 * _G),
                  "deflection": (-0.075, 0.075)}
#: Default stuck time [s]: 20 equal readings at 1 kHz (ours). A working 20-bit
#: ADXL357 (12800 LSB/g on +-40 g: 7.7e-4 (m/s^2)/LSB, against 0.03 m/s^2 rms
#: of noise) does not repeat a reading 20 times; a quantised stroke sensor of a
#: car at rest can, so a parked car may report a stuck stroke sensor.
DEFAULT_STUCK_TIME = 0.02


def _number(where: str, name: str, value, *, positive: bool = False, nonneg: bool = False) -> float:
    from .._validate import finite
    try:      # a string ("0.001") or a boolean (true) is not read as a number
        v = finite(name, value)
    except ParameterError as exc:
        raise ParameterError(f"{where}{exc}") from None
    if positive and v <= 0:
        raise ParameterError(f"{where}`{name}` must be positive (got {v:g})")
    if nonneg and v < 0:
        raise ParameterError(f"{where}`{name}` must be non-negative (got {v:g})")
    return v


@dataclass(frozen=True)
class Sensor:
    """One sensor channel.

    Parameters
    ----------
    noise_density : float
        One-sided white-noise density [unit/sqrt(Hz)] ((m/s^2)/sqrt(Hz) for the
        accelerometers, m/sqrt(Hz) for the stroke sensor). 0 = noiseless.
    bias : float
        Constant offset [unit] added to every sample.
    bandwidth : float
        Corner of the first-order output low-pass [Hz]; 0 = none.
    source : str
        Where the numbers come from (data sheet, derivation).
    range_min, range_max : float, optional
        Physical range [unit]; a reading outside (range_min, range_max) is
        dropped. None: the channel's :data:`DEFAULT_RANGES` (set by :class:`SensorSet`).
    rate_limit : float
        Largest plausible change [unit/s] from the last used reading (0: no limit).
    stuck_time : float
        A reading equal to the previous one (to ``stuck_tolerance``) for this
        long [s] is stuck (0: no check).
    stuck_tolerance : float
        [unit]; 0: exactly equal.
    """

    noise_density: float = 0.0
    bias: float = 0.0
    bandwidth: float = 0.0
    source: str = ""
    range_min: float | None = None
    range_max: float | None = None
    rate_limit: float = 0.0
    stuck_time: float = DEFAULT_STUCK_TIME
    stuck_tolerance: float = 0.0

    def __post_init__(self) -> None:
        plausible("noise_density", _number("", "noise_density", self.noise_density, nonneg=True), "noise_density")
        plausible("bias", _number("", "bias", self.bias), "sensor_bias")
        _number("", "bandwidth", self.bandwidth, nonneg=True)
        for key in ("range_min", "range_max"):
            if getattr(self, key) is not None:
                _number("", key, getattr(self, key))
        if self.range_min is not None and self.range_max is not None and not self.range_min < self.range_max:
            raise ParameterError(f"`range_min` ({self.range_min:g}) must be below `range_max` "
                                 f"({self.range_max:g})")
        _number("", "rate_limit", self.rate_limit, nonneg=True)
        _number("", "stuck_time", self.stuck_time, nonneg=True)
        _number("", "stuck_tolerance", self.stuck_tolerance, nonneg=True)

    def noise_std(self, sample_time: float) -> float:
        """Standard deviation of one sample's noise [unit] at ``sample_time`` [s]."""
        nyquist = 0.5 / sample_time
        band = nyquist if self.bandwidth <= 0 else min(0.5 * math.pi * self.bandwidth, nyquist)
        return self.noise_density * math.sqrt(band)


_FALLBACKS = ("skyhook", "fixed")


@dataclass(frozen=True)
class Health:
    """Observer health and degraded-mode settings (the ``[health]`` table).

    Parameters
    ----------
    innovation_sigma : float
        Innovation bound N [standard deviations of the steady innovation].
    innovation_samples : int
        M: an innovation beyond N sigma on M consecutive samples resets the observer.
    hold_time : float
        A channel unused for longer than this [s] is missing (fallback).
    recovery_samples : int
        K: consecutive samples with every channel in use back to normal.
    fallback : {"skyhook", "fixed"}
        The law in degraded mode: continuous skyhook on the estimate (which
        then rests on the remaining channels) with ``sky_damping`` [N s/m]
        (default: :class:`mrsuspension.control.Skyhook`'s), or the fixed
        current ``fallback_current`` [A], whose ``fallback_source`` must say
        where it comes from.

    Notes
    -----
    Defaults (ours): N = 6, M = 20 -- a healthy filter's innovation is
    Gaussian; six sigma twenty times running does not happen by chance;
    hold time 20 ms and K = 20 samples at 1 kHz -- a 10 ms gap is bridged by the
    observer's prediction without leaving the normal law.
    """

    innovation_sigma: float = 6.0
    innovation_samples: int = 20
    hold_time: float = 0.02
    recovery_samples: int = 20
    fallback: str = "skyhook"
    sky_damping: float = 2500.0
    fallback_current: float | None = None
    fallback_source: str = ""

    def __post_init__(self) -> None:
        _number("", "innovation_sigma", self.innovation_sigma, positive=True)
        _number("", "hold_time", self.hold_time, nonneg=True)
        _number("", "sky_damping", self.sky_damping, nonneg=True)
        for key in ("innovation_samples", "recovery_samples"):
            v = getattr(self, key)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ParameterError(f"`{key}` must be a positive integer (got {v!r})")
        if self.fallback not in _FALLBACKS:
            raise ParameterError(f"`fallback` must be one of {list(_FALLBACKS)} (got {self.fallback!r})")
        if self.fallback == "fixed":
            if self.fallback_current is None or not str(self.fallback_source).strip():
                raise ParameterError("`fallback` 'fixed' needs `fallback_current` [A] and a "
                                     "`fallback_source` saying where the current comes from")
        if self.fallback_current is not None:
            _number("", "fallback_current", self.fallback_current, nonneg=True)


@dataclass(frozen=True)
class SensorSet:
    """The production sensor set of one corner.

    Parameters
    ----------
    body_acc, wheel_acc, deflection : Sensor
        Channels of :data:`SENSOR_CHANNELS`. Defaults: the ADXL357 noise density
        with a 1 kHz output corner (its digital low-pass sits near ODR/4 at the
        4 kHz output data rate), no bias; a stroke sensor of 5e-7 m/sqrt(Hz)
        (ours: 11 um rms at 1 kHz sampling, the quantisation of 12 bits over a
        150 mm stroke), 1 kHz corner.
    sample_time : float
        Sample time of all three [s]; must equal the controller sample time.
    seed : int
        Seed of the noise stream; the simulator combines it with the road seed,
        so a noise sample depends only on (seed, road seed, sample index).
    health : Health
        Observer health check and the law's fallback.
    faults : FaultSchedule, optional
        Faults injected into the simulated measurements (:mod:`.faults`);
        ignored by the runtime, which reads real (or recorded) measurements.
    """

    body_acc: Sensor = field(default_factory=lambda: Sensor(ADXL357_NOISE_DENSITY, 0.0, 1000.0))
    wheel_acc: Sensor = field(default_factory=lambda: Sensor(ADXL357_NOISE_DENSITY, 0.0, 1000.0))
    deflection: Sensor = field(default_factory=lambda: Sensor(5e-7, 0.0, 1000.0))
    sample_time: float = 1e-3
    seed: int = 0
    health: Health = field(default_factory=Health)
    faults: object = None

    def __post_init__(self) -> None:
        from dataclasses import replace
        for name in SENSOR_CHANNELS:
            s = getattr(self, name)
            if not isinstance(s, Sensor):
                raise ParameterError(f"`{name}` must be a Sensor (got {type(s).__name__})")
            lo, hi = DEFAULT_RANGES[name]
            if s.range_min is None or s.range_max is None:
                object.__setattr__(self, name, replace(
                    s, range_min=lo if s.range_min is None else s.range_min,
                    range_max=hi if s.range_max is None else s.range_max))
        if not isinstance(self.health, Health):
            raise ParameterError(f"`health` must be a Health (got {type(self.health).__name__})")
        if self.faults is not None:
            from .faults import FaultSchedule
            if not isinstance(self.faults, FaultSchedule):
                raise ParameterError(f"`faults` must be a FaultSchedule or None (got {type(self.faults).__name__})")
        _number("", "sample_time", self.sample_time, positive=True)
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ParameterError(f"`seed` must be a non-negative integer (got {self.seed!r})")
        if self.seed >= SENSOR_SEED_LIMIT:
            raise ParameterError(f"`seed` must be below 2**24 = {SENSOR_SEED_LIMIT} (got {self.seed}): corner k's "
                                 "noise stream is keyed by k * 2**24 + seed, so a larger seed repeats another "
                                 "corner's noise; give a smaller seed")

    @property
    def channels(self) -> tuple[Sensor, Sensor, Sensor]:
        return (self.body_acc, self.wheel_acc, self.deflection)

    def noise_std(self) -> tuple[float, float, float]:
        """Per-sample noise standard deviations in :data:`SENSOR_CHANNELS` order."""
        return tuple(s.noise_std(self.sample_time) for s in self.channels)

    def biases(self) -> tuple[float, float, float]:
        return tuple(s.bias for s in self.channels)

    def check_sample_time(self, control_dt: float) -> None:
        """Raise unless the sensors are sampled at the controller sample time."""
        if abs(self.sample_time - control_dt) > 1e-12 * max(1.0, control_dt):
            raise ParameterError(
                f"`sample_time` of the sensors ({self.sample_time:g} s) differs from the controller "
                f"sample time ({control_dt:g} s); set them equal (the runtime is single-rate)")

    def with_(self, **changes) -> "SensorSet":
        from dataclasses import replace
        return replace(self, **changes)

    def describe(self) -> dict:
        """JSON-ready description with units in the keys."""
        out = {"sample_time_s": self.sample_time, "seed": self.seed}
        for name, s, std in zip(SENSOR_CHANNELS, self.channels, self.noise_std()):
            unit = "m_s2" if _UNITS[name] == "m/s^2" else "m"
            per_s = "m_s3" if unit == "m_s2" else "m_s"
            out[name] = {f"noise_density_{unit}_per_sqrt_hz": s.noise_density, f"bias_{unit}": s.bias,
                         "bandwidth_hz": s.bandwidth, f"noise_std_{unit}": std, "source": s.source,
                         f"range_min_{unit}": s.range_min, f"range_max_{unit}": s.range_max,
                         f"rate_limit_{per_s}": s.rate_limit, "stuck_time_s": s.stuck_time,
                         f"stuck_tolerance_{unit}": s.stuck_tolerance}
        h = self.health
        out["health"] = {"innovation_sigma": h.innovation_sigma, "innovation_samples": h.innovation_samples,
                         "hold_time_s": h.hold_time, "recovery_samples": h.recovery_samples,
                         "fallback": h.fallback, "sky_damping_N_s_m": h.sky_damping,
                         "fallback_current_A": h.fallback_current, "fallback_source": h.fallback_source}
        if self.faults is not None:
            out["faults"] = self.faults.describe()
        return out


def load_sensors(path: str | Path) -> SensorSet:
    """Read a sensor file (TOML).

    Layout: top-level ``sample_time`` [s] and ``seed``; one table per channel
    of :data:`SENSOR_CHANNELS` with ``noise_density``, ``bias``, ``bandwidth``,
    an optional ``source`` and the plausibility limits ``range_min``,
    ``range_max``, ``rate_limit``, ``stuck_time``, ``stuck_tolerance``; an
    optional ``[health]`` table (:class:`Health`) and ``[faults]`` table
    (:func:`mrsuspension.sensing.faults.parse_faults`). Missing channels take
    the defaults of :class:`SensorSet`; missing limits the channel's defaults.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ParameterError
        An unknown key, a non-numeric or out-of-range value; the message names
        the file and the key.
    """
    from .._files import require_file
    path = require_file(path, "sensor file")
    try:
        from .._files import read_text
        data = tomllib.loads(read_text(path, "sensor file"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not a valid TOML sensor file ({exc})") from None
    known_top = set(SENSOR_CHANNELS) | {"sample_time", "seed", "health", "faults"}
    unknown = sorted(set(data) - known_top)
    if unknown:
        raise ParameterError(f"{path}: unknown key(s) {unknown}; known: {sorted(known_top)}")
    kw: dict = {}
    if "sample_time" in data:
        kw["sample_time"] = _number(f"{path}: ", "sample_time", data["sample_time"], positive=True)
    if "seed" in data:
        kw["seed"] = data["seed"]
    sensor_keys = {f.name for f in fields(Sensor)}
    for name in SENSOR_CHANNELS:
        if name not in data:
            continue
        table = data[name]
        if not isinstance(table, dict):
            raise ParameterError(f"{path}: `{name}` must be a table [{name}] of sensor parameters")
        bad = sorted(set(table) - sensor_keys)
        if bad:
            raise ParameterError(f"{path}: [{name}] has unknown key(s) {bad}; known: {sorted(sensor_keys)}")
        values = {}
        for key in sorted(sensor_keys - {"source"}):
            if key in table:
                values[key] = _number(f"{path}: [{name}] ", key, table[key],
                                      nonneg=key not in ("bias", "range_min", "range_max"))
        values["source"] = str(table.get("source", ""))
        try:
            kw[name] = Sensor(**values)
        except ParameterError as exc:
            raise ParameterError(f"{path}: [{name}] {exc}") from None
    if "health" in data:
        kw["health"] = _load_health(path, data["health"])
    if "faults" in data:
        from .faults import parse_faults
        kw["faults"] = parse_faults(data["faults"], where=f"{path}: [faults]")
    try:
        return SensorSet(**kw)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


def _load_health(path, table) -> Health:
    if not isinstance(table, dict):
        raise ParameterError(f"{path}: `health` must be a table [health]")
    known = {f.name for f in fields(Health)}
    bad = sorted(set(table) - known)
    if bad:
        raise ParameterError(f"{path}: [health] has unknown key(s) {bad}; known: {sorted(known)}")
    values = dict(table)
    for key in ("innovation_sigma", "hold_time", "sky_damping", "fallback_current"):
        if key in values:
            values[key] = _number(f"{path}: [health] ", key, values[key])
    for key in ("fallback", "fallback_source"):
        if key in values and not isinstance(values[key], str):
            raise ParameterError(f"{path}: [health] `{key}` must be a string (got {values[key]!r})")
    try:
        return Health(**values)
    except ParameterError as exc:
        raise ParameterError(f"{path}: [health] {exc}") from None
