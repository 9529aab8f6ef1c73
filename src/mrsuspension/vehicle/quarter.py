"""The quarter kind of :func:`~.engine.run_vehicles` on the quarter car's engine.

A batch of ``kind = "quarter"`` vehicles runs through :func:`mrsuspension.simulate.simulate`
(with sensors, :func:`mrsuspension.sensing.closed_loop.simulate_sensed`): the one
corner's quarter car (:func:`.model.corner_quarter_cars`: Eq. 3 with its tyre and
stops), damper, actuator, law, road, delay profile, preview sensor, model and
initial state become a :class:`mrsuspension.simulate.Scenario`, and the quarter
car's result is read back into a :class:`.result.VehicleResult` whose
``corner(0)`` is that result itself. So the quarter car through either front door
is the same code and gives the same numbers, and every quarter-car feature
(its eight-lane kernel, its compiled variants) serves the quarter kind.

On a quarter car the modal skyhook (:class:`.control.ModalSkyhook`) has one mode,
heave, and one corner: its corner force ``G dz_b`` is the continuous skyhook's
``c_sky dz_b`` with ``c_sky = G`` (:class:`mrsuspension.control.Skyhook`, the
same force to the bit), which is what runs.
"""
from __future__ import annotations

import numpy as np

from .control import ModalSkyhook
from .layout import CHANNELS
from .model import corner_quarter_cars

__all__ = ["routes_to_quarter_engine", "quarter_scenario", "run_quarter_kind"]


def routes_to_quarter_engine(scenarios) -> bool:
    """True when a (packed, so valid) batch runs on the quarter car's engine: every
    vehicle is a quarter car."""
    return all(sc.vehicle.kind == "quarter" for sc in scenarios)


def _corner_law(sc):
    """The quarter car's law of the one corner."""
    if isinstance(sc.controller, ModalSkyhook):
        from ..control import Skyhook
        # G of the one mode and corner: pinv([[1]]) c_z = c_z exactly.
        return Skyhook(sky_damping=float(sc.controller.distribution(sc.design_vehicle)[0, 0]))
    return sc.controller.corner_controllers(sc.vehicle)[0]


def quarter_scenario(sc):
    """The :class:`mrsuspension.simulate.Scenario` of a quarter-kind VehicleScenario."""
    from ..simulate import Scenario
    veh = sc.vehicle
    corner = veh.corners[0]
    model_vehicle = model_damper = None
    if sc.model_vehicle is not None:
        model_vehicle = corner_quarter_cars(sc.model_vehicle)[0]
        model_damper = sc.model_vehicle.corners[0].damper
    if sc.model_damper is not None:
        model_damper = sc.model_damper
    return Scenario(controller=_corner_law(sc), road=sc.road.base,
                    vehicle=corner_quarter_cars(veh)[0], damper=corner.damper, actuator=corner.actuator,
                    passive_damping=sc.passive_damping, delay_profile=sc.delay_profile,
                    ideal_actuator=sc.ideal_actuator, x0=sc.x0,
                    label=f"{sc.label} {veh.corner_names[0]}".strip(), model_vehicle=model_vehicle,
                    model_damper=model_damper, preview=sc.preview_sensor)


def run_quarter_kind(scenarios, b, *, t_end, dt, control_dt, record_every, record, metrics_start, engine,
                     progress, sensors, observer, record_sensing, faults):
    """Run a quarter-kind batch (packed as ``b``) on the quarter car's engine; the
    arguments are :func:`~.engine.run_vehicles`'. Returns a VehicleResult."""
    from ..simulate import simulate
    qs = [quarter_scenario(sc) for sc in scenarios]
    kw = dict(t_end=t_end, dt=dt, control_dt=control_dt, record_every=record_every, record=record,
              metrics_start=metrics_start, engine=engine, progress=progress)
    sensed = None
    if sensors is None:
        res = simulate(qs, **kw)
    else:
        from ..sensing.closed_loop import simulate_sensed
        sensed = simulate_sensed(qs, sensors, observer, record_sensing=record_sensing, faults=faults, **kw)
        res = sensed.result
    return _vehicle_result(scenarios, b, res, sensed, dt)


def _vehicle_result(scenarios, b, res, sensed, dt):
    from .result import VehicleResult, vehicle_messages
    veh = scenarios[0].vehicle
    name = veh.corner_names[0]
    corner = {k: np.array(v) for k, v in (res.summary | res.running).items()}
    body = {"heave": {"acc_rms": corner["body_acc_rms"].copy(), "acc_peak": corner["body_acc_peak"].copy()}}
    # The seat of a quarter car is its body: the seat's Wk value is the corner's.
    comfort = {"seat_a_wz": corner["body_acc_weighted_rms"].copy()}
    status, message = vehicle_messages(res.diverged_at, {name: corner})
    if res.states is None:
        states = body_acc = None
        series = dict.fromkeys(CHANNELS)
    else:
        states, body_acc = res.states, res.body_acceleration[:, :, None]
        series = {ch: getattr(res, ch)[:, :, None] for ch in CHANNELS}
    out = VehicleResult(
        time=res.time, states=states, body_acceleration=body_acc, corner_series=series,
        summary={"body": body, "corners": {name: corner}, "comfort": comfort}, status=status, message=message,
        diverged_at=res.diverged_at.copy(), scenarios=tuple(scenarios), engine=res.engine, kind=veh.kind,
        body_dofs=veh.body_dofs, corner_names=veh.corner_names, static_tire_load=b.static_load.copy(),
        wheelbase_delay_s=b.wheelbase_delay_s.copy(),
        wheelbase_delay_applied_s=b.wheelbase_delay_samples * (0.5 * dt),
        preview_covers_delay=b.preview_covers.copy(), sensing=_sensing(sensed), metrics_start=res.metrics_start)
    out._corners[0] = res          # the quarter car's own result is the corner's view
    return out


def _sensing(sensed) -> dict | None:
    """The ``sensing`` entry of a VehicleResult (one corner) from a SensedResult."""
    if sensed is None or not sensed.status:
        return None
    out = {"status": tuple((st,) for st in sensed.status)}
    if sensed.measurements is not None:
        est = sensed.estimates[:, None]
        out |= {"control_time_s": sensed.control_time, "measurements": sensed.measurements[:, None],
                "estimates": est, "modes": sensed.modes[:, None],
                # the quarter car's laws read the observer's body velocity (estimate row 2)
                "body_velocity_m_s": est[:, :, :, 2].copy()}
    return out
