"""Tyre contact (linear / unilateral), tyre damping and travel stops of the half and full car.

References
----------
* Free fall (analytic): every spring at its free length (stroke s_i = the
  corner's static sprung load / k_i above the static equilibrium; the
  anti-roll bars unloaded, equal left and right strokes), no damper force and
  every wheel in the air: body and wheels all accelerate at -g (heave
  -sum(F_i)/m = -g, pitch and roll moments zero by the lever rule), so wheels
  released H above the road touch it after t = sqrt(2 H / g). RK4 integrates a
  constant acceleration exactly; the touch-down is interpolated between plant
  steps.
* A linear undamped tyre without stops is the linear step to the bit (the
  unilateral and stop terms are exact 0/1 blends): the same run with a
  unilateral tyre that never lifts and stops out of reach gives identical
  numbers.
* The compiled kernel against the numpy reference (1e-9 relative: numba's and
  numpy's tanh may differ in the last bit).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.control import Passive, make_controller
from mrsuspension.errors import ParameterError
from mrsuspension.params import GRAVITY, TravelStops
from mrsuspension.roads import Bump, ZeroRoad, make_road
from mrsuspension.simulate.result import PLANT_METRICS
from mrsuspension.vehicle import VehicleRoad, VehicleScenario, run_vehicles, static_equilibrium
from mrsuspension.vehicle.io import load_vehicle, parse_vehicle

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
HALF = load_vehicle(EXAMPLES / "vehicle_half.toml")
FULL = load_vehicle(EXAMPLES / "vehicle_full.toml")
FAR = TravelStops(free_travel_compression=0.9, free_travel_rebound=0.9, stiffness=1e5, progression=1e8)


def _drop(vehicle, height: float) -> VehicleScenario:
    """Every wheel `height` above touching the flat road, springs at their free length, at rest."""
    eq = static_equilibrium(vehicle)
    s = eq.sprung_load / np.array([c.spring_stiffness for c in vehicle.corners])
    z_t = eq.tire_load / np.array([c.tire_stiffness for c in vehicle.corners]) + height
    q, res, *_ = np.linalg.lstsq(vehicle.corner_map(), z_t + s, rcond=None)
    np.testing.assert_allclose(vehicle.corner_map() @ q, z_t + s, atol=1e-12)   # the geometry permits it
    x0 = np.concatenate([q, s, np.zeros(vehicle.n_body + vehicle.n_corners)])
    return VehicleScenario(vehicle=vehicle, controller=Passive(), road=VehicleRoad(ZeroRoad(), speed=10.0), x0=x0)


def _total_tire_force(res, i=0):
    """Total tyre force (static load included) of every recorded sample and corner [N]."""
    return res.static_tire_load[i][None, :] - res.corner_series["tire_load"][i]


@pytest.mark.parametrize("vf", [HALF, FULL], ids=["half", "full"])
def test_dropped_car_flies_for_the_free_fall_time_and_the_tyre_never_pulls(vf):
    height = 0.05
    t_fall = math.sqrt(2.0 * height / GRAVITY)                 # analytic free fall
    # no stops: the springs' free length lies beyond the example's rebound free travel
    uni = vf.vehicle.with_plant(tire_contact="unilateral", stops=None)
    res = run_vehicles([_drop(uni, height), _drop(uni.with_plant(tire_contact="linear"), height)],
                       t_end=t_fall + 0.005, dt=5e-4, engine="numpy", record_every=2)
    assert res.success
    for name in res.corner_names:
        s = res.summary["corners"][name]
        assert s["lift_off_count"][0] == 1
        assert abs(s["longest_flight_s"][0] - t_fall) < 1e-6
        assert abs(s["lift_off_time_s"][0] - t_fall) < 1e-6
        assert s["tire_force_min_N"][0] == 0.0
        # the linear tyre pulls the wheel down: negative force, an earlier "landing"
        assert s["tire_force_min_N"][1] < 0.0 and s["longest_flight_s"][1] < t_fall - 1e-3
    assert _total_tire_force(res, 0).min() >= 0.0
    assert _total_tire_force(res, 1).min() < 0.0


def test_half_car_over_a_bump_lifts_off_hits_the_stops_and_says_so():
    """A 15 cm, 1 m long bump at 40 km/h with the MR dampers alone at 0 A: the unilateral
    tyre force never goes negative, the wheels fly, the example's stops engage and the
    status message names them; without stops the message does not."""
    road = VehicleRoad(Bump(height=0.15, length=1.0, speed=40.0 / 3.6))
    ctrl = make_controller("passive_mr", current=0.0)
    car = HALF.vehicle.with_plant(tire_contact="unilateral")
    scs = [VehicleScenario(vehicle=v, controller=ctrl, road=road, passive_damping=False)
           for v in (car, car.with_plant(stops=None))]
    # 0.12 s: by then the front wheel has lifted off (at 0.073 s) and hit the compression and
    # rebound stops (measured).
    res = run_vehicles(scs, t_end=0.12, dt=2e-4, engine="numpy", record_every=5)
    assert res.success
    assert _total_tire_force(res, 0).min() >= 0.0 and _total_tire_force(res, 1).min() >= 0.0
    front = res.summary["corners"]["front"]
    assert front["lift_off_count"][0] >= 1 and front["lift_off_time_s"][0] > 0.0
    assert front["tire_force_min_N"][0] == 0.0
    assert max(res.summary["corners"][c]["stop_contact_time_s"][0] for c in res.corner_names) > 0.0
    assert "hit the travel stops" in res.message[0] and "compression stop" in res.message[0]
    assert res.message[1] == "completed"
    for c in res.corner_names:
        assert res.summary["corners"][c]["stop_contact_time_s"][1] == 0.0
    m = res.metrics(0)["corners"]["front"]
    for key in PLANT_METRICS:
        assert key in m
    assert m["lift_off_count"] == int(front["lift_off_count"][0])


def _inactive_pair(vehicle):
    """The linear car and the same car with a unilateral tyre that never lifts and stops out of reach."""
    road = VehicleRoad(make_road("iso-B", speed=15.0, seed=101), tracks="independent")
    ctrl = make_controller("skyhook")
    lin = vehicle.with_plant(tire_contact="linear", tire_damping=0.0, stops=None)
    idle = vehicle.with_plant(tire_contact="unilateral", tire_damping=0.0, stops=FAR)
    return [VehicleScenario(vehicle=v, controller=ctrl, road=road, passive_damping=False) for v in (lin, idle)]


def test_linear_reading_is_unchanged_bit_for_bit_numpy():
    res = run_vehicles(_inactive_pair(HALF.with_delay(0.028)), t_end=0.06, engine="numpy")
    _assert_pair_identical(res)


def _assert_pair_identical(res):
    assert res.success
    for c in res.corner_names:
        assert res.summary["corners"][c]["lift_off_count"][0] == 0    # the tyre never lifts
    np.testing.assert_array_equal(res.states[0], res.states[1])
    np.testing.assert_array_equal(res.body_acceleration[0], res.body_acceleration[1])
    for v in res.corner_series.values():
        np.testing.assert_array_equal(v[0], v[1])
    for c in res.corner_names:
        for k, v in res.summary["corners"][c].items():
            np.testing.assert_array_equal(v[0], v[1], err_msg=k)


def test_vehicle_file_tyre_damping_and_stops():
    text = (EXAMPLES / "vehicle_half.toml").read_text()
    data = {"vehicle": {"kind": "half", "sprung_mass_kg": 700.0, "pitch_inertia_kg_m2": 1200.0,
                        "front_axle_to_cg_m": 1.2, "rear_axle_to_cg_m": 1.5, "tyre": "unilateral"},
            "front": {"unsprung_mass_kg": 40.0, "spring_N_m": 25000.0, "damping_N_s_m": 1500.0,
                      "tire_N_m": 200000.0, "tire_damping_N_s_m": 150.0},
            "rear": {"unsprung_mass_kg": 35.0, "spring_N_m": 25000.0, "damping_N_s_m": 1400.0,
                     "tire_N_m": 200000.0, "stops": FAR.to_dict()},
            "stops": TravelStops(0.05, 0.06, 0.0, 1e8).to_dict()}
    v = parse_vehicle(data).vehicle
    assert [c.tire_contact for c in v.corners] == ["unilateral", "unilateral"]
    assert [c.tire_damping for c in v.corners] == [150.0, 0.0]
    assert v.corners[0].stops == TravelStops(0.05, 0.06, 0.0, 1e8) and v.corners[1].stops == FAR
    assert "[front.stops]" in text and "[rear.stops]" in text            # the example's sourced stops
    for bad, match in (({"vehicle": {**data["vehicle"], "tyre": "soft"}}, "tyre"),
                       ({"stops": {"free_travel_compression_m": 0.05}}, r"\[stops\].*missing"),
                       ({"rear": {**data["rear"], "stops": {**FAR.to_dict(), "k_N_m": 1.0}}}, r"rear\.stops"),
                       ({"front": {**data["front"], "tire_damping_N_s_m": -1.0}}, "tire_damping_N_s_m")):
        with pytest.raises(ParameterError, match=match):
            parse_vehicle({**data, **bad})


def test_simulate_vehicle_tyre_stops_json_and_text(capsys, tmp_path):
    stops = tmp_path / "stops.toml"
    stops.write_text("[stops]\nfree_travel_compression_m = 0.01\nfree_travel_rebound_m = 0.01\n"
                     "stiffness_N_m = 1e5\nprogression_N_m3 = 1e8\n")
    # 0.05 s: the front corner is on its compression stop from 0.037 s (measured: 13 ms of contact).
    argv = ["simulate", "--vehicle", str(EXAMPLES / "vehicle_half.toml"), "--controller", "passive_mr",
            "--layout", "replace", "--road", "bump", "--t-end", "0.05", "--dt", "2e-4", "--engine", "numpy",
            "--tyre", "unilateral",
            "--tire-damping", "100", "--stops", str(stops)]
    assert main([*argv, "--json"]) == 0
    row = json.loads(capsys.readouterr().out)["scenarios"][0]
    assert row["corner_plant"]["rear"] == {"tyre": "unilateral", "tire_damping_N_s_m": 100.0,
                                           "stops": TravelStops(0.01, 0.01, 1e5, 1e8).to_dict()}
    for corner in row["corners"].values():
        for key in PLANT_METRICS:
            assert key in corner
        assert corner["tire_force_min_N"] >= 0.0
    assert any(c["stop_contact_time_s"] > 0 for c in row["corners"].values())
    assert "hit the travel stops" in row["message"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "lift-off" in out and "stop contact" in out and "hit the travel stops" in out
    assert main([*argv[:-4], "--tire-damping", "-5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--tire-damping" in err[0]


# ---------------------------------------------------------------------------
# compiled kernel (the half car's kernel variant: about a minute to compile cold)
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def contact_batch():
    """Unilateral damped tyres and the example's stops, excited hard: a drop, a bump at 0 A
    and a random road with skyhook, in one batch of the half car on both engines."""
    car = HALF.with_delay(0.028).with_plant(tire_contact="unilateral", tire_damping=120.0)
    road = VehicleRoad(Bump(height=0.15, length=1.0, speed=40.0 / 3.6))
    scs = [_drop(car, 0.05),
           VehicleScenario(vehicle=car, controller=make_controller("passive_mr", current=0.0), road=road,
                           passive_damping=False),
           VehicleScenario(vehicle=car, controller=make_controller("skyhook"), passive_damping=False,
                           road=VehicleRoad(make_road("iso-D", speed=20.0, seed=104)))]
    return scs, run_vehicles(scs, t_end=0.5, engine="numpy"), run_vehicles(scs, t_end=0.5, engine="numba")


@pytest.mark.slow
def test_kernel_equals_numpy_with_contact_and_stops(contact_batch):
    scs, a, b = contact_batch
    assert a.success and b.success and a.message == b.message
    assert any("hit the travel stops" in m for m in a.message)
    for got, want in ((b.states, a.states), (b.body_acceleration, a.body_acceleration),
                      *((b.corner_series[k], a.corner_series[k]) for k in a.corner_series)):
        for s in range(len(scs)):
            assert np.abs(got[s] - want[s]).max() <= 1e-9 * max(np.abs(want[s]).max(), 1e-12)
    flights = 0
    for name in a.corner_names:
        flights += a.summary["corners"][name]["lift_off_count"].sum()
        for key, v in a.summary["corners"][name].items():
            np.testing.assert_allclose(b.summary["corners"][name][key], v, rtol=1e-9, atol=1e-9, err_msg=key)
    assert flights >= 3
    assert _total_tire_force(b, 1).min() >= 0.0


@pytest.mark.slow
def test_linear_reading_is_unchanged_bit_for_bit_kernel():
    res = run_vehicles(_inactive_pair(HALF.with_delay(0.028)), t_end=0.3, engine="numba")
    _assert_pair_identical(res)
