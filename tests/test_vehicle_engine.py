"""Vehicle engine: the quarter car as its one-corner case, numba = numpy, controllers,
comfort metrics, the vehicle file and ``simulate --vehicle``.

Reference sources: the quarter-car engine of :mod:`mrsuspension.simulate` (the
existing reference of Eq. 3-4); the numpy reference path for the compiled
kernel; the record-based ISO 2631-1 values (``scipy.signal.sosfilt``) for the
running ones on the same samples; ISO 2631-1:1997 Annex A (Table A.2 We) and Table 1 axis factors,
evaluated analytically here; the minimum-norm property of the pseudo-inverse.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.control import make_controller
from mrsuspension.errors import ParameterError
from mrsuspension.params import Actuator
from mrsuspension.roads import Bump, make_road
from mrsuspension.simulate import Scenario, simulate
from mrsuspension.vehicle import (ModalSkyhook, VehicleModel, VehicleRoad, VehicleScenario,
                                  make_vehicle_controller, run_vehicles)
from mrsuspension.vehicle.comfort import AXIS_FACTORS, running_total_value, vibration_total_value
from mrsuspension.vehicle.io import load_vehicle, parse_vehicle

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FULL = load_vehicle(EXAMPLES / "vehicle_full.toml")


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["numpy", "numba"])
@pytest.mark.parametrize("name", ["passive", "skyhook", "dd_smc", "skyhook_onoff"])
def test_quarter_kind_is_the_quarter_car_engine(name, engine, vehicle_engine_for_quarter_cars):
    """kind = "quarter" reproduces mrsuspension.simulate (numpy reference) to 1e-12
    relative on a random road with the 28 ms delay and the lag of Tables 1-2 (0.2 s:
    seven delays long).
    On the vehicle engine's one-corner case (the fixture turns off the routing of
    quarter cars to the quarter car's engine)."""
    act = Actuator.from_response_times(0.021, 0.027, delay=0.028)
    road = make_road("iso-C", speed=20.0, seed=4)
    ctrl = make_controller(name)
    ref = simulate(Scenario(controller=ctrl, road=road, actuator=act), t_end=0.2)
    res = run_vehicles(VehicleScenario(vehicle=VehicleModel.quarter(actuator=act), controller=ctrl, road=road),
                       t_end=0.2, engine=engine)
    c = res.corner(0)
    for attr in ("states", "body_acceleration", "tire_load", "current_command", "current_applied",
                 "damper_force"):
        got, want = getattr(c, attr)[0], getattr(ref, attr)[0]
        assert np.abs(got - want).max() <= 1e-12 * max(np.abs(want).max(), 1e-300), attr
    for key, v in ref.summary.items():
        assert c.summary[key][0] == pytest.approx(v[0], rel=1e-12), key


@pytest.mark.parametrize("name", ["pred_lqr", "mpc"])
def test_corner_laws_predict_with_the_corners_tyre_damping_contact_and_stops(name):
    """On the full car (examples/vehicle_full.toml with c_t = 300 N s/m and the
    unilateral tyre, its stops kept) every corner's predictor law is packed, to the
    bit, as the quarter car packs it for a Vehicle built by hand from that corner's
    own fields (static share of the body weight / g, spring, c_s, unsprung mass, tyre
    stiffness, c_t, tyre reading, stops): its model predicts with the corner's tyre and
    stops. (The corners' design model dropped c_t, the tyre reading and the stops
    before: a quarter-kind vehicle with them commanded up to 1.25 A off the quarter
    car's pred_lqr over a 10 cm bump.)"""
    from mrsuspension.params import GRAVITY, Vehicle
    from mrsuspension.simulate.scenario import make_grid, pack_batch
    from mrsuspension.vehicle.engine import pack_vehicles
    from mrsuspension.vehicle.model import static_equilibrium
    car = FULL.with_delay(0.028).with_plant(tire_damping=300.0, tire_contact="unilateral")
    assert all(c.stops is not None for c in car.corners)
    grid = make_grid(0.01, 1e-4, 1e-3, 1)
    b = pack_vehicles([VehicleScenario(vehicle=car, controller=make_controller(name), passive_damping=False)], grid)
    share = static_equilibrium(car).sprung_load / GRAVITY
    for i, c in enumerate(car.corners):
        own = Vehicle(sprung_mass=float(share[i]), unsprung_mass=c.unsprung_mass, spring_stiffness=c.spring_stiffness,
                      tire_stiffness=c.tire_stiffness, passive_damping=0.0, tire_damping=c.tire_damping,
                      tire_contact=c.tire_contact, stops=c.stops)
        q = pack_batch([Scenario(vehicle=own, damper=c.damper, actuator=c.actuator, controller=make_controller(name),
                                 passive_damping=False)], grid)
        assert b.lkind[0, i] == q.kind[0]
        np.testing.assert_array_equal(b.params[0, i, :q.params.shape[0]], q.params[:, 0])


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_quarter_kind_runs_on_the_quarter_cars_engine(engine):
    """kind = "quarter" runs through mrsuspension.simulate (vehicle.quarter): the
    VehicleResult carries the quarter car's own numbers bit for bit (states, every
    channel, summary and running metrics), its corner(0) is the quarter car's result,
    with the plant's c_s kept or replaced, a time-varying delay and an initial state."""
    from mrsuspension.vehicle.quarter import quarter_scenario
    act = Actuator(delay=0.028, max_delay=0.1)
    road = make_road("iso-C", speed=20.0, seed=4)
    prof = 0.02 + 0.005 * np.sin(np.arange(101) * 0.05)
    scs = [VehicleScenario(vehicle=VehicleModel.quarter(actuator=act), controller=make_controller(n), road=road,
                           passive_damping=keep, delay_profile=p, x0=x0, label=n)
           for n, keep, p, x0 in (("skyhook", True, None, None), ("pred_lqr", False, prof, None),
                                  ("dd_smc", True, None, (0.01, 0.005, 0.0, 0.1)))]
    res = run_vehicles(scs, t_end=0.1, engine=engine)
    ref = simulate([quarter_scenario(sc) for sc in scs], t_end=0.1, engine=engine)
    assert res.engine == ref.engine == engine and res.kind == "quarter"
    c = res.corner(0)
    assert isinstance(c.scenarios[0], Scenario) and c.scenarios[0].label == "skyhook front"
    np.testing.assert_array_equal(res.states, ref.states)
    for ch, series in res.corner_series.items():
        np.testing.assert_array_equal(series[:, :, 0], getattr(ref, ch))
    for key, v in (ref.summary | ref.running).items():
        np.testing.assert_array_equal(res.summary["corners"]["front"][key], v)
    np.testing.assert_array_equal(res.summary["body"]["heave"]["acc_rms"], ref.summary["body_acc_rms"])
    np.testing.assert_array_equal(res.summary["comfort"]["seat_a_wz"], ref.running["body_acc_weighted_rms"])
    assert not scs[1].keeps_passive_damping and ref.scenarios[1].passive_damping is False


def test_modal_skyhook_on_a_quarter_car_is_its_heave_skyhook(request):
    """On a quarter car the modal skyhook (one mode, one corner: u = G dz_b) runs as the
    continuous skyhook with c_sky = G on the quarter car's engine; the vehicle engine's
    modal law (the independent reference, reached by turning the routing off) gives the
    same series bit for bit, its gain from the damping ratio or given, with the plant's
    c_s kept or replaced, the ideal actuator and a model car that differs."""
    from mrsuspension.params import Vehicle
    act = Actuator.from_response_times(0.021, 0.027, delay=0.028)
    q = VehicleModel.quarter(actuator=act)
    scs = [VehicleScenario(vehicle=q, controller=ModalSkyhook(), road=make_road("iso-C", speed=20.0, seed=4)),
           VehicleScenario(vehicle=q, controller=ModalSkyhook(heave_sky=3000.0), road=Bump(), passive_damping=False),
           VehicleScenario(vehicle=q, controller=ModalSkyhook(damping_ratio=0.3), road=Bump(), ideal_actuator=True,
                           model_vehicle=VehicleModel.quarter(Vehicle(sprung_mass=380.0), actuator=act))]
    new = run_vehicles(scs, t_end=0.1, engine="numpy")
    assert new.corner(0).scenarios[2].controller.name == "skyhook"
    request.getfixturevalue("vehicle_engine_for_quarter_cars")      # the vehicle engine from here
    old = run_vehicles(scs, t_end=0.1, engine="numpy")
    np.testing.assert_array_equal(new.states, old.states)
    for ch, series in old.corner_series.items():
        np.testing.assert_array_equal(new.corner_series[ch], series)


def test_numba_kernel_equals_the_numpy_reference_on_the_full_car():
    """Per-corner laws, the modal skyhook, delays, lags and preview in one batch, and a
    car with unilateral damped tyres and the example's stops over a 15 cm bump at 0 A
    (wheels flying, stops hit): the kernel agrees with the numpy path to 1e-9 relative
    (tanh of numba vs numpy may differ in the last bit)."""
    v28 = FULL.with_delay(0.028)
    lag = tuple(c.with_(actuator=Actuator.from_response_times(0.021, 0.027, delay=0.012 + 0.01 * i))
                for i, c in enumerate(v28.corners))
    vlag = v28.with_(corners=lag)
    road = VehicleRoad(make_road("iso-C", speed=20.0, seed=7), tracks="independent")
    scs = [VehicleScenario(vehicle=v28, controller=make_vehicle_controller("skyhook"), road=road),
           VehicleScenario(vehicle=vlag, controller=make_vehicle_controller("dd_smc"), road=road, preview=True),
           VehicleScenario(vehicle=v28, controller=ModalSkyhook(), road=road, passive_damping=False),
           VehicleScenario(vehicle=vlag, controller=make_vehicle_controller("skyhook_onoff"), road=road),
           VehicleScenario(vehicle=v28.with_plant(tire_contact="unilateral", tire_damping=120.0),
                           controller=make_vehicle_controller("passive_mr", current=0.0), passive_damping=False,
                           road=VehicleRoad(Bump(height=0.15, length=1.0, speed=40.0 / 3.6)))]
    # 0.1 s: the bump car's front wheels have lifted off (at 0.073 s) and hit the stops (measured).
    a = run_vehicles(scs, t_end=0.1, engine="numpy")
    b = run_vehicles(scs, t_end=0.1, engine="numba")
    assert a.success and b.success and a.message == b.message
    front = a.summary["corners"]["front_left"]
    assert front["lift_off_count"][-1] >= 1 and front["stop_contact_time_s"][-1] > 0
    for got, want in ((b.states, a.states), (b.body_acceleration, a.body_acceleration),
                      *((b.corner_series[k], a.corner_series[k]) for k in a.corner_series)):
        for s in range(len(scs)):
            assert np.abs(got[s] - want[s]).max() <= 1e-9 * max(np.abs(want[s]).max(), 1e-12)
    for name in a.corner_names:
        for key, v in a.summary["corners"][name].items():
            np.testing.assert_allclose(b.summary["corners"][name][key], v, rtol=1e-9, atol=1e-12)
    # The running ISO 2631-1 values (seat Wk, pitch and roll We at every plant step): the
    # kernel's are the reference's, and on the same 10 kHz samples the record-based ones
    # (scipy's sosfilt of the same sections) up to the summation order of the RMS.
    assert set(a.summary["comfort"]) == {"seat_a_wz", "pitch_a_w", "roll_a_w"}
    for key, v in a.summary["comfort"].items():
        np.testing.assert_allclose(b.summary["comfort"][key], v, rtol=1e-9, atol=1e-12)
    for s in range(len(scs)):
        rec = vibration_total_value(a.body_acceleration[s], 1e4, scs[s].vehicle.seat_position, a.body_dofs)
        run = running_total_value(a, s)
        assert list(run) == list(rec)
        for key, v in rec.items():
            assert run[key] == (v if key == "comfort_class" else pytest.approx(v, rel=1e-12, abs=1e-15)), key


def test_modal_skyhook_shares_the_modal_forces_out_exactly():
    """T^T G = diag(c): the corner forces add up to the sky forces of every mode; on the
    full car G is the minimum-norm solution (G = pinv(T^T) C)."""
    v = FULL.vehicle
    ms = ModalSkyhook(heave_sky=4000.0, pitch_sky=3000.0, roll_sky=800.0)
    G = ms.distribution(v)
    T = v.corner_map()
    np.testing.assert_allclose(T.T @ G, np.diag([4000.0, 3000.0, 800.0]), atol=1e-9)
    # minimum norm: G lies in the range of T
    np.testing.assert_allclose(T @ np.linalg.lstsq(T, G, rcond=None)[0], G, atol=1e-9)
    auto = ModalSkyhook().gains(v)
    assert np.all(auto > 0)


def test_preview_reports_when_it_does_not_cover_the_delay():
    """L / v = 2.7 / 100 = 27 ms < 28 ms: the rear preview cannot cover the delay."""
    road = VehicleRoad(Bump(speed=100.0))
    res = run_vehicles(VehicleScenario(vehicle=FULL.with_delay(0.028), road=road, preview=True,
                                       controller=make_vehicle_controller("dd_smc")),
                       t_end=0.01, engine="numba")
    np.testing.assert_array_equal(res.preview_covers_delay[0], [True, True, False, False])
    res = run_vehicles(VehicleScenario(vehicle=FULL.with_delay(0.028), road=VehicleRoad(Bump(speed=20.0)),
                                       preview=True, controller=make_vehicle_controller("dd_smc")),
                       t_end=0.01, engine="numba")
    assert res.preview_covers_delay.all()


def test_preview_cover_reads_the_time_varying_delay():
    """A delay profile replaces every corner's delay: L / v = 27 ms (100 m/s) covers
    the actuators' 0 ms but not a profile that reaches 30 ms, and 135 ms (20 m/s) covers
    it (the flag read the actuators' constant delay before)."""
    prof = np.r_[np.full(5, 0.01), np.full(6, 0.03)]           # 11 samples: t_end = 0.01 s
    for speed, rear in ((100.0, False), (20.0, True)):
        res = run_vehicles(VehicleScenario(vehicle=FULL.with_delay(0.0), road=VehicleRoad(Bump(speed=speed)),
                                           preview=True, delay_profile=prof,
                                           controller=make_vehicle_controller("dd_smc")), t_end=0.01,
                           engine="numpy")
        np.testing.assert_array_equal(res.preview_covers_delay[0], [True, True, rear, rear])


def _we_analytic(f):
    """|We(j 2 pi f)| from ISO 2631-1 Table A.2: Hh (0.4 Hz), Hl (100 Hz), Ht (f3 = f4 = 1 Hz, Q4 0.63)."""
    s = 2j * math.pi * f
    w1, w2, w3 = 2 * math.pi * 0.4, 2 * math.pi * 100.0, 2 * math.pi * 1.0
    q = 1 / math.sqrt(2)
    hh = s * s / (s * s + w1 * s / q + w1 * w1)
    hl = w2 * w2 / (s * s + w2 * s / q + w2 * w2)
    ht = (1 + s / w3) / (1 + s / (0.63 * w3) + (s / w3) ** 2)
    return abs(hh * hl * ht)


def test_vibration_total_value_uses_wk_we_and_the_axis_factors():
    """Sines of 1 rad/s^2 amplitude in pitch and roll only: a_w = |We(f)| / sqrt 2 on each
    (to the bilinear warping, 0.1 % at 4 Hz and fs = 2 kHz) and a_v combines them with
    k = 0.40 and 0.63 m/rad; a seat at the CG sees no vertical motion from them."""
    fs = 2000.0
    t = np.arange(int(20 * fs)) / fs
    f = 4.0
    acc = np.zeros((t.size, 3))
    acc[:, 1] = np.sin(2 * math.pi * f * t)
    acc[:, 2] = 0.5 * np.sin(2 * math.pi * f * t)
    out = vibration_total_value(acc, fs, (0.0, 0.0), ("heave", "pitch", "roll"), start=5.0)
    we = _we_analytic(f) / math.sqrt(2)
    assert out["pitch_a_w_rad_s2"] == pytest.approx(we, rel=2e-3)
    assert out["roll_a_w_rad_s2"] == pytest.approx(0.5 * we, rel=2e-3)
    assert out["seat_a_wz_m_s2"] == pytest.approx(0.0, abs=1e-12)
    expect = math.hypot(AXIS_FACTORS["pitch"] * we, AXIS_FACTORS["roll"] * 0.5 * we)
    assert out["a_v_m_s2"] == pytest.approx(expect, rel=2e-3)
    # A seat 1 m behind the CG sees +1 m/s^2 per rad/s^2 of pitch (z_seat = z - x theta).
    out2 = vibration_total_value(acc, fs, (-1.0, 0.0), ("heave", "pitch", "roll"), start=5.0)
    assert out2["seat_a_wz_m_s2"] > 0.1


@pytest.mark.parametrize("kw, match", [
    (dict(scenarios=None), r"`scenarios` must be a VehicleScenario or a sequence of them"),
    (dict(scenarios=[]), r"`scenarios` is empty; give at least one VehicleScenario"),
    (dict(scenarios=[Scenario()]), r"`scenarios\[0\]` must be a VehicleScenario \(got Scenario\)"),
    (dict(progress=5), r"`progress` must be None or a callable"),
    (dict(record="no"), r"`record` must be True or False"),
    (dict(record_sensing=1), r"`record_sensing` must be True or False \(got 1\)"),
    (dict(record_every=True), r"`record_every` must be a positive integer \(got True\)"),
    # it was ignored without a word: there are no readings to keep without sensors
    (dict(record_sensing=True), r"`record_sensing` keeps the sensors' readings and estimates: give `sensors`"),
])
def test_run_vehicles_refuses_bad_run_arguments_by_name(kw, match):
    kw = dict(kw)
    scs = kw.pop("scenarios", [VehicleScenario(vehicle=FULL.vehicle)])
    with pytest.raises(ParameterError, match=match):
        run_vehicles(scs, t_end=0.01, engine="numpy", **kw)


def test_vehicle_file_refuses_unknown_keys_by_name(tmp_path):
    base = (EXAMPLES / "vehicle_half.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(base.replace("spring_N_m = 25000.0             # bounce 1.20 Hz",
                                "spring_N_m = 25000.0\nspring_rate = 3.0"))
    with pytest.raises(ParameterError, match="'spring_rate' in \\[front\\]"):
        load_vehicle(bad)
    with pytest.raises(ParameterError, match="kind"):
        parse_vehicle({"vehicle": {"kind": "truck", "sprung_mass_kg": 1.0}, "front": {}})
    with pytest.raises(ParameterError, match="unknown key\\(s\\) 'wheels'"):
        parse_vehicle({"vehicle": {"kind": "quarter", "sprung_mass_kg": 300.0}, "wheels": {}})
    with pytest.raises(ParameterError, match="anti_roll_N_m"):
        text = base.replace("tire_N_m = 200000.0\n\n[rear]", "tire_N_m = 200000.0\nanti_roll_N_m = 100.0\n\n[rear]")
        (tmp_path / "arb.toml").write_text(text)
        load_vehicle(tmp_path / "arb.toml")
    with pytest.raises(ParameterError, match="`\\[front\\] anti_roll_N_m` needs kind = 'full' \\(a quarter car"):
        parse_vehicle({"vehicle": {"kind": "quarter", "sprung_mass_kg": 320.0},      # accepted and unused before
                       "front": {"unsprung_mass_kg": 40.0, "spring_N_m": 2e4, "damping_N_s_m": 1317.0,
                                 "tire_N_m": 2.2e5, "anti_roll_N_m": 1000.0}})


def test_one_track_cars_refuse_a_one_sided_road_by_name(tmp_path, capsys):
    """A half or quarter car runs on one track, so a road under one side only
    (``side``, a full car's left or right track) has no meaning there: refused by name,
    from the API and from the vehicle file through the CLI (exit 2, one line), instead
    of running the road under both wheels as before. The left/right ``tracks`` rule is
    read as the one track (every rule gives it)."""
    half = load_vehicle(EXAMPLES / "vehicle_half.toml").vehicle
    road = make_road("iso-C", speed=20.0, seed=1)
    for car in (half, VehicleModel.quarter()):
        with pytest.raises(ParameterError, match="`side` = 'left' puts the road under one side of a full car"):
            VehicleScenario(vehicle=car, road=VehicleRoad(road, side="left"))
        VehicleScenario(vehicle=car, road=VehicleRoad(road, tracks="independent"))     # the one track
    text = (EXAMPLES / "vehicle_half.toml").read_text() + '\n[road]\nside = "right"\n'
    (tmp_path / "half_right.toml").write_text(text)
    assert main(["simulate", "--vehicle", str(tmp_path / "half_right.toml"), "--controller", "skyhook",
                 "--road", "bump", "--t-end", "0.01"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "`[road] side` = 'right'" in err[0] and "half car runs on one track" in err[0]


def test_quarter_vehicle_file_is_the_table3_car(tmp_path):
    p = tmp_path / "q.toml"
    p.write_text('[vehicle]\nkind = "quarter"\nsprung_mass_kg = 320.0\n[front]\nunsprung_mass_kg = 40.0\n'
                 'spring_N_m = 20000.0\ndamping_N_s_m = 1317.0\ntire_N_m = 220000.0\n')
    assert load_vehicle(p).vehicle == VehicleModel.quarter()


CLI_KEYS_BODY = ("heave_acc_rms_m_s2", "pitch_acc_rms_rad_s2", "roll_acc_rms_rad_s2", "heave_acc_peak_m_s2",
                 "pitch_acc_peak_rad_s2", "roll_acc_peak_rad_s2", "a_v_m_s2", "status")
CLI_KEYS_CORNER = ("body_acc_rms_m_s2", "body_acc_peak_m_s2", "deflection_rms_m", "deflection_peak_m",
                   "tire_deflection_rms_m", "tire_load_rms_N", "tire_load_peak_N", "body_acc_weighted_rms_m_s2",
                   "wheel_lift_off", "lift_off_fraction")


@pytest.mark.slow
def test_simulate_vehicle_full_json(capsys):
    """The command of the vehicle section of the README, as written (9 scenarios x 10 s)."""
    code = main(["simulate", "--vehicle", str(EXAMPLES / "vehicle_full.toml"), "--controller",
                 "passive,skyhook,modal_skyhook", "--road", "iso-C", "--speed", "20", "--delay-ms", "28",
                 "--seeds", "3", "--t-end", "10", "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    rows = doc["scenarios"]
    assert len(rows) == 9
    assert {(r["controller"], r["seed"]) for r in rows} == {
        (c, s) for c in ("passive", "skyhook", "modal_skyhook") for s in range(3)}
    for r in rows:
        assert r["delay_s"] == 0.028 and r["wheelbase_delay_s"] == pytest.approx(2.7 / 20)
        for key in CLI_KEYS_BODY:
            assert key in r["metrics"], key
        assert list(r["corners"]) == ["front_left", "front_right", "rear_left", "rear_right"]
        for corner in r["corners"].values():
            for key in CLI_KEYS_CORNER:
                assert key in corner, key
        assert r["metrics"]["status"] == "ok"


def test_simulate_vehicle_half_out_and_bad_input(capsys, tmp_path):
    code = main(["simulate", "--vehicle", str(EXAMPLES / "vehicle_half.toml"), "--controller", "dd_smc",
                 "--road", "bump", "--delay-ms", "28", "--t-end", "0.3", "--json", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert list(doc["scenarios"][0]["corners"]) == ["front", "rear"]
    assert "roll_acc_rms_rad_s2" not in doc["scenarios"][0]["metrics"]
    data = np.load(tmp_path / "vehicle_timeseries.npz")
    assert data["states"].shape[-1] == 8 and data["corner_tire_load"].shape[-1] == 2
    assert (tmp_path / "vehicle.png").is_file()
    for argv, match in ((["--vehicle", str(tmp_path / "none.toml")], "does not exist"),
                        (["--vehicle", str(EXAMPLES / "vehicle_full.toml"), "--controller", "nope"], "nope")):
        assert main(["simulate", *argv, "--t-end", "0.01"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and match in err[0]


def test_every_registered_law_runs_per_corner_in_both_engines():
    """Every built-in controller that acts on states (all but the open-loop sequence and
    the plain-Python law, which the engine refuses by name) runs on all four corners; the
    kernel agrees with the numpy path to 1e-9 relative. (Registered laws, mpc included, are
    checked in test_registered_laws_run_on_the_vehicle_kernel: they compile a variant of their own.)"""
    from mrsuspension.control import CONTROLLER_NAMES
    # The mpc law is compiled as a law of its own kind (a kernel variant of its own, see below).
    names = [n for n in CONTROLLER_NAMES if n not in ("open_loop", "python", "mpc")]
    v = FULL.with_delay(0.028)
    road = VehicleRoad(make_road("iso-C", speed=20.0, seed=1), tracks="independent")
    scs = [VehicleScenario(vehicle=v, controller=make_vehicle_controller(n), road=road, preview=True)
           for n in names]
    a = run_vehicles(scs, t_end=0.05, engine="numpy")
    b = run_vehicles(scs, t_end=0.05, engine="numba")
    assert a.success and b.success
    for s in range(len(scs)):
        assert np.abs(a.states[s] - b.states[s]).max() <= 1e-9 * np.abs(a.states[s]).max(), names[s]
    with pytest.raises(ParameterError, match="plain Python and runs on the numpy engine only"):
        run_vehicles(VehicleScenario(vehicle=v, controller=make_vehicle_controller("python", func=lambda *a: 0.0)),
                     t_end=0.01, engine="numba")


def test_plain_python_law_runs_per_corner_on_the_numpy_engine(vehicle_engine_for_quarter_cars):
    """A plain-Python law per corner (numpy engine; ``engine="auto"`` picks it):
    on kind = "quarter" it reproduces the quarter car with the same law
    (mrsuspension.simulate, to 1e-12 of scale), and on the full car a Python
    skyhook force ``c dz_b`` commands what the built-in skyhook (the same
    force through the same inverse damper model) commands, to 1e-12 A. Its
    ``memory`` is kept per corner.
    On the vehicle engine's one-corner case (the fixture turns off the routing of
    quarter cars to the quarter car's engine)."""
    from mrsuspension.control import PythonLaw, Skyhook
    act = Actuator(delay=0.028, max_delay=0.1)
    road = make_road("iso-C", speed=20.0, seed=4)
    calls = []

    def sky(t, state, zr, memory):
        memory["n"] = memory.get("n", 0) + 1
        calls.append(memory["n"])
        return 2500.0 * state[2]

    law = PythonLaw(func=sky, output="force")
    ref = simulate(Scenario(controller=law, road=road, actuator=act), t_end=0.1, engine="numpy")
    res = run_vehicles(VehicleScenario(vehicle=VehicleModel.quarter(actuator=act), controller=law, road=road),
                       t_end=0.1, engine="auto")
    assert res.engine == "numpy"
    c = res.corner(0)
    for attr in ("states", "current_command", "damper_force"):
        got, want = getattr(c, attr)[0], getattr(ref, attr)[0]
        assert np.abs(got - want).max() <= 1e-12 * max(np.abs(want).max(), 1e-300), attr
    calls.clear()
    v = FULL.with_delay(0.028)
    vroad = VehicleRoad(road, tracks="independent")
    py = run_vehicles(VehicleScenario(vehicle=v, controller=law, road=vroad), t_end=0.03)
    assert max(calls) == 31                   # 31 controller samples, one memory per corner
    built = run_vehicles(VehicleScenario(vehicle=v, controller=Skyhook(sky_damping=2500.0), road=vroad),
                         t_end=0.03, engine="numpy")
    assert np.abs(py.corner_series["current_command"] - built.corner_series["current_command"]).max() <= 1e-12


def test_simulate_vehicle_params_route_to_the_right_controller(capsys):
    code = main(["simulate", "--vehicle", str(EXAMPLES / "vehicle_full.toml"), "--road", "iso-C",
                 "--controller", "skyhook,modal_skyhook", "--param", "heave_sky=3000",
                 "--param", "sky_damping=2000", "--t-end", "0.02", "--json"])
    assert code == 0
    rows = json.loads(capsys.readouterr().out)["scenarios"]
    assert [(r["controller"], r["params"]) for r in rows] == [("skyhook", {"sky_damping": 2000.0}),
                                                              ("modal_skyhook", {"heave_sky": 3000.0})]
    for argv in (["--controller", "modal_skyhook", "--param", "bogus=1"],
                 ["--controller", "modal_skyhook", "--param", "roll_sky=-1"]):
        assert main(["simulate", "--vehicle", str(EXAMPLES / "vehicle_full.toml"), *argv, "--t-end", "0.01"]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


class _NaNLaw:
    """A linear law with a NaN gain: its output is NaN at the first sample (test-only)."""

    @staticmethod
    def controller():
        from mrsuspension.control import Controller, PackedLaw, laws

        class NaNGain(Controller):
            name = "nan_gain"

            def pack(self, plant, damper, control_dt, actuator=None):
                return PackedLaw(laws.KIND_LINEAR, np.array([0.0, 0.0, np.nan, 0.0]))

        return NaNGain()


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_non_finite_law_output_is_refused_on_every_path(engine):
    """A law returning NaN raises ParameterError naming the scenario and corner on the
    vehicle, on both backends (numpy at the sample, the kernel after the chunk),
    instead of a silent NaN or a divergence. (The quarter car's paths:
    ``tests/test_kernel.py::test_non_finite_law_output_is_refused``, in the worker
    that compiles the quarter car's kernel anyway.)"""
    ctrl = _NaNLaw.controller()
    with pytest.raises(ParameterError, match=r"scenario 0 \(corner 0\) returned a non-finite output"):
        run_vehicles(VehicleScenario(vehicle=FULL.vehicle, controller=ctrl, road=VehicleRoad(Bump())),
                     t_end=0.01, engine=engine)


def _vehicle_test_skyhook_law(p, cs, x, zr, u_old):
    """A user's skyhook law, c_sky dz_b [N] (the arithmetic of the built-in linear law on g = [0, 0, c, 0])."""
    return p[0] * x[2]


@pytest.mark.slow
def test_registered_laws_run_on_the_vehicle_kernel():
    """The mpc law (a compiled law of its own kind) and a user-registered law run per corner
    on the full-car kernel, one variant for both, and agree with the numpy path to 1e-9
    relative, with and without a preview window; the user's skyhook equals the built-in skyhook
    bit for bit (same arithmetic)."""
    from dataclasses import dataclass

    from mrsuspension.control import Controller, register_controller, register_law
    from mrsuspension.control.base import PackedLaw
    from mrsuspension.control.registry import controller_names

    if "vehicle_test_skyhook" not in controller_names():
        kind = register_law("vehicle_test_skyhook", _vehicle_test_skyhook_law)

        @register_controller("vehicle_test_skyhook")
        @dataclass(frozen=True)
        class _Sky(Controller):
            sky_damping: float = 2500.0
            name = "vehicle_test_skyhook"

            def pack(self, plant, damper, control_dt, actuator=None):
                return PackedLaw(kind, np.array([self.sky_damping]))

    v = FULL.with_delay(0.028)
    road = VehicleRoad(make_road("iso-C", speed=20.0, seed=3), tracks="independent")
    names = ["mpc", "vehicle_test_skyhook", "skyhook"]
    scs = [VehicleScenario(vehicle=v, controller=make_vehicle_controller(n), road=road) for n in names]
    # The preview channel on the vehicle kernel: mpc with the wheelbase window and with a
    # noisy, late front sensor.
    from mrsuspension.sensing import PreviewSensor
    names += ["mpc + wheelbase preview", "mpc + front sensor"]
    scs += [VehicleScenario(vehicle=v, controller=make_vehicle_controller("mpc"), road=road, preview=True),
            VehicleScenario(vehicle=v, controller=make_vehicle_controller("mpc"), road=road,
                            preview_sensor=PreviewSensor(lookahead_s=0.05, height_noise_rms_m=1e-3,
                                                         latency_s=0.01, dropout_rate_per_s=20.0))]
    a = run_vehicles(scs, t_end=0.2, engine="numpy")     # past L/v = 135 ms: the rear road arrives
    b = run_vehicles(scs, t_end=0.2, engine="numba")
    assert a.success and b.success
    assert np.abs(a.states[3] - a.states[0]).max() > 0 and np.abs(a.states[4] - a.states[0]).max() > 0
    for s, n in enumerate(names):
        assert np.abs(a.states[s] - b.states[s]).max() <= 1e-9 * np.abs(a.states[s]).max(), n
    np.testing.assert_array_equal(b.states[1], b.states[2])


def test_open_loop_runs_per_corner_on_both_vehicle_engines():
    """An open-loop current sequence on every corner of the full car: the corners command
    exactly the sequence, the kernel agrees with the numpy path, and a constant 0.5 A
    sequence is the fixed-current damper at 0.5 A bit for bit (same command every sample);
    a sequence shorter than the run is refused in one line."""
    v = FULL.with_delay(0.028)
    road = VehicleRoad(Bump(speed=20.0, height=0.02))
    cur = 0.5 + 0.5 * np.sin(np.arange(301) * 0.05)
    scs = [VehicleScenario(vehicle=v, controller=make_controller("open_loop", currents=tuple(cur)), road=road,
                           passive_damping=False),
           VehicleScenario(vehicle=v, controller=make_controller("open_loop", currents=(0.5,) * 301), road=road,
                           passive_damping=False),
           VehicleScenario(vehicle=v, controller=make_controller("passive_mr", current=0.5), road=road,
                           passive_damping=False)]
    a = run_vehicles(scs, t_end=0.1, engine="numpy")
    b = run_vehicles(scs, t_end=0.1, engine="numba")
    assert a.success and b.success
    for s in range(3):
        assert np.abs(a.states[s] - b.states[s]).max() <= 1e-9 * np.abs(a.states[s]).max()
    for c in range(v.n_corners):
        cmd = a.corner(c).current_command[0][::10]          # one per controller sample
        np.testing.assert_array_equal(cmd, cur[:cmd.size])
    np.testing.assert_array_equal(b.states[1], b.states[2])
    with pytest.raises(ParameterError, match="open-loop current sequence has 301 samples"):
        run_vehicles(scs[:1], t_end=0.5)


@pytest.mark.parametrize("engine", ["numpy", pytest.param("numba", marks=pytest.mark.slow)])
def test_time_varying_delay_on_the_vehicle_is_the_quarter_cars(engine, vehicle_engine_for_quarter_cars):
    """A delay profile tau(t) (5 ms .. 30 ms, Fig. 9's range) on a kind = "quarter"
    vehicle reproduces mrsuspension.simulate with the same profile (numpy reference) to
    1e-12 relative; a profile beyond the corners' max_delay is refused.
    On the vehicle engine's one-corner case (the fixture turns off the routing of
    quarter cars to the quarter car's engine)."""
    act = Actuator.from_response_times(0.021, 0.027, delay=0.028)
    road = make_road("iso-C", speed=20.0, seed=4)
    prof = 0.0175 + 0.0125 * np.sin(np.arange(201) * 0.07)
    ctrl = make_controller("skyhook")
    # 0.15 s (five delays): the profile has moved the states by 1e-3 since 0.12 s (measured; at 0.1 s not yet).
    ref = simulate(Scenario(controller=ctrl, road=road, actuator=act, delay_profile=prof), t_end=0.15)
    res = run_vehicles(VehicleScenario(vehicle=VehicleModel.quarter(actuator=act), controller=ctrl, road=road,
                                       delay_profile=prof), t_end=0.15, engine=engine)
    c = res.corner(0)
    const = simulate(Scenario(controller=ctrl, road=road, actuator=act), t_end=0.15)
    assert np.abs(const.states[0] - ref.states[0]).max() > 1e-6       # the profile matters
    for attr in ("states", "current_applied"):
        got, want = getattr(c, attr)[0], getattr(ref, attr)[0]
        assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max(), attr
    with pytest.raises(ParameterError, match="`delay_profile` must stay within"):
        VehicleScenario(vehicle=FULL.with_delay(0.028), delay_profile=np.full(10, 1.0))


def test_time_varying_delay_full_car_kernel_equals_numpy():
    """The same profile on every corner of the full car: the kernel agrees with the numpy
    path to 1e-9 relative, and differs from the constant-delay run; a profile holding the
    corners' own delay changes nothing (bit for bit)."""
    v = FULL.with_delay(0.028)
    road = VehicleRoad(make_road("iso-C", speed=20.0, seed=3))
    prof = 0.0175 + 0.0125 * np.sin(np.arange(301) * 0.07)
    scs = [VehicleScenario(vehicle=v, controller=make_vehicle_controller(n), road=road, passive_damping=False,
                           delay_profile=prof) for n in ("skyhook", "pred_lqr")]
    scs += [VehicleScenario(vehicle=v, controller=make_vehicle_controller("skyhook"), road=road,
                            passive_damping=False, delay_profile=p) for p in (None, np.full(301, 0.028))]
    # 0.1 s: the profile has moved the states by 1e-3 against the constant delay (measured).
    a = run_vehicles(scs, t_end=0.1, engine="numpy")
    b = run_vehicles(scs, t_end=0.1, engine="numba")
    for s_ in range(len(scs)):
        assert np.abs(a.states[s_] - b.states[s_]).max() <= 1e-9 * np.abs(a.states[s_]).max(), s_
    assert np.abs(a.states[0] - a.states[2]).max() > 1e-6
    # A profile holding the corners' own delay changes nothing, on both engines.
    np.testing.assert_array_equal(a.states[2], a.states[3])
    np.testing.assert_array_equal(b.states[2], b.states[3])


@pytest.mark.parametrize("engine", ["numpy", pytest.param("numba", marks=pytest.mark.slow)])
def test_force_reading_on_the_vehicle_is_the_quarter_cars(engine, vehicle_engine_for_quarter_cars):
    """The force reading of Eq. 3 (``|F_MRD|(t - tau) sgn(ds)``) on a kind = "quarter"
    vehicle reproduces mrsuspension.simulate with the same actuator (numpy reference)
    to 1e-12 relative over 0.12 s (four delays), with the lag of Tables 1-2, a
    constant delay and a delay profile; it differs from the current reading.
    On the vehicle engine's one-corner case (the fixture turns off the routing of
    quarter cars to the quarter car's engine)."""
    act = Actuator.from_response_times(0.021, 0.027, delay=0.028, reading="force")
    road = make_road("iso-C", speed=20.0, seed=4)
    prof = 0.0175 + 0.0125 * np.sin(np.arange(121) * 0.07)
    ctrl = make_controller("skyhook")
    for profile in (None, prof):
        ref = simulate(Scenario(controller=ctrl, road=road, actuator=act, delay_profile=profile), t_end=0.12)
        res = run_vehicles(VehicleScenario(vehicle=VehicleModel.quarter(actuator=act), controller=ctrl, road=road,
                                           delay_profile=profile), t_end=0.12, engine=engine)
        c = res.corner(0)
        for attr in ("states", "current_applied", "damper_force"):
            got, want = getattr(c, attr)[0], getattr(ref, attr)[0]
            assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max(), (attr, profile is None)
    cur = simulate(Scenario(controller=ctrl, road=road, actuator=Actuator.from_response_times(
        0.021, 0.027, delay=0.028)), t_end=0.12)
    assert np.abs(cur.states[0] - ref.states[0]).max() > 1e-6           # the reading matters


@pytest.mark.slow
def test_force_reading_full_car_kernel_equals_numpy(capsys):
    """``simulate --vehicle ... --reading force`` runs on the compiled default engine,
    and a full car with some corners on the force reading (one with a time-varying
    delay) agrees between the kernel and the numpy path to 1e-9 relative."""
    v = FULL.with_delay(0.028, reading="force")
    mixed = v.with_(corners=tuple(c if i % 2 else c.with_(actuator=Actuator(delay=0.02)) for i, c in
                                  enumerate(v.corners)))
    road = VehicleRoad(make_road("iso-C", speed=20.0, seed=3))
    prof = 0.0175 + 0.0125 * np.sin(np.arange(301) * 0.07)
    scs = [VehicleScenario(vehicle=v, controller=make_vehicle_controller("skyhook"), road=road,
                           passive_damping=False),
           VehicleScenario(vehicle=mixed, controller=make_vehicle_controller("pred_lqr"), road=road),
           VehicleScenario(vehicle=v, controller=make_vehicle_controller("skyhook"), road=road,
                           passive_damping=False, delay_profile=prof)]
    a = run_vehicles(scs, t_end=0.15, engine="numpy")
    b = run_vehicles(scs, t_end=0.15, engine="numba")
    for s_ in range(len(scs)):
        assert np.abs(a.states[s_] - b.states[s_]).max() <= 1e-9 * np.abs(a.states[s_]).max(), s_
    assert main(["simulate", "--vehicle", str(EXAMPLES / "vehicle_full.toml"), "--controller", "skyhook",
                 "--reading", "force", "--delay-ms", "28", "--road", "iso-C", "--t-end", "0.2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["scenarios"][0]["reading"] == "force"


@pytest.mark.parametrize("engine", ["numpy", pytest.param("numba", marks=pytest.mark.slow)])
def test_model_mismatch_on_the_vehicle_is_the_quarter_cars(engine, vehicle_engine_for_quarter_cars):
    """``model_vehicle`` / ``model_damper`` on a kind = "quarter" vehicle reproduce
    mrsuspension.simulate's model mismatch (numpy reference) to 1e-12 relative: the
    clipped LQR designs with a car of 0.8x the sprung mass and a damper of 1.2x the
    force, and its inverse model is that damper's; the plant keeps Table 3. The
    mismatch changes the run. (The predictor laws with a mismatched model: the
    full-car test below.)
    On the vehicle engine's one-corner case (the fixture turns off the routing of
    quarter cars to the quarter car's engine)."""
    from dataclasses import replace
    from mrsuspension.params import SigmoidDamper, Vehicle
    act = Actuator(delay=0.028)
    road = make_road("iso-C", speed=15.0, seed=4)
    plant = Vehicle()
    model = plant.with_(sprung_mass=0.8 * plant.sprung_mass)
    d = SigmoidDamper()
    md = replace(d, f0=1.2 * d.f0, b1=1.2 * d.b1, b2=1.2 * d.b2, c1=1.2 * d.c1, c2=1.2 * d.c2)
    ctrl = make_controller("clipped_lqr")
    # 0.12 s (four delays): the mismatch has moved the command by 0.8 A (measured).
    ref = simulate(Scenario(controller=ctrl, road=road, actuator=act, passive_damping=False, model_vehicle=model,
                            model_damper=md), t_end=0.12, engine="numpy")
    res = run_vehicles(VehicleScenario(vehicle=VehicleModel.quarter(actuator=act), controller=ctrl, road=road,
                                       passive_damping=False, model_vehicle=VehicleModel.quarter(model),
                                       model_damper=md), t_end=0.12, engine=engine)
    c = res.corner(0)
    for attr in ("states", "current_command", "damper_force"):
        got, want = getattr(c, attr)[0], getattr(ref, attr)[0]
        assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max(), attr
    nominal = simulate(Scenario(controller=ctrl, road=road, actuator=act, passive_damping=False), t_end=0.12,
                       engine="numpy")
    assert np.abs(nominal.current_command[0] - ref.current_command[0]).max() > 1e-3   # the model matters
    with pytest.raises(ParameterError, match="`model_vehicle` must be a full car"):
        VehicleScenario(vehicle=FULL.with_delay(0.028), model_vehicle=VehicleModel.quarter())
    # Wrong types are ParameterTypeError (a ParameterError and a TypeError), as on Scenario.
    from mrsuspension.errors import ParameterTypeError
    for kw, msg in ((dict(model_damper="hard"), "`model_damper` must be a SigmoidDamper"),
                    (dict(model_vehicle="hard"), "`model_vehicle` must be a VehicleModel"),
                    (dict(controller=3), "`controller` must be a Controller"),
                    (dict(preview_sensor=0.1), "`preview_sensor` must be a PreviewSensor")):
        with pytest.raises(ParameterTypeError, match=msg):
            VehicleScenario(vehicle=FULL.with_delay(0.028), **kw)
    with pytest.raises(ParameterTypeError, match="`vehicle` must be a VehicleModel"):
        VehicleScenario(vehicle="full")


@pytest.mark.slow
def test_model_mismatch_full_car_kernel_equals_numpy():
    """A full car whose laws design with a 1.2x heavier body and a 0.8x damper model,
    with per-corner laws and sensors in the loop: the kernel agrees with the numpy path
    to 1e-9 relative, and the mismatch changes the commands."""
    from dataclasses import replace
    from mrsuspension.sensing import load_sensors
    v = FULL.with_delay(0.028)
    d = v.corners[0].damper
    md = replace(d, f0=0.8 * d.f0, b1=0.8 * d.b1, b2=0.8 * d.b2, c1=0.8 * d.c1, c2=0.8 * d.c2)
    heavy = v.with_(sprung_mass=1.2 * v.sprung_mass)
    road = VehicleRoad(make_road("iso-C", speed=20.0, seed=3))
    scs = [VehicleScenario(vehicle=v, controller=make_vehicle_controller(n), road=road, passive_damping=False,
                           model_vehicle=heavy, model_damper=md) for n in ("skyhook", "pred_lqr")]
    scs.append(VehicleScenario(vehicle=v, controller=make_vehicle_controller("pred_lqr"), road=road,
                               passive_damping=False))
    a = run_vehicles(scs, t_end=0.1, engine="numpy")
    b = run_vehicles(scs, t_end=0.1, engine="numba")
    for s_ in range(len(scs)):
        assert np.abs(a.states[s_] - b.states[s_]).max() <= 1e-9 * np.abs(a.states[s_]).max(), s_
    assert np.abs(a.states[1] - a.states[2]).max() > 1e-6
    sens = load_sensors(EXAMPLES / "sensors.toml")
    a = run_vehicles(scs[1:], t_end=0.05, engine="numpy", sensors=sens)
    b = run_vehicles(scs[1:], t_end=0.05, engine="numba", sensors=sens)
    for s_ in range(2):
        assert np.abs(a.states[s_] - b.states[s_]).max() <= 1e-9 * np.abs(a.states[s_]).max(), s_
    assert np.abs(a.states[0] - a.states[1]).max() > 1e-6


def test_simulate_vehicle_model_mismatch_cli(tmp_path, capsys):
    """``simulate --vehicle F --model-vehicle M``: the laws design with M's 1.2x heavier
    body, the plant is F's; the run differs from the one without a model, and the
    label names the file."""
    text = (EXAMPLES / "vehicle_half.toml").read_text()
    heavy = tmp_path / "heavy.toml"
    heavy.write_text(text.replace("sprung_mass_kg = 700.0", "sprung_mass_kg = 840.0"))
    argv = ["simulate", "--vehicle", str(EXAMPLES / "vehicle_half.toml"), "--controller", "clipped_lqr",
            "--road", "iso-C", "--delay-ms", "28", "--layout", "replace", "--t-end", "0.3", "--json",
            "--engine", "numba"]
    assert main(argv) == 0
    base = json.loads(capsys.readouterr().out)["scenarios"][0]
    assert main(argv + ["--model-vehicle", str(heavy)]) == 0
    row = json.loads(capsys.readouterr().out)["scenarios"][0]
    assert row["model_vehicle"] == str(heavy)
    assert row["metrics"] != base["metrics"]


def test_delay_file_on_the_cli_is_the_api_delay_profile(tmp_path, capsys):
    """``simulate --delay-file F`` (a CSV ``time [s],delay [ms]``, held between its
    samples) gives the quarter car and the full car the same run as the API's
    ``delay_profile`` built by hand from the same samples (bit for bit), and the
    profile changes the run against the constant 28 ms."""
    f = tmp_path / "delay.csv"
    f.write_text("time [s],delay [ms]\n0,10\n0.03,30\n0.06,5\n0.1,20\n")
    n = 101                                                     # 0 .. 0.1 s at 1 ms
    prof = np.select([np.arange(n) < 30, np.arange(n) < 60, np.arange(n) < 100], [0.010, 0.030, 0.005], 0.020)
    act = Actuator(delay=0.028, max_delay=0.1)
    road = make_road("iso-C", speed=20.0, seed=0)
    ctrl = make_controller("skyhook")
    common = ["--controller", "skyhook", "--road", "iso-C", "--speed", "20", "--seeds", "0,", "--delay-ms", "28",
              "--t-end", "0.1", "--json", "--engine", "numpy"]
    assert main(["simulate", *common, "--delay-file", str(f)]) == 0
    row = json.loads(capsys.readouterr().out)["scenarios"][0]
    assert row["delay_file"] == str(f) and row["delay_max_s"] == 0.03
    ref = simulate(Scenario(controller=ctrl, road=road, actuator=act, delay_profile=prof), t_end=0.1, engine="numpy")
    assert row["metrics"]["body_acc_rms_m_s2"] == float(ref.summary["body_acc_rms"][0])
    const = simulate(Scenario(controller=ctrl, road=road, actuator=act), t_end=0.1, engine="numpy")
    assert const.summary["body_acc_rms"][0] != ref.summary["body_acc_rms"][0]
    assert main(["simulate", "--vehicle", str(EXAMPLES / "vehicle_full.toml"), *common[:-1], "numba",
                 "--delay-file", str(f)]) == 0
    row = json.loads(capsys.readouterr().out)["scenarios"][0]
    res = run_vehicles(VehicleScenario(vehicle=FULL.with_delay(0.028), controller=make_vehicle_controller("skyhook"),
                                       road=VehicleRoad(road, tracks=FULL.tracks, side=FULL.side), delay_profile=prof),
                       t_end=0.1, engine="numba")
    assert row["metrics"]["heave_acc_rms_m_s2"] == float(res.summary["body"]["heave"]["acc_rms"][0])


def _probe_corner_law(p, cs, x, zr, u_old):
    return p[0] * x[2]


_PROBE = []   # the probe law's kind, registered once per process


def test_auto_engine_of_the_vehicles_runs_a_short_registered_law_on_numpy(monkeypatch):
    """run_vehicles(engine="auto"): a short batch of a user-registered row law takes numpy
    (its kernel variant would compile first, as on the quarter car:
    mrsuspension.simulate.AUTO_NUMPY_COMPILE_STEPS), a long one the kernel; built-in row
    laws take numpy only for a batch within AUTO_NUMPY_STEPS in a process that has not
    loaded the vehicle kernel (as the quarter car's rule), the predictor laws the kernel."""
    import sys
    from dataclasses import dataclass
    from typing import ClassVar

    from mrsuspension.control import Controller, PackedLaw, register_law
    from mrsuspension.simulate import AUTO_NUMPY_COMPILE_STEPS, AUTO_NUMPY_STEPS
    from mrsuspension.simulate.scenario import make_grid
    from mrsuspension.vehicle.engine import auto_engine, pack_vehicles

    if not _PROBE:
        _PROBE.append(register_law("vehicle_auto_probe", _probe_corner_law))

    @dataclass(frozen=True)
    class Probe(Controller):
        name: ClassVar[str] = "vehicle_auto_probe"

        def pack(self, plant, damper, control_dt, actuator=None):
            return PackedLaw(_PROBE[0], np.array([2500.0]))

    grid = make_grid(0.01, 1e-4, 1e-3, 1)
    car = FULL.vehicle
    own = pack_vehicles([VehicleScenario(vehicle=car, controller=Probe())], grid)
    builtin = pack_vehicles([VehicleScenario(vehicle=car, controller=make_vehicle_controller("skyhook"))], grid)
    per_step = 4 * (1 + 4 / 30)                   # one full car: four corners, four corner rows
    assert auto_engine(own, int(0.99 * AUTO_NUMPY_COMPILE_STEPS / per_step)) == "numpy"
    assert auto_engine(own, int(1.01 * AUTO_NUMPY_COMPILE_STEPS / per_step)) == "numba"
    pred = pack_vehicles([VehicleScenario(vehicle=car, controller=make_vehicle_controller("pred_lqr"))], grid)
    short, long_ = int(0.99 * AUTO_NUMPY_STEPS / per_step), int(1.01 * AUTO_NUMPY_STEPS / per_step)
    monkeypatch.delitem(sys.modules, "mrsuspension.vehicle.kernel", raising=False)
    assert auto_engine(builtin, short) == "numpy" and auto_engine(builtin, long_) == "numba"
    assert auto_engine(pred, 10) == "numba"
    monkeypatch.setitem(sys.modules, "mrsuspension.vehicle.kernel", object())     # loaded
    assert auto_engine(builtin, short) == "numba"


def test_both_packers_refuse_a_corner_law_in_the_same_words():
    """The quarter car's and the vehicles' packers pack each corner with one function
    (simulate.scenario.pack_corner): a current law on an ideal force actuator and an
    open-loop sequence shorter than the run are refused with the same message on both, and
    a corner packs to the same law arrays, delay and lag gains (full car's front-left corner
    against the quarter car built from it)."""
    from mrsuspension.simulate.scenario import make_grid, pack_batch
    from mrsuspension.vehicle.engine import pack_vehicles
    from mrsuspension.vehicle.model import corner_quarter_cars
    grid = make_grid(0.05, 1e-4, 1e-3, 1)
    car = FULL.with_delay(0.028)
    messages = []
    for pack in (lambda kw: pack_batch([Scenario(**kw)], grid),
                 lambda kw: pack_vehicles([VehicleScenario(vehicle=car, **kw)], grid)):
        for kw in (dict(controller=make_controller("sh_add"), ideal_actuator=True),
                   dict(controller=make_controller("open_loop", currents=[0.5] * 10))):
            with pytest.raises(ParameterError) as err:
                pack(kw)
            messages.append(str(err.value))
    assert messages[:2] == messages[2:]
    assert "`ideal_actuator` needs a force law" in messages[0] and "open-loop current sequence" in messages[1]
    corner = car.corners[0]
    q = Scenario(controller=make_controller("pred_lqr"), vehicle=corner_quarter_cars(car)[0],
                 damper=corner.damper, actuator=corner.actuator)
    b = pack_batch([q], grid)
    v = pack_vehicles([VehicleScenario(vehicle=car, controller=make_controller("pred_lqr"))], grid)
    n = b.params.shape[0]
    np.testing.assert_array_equal(v.params[0, 0, :n], b.params[:, 0])
    assert (v.lkind[0, 0], v.window[0, 0], v.delay_steps[0, 0]) == (b.kind[0], b.window[0], b.delay_steps[0, 0])
    assert (v.gain_rise[0, 0], v.gain_fall[0, 0]) == (b.gain_rise[0], b.gain_fall[0])
