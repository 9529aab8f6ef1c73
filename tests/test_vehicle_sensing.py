"""Sensors and observers at every corner of the vehicles.

Reference sources: the quarter car's sensed loop
(:func:`mrsuspension.sensing.closed_loop.simulate_sensed`, numpy reference) for
the one-corner case; the vehicle's numpy reference for its compiled kernel;
the front corner's recorded readings and estimates (an independent
state-space recomputation) and the true front road for the rear corners'
estimated wheelbase track; the vehicle without preview for the bump-peak
comparison.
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
def test_sensed_quarter_kind_is_the_sensed_quarter_car(name, engine, vehicle_engine_for_quarter_cars):
    """kind = "quarter" with sensors, observer, a NaN burst and a stuck stroke sensor
    (fallback entered and left) reproduces the quarter car's sensed loop: plant,
    estimates, modes and counters (numpy to 1e-12 of scale, the kernel to 1e-10).
    On the vehicle engine's one-corner case (the fixture turns off the routing of
    quarter cars to the quarter car's engine)."""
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
    bv = a.sensing["body_velocity_m_s"]
    assert np.abs(b.sensing["body_velocity_m_s"] - bv).max() <= 1e-9 * np.abs(bv).max()
    assert a.sensing["status"][0][0]["fallback_entries"] == 1 and a.sensing["modes"][0].any()


def test_reconstructed_track_kernel_equals_the_numpy_reference_through_a_wheel_sensor_fault():
    """A 10 ms NaN burst on every wheel accelerometer (shorter than the hold
    time: the observer runs without the channel, no fallback) while the rear
    tracks are reconstructed: the front observer's model wheel acceleration
    replaces the dropped reading, the track stays finite, and the kernel agrees
    with the numpy path (tracks and plant to 1e-9 of their scale)."""
    road = VehicleRoad(make_road("iso-C", speed=20.0, seed=7), tracks="independent")
    wheel_nan = FaultSchedule((FaultEvent("nan", "wheel_acc", start=0.04, duration=0.01),))
    sc = VehicleScenario(vehicle=FULL, controller=make_vehicle_controller("pred_lqr"), road=road, preview=True,
                         passive_damping=False)
    kw = dict(t_end=0.1, dt=2e-4, sensors=SENS, record_sensing=True, faults=[wheel_nan])
    a = run_vehicles(sc, engine="numpy", **kw)
    b = run_vehicles(sc, engine="numba", **kw)
    ta, tb = a.sensing["wheelbase_track_m"], b.sensing["wheelbase_track_m"]
    assert np.isnan(a.sensing["measurements"][0, 0, 40:50, 1]).all() and not a.sensing["modes"].any()
    assert np.isfinite(ta).all() and np.abs(ta[0, 2:]).max() > 0
    assert np.abs(tb - ta).max() <= 1e-9 * np.abs(ta).max()
    bv = a.sensing["body_velocity_m_s"]
    assert np.abs(b.sensing["body_velocity_m_s"] - bv).max() <= 1e-9 * np.abs(bv).max()
    for ch, v in a.corner_series.items():
        assert np.abs(b.corner_series[ch] - v).max() <= 1e-9 * max(np.abs(v).max(), 1.0), ch


def test_vehicle_law_body_velocity_follows_the_true_body_velocity():
    """On a full car the corner's quarter-car observer discounts the body
    accelerometer (its model misses the other corners' forces), so the law
    reads the body velocity of the complementary filter
    (:func:`mrsuspension.estimation.sample.body_velocity`). On a seed the
    crossover was not set on (pred_lqr, ISO C harmonic, coherent tracks, 20 m/s,
    seed 7, 3 s) the recorded velocity equals the filter recomputed from the
    recorded readings and estimates with ``scipy.signal.lfilter`` (1e-12 of
    its scale), and against the true body velocity at each corner (both
    high-passed by a centred 0.2 s moving average, from 1 s on) its
    regression slope is 1 within 5 % and its error below 15 % of the true
    RMS (measured 0.986-1.008 and 8.8-11.3 %), where the observer's estimate
    has slope 0.65-0.74 and error 44-59 % (with mpc: 0.984-1.014 and
    7.5-10.9 %, observer 0.68-0.79 and 43-55 %). pred_lqr runs on the kernel
    of the built-in laws, which the other vehicle tests compile anyway."""
    from scipy.signal import lfilter
    from mrsuspension.vehicle.engine import VEHICLE_BODY_VELOCITY_CROSSOVER_HZ
    road = VehicleRoad(make_road("iso-C:harmonic", speed=20.0, seed=7), tracks="coherent")
    res = run_vehicles(VehicleScenario(vehicle=FULL, controller=make_vehicle_controller("pred_lqr"), road=road,
                                       passive_damping=False),
                       t_end=3.0, sensors=SENS, record_sensing=True, engine="numba", record_every=10)

    def hp(x, m=200):
        c = np.convolve(x, np.ones(m) / m, mode="valid")
        return x[m // 2:m // 2 + c.size] - c

    assert not res.sensing["modes"].any()
    wdt = 2 * np.pi * VEHICLE_BODY_VELOCITY_CROSSOVER_HZ * 1e-3
    for i in range(4):
        est, meas = res.sensing["estimates"][0, i], res.sensing["measurements"][0, i]
        law = res.sensing["body_velocity_m_s"][0, i]
        # v_j = (1 - w dt) v_{j-1} + dt (a_j - b_j) + w dt dz_b_hat_j, v_0 = dz_b_hat_0.
        x = 1e-3 * (meas[:, 0] - est[:, 5]) + wdt * est[:, 2]
        v, _ = lfilter([1.0], [1.0, -(1 - wdt)], x[1:], zi=[(1 - wdt) * est[0, 2]])
        assert np.abs(np.concatenate([[est[0, 2]], v]) - law).max() <= 1e-12 * np.abs(law).max()
        true = hp(res.corner(i).states[0, 1000:3001, 2])
        got, obs = hp(law[1000:3001]), hp(est[1000:3001, 2])
        assert abs(got @ true / (true @ true) - 1.0) < 0.05
        assert np.std(got - true) < 0.15 * np.std(true)
        assert obs @ true / (true @ true) < 0.85 and np.std(obs - true) > 0.3 * np.std(true)


def _track_from_records(est, meas, crossover, dt):
    """The wheelbase track of :func:`mrsuspension.estimation.sample.track_point`
    recomputed from one front corner's recorded estimates (n, 7) and readings
    (n, 3), every channel in use and no fallback: the complementary filter as a
    discrete state-space system (``scipy.signal.dlsim``), not the engines' loop."""
    from scipy.signal import dlsim
    w = 2 * np.pi * crossover
    w2, w2x = w * w * dt, 2 * w * dt
    A = np.array([[1 - dt * w2 - w2x, dt], [-w2, 1.0]])
    B = np.array([[dt * dt, dt * w2 + w2x], [dt, w2]])
    ref = est[:, 0] - est[:, 1]
    u = np.stack([meas[:, 1] - est[:, 6], ref], axis=1)
    # x = (p, v) before the sample; the output is p after it (feed-through of this sample's input).
    _, p, _ = dlsim((A, B, A[:1], B[:1], 1.0), u[1:], x0=np.array([ref[0], 0.0]))
    p = np.concatenate([[ref[0]], p[:, 0]])
    return p - ref + est[:, 4]


def test_rear_wheelbase_track_is_the_front_observers_reconstructed_road():
    """With sensors, the rear corner's window holds the front corner's road
    reconstructed from its observer and wheel accelerometer (no true road in the
    loop): equal to the independent state-space recomputation from the recorded
    readings and estimates (1e-9 of the bump's height). Over a 2 cm bump (half
    car, pred_lqr, 28 ms) it has the true front road's height within 10 %
    (measured 0.99x, correlation 0.97: the filter's tail after the bump), where
    the observer's road estimate (``track_crossover=None``, kept as the track
    exactly) has the shape (correlation > 0.99) at about half the height
    (measured 0.52x: the Kalman road model's gain is set for ISO roads, not for
    a 0.1 s bump). The rear corner's a_b RMS and peak with the reconstructed
    window are below those without the window (measured 0.847 against 0.945
    m/s^2, peak 2.58 against 2.84) and below those with the observer's road
    (0.854, peak 3.50). Both engines' default observer on the half car (the
    body-velocity filter on)."""
    from mrsuspension.sensing import KalmanObserver
    from mrsuspension.sensing.kalman import TRACK_CROSSOVER_HZ
    from mrsuspension.vehicle.engine import VEHICLE_BODY_ACC_MODEL_STD, VEHICLE_BODY_VELOCITY_CROSSOVER_HZ
    bump = VehicleRoad(Bump(height=0.02, start=0.1, speed=20.0))
    kw = dict(t_end=0.45, sensors=SENS, record_sensing=True, engine="numba", record_every=10)
    ctrl = make_vehicle_controller("pred_lqr")
    half = load_vehicle(EXAMPLES / "vehicle_half.toml").with_delay(0.028)
    base = VehicleScenario(vehicle=half, controller=ctrl, road=bump, passive_damping=False)
    on = run_vehicles(VehicleScenario(vehicle=half, controller=ctrl, road=bump, passive_damping=False,
                                      preview=True), **kw)
    raw = run_vehicles(VehicleScenario(vehicle=half, controller=ctrl, road=bump, passive_damping=False,
                                       preview=True),
                       observer=KalmanObserver(body_acc_model_std=VEHICLE_BODY_ACC_MODEL_STD, track_crossover=None,
                                               body_velocity_crossover=VEHICLE_BODY_VELOCITY_CROSSOVER_HZ),
                       **kw)
    off = run_vehicles(base, **kw)
    true_front = on.corner_series["road"][0, :, 0]               # 1 kHz record of the front road
    # The observer's road estimate as the track.
    track = raw.sensing["wheelbase_track_m"][0, 1]            # rear corner
    front_est = raw.sensing["estimates"][0, 0, :, 4]
    np.testing.assert_array_equal(track, front_est)            # no fallback on this record
    n = min(true_front.size, front_est.size)
    assert np.corrcoef(front_est[:n], true_front[:n])[0, 1] > 0.99
    assert 0.3 < front_est.max() / true_front.max() < 0.8
    # The reconstructed road (the default).
    for r in (on, raw):
        assert not r.sensing["modes"].any()
        assert np.abs(r.sensing["wheelbase_track_m"][0, 0]).max() == 0.0   # the front corner has none
    track = on.sensing["wheelbase_track_m"][0, 1]
    want = _track_from_records(on.sensing["estimates"][0, 0], on.sensing["measurements"][0, 0],
                               TRACK_CROSSOVER_HZ, 1e-3)
    assert np.abs(track - want).max() <= 1e-9 * 0.02
    assert 0.9 < track[:n].max() / true_front.max() < 1.1
    assert np.corrcoef(track[:n], true_front[:n])[0, 1] > 0.95
    rear = on.corner_names[1]
    got, none, obs_road = (r.summary["corners"][rear] for r in (on, off, raw))
    assert got["body_acc_rms"][0] < obs_road["body_acc_rms"][0] < none["body_acc_rms"][0]
    assert got["body_acc_peak"][0] < none["body_acc_peak"][0] < obs_road["body_acc_peak"][0]


def test_reconstructed_track_has_the_random_roads_amplitude():
    """On a random road the weights were not set on (full car, pred_lqr, ISO C
    harmonic, coherent tracks, 20 m/s, seed 7, 3 s, the default observer; the
    crossovers were set on seeds 0-4) each rear track follows its front
    wheel's true road, both high-passed by a centred 0.2 s moving average from
    1 s on: regression slope 1 within 5 % (measured 0.984 and 0.975; with mpc
    0.981 on both sides), correlation > 0.97 (0.987, 0.988) and no lag (the
    best of -20 .. 20 ms shifts: 0). The observer's road estimate on the same
    record: slope 0.57 and 0.58."""
    road = VehicleRoad(make_road("iso-C:harmonic", speed=20.0, seed=7), tracks="coherent")
    res = run_vehicles(VehicleScenario(vehicle=FULL, controller=make_vehicle_controller("pred_lqr"), road=road,
                                       preview=True, passive_damping=False),
                       t_end=3.0, sensors=SENS, record_sensing=True, engine="numba", record_every=10)

    def hp(x, m=200):
        c = np.convolve(x, np.ones(m) / m, mode="valid")
        return x[m // 2:m // 2 + c.size] - c

    assert not res.sensing["modes"].any()
    for rear in (2, 3):
        front = rear - 2
        true = hp(res.corner_series["road"][0, 1000:3001, front])
        track = hp(res.sensing["wheelbase_track_m"][0, rear, 1000:3001])
        obs = hp(res.sensing["estimates"][0, front, 1000:3001, 4])
        assert abs(track @ true / (true @ true) - 1.0) < 0.05
        assert np.corrcoef(track, true)[0, 1] > 0.97
        shifts = [track[50 + k:track.size - 50 + k] @ true[50:-50] for k in range(-20, 21)]
        assert int(np.argmax(shifts)) == 20
        assert 0.5 < obs @ true / (true @ true) < 0.7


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
    from mrsuspension.sensing import KalmanObserver
    for bad in (0.0, -1.0, float("nan"), "0.2", True):
        with pytest.raises(ParameterError, match="`track_crossover` must be a positive frequency in Hz or None"):
            KalmanObserver(track_crossover=bad)


def test_cli_vehicle_estimated_sensing_runs_and_refuses_sensors_without_it(capsys):
    veh = str(EXAMPLES / "vehicle_half.toml")
    assert main(["simulate", "--vehicle", veh, "--controller", "skyhook", "--road", "iso-C", "--t-end", "0.05",
                 "--sensing", "estimated", "--sensors", str(EXAMPLES / "sensors.toml"), "--engine", "numpy",
                 "--json"]) == 0
    import json
    out = json.loads(capsys.readouterr().out)
    assert out["engine"] == "numpy+sensing"
    assert main(["simulate", "--vehicle", veh, "--controller", "skyhook", "--road", "iso-C", "--t-end", "0.2",
                 "--sensors", str(EXAMPLES / "sensors.toml")]) == 2
    assert "`--sensors` needs `--sensing estimated`" in capsys.readouterr().err
