"""Vehicle files (TOML): load a :class:`~.params.VehicleModel` and its road options.

Keys carry their SI unit (as the study files do)::

    [vehicle]
    kind = "full"                    # "quarter" | "half" | "full"
    sprung_mass_kg = 1400.0
    pitch_inertia_kg_m2 = 2400.0     # half, full
    roll_inertia_kg_m2 = 500.0       # full
    front_axle_to_cg_m = 1.2         # half, full
    rear_axle_to_cg_m = 1.5          # half, full
    track_width_m = 1.55             # full
    seat_x_m = 0.2                   # optional: driver seat from the CG (forward)
    seat_y_m = 0.37                  # optional: (left); default the CG
    tyre = "linear"                  # optional: "linear" (Eq. 3, default) | "unilateral"

    [front]                          # [rear] likewise (half, full)
    unsprung_mass_kg = 40.0
    spring_N_m = 25000.0
    damping_N_s_m = 1500.0           # c_s beside the MR damper (0: none)
    tire_N_m = 200000.0
    anti_roll_N_m = 12000.0          # full only
    damper = "damper.toml"           # optional: damper file (relative to this file)
    delay_ms = 28.0                  # optional: this axle's actuator delay
    rise_t95_ms = 21.0               # optional: current lag, 95 % rise time
    fall_t95_ms = 27.0               # optional: 95 % fall time
    tire_damping_N_s_m = 0.0         # optional: tyre damping c_t (default 0, as Table 3)

    [stops]                          # optional: travel stops of every corner
    free_travel_compression_m = 0.07 # free travel from the static equilibrium
    free_travel_rebound_m = 0.08
    stiffness_N_m = 0.0              # stop force stiffness d + progression d^3
    progression_N_m3 = 2e8           # at the penetration d beyond the free travel

    [rear.stops]                     # optional: this axle's own stops (same keys)

    [road]                           # optional
    tracks = "independent"           # "identical" | "independent" | "coherent"
    side = "both"                    # "both" | "left" | "right"

For ``kind = "quarter"`` only ``sprung_mass_kg`` and ``[front]`` are used (the
quarter car of Eq. 3). Unknown keys and tables are refused by name.
``tyre``, ``tire_damping_N_s_m`` and the stops act on the plant and on the
corner quarter cars the laws predict with and the observers are designed on
(:func:`.model.corner_quarter_cars`).
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from .._validate import plausible
from ..errors import ParameterError
from ..params import TIRE_CONTACTS, Actuator, SigmoidDamper, TravelStops
from .params import KINDS, Corner, VehicleModel
from .roads import SIDES, TRACK_MODELS

__all__ = ["VehicleFile", "load_vehicle", "parse_vehicle", "VEHICLE_KEYS", "AXLE_KEYS", "ROAD_KEYS"]

VEHICLE_KEYS = ("kind", "sprung_mass_kg", "pitch_inertia_kg_m2", "roll_inertia_kg_m2", "front_axle_to_cg_m",
                "rear_axle_to_cg_m", "track_width_m", "seat_x_m", "seat_y_m", "tyre")
AXLE_KEYS = ("unsprung_mass_kg", "spring_N_m", "damping_N_s_m", "tire_N_m", "anti_roll_N_m", "damper",
             "delay_ms", "rise_t95_ms", "fall_t95_ms", "tire_damping_N_s_m", "stops")
ROAD_KEYS = ("tracks", "side")
_TABLES = ("vehicle", "front", "rear", "road", "stops")
#: [vehicle] keys that only some kinds read (a quarter car has no pitch, a half car no roll).
_KIND_KEYS = {"pitch_inertia_kg_m2": ("half", "full"), "front_axle_to_cg_m": ("half", "full"),
              "rear_axle_to_cg_m": ("half", "full"), "seat_x_m": ("half", "full"),
              "roll_inertia_kg_m2": ("full",), "track_width_m": ("full",), "seat_y_m": ("full",)}
_REQUIRED_AXLE = ("unsprung_mass_kg", "spring_N_m", "damping_N_s_m", "tire_N_m")
_REQUIRED_BODY = {"quarter": ("sprung_mass_kg",),
                  "half": ("sprung_mass_kg", "pitch_inertia_kg_m2", "front_axle_to_cg_m", "rear_axle_to_cg_m"),
                  "full": ("sprung_mass_kg", "pitch_inertia_kg_m2", "roll_inertia_kg_m2", "front_axle_to_cg_m",
                           "rear_axle_to_cg_m", "track_width_m")}


@dataclass(frozen=True)
class VehicleFile:
    """A loaded vehicle file.

    Attributes
    ----------
    vehicle : VehicleModel
        The car, with every corner's damper; actuators carry the file's
        delays (0 where ``delay_ms`` is absent) and lags.
    axle_delay_s : dict
        ``{"front": s or None, "rear": s or None}``: the delays the file
        fixes (None: the caller's, e.g. ``--delay-ms``).
    tracks, side : str
        Road options (:class:`~.roads.VehicleRoad`).
    path : str
    """

    vehicle: VehicleModel
    axle_delay_s: dict
    tracks: str
    side: str
    path: str

    @property
    def plant(self) -> dict:
        """The front corner's ``tire_contact``, ``tire_damping`` and ``stops``
        (keyword arguments of :class:`~mrsuspension.params.Vehicle`)."""
        c = self.vehicle.corners[0]
        return {"tire_contact": c.tire_contact, "tire_damping": c.tire_damping, "stops": c.stops}

    def with_delay(self, delay: float, *, max_delay: float = 0.1, reading: str = "current") -> VehicleModel:
        """The vehicle with ``delay`` [s] on every axle whose delay the file does not fix,
        read as ``reading`` (:class:`~mrsuspension.params.Actuator`: "current" or "force")."""
        v = self.vehicle
        corners = []
        for name, c in zip(v.corner_names, v.corners):
            fixed = self.axle_delay_s["front" if name.startswith("front") else "rear"]
            d = delay if fixed is None else fixed
            md = max(max_delay, d + 0.01)
            corners.append(c.with_(actuator=Actuator(delay=d, max_delay=md, reading=reading,
                                                     rise_time_constant=c.actuator.rise_time_constant,
                                                     fall_time_constant=c.actuator.fall_time_constant)))
        return v.with_(corners=tuple(corners))


def _number(table: str, key: str, value, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"`[{table}] {key}` must be a number (got {value!r})")
    v = float(value)
    if v != v or v in (float("inf"), float("-inf")) or v < 0 or (positive and v == 0):
        raise ParameterError(f"`[{table}] {key}` must be a {'positive' if positive else 'non-negative'} "
                             f"finite number (got {value!r})")
    return v


def _signed(table: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value \
            or value in (float("inf"), float("-inf")):
        raise ParameterError(f"`[{table}] {key}` must be a finite number (got {value!r})")
    return float(value)


def _refuse_unknown(table: str, data: dict, known: tuple) -> None:
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ParameterError(f"unknown key(s) {', '.join(repr(k) for k in unknown)} in [{table}]; "
                             f"known: {', '.join(known)}")


def _stops(table: str, data) -> TravelStops:
    if not isinstance(data, dict):
        raise ParameterError(f"[{table}] must be a table of keys")
    try:
        return TravelStops.from_dict(data)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"[{table}]: {exc}") from None


def _axle(name: str, data: dict, base_dir: Path, default_damper: SigmoidDamper, kind: str,
          tyre: str = "linear", stops: TravelStops | None = None) -> tuple[Corner, float | None]:
    if not isinstance(data, dict):
        raise ParameterError(f"[{name}] must be a table of keys")
    _refuse_unknown(name, data, AXLE_KEYS)
    missing = [k for k in _REQUIRED_AXLE if k not in data]
    if missing:
        raise ParameterError(f"[{name}] is missing {', '.join(missing)}")
    damper = default_damper
    if "damper" in data:
        if not isinstance(data["damper"], str):
            raise ParameterError(f"`[{name}] damper` must be a damper file path (got {data['damper']!r})")
        from ..lab import load_damper
        p = Path(data["damper"])
        damper = load_damper(p if p.is_absolute() else base_dir / p)
    delay = None
    if "delay_ms" in data:
        delay = _number(name, "delay_ms", data["delay_ms"]) / 1000.0
    rise, fall = (plausible(f"[{name}] {k}", _number(name, k, data.get(k, 0.0)), "delay_ms") / 1000.0
                  for k in ("rise_t95_ms", "fall_t95_ms"))
    d = delay or 0.0
    try:
        act = Actuator.from_response_times(rise, fall, delay=d, max_delay=max(0.1, d + 0.01))
    except ValueError as exc:
        raise ParameterError(f"[{name}]: {exc}") from None
    if "stops" in data:
        stops = _stops(f"{name}.stops", data["stops"])
    corner = Corner(unsprung_mass=_number(name, "unsprung_mass_kg", data["unsprung_mass_kg"], positive=True),
                    spring_stiffness=_number(name, "spring_N_m", data["spring_N_m"], positive=True),
                    passive_damping=_number(name, "damping_N_s_m", data["damping_N_s_m"]),
                    tire_stiffness=_number(name, "tire_N_m", data["tire_N_m"], positive=True),
                    damper=damper, actuator=act,
                    tire_damping=_number(name, "tire_damping_N_s_m", data.get("tire_damping_N_s_m", 0.0)),
                    tire_contact=tyre, stops=stops)
    return corner, delay


def parse_vehicle(data: dict, *, base_dir: str | Path = ".", damper: SigmoidDamper | None = None,
                  path: str = "<mapping>") -> VehicleFile:
    """Build a :class:`VehicleFile` from a parsed TOML mapping (module docstring)."""
    if not isinstance(data, dict):
        raise ParameterError("a vehicle file must hold tables [vehicle], [front], ...")
    _refuse_unknown("file", data, _TABLES)
    if "vehicle" not in data or not isinstance(data["vehicle"], dict):
        raise ParameterError("the vehicle file needs a [vehicle] table with `kind` and `sprung_mass_kg`")
    veh = data["vehicle"]
    _refuse_unknown("vehicle", veh, VEHICLE_KEYS)
    kind = veh.get("kind")
    if kind not in KINDS:
        raise ParameterError(f"`[vehicle] kind` must be one of {', '.join(KINDS)} (got {kind!r})")
    missing = [k for k in _REQUIRED_BODY[kind] if k not in veh]
    if missing:
        raise ParameterError(f"[vehicle] of kind {kind!r} is missing {', '.join(missing)}")
    for key, kinds in _KIND_KEYS.items():
        if key in veh and kind not in kinds:
            raise ParameterError(f"`[vehicle] {key}` belongs to a {' or '.join(kinds)} car, not to kind = "
                                 f"{kind!r}; remove it or change `kind`")
    if "front" not in data:
        raise ParameterError("the vehicle file needs a [front] table")
    if kind != "quarter" and "rear" not in data:
        raise ParameterError(f"a {kind} car needs a [rear] table")
    if kind == "quarter" and "rear" in data:
        raise ParameterError("a quarter car has one corner, its [front] table: remove the [rear] table "
                             "or change `[vehicle] kind`")
    base_dir = Path(base_dir)
    dmp = damper or SigmoidDamper()
    tyre = veh.get("tyre", "linear")
    if tyre not in TIRE_CONTACTS:
        raise ParameterError(f"`[vehicle] tyre` must be one of {', '.join(TIRE_CONTACTS)} (got {tyre!r})")
    stops = _stops("stops", data["stops"]) if "stops" in data else None
    front, fd = _axle("front", data["front"], base_dir, dmp, kind, tyre, stops)
    rear, rd = (None, None) if kind == "quarter" else _axle("rear", data["rear"], base_dir, dmp, kind, tyre, stops)
    arb = (0.0, 0.0)
    if kind == "full":
        arb = tuple(_number(t, "anti_roll_N_m", data[t].get("anti_roll_N_m", 0.0)) for t in ("front", "rear"))
    else:
        for t in ("front",) if kind == "quarter" else ("front", "rear"):
            if data[t].get("anti_roll_N_m", 0.0):
                raise ParameterError(f"`[{t}] anti_roll_N_m` needs kind = 'full' (a {kind} car has no "
                                     "left/right pair); remove it")

    def num(key, positive=True):
        return _number("vehicle", key, veh[key], positive=positive) if key in veh else 0.0

    seat = tuple(_signed("vehicle", k, veh.get(k, 0.0)) for k in ("seat_x_m", "seat_y_m"))
    vehicle = VehicleModel.from_axles(
        kind, sprung_mass=num("sprung_mass_kg"), front=front, rear=rear,
        pitch_inertia=num("pitch_inertia_kg_m2") if kind != "quarter" else 0.0,
        roll_inertia=num("roll_inertia_kg_m2") if kind == "full" else 0.0,
        front_axle_to_cg=num("front_axle_to_cg_m") if kind != "quarter" else 0.0,
        rear_axle_to_cg=num("rear_axle_to_cg_m") if kind != "quarter" else 0.0,
        track_width=num("track_width_m") if kind == "full" else 0.0, anti_roll=arb,
        seat_position=seat if kind != "quarter" else (0.0, 0.0))
    road = data.get("road", {})
    if not isinstance(road, dict):
        raise ParameterError("[road] must be a table of keys")
    _refuse_unknown("road", road, ROAD_KEYS)
    tracks = road.get("tracks", "independent" if kind == "full" else "identical")
    side = road.get("side", "both")
    if tracks not in TRACK_MODELS:
        raise ParameterError(f"`[road] tracks` must be one of {', '.join(TRACK_MODELS)} (got {tracks!r})")
    if side not in SIDES:
        raise ParameterError(f"`[road] side` must be one of {', '.join(SIDES)} (got {side!r})")
    if kind != "full" and side != "both":
        # (tracks is read as the one track there: every left/right rule gives it.)
        raise ParameterError(f"`[road] side` = {side!r} puts the road under one side of a full car; a {kind} "
                             "car runs on one track: remove it (or give side = 'both')")
    return VehicleFile(vehicle=vehicle, axle_delay_s={"front": fd, "rear": rd}, tracks=tracks, side=side,
                       path=path)


def load_vehicle(path: str | Path, *, damper: SigmoidDamper | None = None) -> VehicleFile:
    """Read a vehicle TOML file (module docstring).

    Parameters
    ----------
    path : str or Path
    damper : SigmoidDamper, optional
        The damper of the axles without a ``damper`` file (default Table 3).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ParameterError
        For invalid TOML, unknown keys or invalid values (the message names the key).
    """
    from .._files import require_file
    path = require_file(path, "vehicle file")
    try:
        from .._files import read_text
        data = tomllib.loads(read_text(path, "vehicle file"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not a valid TOML vehicle file ({exc})") from None
    try:
        return parse_vehicle(data, base_dir=path.parent, damper=damper, path=str(path))
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") if not str(exc).startswith(str(path)) else exc from None
