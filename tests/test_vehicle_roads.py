"""The filtered-noise roads the vehicle kernel steps itself (vehicle.engine.VehicleRoadPlan).

Reference numbers: the road heights of :class:`mrsuspension.vehicle.roads.TrackFeeder`
(the existing path, which feeds every road from Python), the kernel's run with every
road fed (``kernel_roads=False``) and the numpy reference stepper (fed by the feeder).
"""
from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from mrsuspension.errors import ParameterError
from mrsuspension.roads import Bump, Eq22Road, FilteredNoiseRoad, make_road, ou_parameters
from mrsuspension.simulate.scenario import make_grid
from mrsuspension.vehicle import VehicleRoad, VehicleScenario, make_vehicle_controller, run_vehicles
from mrsuspension.vehicle import engine as vengine
from mrsuspension.vehicle.io import load_vehicle
from mrsuspension.vehicle.roads import RIGHT_SEED_OFFSET, TrackFeeder

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FULL = load_vehicle(EXAMPLES / "vehicle_full.toml").with_delay(0.028)
HALF = load_vehicle(EXAMPLES / "vehicle_half.toml").with_delay(0.02)
#: 40 m/s: the rear wheels reach the start after L / v = 2.7 / 40 s (1350 road steps of 50 us).
SPEED = 40.0


def _sc(vehicle, road, ctrl="skyhook", **kw):
    return VehicleScenario(vehicle=vehicle, controller=make_vehicle_controller(ctrl), road=road, **kw)


def _full_roads():
    """Every way a full car's tracks are built from a filtered-noise road."""
    return [VehicleRoad(make_road("iso-C", speed=SPEED, seed=3), tracks="independent"),
            VehicleRoad(make_road("iso-D", speed=SPEED, seed=4), tracks="identical", side="left"),
            VehicleRoad(Eq22Road(speed=SPEED, seed=5, initial="stationary"), tracks="independent", side="right"),
            VehicleRoad(FilteredNoiseRoad(road_class="B", speed=SPEED, seed=6, initial="stationary"),
                        tracks="identical", side="right")]


def _feeder_heights(sc, grid):
    """(nc, n_record) plant road under each corner at the plant steps, from TrackFeeder."""
    v = sc.vehicle
    z = TrackFeeder(sc.road, v.kind, v.wheelbase, v.track_width, 0.5 * grid.dt).next(2 * grid.n_steps + 1)
    return z[:v.n_corners, ::2]


def test_the_plan_steps_the_filtered_noise_roads_and_feeds_the_others():
    """Filtered-noise roads (ISO by the filtered method, Eq. 22, FilteredNoiseRoad) are
    stepped in the kernel unless their tracks are coherent; bumps, harmonic ISO roads and
    file roads stay fed. The rear delay is the wheelbase's, the ring d + 3 long; the
    independent right track is the base road with seed + RIGHT_SEED_OFFSET."""
    grid = make_grid(0.01, 1e-4, 1e-3, 1)
    scs = [_sc(FULL, r) for r in _full_roads()]
    scs += [_sc(FULL, VehicleRoad(Bump(speed=SPEED))),
            _sc(FULL, VehicleRoad(make_road("iso-C:harmonic", speed=SPEED, seed=1), tracks="coherent")),
            _sc(FULL, VehicleRoad(make_road("iso-C:ifft", speed=SPEED, seed=1)))]
    b = vengine.pack_vehicles(scs, grid)
    plan = vengine._road_plan(scs, b, 0.5 * grid.dt, True)
    np.testing.assert_array_equal(plan.own, [1, 1, 1, 1, 0, 0, 0])
    assert plan.fed == (4, 5, 6)
    np.testing.assert_array_equal(plan.zrow[4:], [0, 1, 2])
    d = round(FULL.wheelbase / SPEED / (0.5 * grid.dt))
    np.testing.assert_array_equal(plan.delay[:4], d)
    assert plan.ring_len == d + 3
    np.testing.assert_array_equal(plan.copy[:4], [0, 1, 0, 1])
    np.testing.assert_array_equal(plan.mute[:4], [[0, 0], [0, 1], [1, 0], [1, 0]])
    right = ou_parameters(make_road("iso-C", speed=SPEED, seed=3 + RIGHT_SEED_OFFSET), 0.5 * grid.dt)
    assert int(plan.base[0, 1]) == right.base and plan.sigma[0, 1] == right.sigma
    fed_only = vengine._road_plan(scs, b, 0.5 * grid.dt, False)
    assert fed_only.fed == tuple(range(len(scs))) and not fed_only.own.any()


@pytest.mark.parametrize("vehicle", [FULL, HALF], ids=["full", "half"])
def test_kernel_road_heights_are_the_feeders_exactly(vehicle, monkeypatch):
    """The road under every corner (recorded ``road`` series) of the in-kernel tracks equals
    TrackFeeder's heights bit for bit -- wheelbase delay (before the rear wheel reaches the
    start it sees the first height), independent and identical tracks, one-sided excitation,
    a stationary start -- across kernel calls (chunks of 777 steps here), and the whole
    run equals the kernel's run on the fed tracks bit for bit."""
    monkeypatch.setattr(vengine, "LONG_CHUNK_STEPS", 777)
    roads = _full_roads() if vehicle is FULL else [VehicleRoad(make_road("iso-C", speed=SPEED, seed=3)),
                                                   VehicleRoad(Eq22Road(speed=SPEED, seed=5, initial="stationary"))]
    scs = [_sc(vehicle, r) for r in roads]
    t_end = 0.2
    own = run_vehicles(scs, t_end=t_end, engine="numba")
    fed = run_vehicles(scs, t_end=t_end, engine="numba", kernel_roads=False)
    grid = make_grid(t_end, 1e-4, 1e-3, 1)
    d = round(vehicle.wheelbase / SPEED / 0.5e-4)
    for s, sc in enumerate(scs):
        want = _feeder_heights(sc, grid)
        got = own.corner_series["road"][s].T
        np.testing.assert_array_equal(got, want)
        rear = vehicle.n_corners // 2
        assert np.all(got[rear:, : d // 2 + 1] == want[:rear, :1])   # the first height, held
        assert np.ptp(got[rear:, d // 2 + 1:]) > 0 or sc.road.side != "both"
    for got, want in ((own.states, fed.states), (own.body_acceleration, fed.body_acceleration),
                      *((own.corner_series[k], fed.corner_series[k]) for k in fed.corner_series)):
        np.testing.assert_array_equal(got, want)
    for name in fed.corner_names:
        for key, v in fed.summary["corners"][name].items():
            np.testing.assert_array_equal(own.summary["corners"][name][key], v)


@pytest.mark.parametrize("vehicle", [FULL, HALF], ids=["full", "half"])
def test_kernel_on_its_own_roads_equals_the_numpy_reference(vehicle):
    """The kernel stepping the tracks itself against the numpy reference fed by
    TrackFeeder: with the wheelbase delay, independent tracks and one-sided excitation
    they agree to 1e-12 relative (states, body accelerations, every corner series and
    the running metrics)."""
    roads = (_full_roads()[:3] if vehicle is FULL
             else [VehicleRoad(make_road("iso-C", speed=SPEED, seed=3)),
                   VehicleRoad(Eq22Road(speed=SPEED, seed=5, initial="stationary"))])
    scs = [_sc(vehicle, r, ctrl) for r, ctrl in zip(roads, ("skyhook", "dd_smc", "passive"))]
    t_end = 0.1       # the rear wheels on the road from L / v = 67.5 ms (SPEED)
    a = run_vehicles(scs, t_end=t_end, engine="numpy")
    b = run_vehicles(scs, t_end=t_end, engine="numba")
    assert a.success and b.success
    grid = make_grid(t_end, 1e-4, 1e-3, 1)
    for s, sc in enumerate(scs):
        np.testing.assert_array_equal(a.corner_series["road"][s].T, _feeder_heights(sc, grid))
    for got, want in ((b.states, a.states), (b.body_acceleration, a.body_acceleration),
                      *((b.corner_series[k], a.corner_series[k]) for k in a.corner_series)):
        for s in range(len(scs)):
            assert np.abs(got[s] - want[s]).max() <= 1e-12 * max(np.abs(want[s]).max(), 1e-300)
    for name in a.corner_names:
        for key, v in a.summary["corners"][name].items():
            np.testing.assert_allclose(b.summary["corners"][name][key], v, rtol=1e-12, atol=0.0)


def test_mixed_batch_of_fed_and_kernel_roads():
    """Fed roads (a bump, coherent harmonic tracks) and in-kernel roads in one batch: each
    scenario's run equals the kernel's run of the fed batch, bit for bit, and the fed
    scenarios read their own rows of the road chunk."""
    scs = [_sc(FULL, VehicleRoad(Bump(speed=SPEED, height=0.03, start=0.02))),
           _sc(FULL, _full_roads()[0]),
           _sc(FULL, VehicleRoad(make_road("iso-C:harmonic", speed=SPEED, seed=2), tracks="coherent",
                                 side="left")),
           _sc(FULL, _full_roads()[1])]
    mixed = run_vehicles(scs, t_end=0.1, engine="numba")
    fed = run_vehicles(scs, t_end=0.1, engine="numba", kernel_roads=False)
    alone = run_vehicles(scs[2], t_end=0.1, engine="numba")
    np.testing.assert_array_equal(mixed.states, fed.states)
    for k in fed.corner_series:
        np.testing.assert_array_equal(mixed.corner_series[k], fed.corner_series[k])
    np.testing.assert_array_equal(mixed.states[2], alone.states[0])


def test_memory_stays_flat_in_t_end_without_records():
    """record=False with the tracks in the kernel: no road chunk is built, the state holds
    a ring of d + 3 heights per side; the peak of traced allocations of a 10x longer run
    grows by less than 1 MB."""
    scs = [_sc(FULL, _full_roads()[0]) for _ in range(2)]
    run_vehicles(scs, t_end=0.01, engine="numba", record=False)     # compile / load
    peaks = []
    for t_end in (0.2, 2.0):
        tracemalloc.start()
        run_vehicles(scs, t_end=t_end, engine="numba", record=False)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] - peaks[0] < 1e6, peaks


def test_kernel_roads_refuses_a_non_bool():
    with pytest.raises(ParameterError, match="kernel_roads"):
        run_vehicles(_sc(FULL, _full_roads()[0]), t_end=0.01, engine="numba", kernel_roads="yes")


def test_a_rounded_wheelbase_delay_warns_and_rounds_as_the_feeder():
    """L / v not a whole number of road steps (17 m/s: 2.7 / 17 s = 3176.5 road steps):
    the in-kernel run warns as the fed one does and delays the rear by the feeder's
    rounded d (heights equal to TrackFeeder's)."""
    sc = _sc(FULL, VehicleRoad(make_road("iso-C", speed=17.0, seed=8), tracks="independent"))
    with pytest.warns(UserWarning, match="wheelbase delay"):
        res = run_vehicles(sc, t_end=0.2, engine="numba")
    grid = make_grid(0.2, 1e-4, 1e-3, 1)
    with pytest.warns(UserWarning, match="wheelbase delay"):
        want = _feeder_heights(sc, grid)
    np.testing.assert_array_equal(res.corner_series["road"][0].T, want)
