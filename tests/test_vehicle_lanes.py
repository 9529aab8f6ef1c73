"""The vehicle kernel's lane groups (four scenarios in lock-step): a scenario that
diverges inside a group, padded groups and records every few steps.

The reference is the numpy vehicle engine, which steps every scenario on its own
rows: the kernel must give the same status, divergence time and bits, and a
scenario's results must not depend on the other lanes of its group.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from mrsuspension.roads import Bump, make_road
from mrsuspension.vehicle import VehicleRoad, VehicleScenario, make_vehicle_controller, run_vehicles
from mrsuspension.vehicle.io import load_vehicle
from mrsuspension.vehicle.layout import VEHICLE_LANES

FULL = load_vehicle(Path(__file__).resolve().parents[1] / "examples" / "vehicle_full.toml").with_delay(0.028)


def _batch():
    # Five full cars: two lane groups, the second padded. Scenario 3 meets a 5 m bump at
    # 30 m/s and leaves the state bounds (1 m of travel) at 6.3 ms, inside the first group;
    # the others run ISO C roads and a 5 cm bump.
    scs = []
    for s in range(5):
        road = (VehicleRoad(Bump(height=5.0, length=0.5, speed=30.0) if s == 3 else Bump(height=0.05, length=0.5))
                if s % 2
                else VehicleRoad(make_road("iso-C", speed=20.0, seed=s)))
        scs.append(VehicleScenario(vehicle=FULL, controller=make_vehicle_controller("skyhook"), road=road))
    return scs


def test_a_lane_that_diverges_inside_a_group_is_the_numpy_references():
    scs = _batch()
    assert len(scs) % VEHICLE_LANES != 0 and len(scs) > VEHICLE_LANES
    a = run_vehicles(scs, t_end=0.06, engine="numpy", record=True, record_every=3)
    b = run_vehicles(scs, t_end=0.06, engine="numba", record=True, record_every=3)
    assert a.status == b.status == ("ok", "ok", "ok", "diverged", "ok")
    assert np.array_equal(a.diverged_at, b.diverged_at, equal_nan=True)
    for got, want in ((b.states, a.states), (b.body_acceleration, a.body_acceleration),
                      *((b.corner_series[k], a.corner_series[k]) for k in a.corner_series)):
        assert np.array_equal(got, want, equal_nan=True)
    for name in a.corner_names:
        for key, value in a.summary["corners"][name].items():
            assert np.array_equal(b.summary["corners"][name][key], value, equal_nan=True), (name, key)
    for key, value in a.summary["comfort"].items():
        assert np.array_equal(b.summary["comfort"][key], value, equal_nan=True), key


def test_a_scenario_does_not_depend_on_the_other_lanes_of_its_group():
    scs = _batch()
    batch = run_vehicles(scs, t_end=0.06, engine="numba", record=True, record_every=3)
    for i in (2, 4):        # beside the diverging lane in the first group; alone in the padded second one
        alone = run_vehicles([scs[i]], t_end=0.06, engine="numba", record=True, record_every=3)
        assert alone.metrics(0) == batch.metrics(i)
        assert np.array_equal(alone.states[0], batch.states[i])
