"""Frozen, validated parameter sets in SI units.

* :class:`Vehicle` -- the quarter car of Table 3 of Zhu et al. (2022).
* :class:`SigmoidDamper` -- the Sigmoid MR-damper model of Eq. 1-2 with the
  coefficients of Table 3.
* :class:`Actuator` -- where and how the damper's delay acts (Section IV,
  Tables 1-2, docs/errata.md §2–3).

Every class validates itself in ``__post_init__`` and raises ``ValueError``
naming the field; none uses ``assert``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from .errors import ParameterError, ParameterTypeError
from ._validate import finite, nonnegative, numbers_as_float, plausible, positive

__all__ = ["Vehicle", "TravelStops", "SigmoidDamper", "Actuator", "LN20", "SIGMOID_FIELDS", "TIRE_CONTACTS",
           "GRAVITY"]

_VEHICLE_UNITS = {"sprung_mass": "kg", "unsprung_mass": "kg", "spring_stiffness": "N_per_m",
                  "tire_stiffness": "N_per_m", "passive_damping": "Ns_per_m", "tire_damping": "Ns_per_m"}
#: Standard gravity [m/s^2] of the static loads.
GRAVITY = 9.81
#: Tyre readings: ``linear`` (the paper's Eq. 3: the tyre also pulls) and
#: ``unilateral`` (the tyre only pushes: the wheel flies when its force reaches zero).
TIRE_CONTACTS = ("linear", "unilateral")
_STOP_KEYS = {"free_travel_compression_m": "free_travel_compression", "free_travel_rebound_m": "free_travel_rebound",
              "stiffness_N_m": "stiffness", "progression_N_m3": "progression"}
#: Unit suffix of each Eq. 1-2 parameter in JSON, damper files and study files.
SIGMOID_UNITS = {"a": "s_per_m", "k0": "per_s", "f0": "N", "b1": "N_per_A", "b2": "Ns_per_m_per_A",
                 "c1": "N", "c2": "Ns_per_m", "max_current": "A"}
#: Largest plausible damper delay [s]: MR dampers respond within tens of ms (Section IV,
#: Tables 1-2: at most 28 ms); beyond 1 s the value is a unit slip (ms given as s).
MAX_PLAUSIBLE_DELAY = 1.0
_ACTUATOR_UNITS = {"delay": "s", "rise_time_constant": "s", "fall_time_constant": "s", "max_delay": "s"}

#: The numeric parameters of Eq. 1-2 in the order of the parameter vector.
SIGMOID_FIELDS = ("a", "k0", "f0", "b1", "b2", "c1", "c2", "max_current")

#: ln 20: a first-order lag reaches 95 % of a step after T * ln 20 (docs/errata.md §3).
LN20 = math.log(20.0)


@dataclass(frozen=True)
class TravelStops:
    """Compression and rebound stops of the suspension, SI units.

    The suspension travels freely for ``free_travel_compression`` (towards
    the wheel) and ``free_travel_rebound`` (away from it) from the static
    equilibrium; beyond, an elastomer stop adds the progressive force
    ``stiffness d + progression d^3`` at the penetration ``d`` [m],
    resisting the motion (compression stop: pushes the body up; rebound
    stop: pulls it down).

    Parameters
    ----------
    free_travel_compression, free_travel_rebound : float
        Free travel [m] from the static equilibrium (> 0).
    stiffness : float
        Initial stop stiffness [N/m] (>= 0).
    progression : float
        Cubic progression [N/m^3] (>= 0).
    """

    free_travel_compression: float
    free_travel_rebound: float
    stiffness: float
    progression: float = 0.0

    def __post_init__(self) -> None:
        numbers_as_float(self)
        positive("free_travel_compression", self.free_travel_compression, "m")
        positive("free_travel_rebound", self.free_travel_rebound, "m")
        nonnegative("stiffness", self.stiffness, "N/m")
        nonnegative("progression", self.progression, "N/m^3")
        if self.free_travel_compression > 1.0 or self.free_travel_rebound > 1.0:
            raise ParameterError("stop free travel beyond 1 m is a unit slip: give metres, e.g. 0.07 for 70 mm")

    def to_dict(self) -> dict:
        """The ``[stops]`` table: unit-named keys (``free_travel_compression_m``, ...)."""
        return {key: getattr(self, name) for key, name in _STOP_KEYS.items()}

    @classmethod
    def from_dict(cls, data: dict) -> "TravelStops":
        """Build from a ``[stops]`` table (:meth:`to_dict` keys), refusing unknown or missing keys by name."""
        if not isinstance(data, dict):
            raise ParameterTypeError(f"`stops` must be a table of {sorted(_STOP_KEYS)} (got {data!r})")
        unknown = sorted(set(data) - set(_STOP_KEYS))
        if unknown:
            raise ParameterError(f"unknown [stops] key(s) {unknown}; known: {sorted(_STOP_KEYS)}")
        missing = [k for k in _STOP_KEYS if k not in data and k != "progression_N_m3"]
        if missing:
            raise ParameterError(f"[stops] is missing {', '.join(missing)}")
        kw = {}
        for key, value in data.items():
            if isinstance(value, (str, bool)) or not isinstance(value, (int, float)):
                raise ParameterTypeError(f"[stops] `{key}` must be a number (got {value!r})")
            kw[_STOP_KEYS[key]] = float(value)
        return cls(**kw)


@dataclass(frozen=True)
class Vehicle:
    """Quarter-car parameters (Table 3 of the paper), SI units.

    Parameters
    ----------
    sprung_mass : float
        m_b [kg]. Table 3: 320 kg.
    unsprung_mass : float
        m_t [kg]. Table 3: 40 kg.
    spring_stiffness : float
        k_b [N/m]. Table 3: 20 kN/m.
    tire_stiffness : float
        k_t [N/m]. Table 3: 220 kN/m.
    passive_damping : float
        c_s [N s/m]. Table 3: 1317 N s/m. May be zero (MR damper alone).
    tire_damping : float
        c_t [N s/m] of the tyre. Table 3 has none: 0.
    tire_contact : {"linear", "unilateral"}
        ``"linear"`` (the paper's Eq. 3, default): the tyre force
        k_t (z_r - z_t) acts with either sign, so the tyre also pulls the
        wheel down. ``"unilateral"``: the total tyre force
        max(0, F_static + k_t (z_r - z_t) + c_t (dz_r - dz_t)); the wheel
        flies when it reaches zero and lands again.
    stops : TravelStops, optional
        Compression and rebound stops; none in the paper (default).

    The plant steps :meth:`plant_array`; the laws' models (LQR gain,
    observer, Eq. 3 outputs) read only the first five fields
    (:meth:`as_array`).
    """

    sprung_mass: float = 320.0
    unsprung_mass: float = 40.0
    spring_stiffness: float = 20_000.0
    tire_stiffness: float = 220_000.0
    passive_damping: float = 1317.0
    tire_damping: float = 0.0
    tire_contact: Literal["linear", "unilateral"] = "linear"
    stops: TravelStops | None = None

    def __post_init__(self) -> None:
        numbers_as_float(self)
        for name, unit in (("sprung_mass", "kg"), ("unsprung_mass", "kg"),
                           ("spring_stiffness", "N/m"), ("tire_stiffness", "N/m")):
            positive(name, getattr(self, name), unit)
        nonnegative("passive_damping", self.passive_damping, "N s/m")
        nonnegative("tire_damping", self.tire_damping, "N s/m")
        # The plausibility limits the vehicle files and the half and full cars' corners use
        # (a unit slip, 3.2e8 kg for 320 kg, is refused here as there).
        for name, kind in (("sprung_mass", "sprung_mass"), ("unsprung_mass", "unsprung_mass"),
                           ("spring_stiffness", "stiffness"), ("tire_stiffness", "stiffness"),
                           ("passive_damping", "damping"), ("tire_damping", "damping")):
            plausible(name, getattr(self, name), kind)
        if self.tire_contact not in TIRE_CONTACTS:
            raise ParameterError(f"`tire_contact` (tyre) must be 'linear' or 'unilateral' (got {self.tire_contact!r})")
        if self.stops is not None and not isinstance(self.stops, TravelStops):
            if isinstance(self.stops, dict):
                object.__setattr__(self, "stops", TravelStops.from_dict(self.stops))
            else:
                raise ParameterTypeError(f"`stops` must be TravelStops or a [stops] table (got {self.stops!r})")

    @property
    def static_tire_load(self) -> float:
        """Static tyre load (m_b + m_t) g [N], g = 9.81 m/s^2."""
        return (self.sprung_mass + self.unsprung_mass) * GRAVITY

    def to_dict(self) -> dict:
        """Parameters under unit-named keys (``sprung_mass_kg``, ...), as in JSON and study files."""
        out = {f"{name}_{unit}": getattr(self, name) for name, unit in _VEHICLE_UNITS.items()}
        out["tire_contact"] = self.tire_contact
        out["stops"] = None if self.stops is None else self.stops.to_dict()
        return out

    def with_(self, **changes) -> "Vehicle":
        """Return a copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def as_array(self) -> np.ndarray:
        """The five parameters of Eq. 3 (``model.VEHICLE_FIELDS`` order): what the laws' models read."""
        return np.array([self.sprung_mass, self.unsprung_mass, self.spring_stiffness, self.tire_stiffness,
                         self.passive_damping], dtype=float)

    def plant_array(self) -> np.ndarray:
        """The vector the plant steps (``dynamics.PLANT_FIELDS`` order): :meth:`as_array`,
        then c_t, the unilateral flag (0/1), the static tyre load [N] and the stops
        (free travel in compression and rebound [m], stiffness [N/m], progression
        [N/m^3]; zero stiffness and 1 m free travel without stops)."""
        st = self.stops
        stop = (1.0, 1.0, 0.0, 0.0) if st is None else (
            st.free_travel_compression, st.free_travel_rebound, st.stiffness, st.progression)
        return np.concatenate((self.as_array(), [self.tire_damping, float(self.tire_contact == "unilateral"),
                                                 self.static_tire_load, *stop]))


@dataclass(frozen=True)
class SigmoidDamper:
    """Sigmoid MR-damper model, Eq. 1-2 of the paper, in the tanh form.

    ``F = F0(I) * tanh(a*w/2) + C0(I) * w + f0`` with ``w = xdot + k0*x``,
    ``F0 = b1*I + c1`` and ``C0 = b2*I + c2`` (Eq. 2). The exp ratio of Eq. 1,
    (1 - e^{-aw})/(1 + e^{-aw}), equals tanh(a w / 2) exactly and does not
    overflow (docs/errata.md §2).

    Parameters
    ----------
    a : float
        Pre-yield slope parameter [s/m]. Table 3: 843.72.
    k0 : float
        Hysteresis width factor [1/s]; w = xdot + k0 x is a velocity. Table 3: 0.31.
    f0 : float
        Offset force [N]. Table 3 prints "a, F0, k0 = 843.72, 6.99, 0.31"; since
        Eq. 2 makes F0 a function of current, the one Eq. 1 parameter given
        nowhere else is f0, so we read **f0 = 6.99 N** (docs/errata.md §2).
        Set ``f0=0`` for the other reading.
    b1, c1 : float
        F0 = b1 I + c1: b1 [N/A] = 119.01, c1 [N] = 40.78 (Table 3).
    b2, c2 : float
        C0 = b2 I + c2: b2 [N s/(m A)] = 451.67, c2 [N s/m] = 161.85 (Table 3).
    max_current : float
        Coil current limit I_max [A]; the paper drives 0-2 A (Section VI).
    offset : {"preload", "force"}
        How the simulator reads f0 at rest (docs/errata.md §2). Eq. 1 gives
        F = f0 at zero stroke and stroke rate, which the semi-active test
        F v >= 0 lets through. ``"preload"`` (default): f0 is a static
        preload, like a gas spring's, absorbed in the static equilibrium
        around which the car is simulated, so a car at rest stays at rest.
        ``"force"``: f0 acts as Eq. 1 prints it (a 6.99 N step at t = 0 for a
        car at rest). :meth:`as_array` always holds f0 (a rig measures the
        absolute force); :meth:`plant_array` is what the simulator uses.
    """

    a: float = 843.72
    k0: float = 0.31
    f0: float = 6.99
    b1: float = 119.01
    b2: float = 451.67
    c1: float = 40.78
    c2: float = 161.85
    max_current: float = 2.0
    offset: Literal["preload", "force"] = "preload"

    def __post_init__(self) -> None:
        numbers_as_float(self)
        if self.offset not in ("preload", "force"):
            raise ParameterError(f"`offset` must be 'preload' (f0 absorbed in the static equilibrium) "
                                 f"or 'force' (f0 acts as Eq. 1 prints it) (got {self.offset!r})")
        positive("a", self.a, "s/m")
        nonnegative("k0", self.k0, "1/s")
        finite("f0", self.f0, "N")
        for name in ("b1", "b2", "c1", "c2"):
            nonnegative(name, getattr(self, name))
        positive("max_current", self.max_current, "A")

    def as_array(self) -> np.ndarray:
        """Eq. 1-2 parameters as a float vector in ``damper.DAMPER_FIELDS`` order, f0 included."""
        return np.array([getattr(self, name) for name in SIGMOID_FIELDS], dtype=float)

    def plant_array(self) -> np.ndarray:
        """The vector the simulator (and the controllers' inverse model) uses:
        :meth:`as_array` with f0 = 0 under the ``"preload"`` reading."""
        pd = self.as_array()
        if self.offset == "preload":
            pd[SIGMOID_FIELDS.index("f0")] = 0.0
        return pd

    def to_dict(self) -> dict:
        """Parameters under unit-named keys (``a_s_per_m``, ``f0_N``, ...) and ``offset``:
        the layout of damper files and of every JSON output."""
        out = {f"{name}_{SIGMOID_UNITS[name]}": getattr(self, name) for name in SIGMOID_FIELDS}
        out["offset"] = self.offset
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "SigmoidDamper":
        """Build from a mapping of unit-named keys (:meth:`to_dict`) or field names
        (SI units), rejecting unknown keys by name."""
        by_key = {f"{name}_{unit}": name for name, unit in SIGMOID_UNITS.items()}
        by_key |= {name: name for name in SIGMOID_FIELDS} | {"offset": "offset"}
        unknown = sorted(set(data) - set(by_key))
        if unknown:
            raise ParameterError(f"unknown damper parameter(s) {unknown}; known: "
                                 f"{sorted(k for k in by_key if k not in SIGMOID_FIELDS)}")
        kw: dict = {}
        for k, v in data.items():
            name = by_key[k]
            if name in kw:
                raise ParameterError(f"damper parameter `{name}` is given twice (as {name} and with its unit)")
            if name == "offset":
                kw[name] = v
            elif isinstance(v, (str, bool)):
                raise ParameterTypeError(f"damper parameter `{k}` must be a number (got {v!r})")
            else:
                kw[name] = float(v)
        return cls(**kw)


DelayReading = Literal["current", "force"]


@dataclass(frozen=True)
class Actuator:
    """How the damper's response delay enters the loop.

    Parameters
    ----------
    delay : float
        Constant transport delay tau [s] (>= 0). The paper's worst case is 28 ms
        (Section IV).
    reading : {"current", "force"}
        ``"current"`` (default, physical): the coil current arrives late,
        F(t) = F_MRD(I(t - tau), x(t), xdot(t)). ``"force"``: the paper's Eq. 3
        literally, F_MRD(t - tau) * sgn(dz_b - dz_t) -- the force magnitude
        computed tau ago, with the direction of the present relative velocity
        (docs/errata.md §2).
    rise_time_constant, fall_time_constant : float
        Time constants [s] of an asymmetric first-order lag on the current
        (0 = no lag). Use :meth:`from_response_times` to give 95 % times.
    max_delay : float
        Length of the delay ring buffers [s]. Any delay, constant or
        time-varying, must stay at or below it.
    """

    delay: float = 0.0
    reading: DelayReading = "current"
    rise_time_constant: float = 0.0
    fall_time_constant: float = 0.0
    max_delay: float = 0.1

    def __post_init__(self) -> None:
        numbers_as_float(self)
        d = finite("delay", self.delay, "s")
        if d < 0:
            raise ParameterError(f"`delay` must be non-negative (got {d:g} s); a delay cannot be negative")
        if d > MAX_PLAUSIBLE_DELAY:
            raise ParameterError(f"`delay` = {d:g} s is implausible for a damper (the paper measures at most "
                                 f"28 ms; limit {MAX_PLAUSIBLE_DELAY:g} s): give seconds, e.g. 0.028 for 28 ms")
        positive("max_delay", self.max_delay, "s")
        if self.max_delay > 10 * MAX_PLAUSIBLE_DELAY:
            raise ParameterError(f"`max_delay` = {self.max_delay:g} s is beyond the "
                                 f"{10 * MAX_PLAUSIBLE_DELAY:g} s the delay buffers allow; give seconds")
        if d > self.max_delay:
            raise ParameterError(
                f"`delay` = {d:g} s is beyond the buffer (`max_delay` = {self.max_delay:g} s); "
                "raise `max_delay`")
        if self.reading not in ("current", "force"):
            raise ParameterError(f"`reading` must be 'current' or 'force' (got {self.reading!r})")
        nonnegative("rise_time_constant", self.rise_time_constant, "s")
        nonnegative("fall_time_constant", self.fall_time_constant, "s")

    @classmethod
    def from_response_times(cls, rise_t95: float, fall_t95: float, **kw) -> "Actuator":
        """Asymmetric lag whose 95 % response times are ``rise_t95`` and ``fall_t95`` [s].

        T = t95 / ln 20 (docs/errata.md §3). Tables 1-2 give t95 of about
        21 ms (rise) and 27 ms (fall).
        """
        rise = nonnegative("rise_t95", rise_t95, "s")
        fall = nonnegative("fall_t95", fall_t95, "s")
        return cls(rise_time_constant=rise / LN20, fall_time_constant=fall / LN20, **kw)

    def to_dict(self) -> dict:
        """Fields under unit-named keys (``delay_s``, ...), as in JSON output."""
        out = {f"{name}_{_ACTUATOR_UNITS[name]}": getattr(self, name) for name in _ACTUATOR_UNITS}
        out["reading"] = self.reading
        return out

    @property
    def has_lag(self) -> bool:
        return self.rise_time_constant > 0 or self.fall_time_constant > 0
