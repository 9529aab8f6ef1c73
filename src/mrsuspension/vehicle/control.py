"""Controllers of a vehicle: any registered law per corner, and the modal skyhook.

* :class:`PerCorner` -- one law of :mod:`mrsuspension.control` runs on every
  corner, on that corner's states: ``[z_i, s_i, dz_i, ds_i]`` with the body
  height and velocity above the corner from heave, pitch and roll
  (``z_i = T_i q``), the corner's road and its own law state. Each corner packs
  the law (``Controller.pack``) for its own quarter car
  (:func:`.model.corner_quarter_cars`: the corner's static share of the body
  on its spring, c_s, wheel and tyre), damper and actuator, so a delay-aware
  law compensates that corner's delay.
* :class:`ModalSkyhook` -- sky dampers on the body modes: the desired modal
  forces ``-c_z dz``, ``-c_theta dtheta``, ``-c_phi dphi`` are shared out to the
  corners by the minimum-norm solution of ``T^T u = C_sky dq`` (T the corner
  map; exact for the quarter and half car, least-norm over the 4 corners of
  the full car). Each corner's force goes through its own inverse damper
  model and semi-active clip.

Wheelbase preview (``preview=True`` on the scenario)
----------------------------------------------------
Each rear corner's law is given, through the preview channel of the law
interface (:mod:`mrsuspension.control.preview`), the window of road heights
its wheel meets over the next L / v: the road the front wheel on the same
side has already passed (at 20 m/s and L = 2.7 m, 135 controller samples).
Its road "now" stays its own. The laws that read the window (``pred_lqr``
and the other predictor laws over the delay, ``mpc`` over its horizon)
use it; the others are unchanged. The window covers the delay when
L / v >= tau (the result's ``preview_covers_delay``); above v = L / tau
it is shorter than the delay and the predictor goes on past its end with its
road-velocity estimate. Without sensors the window is the true front road (a
simulation idealisation); with sensors in the loop
(:func:`mrsuspension.vehicle.run_vehicles` ``sensors``) it is the front
corner's observer's road estimate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import ClassVar

import numpy as np

from ..control import Controller, Passive, make_controller
from ..errors import ParameterError
from .params import VehicleModel

__all__ = ["PerCorner", "ModalSkyhook", "make_vehicle_controller", "VEHICLE_CONTROLLERS",
           "KIND_MODAL", "modal_law"]

#: Law kind of the modal skyhook inside the vehicle engines (outside the range
#: of :mod:`mrsuspension.control.laws` kinds, which are non-negative).
KIND_MODAL = -1


def modal_law(p, x, nb, nv):
    """Desired corner force ``u_i = sum_j G[i, j] dq_j`` [N]; ``p[0:nb]`` = G[i], ``x`` the vehicle state."""
    y = p[0] * x[nv]
    for j in range(1, nb):
        y = y + p[j] * x[nv + j]
    return y


@dataclass(frozen=True)
class PerCorner:
    """Run ``controller`` on every corner.

    Parameters
    ----------
    controller : Controller
        Any controller of :mod:`mrsuspension.control`.
    design_delay_from_actuator : bool
        For laws with a ``design_delay`` parameter: each corner compensates
        its own actuator's delay (what the CLI does when no design delay is
        given).
    """

    controller: Controller
    design_delay_from_actuator: bool = False

    def __post_init__(self) -> None:
        if not hasattr(self.controller, "pack"):
            raise ParameterError(f"`controller` must be a Controller (got {type(self.controller).__name__})")

    @property
    def name(self) -> str:
        return self.controller.name

    @property
    def is_passive(self) -> bool:
        return isinstance(self.controller, Passive)

    def corner_controllers(self, vehicle: VehicleModel) -> tuple:
        names = {f.name for f in fields(self.controller)}
        if not (self.design_delay_from_actuator and "design_delay" in names):
            return (self.controller,) * vehicle.n_corners
        return tuple(replace(self.controller, design_delay=c.actuator.delay) for c in vehicle.corners)

    def describe(self) -> dict:
        return self.controller.describe()


@dataclass(frozen=True)
class ModalSkyhook:
    """Skyhook on heave, pitch and roll (module docstring).

    Parameters
    ----------
    heave_sky : float, optional
        c_z [N s/m].
    pitch_sky : float, optional
        c_theta [N m s/rad].
    roll_sky : float, optional
        c_phi [N m s/rad].
    damping_ratio : float
        A gain left as None is ``2 zeta sqrt(K_j M_j)``: ``zeta`` = this ratio
        of the critical damping of mode j, with K_j the modal ride rate
        (``T^T K_ride T``, each corner's spring in series with its tyre, plus
        the anti-roll bars for roll) and M_j the body mass or inertia.
    """

    heave_sky: float | None = None
    pitch_sky: float | None = None
    roll_sky: float | None = None
    damping_ratio: float = 0.5
    name: ClassVar[str] = "modal_skyhook"

    def __post_init__(self) -> None:
        for f in ("heave_sky", "pitch_sky", "roll_sky"):
            v = getattr(self, f)
            if v is not None and (not math.isfinite(float(v)) or float(v) < 0):
                raise ParameterError(f"`{f}` must be a non-negative gain (got {v!r})")
        if not math.isfinite(self.damping_ratio) or self.damping_ratio < 0:
            raise ParameterError(f"`damping_ratio` must be non-negative (got {self.damping_ratio!r})")

    is_passive = False

    def gains(self, vehicle: VehicleModel) -> np.ndarray:
        """Sky gains (n_b,) [N s/m, N m s/rad, N m s/rad]."""
        T = vehicle.corner_map()
        k = np.array([c.spring_stiffness for c in vehicle.corners])
        kt = np.array([c.tire_stiffness for c in vehicle.corners])
        ride = np.diag(k * kt / (k + kt))
        arb = vehicle.corner_anti_roll()
        partner = vehicle.partners()
        for i, kb in enumerate(arb):
            ride[i, i] += kb
            ride[i, partner[i]] -= kb
        modal = T.T @ ride @ T
        auto = 2.0 * self.damping_ratio * np.sqrt(np.diag(modal) * vehicle.body_inertia)
        given = (self.heave_sky, self.pitch_sky, self.roll_sky)[: vehicle.n_body]
        return np.array([auto[j] if g is None else float(g) for j, g in enumerate(given)])

    def distribution(self, vehicle: VehicleModel) -> np.ndarray:
        """G (n_c, n_b): corner forces ``u = G dq`` with ``T^T u = diag(gains) dq``."""
        T = vehicle.corner_map()
        return np.linalg.pinv(T.T) @ np.diag(self.gains(vehicle))

    def describe(self) -> dict:
        return {"name": self.name, "heave_sky": self.heave_sky, "pitch_sky": self.pitch_sky,
                "roll_sky": self.roll_sky, "damping_ratio": self.damping_ratio}


#: Controllers that exist only on a vehicle (all others run per corner).
VEHICLE_CONTROLLERS = {"modal_skyhook": ModalSkyhook}


def make_vehicle_controller(name: str, *, design_delay_from_actuator: bool = True, **params):
    """A vehicle controller by name: ``modal_skyhook``, or any registered law per corner."""
    if name in VEHICLE_CONTROLLERS:
        try:
            return VEHICLE_CONTROLLERS[name](**params)
        except TypeError as exc:
            raise ParameterError(f"controller {name!r}: {exc}") from None
    return PerCorner(make_controller(name, **params), design_delay_from_actuator=design_delay_from_actuator)
