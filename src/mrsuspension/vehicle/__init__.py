"""Half car (4 DOF) and full car (7 DOF) with per-corner MR dampers, delays and controllers.

The quarter car of Zhu et al. (2022) is the one-corner kind; it runs on the
quarter car's own engine (:mod:`.quarter`, through :func:`mrsuspension.simulate.simulate`).
Modules: :mod:`.params` (corners and body), :mod:`.model` (matrices,
static loads), :mod:`.physics` (the elementwise step both engines run),
:mod:`.roads` (wheel tracks: wheelbase delay, left/right coherence),
:mod:`.control` (per-corner laws, modal skyhook, wheelbase preview),
:mod:`.engine` (batched driver and numpy reference), :mod:`.quarter` (the
quarter kind on the quarter car's engine), :mod:`.kernel`
(numba), :mod:`.result`, :mod:`.comfort` (ISO 2631-1 a_v), :mod:`.io`
(vehicle TOML files).
"""
from __future__ import annotations

from .control import ModalSkyhook, PerCorner, make_vehicle_controller
from .engine import VehicleScenario, run_vehicles
from .model import VehicleStateSpace, corner_quarter_cars, state_space, static_equilibrium
from .params import CORNER_NAMES, KINDS, Corner, VehicleModel
from .result import VehicleResult
from .roads import VehicleRoad, isotropic_coherence

__all__ = ["Corner", "VehicleModel", "KINDS", "CORNER_NAMES", "VehicleStateSpace", "state_space",
           "static_equilibrium", "corner_quarter_cars", "VehicleRoad", "isotropic_coherence",
           "PerCorner", "ModalSkyhook", "make_vehicle_controller", "VehicleScenario", "run_vehicles",
           "VehicleResult", "simulate_vehicles"]


def simulate_vehicles(scenarios, **kw) -> VehicleResult:
    """Simulate a batch of :class:`VehicleScenario` (see :func:`.engine.run_vehicles`)."""
    return run_vehicles(scenarios, **kw)
