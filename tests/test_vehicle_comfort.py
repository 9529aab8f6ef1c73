"""The vehicle's running ISO 2631-1 metrics: the seat's Wk, pitch and roll We, a_v, and each
corner's Wk and settling times, filtered at every plant step in the engines.

Reference sources: ``scipy.signal.sosfilt`` on the sections of
:func:`mrsuspension.metrics.wk_sos` (an independent implementation of the same
filter); the record-based metrics of :mod:`mrsuspension.vehicle.comfort` and
:func:`mrsuspension.summary.scenario_metrics` on recorded series (the existing
definitions), on the same samples (10 kHz records: the same numbers up to the
summation order) and on 1 kHz records (the bilinear design of the same filter
at 1 kHz instead of 10 kHz: the :func:`~mrsuspension.metrics.wk_sos` docstring
bounds its magnitude error from 0.1 to 80 Hz by 1.4 % at 1 kHz, about 0.01 %
at 10 kHz; measured here on the scenarios below: at most 0.15 % on the seat's
Wk, 0.24 % on pitch We, 0.15 % on a corner's Wk); the settling time of the
records is located on the 1 ms grid of the records (measured: within 0.6 ms).
"""
from __future__ import annotations

import json
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.errors import ParameterError
from mrsuspension.metrics import WE_PARAMETERS, WK_PARAMETERS, wk_sos
from mrsuspension.roads import Bump, make_road
from mrsuspension.simulate.running import WK_SECTIONS, weighting_sections, wk_step
from mrsuspension.summary import scenario_metrics
from mrsuspension.vehicle import VehicleRoad, VehicleScenario, make_vehicle_controller, run_vehicles
from mrsuspension.vehicle.comfort import running_total_value
from mrsuspension.vehicle.io import load_vehicle

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FULL = load_vehicle(EXAMPLES / "vehicle_full.toml").with_delay(0.028)
HALF = load_vehicle(EXAMPLES / "vehicle_half.toml").with_delay(0.028)
SIGNALS = ("body_acc", "deflection", "tire_deflection", "tire_load")


@pytest.mark.parametrize("weighting, parameters", [("wk", WK_PARAMETERS), ("we", WE_PARAMETERS)])
def test_weighting_sections_step_is_sosfilt(weighting, parameters):
    """wk_step on the engines' coefficients (We padded with a pass-through section) is
    scipy's sosfilt of the standard's sections, sample by sample, to 1e-12 of the peak."""
    from scipy import signal
    fs = 1e4
    c, ok = weighting_sections(fs, weighting)
    assert ok and c.shape == (6 * WK_SECTIONS,)
    x = np.random.default_rng(3).standard_normal(3000)
    want = signal.sosfilt(wk_sos(fs, parameters), x)
    z = np.zeros(2 * WK_SECTIONS)
    got = np.empty_like(x)
    for k, v in enumerate(x):
        got[k], z = wk_step(v, z, c)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_weighting_sections_refuse_bad_input():
    with pytest.raises(ParameterError, match="weighting"):
        weighting_sections(1e4, "wz")
    c, ok = weighting_sections(150.0, "wk")       # Wk is defined to 100 Hz: no filter below 200 Hz
    assert not ok and not c.any()


def _iso(seed):
    return VehicleRoad(make_road("iso-C", speed=20.0, seed=seed), tracks="independent")


@pytest.mark.parametrize("vehicle, ctrl, road", [
    (FULL, "skyhook", _iso(0)), (FULL, "skyhook", VehicleRoad(Bump())), (HALF, "dd_smc", _iso(3))],
    ids=["full-iso", "full-bump", "half-iso"])
def test_running_metrics_follow_the_1_khz_records(vehicle, ctrl, road):
    """Running (every 0.1 ms step) vs record-based (1 kHz records) on 2 s: a_v and its
    components within 1.5 % (the 1 kHz design's bound, module docstring), each
    corner's Wk as well, its settling times within 1 ms (one record interval) on the
    bump (on the random roads neither has one)."""
    sc = VehicleScenario(vehicle=vehicle, controller=make_vehicle_controller(ctrl), road=road)
    res = run_vehicles(sc, t_end=2.0, engine="numba", record_every=10)
    rec = res.metrics(0, excitation_start=road.start)["metrics"]
    run = running_total_value(res, 0)
    assert set(run) == {k for k in rec if k.startswith(("a_v", "seat_", "pitch_a_w", "roll_a_w", "comfort"))}
    for key, v in run.items():
        if key != "comfort_class":
            assert v == pytest.approx(rec[key], rel=1.5e-2, abs=1e-9), key
    for c in res.corner_names:
        q = scenario_metrics(res.corner(c), 0, excitation_start=road.start)
        s = res.summary["corners"][c]
        assert s["body_acc_weighted_rms"][0] == pytest.approx(q["body_acc_weighted_rms_m_s2"], rel=1.5e-2), c
        if road.stationary:   # a random road: nothing settles, no settling time either way
            assert not any(k.endswith("settling_time_s") for k in q), c
            assert not any(k.endswith("settling_time") for k in s), c
            continue
        for key in SIGNALS:
            want, got = q[f"{key}_settling_time_s"], s[f"{key}_settling_time"][0]
            if want is None:
                assert np.isnan(got), (c, key)
            else:
                assert got == pytest.approx(want, abs=1e-3), (c, key)


def test_recorded_metrics_count_from_metrics_start_as_the_running_ones():
    """With ``metrics_start`` > 0 a recorded run's metrics (a_v and its components, each
    corner's Wk, tyre-load peak and index, from the 10 kHz series) count from
    ``metrics_start`` as the running ones do (the reference: the same run without
    records, whose accumulators count from there), to rounding. (The series' values
    counted from t = 0 before: 1-18 % off here.)"""
    sc = VehicleScenario(vehicle=HALF, controller=make_vehicle_controller("skyhook"), road=VehicleRoad(Bump()))
    full = run_vehicles(sc, t_end=0.3, engine="numba", metrics_start=0.1)
    bare = run_vehicles(sc, t_end=0.3, engine="numba", metrics_start=0.1, record=False)
    assert full.metrics_start == bare.metrics_start == full.corner(0).metrics_start == pytest.approx(0.1, abs=1e-12)
    got, want = full.metrics(0), bare.metrics(0)
    for key, v in want["metrics"].items():
        assert got["metrics"][key] == (v if not isinstance(v, float) else pytest.approx(v, rel=1e-9)), key
    for c in full.corner_names:
        for key in ("body_acc_weighted_rms_m_s2", "tire_load_peak_N", "tire_load_rms_over_static",
                    "lift_off_fraction"):
            assert got["corners"][c][key] == pytest.approx(want["corners"][c][key], rel=1e-9, abs=1e-12), (c, key)


def test_coarse_records_report_the_running_weighted_values():
    """Records at 100 Hz (``record_every=100``) are too coarse for Wk and We: a_v, its
    components and each corner's Wk are then the engine's running values, as without
    records (the reference: the same run with ``record=False``), to the bit. (They were
    left out of the metrics before.)"""
    sc = VehicleScenario(vehicle=HALF, controller=make_vehicle_controller("skyhook"), road=VehicleRoad(Bump()))
    # (on the kernel: 0.3 s of the numpy reference's half car took 37 s of the suite)
    coarse = run_vehicles(sc, t_end=0.3, engine="numba", record_every=100)
    bare = run_vehicles(sc, t_end=0.3, engine="numba", record=False)
    got, want = coarse.metrics(0), bare.metrics(0)
    for key in ("a_v_m_s2", "seat_a_wz_m_s2", "pitch_a_w_rad_s2", "comfort_class"):
        assert got["metrics"][key] == want["metrics"][key], key
    for c in coarse.corner_names:
        for key in ("body_acc_weighted_rms_m_s2", "comfort_class"):
            assert got["corners"][c][key] == want["corners"][c][key], (c, key)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_vehicle_on_stationary_roads_tracks_no_settling_and_changes_nothing_else(engine):
    """As on the quarter car (``test_running_metrics``): full cars on random roads alone track
    no settling states and report none; every other metric is bit for bit that of the same
    car in a batch with a bump car, which tracks them."""
    rnd = VehicleScenario(vehicle=FULL, controller=make_vehicle_controller("skyhook"), road=_iso(1))
    # A groundhook car over a 25 cm bump: its front-left body acceleration settles at 0.105 s
    # (measured at 0.5 ms and at 0.1 ms steps, 0.1046 and 0.1047 s) and stays settled to 0.3 s,
    # so a 0.15 s run reports a settling time. The 0.5 ms step keeps the numpy reference to
    # 300 steps (its cost is its number of steps); the property tested does not depend on it.
    bump = VehicleScenario(vehicle=FULL, controller=make_vehicle_controller("groundhook"),
                           road=VehicleRoad(Bump(length=0.25)))
    alone = run_vehicles([rnd], t_end=0.15, dt=5e-4, engine=engine, record=False)
    mixed = run_vehicles([rnd, bump], t_end=0.15, dt=5e-4, engine=engine, record=False)
    m_alone, m_mixed = alone.metrics(0), mixed.metrics(0)
    assert m_alone == m_mixed
    for c in alone.corner_names:
        assert not any(k.endswith("settling_time") for k in alone.summary["corners"][c]), c
        for key, v in alone.summary["corners"][c].items():
            np.testing.assert_array_equal(v[0], mixed.summary["corners"][c][key][0], err_msg=(c, key))
    assert mixed.metrics(1)["corners"]["front_left"]["body_acc_settling_time_s"] is not None


def _cli(extra, t_end):
    return ["simulate", "--vehicle", str(EXAMPLES / "vehicle_full.toml"), "--controller", "skyhook",
            "--road", "bump", "--delay-ms", "28", "--t-end", f"{t_end:g}", "--json", *extra]


def test_cli_without_out_keeps_no_series_and_the_same_metrics(capsys):
    """Without --out the CLI records nothing: the keys are those of a recorded run
    (--record-every 1: the same 10 kHz samples), the values the same up to the
    summation order (1e-9 relative), and the peak of traced allocations of a 10x
    longer run grows by less than 1 MB (the records of 5 s would be 21 MB; the bump
    is fed in chunks of CHUNK_STEPS, which both runs fill)."""
    assert main(_cli(["--record-every", "1"], 1.0)) == 0
    rec = json.loads(capsys.readouterr().out)["scenarios"][0]
    peaks = []
    for t_end in (0.5, 5.0):
        tracemalloc.start()
        assert main(_cli([], t_end)) == 0
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] - peaks[0] < 1e6, peaks
    capsys.readouterr()
    assert main(_cli([], 1.0)) == 0
    run = json.loads(capsys.readouterr().out)["scenarios"][0]
    for got, want in [(run["metrics"], rec["metrics"])] + [(run["corners"][c], rec["corners"][c])
                                                          for c in rec["corners"]]:
        assert set(got) == set(want)      # the order of the keys is the quarter car's of each path
        for key, v in want.items():
            if isinstance(v, float):
                assert got[key] == pytest.approx(v, rel=1e-9, abs=1e-12), key
            else:
                assert got[key] == v, key
