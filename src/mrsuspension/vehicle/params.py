"""Vehicle parameter sets: a rigid body on one, two or four corners.

* :class:`Corner` -- one suspension corner: unsprung mass, spring, c_s, tyre,
  its own MR damper (:class:`~mrsuspension.params.SigmoidDamper`, Eq. 1-2 of
  Zhu et al. 2022) and its own actuator delay/lag
  (:class:`~mrsuspension.params.Actuator`), and the plant's tyre contact,
  tyre damping and travel stops (as :class:`~mrsuspension.params.Vehicle`).
* :class:`VehicleModel` -- ``kind`` "quarter" (1 corner, the car of Eq. 3),
  "half" (heave + pitch, corners front, rear; 4 DOF) or "full" (heave, pitch,
  roll, corners front_left, front_right, rear_left, rear_right; 7 DOF), with
  anti-roll bars per axle on the full car.

Axes follow ISO 8855: x forward, y left, z up. Pitch ``theta`` is positive
nose down, roll ``phi`` positive left side up, so the body height above
corner i at (x_i, y_i) from the centre of gravity is
``z_i = z - x_i theta + y_i phi`` (small angles). The front axle is at
x = +a, the rear at x = -b.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from .._validate import nonnegative, numbers_as_float, plausible
from ..errors import ParameterError
from ..params import TIRE_CONTACTS, Actuator, SigmoidDamper, TravelStops, Vehicle

__all__ = ["Corner", "VehicleModel", "KINDS", "CORNER_NAMES", "BODY_DOFS", "GRAVITY"]

#: Standard gravity [m/s^2] (the value of :attr:`mrsuspension.params.Vehicle.static_tire_load`).
GRAVITY = 9.81

KINDS = ("quarter", "half", "full")

#: Corner order of each kind (the order of every per-corner array).
CORNER_NAMES = {
    "quarter": ("front",),
    "half": ("front", "rear"),
    "full": ("front_left", "front_right", "rear_left", "rear_right"),
}

#: Body degrees of freedom of each kind.
BODY_DOFS = {"quarter": ("heave",), "half": ("heave", "pitch"), "full": ("heave", "pitch", "roll")}


def _check(fn, *args):
    try:
        return fn(*args)
    except (TypeError, ValueError) as exc:
        raise ParameterError(str(exc)) from None


@dataclass(frozen=True)
class Corner:
    """One suspension corner, SI units.

    Parameters
    ----------
    unsprung_mass : float
        Wheel, hub and brake mass m_t [kg].
    spring_stiffness : float
        Spring rate at the wheel k [N/m].
    passive_damping : float
        c_s beside the MR damper [N s/m]; 0 for the MR damper alone.
    tire_stiffness : float
        Vertical tyre rate k_t [N/m].
    damper : SigmoidDamper
        This corner's MR damper (Eq. 1-2).
    actuator : Actuator
        This corner's delay, its reading (the coil current arrives late, or
        the force of Eq. 3 literally) and current lag.
    tire_damping : float
        Tyre damping c_t [N s/m]; 0 as in Table 3 (default).
    tire_contact : {"linear", "unilateral"}
        The tyre reading of :class:`~mrsuspension.params.Vehicle`: linear
        (Eq. 3, default) or unilateral (the total tyre force, static load
        included, cannot pull: the wheel flies when it reaches zero).
    stops : TravelStops, optional
        This corner's compression and rebound stops (none by default).

    The laws, their predictors and the observers design with the corner's
    quarter car (:func:`.model.corner_quarter_cars`), these three fields
    included, as on the quarter car.
    """

    unsprung_mass: float = 40.0
    spring_stiffness: float = 20_000.0
    passive_damping: float = 1317.0
    tire_stiffness: float = 220_000.0
    damper: SigmoidDamper = field(default_factory=SigmoidDamper)
    actuator: Actuator = field(default_factory=Actuator)
    tire_damping: float = 0.0
    tire_contact: Literal["linear", "unilateral"] = "linear"
    stops: TravelStops | None = None

    def __post_init__(self) -> None:
        numbers_as_float(self)
        for name, kind in (("unsprung_mass", "unsprung_mass"), ("spring_stiffness", "stiffness"),
                           ("tire_stiffness", "stiffness"), ("passive_damping", "damping"),
                           ("tire_damping", "damping")):
            _check(plausible, name, getattr(self, name), kind)
        if self.tire_contact not in TIRE_CONTACTS:
            raise ParameterError(f"`tire_contact` (tyre) must be one of {', '.join(TIRE_CONTACTS)} "
                                 f"(got {self.tire_contact!r})")
        if self.stops is not None and not isinstance(self.stops, TravelStops):
            if isinstance(self.stops, dict):
                object.__setattr__(self, "stops", TravelStops.from_dict(self.stops))
            else:
                raise ParameterError(f"`stops` must be TravelStops or a [stops] table (got {self.stops!r})")
        if not isinstance(self.damper, SigmoidDamper):
            raise ParameterError(f"`damper` must be a SigmoidDamper (got {type(self.damper).__name__})")
        if not isinstance(self.actuator, Actuator):
            raise ParameterError(f"`actuator` must be an Actuator (got {type(self.actuator).__name__})")

    def with_(self, **changes) -> "Corner":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class VehicleModel:
    """A rigid body on 1, 2 or 4 corners (see the module docstring for axes).

    Parameters
    ----------
    kind : {"quarter", "half", "full"}
    sprung_mass : float
        Body mass m [kg] (for the quarter car: m_b of Eq. 3).
    corners : tuple of Corner
        One per corner in :data:`CORNER_NAMES` order.
    pitch_inertia : float
        I_y about the lateral axis through the centre of gravity [kg m^2]
        (half, full).
    roll_inertia : float
        I_x about the longitudinal axis [kg m^2] (full).
    front_axle_to_cg, rear_axle_to_cg : float
        a and b [m] (half, full); wheelbase L = a + b.
    track_width : float
        Lateral distance between the left and right wheels [m] (full).
    anti_roll : (float, float)
        Anti-roll bar rate of the front and rear axle at the wheel [N/m]
        (full): a stroke difference Delta between the axle's two corners
        loads them with +-k_arb Delta.
    seat_position : (float, float)
        Driver seat point (x, y) from the centre of gravity [m], for the ISO
        2631-1 a_v; default the centre of gravity.
    """

    kind: Literal["quarter", "half", "full"] = "quarter"
    sprung_mass: float = 320.0
    corners: tuple = (Corner(),)
    pitch_inertia: float = 0.0
    roll_inertia: float = 0.0
    front_axle_to_cg: float = 0.0
    rear_axle_to_cg: float = 0.0
    track_width: float = 0.0
    anti_roll: tuple = (0.0, 0.0)
    seat_position: tuple = (0.0, 0.0)

    def __post_init__(self) -> None:
        numbers_as_float(self)
        if self.kind not in KINDS:
            raise ParameterError(f"`kind` must be one of {', '.join(KINDS)} (got {self.kind!r})")
        _check(plausible, "sprung_mass", self.sprung_mass, "sprung_mass")
        corners = tuple(self.corners)
        n = len(CORNER_NAMES[self.kind])
        if len(corners) != n or not all(isinstance(c, Corner) for c in corners):
            raise ParameterError(f"`corners` of a {self.kind} car must be {n} Corner objects "
                                 f"({', '.join(CORNER_NAMES[self.kind])}); got {len(corners)}")
        object.__setattr__(self, "corners", corners)
        if self.kind in ("half", "full"):
            _check(plausible, "pitch_inertia", self.pitch_inertia, "inertia")
            _check(plausible, "front_axle_to_cg", self.front_axle_to_cg, "length")
            _check(plausible, "rear_axle_to_cg", self.rear_axle_to_cg, "length")
        if self.kind == "full":
            _check(plausible, "roll_inertia", self.roll_inertia, "inertia")
            _check(plausible, "track_width", self.track_width, "length")
        arb = tuple(float(_check(nonnegative, "anti_roll", v, "N/m")) for v in self.anti_roll)
        for v in arb:
            if v:
                _check(plausible, "anti_roll", v, "stiffness")
        if len(arb) != 2:
            raise ParameterError("`anti_roll` must be (front, rear) in N/m")
        if self.kind != "full" and any(arb):
            raise ParameterError(f"`anti_roll` needs kind = 'full' (a {self.kind} car has no left/right pair)")
        object.__setattr__(self, "anti_roll", arb)
        seat = tuple(float(_check(plausible, "seat_position", v, "position")) for v in self.seat_position)
        if len(seat) != 2:
            raise ParameterError("`seat_position` must be (x, y) in m")
        object.__setattr__(self, "seat_position", seat)

    # -- construction --------------------------------------------------------
    @classmethod
    def quarter(cls, vehicle: Vehicle | None = None, damper: SigmoidDamper | None = None,
                actuator: Actuator | None = None) -> "VehicleModel":
        """The quarter car of Eq. 3 (Table 3 by default) as a one-corner vehicle."""
        v = vehicle or Vehicle()
        c = Corner(v.unsprung_mass, v.spring_stiffness, v.passive_damping, v.tire_stiffness,
                   damper or SigmoidDamper(), actuator or Actuator(), tire_damping=v.tire_damping,
                   tire_contact=v.tire_contact, stops=v.stops)
        return cls(kind="quarter", sprung_mass=v.sprung_mass, corners=(c,))

    @classmethod
    def from_axles(cls, kind: str, *, sprung_mass: float, front: Corner, rear: Corner | None = None,
                   pitch_inertia: float = 0.0, roll_inertia: float = 0.0, front_axle_to_cg: float = 0.0,
                   rear_axle_to_cg: float = 0.0, track_width: float = 0.0,
                   anti_roll: tuple = (0.0, 0.0), seat_position: tuple = (0.0, 0.0)) -> "VehicleModel":
        """Corners from one front and one rear :class:`Corner` (left = right on the full car)."""
        if kind not in KINDS:
            raise ParameterError(f"`kind` must be one of {', '.join(KINDS)} (got {kind!r})")
        if kind != "quarter" and rear is None:
            raise ParameterError(f"a {kind} car needs a `rear` corner")
        corners = {"quarter": (front,), "half": (front, rear), "full": (front, front, rear, rear)}[kind]
        return cls(kind=kind, sprung_mass=sprung_mass, corners=corners, pitch_inertia=pitch_inertia,
                   roll_inertia=roll_inertia, front_axle_to_cg=front_axle_to_cg,
                   rear_axle_to_cg=rear_axle_to_cg, track_width=track_width, anti_roll=anti_roll,
                   seat_position=seat_position)

    def with_(self, **changes) -> "VehicleModel":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def with_plant(self, **changes) -> "VehicleModel":
        """A copy with ``tire_contact``, ``tire_damping`` and/or ``stops`` set on every corner."""
        unknown = sorted(set(changes) - {"tire_contact", "tire_damping", "stops"})
        if unknown:
            raise ParameterError(f"`with_plant` sets tire_contact, tire_damping and stops (got {unknown})")
        return self.with_(corners=tuple(c.with_(**changes) for c in self.corners))

    # -- geometry ------------------------------------------------------------
    @property
    def corner_names(self) -> tuple[str, ...]:
        return CORNER_NAMES[self.kind]

    @property
    def body_dofs(self) -> tuple[str, ...]:
        return BODY_DOFS[self.kind]

    @property
    def n_corners(self) -> int:
        return len(self.corners)

    @property
    def n_body(self) -> int:
        return len(self.body_dofs)

    @property
    def wheelbase(self) -> float:
        """L = a + b [m] (0 for the quarter car)."""
        return self.front_axle_to_cg + self.rear_axle_to_cg

    @property
    def body_inertia(self) -> np.ndarray:
        """Diagonal of the body mass matrix [kg, kg m^2, kg m^2] in :attr:`body_dofs` order."""
        return np.array([self.sprung_mass, self.pitch_inertia, self.roll_inertia][: self.n_body])

    def corner_positions(self) -> np.ndarray:
        """(n_corners, 2) corner positions (x, y) from the centre of gravity [m]."""
        a, b, w = self.front_axle_to_cg, self.rear_axle_to_cg, 0.5 * self.track_width
        return {"quarter": np.array([[0.0, 0.0]]),
                "half": np.array([[a, 0.0], [-b, 0.0]]),
                "full": np.array([[a, w], [a, -w], [-b, w], [-b, -w]])}[self.kind]

    def corner_map(self) -> np.ndarray:
        """T (n_corners, n_body): body height above corner i is ``T[i] @ [z, theta, phi]``."""
        pos = self.corner_positions()
        cols = [np.ones(len(pos)), -pos[:, 0], pos[:, 1]]
        return np.column_stack(cols[: self.n_body])

    def partners(self) -> np.ndarray:
        """Anti-roll bar partner of each corner (itself where there is no bar)."""
        return {"quarter": np.array([0]), "half": np.array([0, 1]),
                "full": np.array([1, 0, 3, 2])}[self.kind]

    def corner_anti_roll(self) -> np.ndarray:
        """Anti-roll bar rate seen by each corner [N/m]."""
        if self.kind != "full":
            return np.zeros(self.n_corners)
        f, r = self.anti_roll
        return np.array([f, f, r, r])

    def is_front(self) -> np.ndarray:
        """True for the front corners (the quarter car's one corner is a front corner)."""
        return np.array([name.startswith("front") for name in self.corner_names])
