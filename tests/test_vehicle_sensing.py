"""Sensors and observers at every corner of the vehicles.

Reference sources: the quarter car's sensed loop
(:func:`mrsuspension.sensing.closed_loop.simulate_sensed`, numpy reference) for
the one-corner case; the vehicle's numpy reference for its compiled kernel;
the front corner's own observer estimate for the rear corners' estimated
wheelbase track; the vehicle without preview for the bump-peak comparison.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.control import make_controller
from mrsuspension.errors import ParameterError
from mrsuspension.params import Actuator
from mrsuspension.roads import Bump, make_road
from mrsuspension.sensing import SensorSet, load_sensors
from mrsuspension.sensing.closed_loop import simulate_sensed
from mrsuspension.sensing.faults import FaultEvent, FaultSchedule
from mrsuspension.simulate import Scenario
from mrsuspension.vehicle import (ModalSkyhook, VehicleModel, VehicleRoad, VehicleScenario,
                                  make_vehicle_controller, run_vehicles)
from mrsuspension.vehicle.io import load_vehicle

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SENS = load_sensors(EXAMPLES / "sensors.toml")
FULL = load_vehicle(EXAMPLES / "vehicle_full.toml").with_delay(0.028)
FAULTS = FaultSchedule((FaultEvent("nan", "body_acc", start=0.1, duration=0.01, period=0.2),
                        FaultEvent("stuck", "deflection", start=0.25, duration=0.15)))
FAULTS_EARLY = FaultSchedule((FaultEvent("nan", "body_acc", start=0.05, duration=0.01),
                              FaultEvent("stuck", "deflection", start=0.08, duration=0.05)))


@pytest.mark.parametrize("engine", ["numpy", pytest.param("numba", marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", ["skyhook", "pred_lqr"])
def test_sensed_quarter_kind_is_the_sensed_quarter_car(name, engine):
    """kind = "quarter" with sensors, observer, a NaN burst and a stuck stroke sensor
    (fallback entered and left) reproduces the quarter car's sensed loop: plant,
    estimates, modes and counters (numpy to 1e-12 of scale, the kernel to 1e-10)."""
    act = Actuator(delay=0.028, max_delay=0.1)
    road = make_road("iso-B", speed=20, seed=101)
    ref = simulate_sensed([Scenario(controller=make_controller(name), road=road, actuator=act,
                                    passive_damping=False)], SENS, t_end=0.5, dt=5e-4, record_sensing=True,
                          engine="numpy", faults=[FAULTS])
    res = run_vehicles(VehicleScenario(vehicle=VehicleModel.quarter(actuator=act), controller=make_controller(name),
                                       road=road, passive_damping=False),
                       t_end=0.5, dt=5e-4, engine=engine, sensors=SENS, record_sensing=True, faults=[FAULTS])
    assert res.engine == f"{engine}+sensing"
    c = res.corner(0)
    tol = 1e-12 if engine == "numpy" else 1e-10
    for got, want in ((c.body_acceleration[0], ref.result.body_acceleration[0]),
                      (c.current_command[0], ref.result.current_command[0]),
                      (res.sensing["estimates"][0, 0], ref.estimates[0])):
        assert np.abs(got - want).max() <= tol * max(np.abs(want).max(), 1.0)
    np.testing.assert_array_equal(res.sensing["modes"][0, 0], ref.modes[0])
    assert res.sensing["status"][0][0] == ref.status[0]
    # NaN bursts at 0.1 and 0.3 s (10 samples each) and the first sample of the one at 0.5 s.
    assert ref.status[0]["fallback_entries"] == 1 and ref.status[0]["body_acc_nonfinite"] == 21


def test_full_car_sensed_kernel_equals_the_numpy_reference():
    """Every corner with its own observer, the rear corners with the front
    observers' wheelbase track, one scenario with sensor faults: the kernel agrees
    with the numpy path (plant series to 1e-9 of their scale, estimates, modes and
    counters)."""
    road = VehicleRoad(make_road("iso-C", speed=20.0, seed=7), tracks="independent")
    scs = [VehicleScenario(vehicle=FULL, controller=make_vehicle_controller("pred_lqr"), road=road, preview=True,
                           passive_damping=False),
           VehicleScenario(vehicle=FULL, controller=make_vehicle_controller("skyhook"), road=road,
                           passive_damping=False)]
    kw = dict(t_end=0.16, dt=2e-4, sensors=SENS, record_sensing=True, faults=[FAULTS_EARLY, None])
    a = run_vehicles(scs, engine="numpy", **kw)
    b = run_vehicles(scs, engine="numba", **kw)
    for ch, v in a.corner_series.items():
        assert np.abs(b.corner_series[ch] - v).max() <= 1e-9 * max(np.abs(v).max(), 1.0), ch
    assert np.abs(b.sensing["estimates"] - a.sensing["estimates"]).max() <= 1e-9
    np.testing.assert_array_equal(b.sensing["modes"], a.sensing["modes"])
    assert b.sensing["status"] == a.sensing["status"]
    np.testing.assert_allclose(b.sensing["wheelbase_track_m"], a.sensing["wheelbase_track_m"], rtol=0, atol=1e-12)
    assert a.sensing["status"][0][0]["fallback_entries"] == 1 and a.sensing["modes"][0].any()


def test_rear_wheelbase_track_is_the_front_observers_road():
    """With sensors, the rear corner's window holds the front corner's road
    estimate of each sample (no true road in the loop). Over a 2 cm bump (half
    car, pred_lqr, 28 ms) the estimate has the true front road's shape
    (correlation > 0.99) but about half its height (measured 0.53x: the Kalman
    road model's gain is set for ISO roads, not for a 0.1 s bump), and the rear
    corner's a_b RMS with the window is lower than without it (measured 0.81
    against 0.86 m/s^2; its peak is higher, 3.5 against 2.8 m/s^2, and 2.6 with
    the true road's window)."""
    bump = VehicleRoad(Bump(height=0.02, start=0.1, speed=20.0))
    kw = dict(t_end=0.45, sensors=SENS, record_sensing=True, engine="numba", record_every=10)
    ctrl = make_vehicle_controller("pred_lqr")
    half = load_vehicle(EXAMPLES / "vehicle_half.toml").with_delay(0.028)
    base = VehicleScenario(vehicle=half, controller=ctrl, road=bump, passive_damping=False)
    on = run_vehicles(VehicleScenario(vehicle=half, controller=ctrl, road=bump, passive_damping=False,
                                      preview=True), **kw)
    off = run_vehicles(base, **kw)
    track = on.sensing["wheelbase_track_m"][0, 1]            # rear corner
    front_est = on.sensing["estimates"][0, 0, :, 4]
    np.testing.assert_array_equal(track, front_est)            # no fallback on this record
    assert not on.sensing["modes"].any()
    assert np.abs(on.sensing["wheelbase_track_m"][0, 0]).max() == 0.0   # the front corner has none
    true_front = on.corner_series["road"][0, :, 0]               # 1 kHz record of the front road
    n = min(true_front.size, front_est.size)
    assert np.corrcoef(front_est[:n], true_front[:n])[0, 1] > 0.99
    assert 0.3 < front_est.max() / true_front.max() < 0.8
    rear = on.corner_names[1]
    assert on.summary["corners"][rear]["body_acc_rms"][0] < off.summary["corners"][rear]["body_acc_rms"][0]


def test_sensed_vehicle_refusals_name_the_parameter():
    road = VehicleRoad(make_road("iso-C", speed=20.0, seed=7))
    with pytest.raises(ParameterError, match="modal skyhook reads the body's true modal velocities"):
        run_vehicles(VehicleScenario(vehicle=FULL, controller=ModalSkyhook(), road=road), t_end=0.01, sensors=SENS)
    with pytest.raises(ParameterError, match="`sensors` must be a SensorSet"):
        run_vehicles(VehicleScenario(vehicle=FULL, road=road), t_end=0.01, sensors="sensors.toml")
    with pytest.raises(ParameterError, match="sample time"):
        run_vehicles(VehicleScenario(vehicle=FULL, road=road), t_end=0.01, sensors=SensorSet(sample_time=2e-3))
    with pytest.raises(ParameterError, match="`faults` must hold one FaultSchedule or None per scenario"):
        run_vehicles(VehicleScenario(vehicle=FULL, road=road), t_end=0.01, sensors=SENS, faults=[None, None])


def test_cli_vehicle_estimated_sensing_runs_and_refuses_sensors_without_it(capsys):
    veh = str(EXAMPLES / "vehicle_half.toml")
    assert main(["simulate", "--vehicle", veh, "--controller", "skyhook", "--road", "iso-C", "--t-end", "0.2",
                 "--sensing", "estimated", "--sensors", str(EXAMPLES / "sensors.toml"), "--engine", "numpy",
                 "--json"]) == 0
    import json
    out = json.loads(capsys.readouterr().out)
    assert out["engine"] == "numpy+sensing"
    assert main(["simulate", "--vehicle", veh, "--controller", "skyhook", "--road", "iso-C", "--t-end", "0.2",
                 "--sensors", str(EXAMPLES / "sensors.toml")]) == 2
    assert "`--sensors` needs `--sensing estimated`" in capsys.readouterr().err
