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

References
----------
Analog Devices, ADXL356/ADXL357 data sheet, Rev. A (2020): noise spectral
density 75 ug/sqrt(Hz) on all axes, 0 g offset drift 0.75 mg/degC maximum.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from ..errors import ParameterError

__all__ = ["Sensor", "SensorSet", "load_sensors", "SENSOR_CHANNELS", "ADXL357_NOISE_DENSITY"]

#: Channel order of every measurement vector: body acceleration [m/s^2],
#: wheel acceleration [m/s^2], suspension deflection [m].
SENSOR_CHANNELS = ("body_acc", "wheel_acc", "deflection")

#: ADXL357 noise spectral density, 75 ug/sqrt(Hz) (data sheet Rev. A), in
#: (m/s^2)/sqrt(Hz) with g = 9.80665 m/s^2.
ADXL357_NOISE_DENSITY = 75e-6 * 9.80665

_UNITS = {"body_acc": "m/s^2", "wheel_acc": "m/s^2", "deflection": "m"}


def _number(where: str, name: str, value, *, positive: bool = False, nonneg: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}`{name}` must be a number (got {value!r})") from None
    if not math.isfinite(v):
        raise ParameterError(f"{where}`{name}` must be finite (got {v})")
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
    """

    noise_density: float = 0.0
    bias: float = 0.0
    bandwidth: float = 0.0
    source: str = ""

    def __post_init__(self) -> None:
        _number("", "noise_density", self.noise_density, nonneg=True)
        _number("", "bias", self.bias)
        _number("", "bandwidth", self.bandwidth, nonneg=True)

    def noise_std(self, sample_time: float) -> float:
        """Standard deviation of one sample's noise [unit] at ``sample_time`` [s]."""
        nyquist = 0.5 / sample_time
        band = nyquist if self.bandwidth <= 0 else min(0.5 * math.pi * self.bandwidth, nyquist)
        return self.noise_density * math.sqrt(band)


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
    """

    body_acc: Sensor = field(default_factory=lambda: Sensor(ADXL357_NOISE_DENSITY, 0.0, 1000.0))
    wheel_acc: Sensor = field(default_factory=lambda: Sensor(ADXL357_NOISE_DENSITY, 0.0, 1000.0))
    deflection: Sensor = field(default_factory=lambda: Sensor(5e-7, 0.0, 1000.0))
    sample_time: float = 1e-3
    seed: int = 0

    def __post_init__(self) -> None:
        for name in SENSOR_CHANNELS:
            if not isinstance(getattr(self, name), Sensor):
                raise ParameterError(f"`{name}` must be a Sensor (got {type(getattr(self, name)).__name__})")
        _number("", "sample_time", self.sample_time, positive=True)
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ParameterError(f"`seed` must be a non-negative integer (got {self.seed!r})")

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
            out[name] = {f"noise_density_{unit}_per_sqrt_hz": s.noise_density, f"bias_{unit}": s.bias,
                         "bandwidth_hz": s.bandwidth, f"noise_std_{unit}": std, "source": s.source}
        return out


def load_sensors(path: str | Path) -> SensorSet:
    """Read a sensor file (TOML).

    Layout: top-level ``sample_time`` [s] and ``seed``; one table per channel
    of :data:`SENSOR_CHANNELS` with ``noise_density``, ``bias``, ``bandwidth``
    and an optional ``source``. Missing channels take the defaults of
    :class:`SensorSet`.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ParameterError
        An unknown key, a non-numeric or out-of-range value; the message names
        the file and the key.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"sensor file {str(path)!r} does not exist")
    try:
        from .._files import read_text
        data = tomllib.loads(read_text(path, "sensor file"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not a valid TOML sensor file ({exc})") from None
    known_top = set(SENSOR_CHANNELS) | {"sample_time", "seed"}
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
        for key in ("noise_density", "bias", "bandwidth"):
            if key in table:
                values[key] = _number(f"{path}: [{name}] ", key, table[key],
                                      nonneg=key != "bias")
        values["source"] = str(table.get("source", ""))
        kw[name] = Sensor(**values)
    try:
        return SensorSet(**kw)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None
