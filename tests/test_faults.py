"""Sensor faults: plausibility, masked update, observer health, degraded modes
(Python runtime and the exported C under AddressSanitizer/UBSan), the sensors
file's validation and the fault injection of the sensed simulation.

References: the Kalman gain of a subset of channels is the standard update with
the rows of C and R of those channels, K_S = P C_S' (C_S P C_S' + R_S)^-1
(Simon, Optimal State Estimation, 2006, Sec. 5.1); the ADXL357 ranges
(+-10 g, +-40 g) are from its data sheet, Rev. A.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.control import make_controller
from mrsuspension.errors import ParameterError
from mrsuspension.export import export_c
from mrsuspension.params import Actuator
from mrsuspension.runtime import Runtime
from mrsuspension.runtime.replay import write_sensor_csv
from mrsuspension.sensing import KalmanObserver, SensorSet, load_sensors
from mrsuspension.estimation import health as h
from mrsuspension.estimation import observer as ob
from mrsuspension.sensing.synthetic import linear_car_record
from mrsuspension.sensing.faults import (FaultEvent, FaultInjector, FaultSchedule, inject,
                                         parse_faults)
from mrsuspension.sensing.sensors import Health

ROOT = Path(__file__).resolve().parents[1]
CC = shutil.which("gcc") or shutil.which("cc")
ACT = Actuator(delay=0.028)
SENS = load_sensors(ROOT / "examples" / "sensors.toml")
N = 3000          # 3 s at 1 kHz
#: NaN body acceleration at 1 s, saturated wheel acceleration at 1.5 s, dropout of all channels at 2 s.
FAULTS = FaultSchedule((FaultEvent("nan", "body_acc", 1.0, 0.010),
                        FaultEvent("saturate", "wheel_acc", 1.5, 0.010, value=1e308),
                        FaultEvent("dropout", "all", 2.0, 0.100)))


def _runtime(name="pred_lqr", **kw):
    return Runtime(make_controller(name), sample_time=1e-3, actuator=ACT, passive_damping=False,
                   sensors=kw.pop("sensors", SENS), **kw)


@pytest.fixture(scope="module")
def records():
    clean = linear_car_record(SENS, N, seed=11)
    return clean, inject(clean, FAULTS, 1e-3)


@pytest.fixture(scope="module")
def c_replay(records, tmp_path_factory):
    """The exported pred_lqr controller compiled once with -fsanitize=address,undefined
    and -Wall -Wextra -Werror -pedantic, run on the faulted record."""
    if CC is None:
        pytest.skip("no C compiler on this machine")
    tmp = tmp_path_factory.mktemp("c")
    export_c(_runtime(backend="python"), tmp)
    csv = write_sensor_csv(tmp / "faulted.csv", np.arange(N) * 1e-3, records[1])
    exe = tmp / "replay"
    subprocess.run([CC, "-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-I", str(tmp),
                    str(tmp / "mrs_controller.c"), str(ROOT / "examples" / "mrs_replay_main.c"), "-lm", "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    res = subprocess.run([str(exe), str(csv)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return np.loadtxt(res.stdout.splitlines()[1:], delimiter=",", ndmin=2)[:, 1], res.stderr, csv


def test_masked_steady_gain_matches_the_elementwise_riccati_gain():
    """Two implementations of K_S: numpy's solve on the used rows (health.masked_gains)
    and the elementwise kalman_gain with a channel mask, from the same prior P."""
    rt = _runtime(backend="python")
    d = rt.design
    gains = h.masked_gains(d)
    for m in range(8):
        w = np.array([float(m >> c & 1) for c in range(3)])
        op = d.packed()
        cov = np.zeros(ob.COV_LEN)
        cov[:ob.NX * ob.NX] = d.P_prior.ravel()
        ob.kalman_gain(op, cov, d.packed_noise(), w)
        k = op[ob.O_K:ob.O_K + ob.NX * ob.NY].reshape(ob.NX, ob.NY)
        np.testing.assert_allclose(k, gains[m], rtol=1e-9, atol=1e-12)
        assert np.all(k[:, w == 0] == 0.0)


def test_a_dropped_reading_is_not_substituted():
    """NaN and a saturated reading are both dropped: the same currents and estimates;
    counted under their own cause."""
    meas = linear_car_record(SENS, 200, seed=3)
    a, b = meas.copy(), meas.copy()
    a[100:105, 0] = np.nan
    b[100:105, 0] = 1e308
    ra, rb = _runtime("skyhook", backend="python"), _runtime("skyhook", backend="python")
    np.testing.assert_array_equal(ra.run(a), rb.run(b))
    np.testing.assert_array_equal(ra.estimate, rb.estimate)
    assert np.all(np.isfinite(ra.estimate))
    assert ra.status()["body_acc_nonfinite"] == 5 and ra.status()["body_acc_out_of_range"] == 0
    assert rb.status()["body_acc_out_of_range"] == 5 and rb.status()["body_acc_nonfinite"] == 0
    assert ra.status()["mode"] == "normal" and ra.status()["fallback_entries"] == 0   # 5 ms < hold time


def test_non_finite_estimate_resets_to_the_steady_state_of_the_last_reading():
    rt = _runtime("skyhook", backend="python")
    y = np.array([0.3, -2.0, 0.004])
    rt.step(y)
    rt.set_estimate(np.full(ob.NX, np.nan))
    rt.step([np.nan, np.nan, np.nan])
    assert rt.status()["observer_resets"] == 1
    # The estimate after the reset is xi+ = (I - (I - K C) Phi)^-1 K y, then one prediction.
    assert np.all(np.isfinite(rt.estimate))
    xi = h.reset_matrix(rt.design) @ y
    # its fixed point: the steady filter fed y forever (input force 0) stays at xi
    d = rt.design
    prior = d.Phi @ xi
    np.testing.assert_allclose(prior + d.K @ (y - d.C @ prior), xi, rtol=1e-9, atol=1e-12)


def test_stuck_and_missing_channels_enter_and_leave_the_fallback():
    sens = SENS.with_(health=Health(fallback="fixed", fallback_current=0.5,
                                    fallback_source="test value"))
    rt = _runtime("skyhook", sensors=sens, backend="python")
    meas = linear_car_record(SENS, 400, seed=5)
    meas[100:200, 2] = meas[100, 2]            # stroke sensor stuck for 100 ms
    cur, mode = rt.run(meas[:150], modes=True)
    st = rt.status()
    # 20 equal readings (stuck_time 0.02 s) -> stuck at sample 120; held 0.5 A from there.
    assert st["mode"] == "fallback" and "deflection_stuck" in st["faults"]
    assert mode[:120].sum() == 0 and mode[120:].all()
    np.testing.assert_array_equal(cur[120:], 0.5)
    cur2, mode2 = rt.run(meas[150:], modes=True)
    st = rt.status()
    # Missing after the hold time (20 samples unused), back to normal 20 good samples after the end.
    assert st["deflection_missing"] == 1 and st["fallback_entries"] == 1
    assert st["mode"] == "normal" and st["faults"] == []
    back = 150 + int(np.argmin(mode2))
    assert back == 200 + sens.health.recovery_samples - 1


@pytest.mark.slow
def test_python_and_sanitized_c_agree_on_the_faulted_record(records, c_replay):
    clean, faulted = records
    rt = _runtime()
    py, mode = rt.run(faulted, modes=True)
    c, stderr, _ = c_replay
    assert c.size == N and np.all(np.isfinite(py))
    assert np.max(np.abs(c - py)) <= 1e-9
    st = rt.status()
    for ch in ("body_acc", "wheel_acc", "deflection"):
        assert f"{ch}_stuck" in st and st[f"{ch}_missing"] == 1       # the dropout
    assert st["body_acc_nonfinite"] == 10 and st["wheel_acc_out_of_range"] == 10
    assert st["fallback_entries"] == 1 and st["mode"] == "normal"
    # mrs_status reports the same counters (printed by examples/mrs_replay_main.c).
    assert (f"nonfinite {st['body_acc_nonfinite']}/{st['wheel_acc_nonfinite']}/{st['deflection_nonfinite']}"
            in stderr)
    assert "missing 1/1/1" in stderr and "observer_resets" in stderr
    # The fallback covers the dropout only: from its detection to K samples after its end.
    on = np.flatnonzero(mode)
    assert on[0] >= 2000 and on[-1] < 2100 + 2 * SENS.health.recovery_samples


def test_runtime_replay_prints_counters_and_modes(c_replay, capsys):
    _, _, csv = c_replay
    rc = main(["runtime", "replay", str(csv), "--controller", "pred_lqr", "--delay-ms", "28",
               "--layout", "replace", "--sensors", str(ROOT / "examples" / "sensors.toml")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "body_acc_nonfinite 10" in out and "wheel_acc_out_of_range 10" in out
    assert "fallback spans: 2.0" in out and "mode at end: normal" in out


def test_time_varying_filter_survives_the_faults(records):
    f = records[1]
    rt = _runtime("skyhook", observer=KalmanObserver(kind="time_varying"), backend="python")
    cur = rt.run(np.vstack([f[950:1050], f[1500:1520], f[1990:2130]]))    # the three faults
    assert np.all(np.isfinite(cur)) and np.all(np.isfinite(rt.covariance))
    st = rt.status()
    assert st["body_acc_nonfinite"] == 10 and st["wheel_acc_out_of_range"] == 10 and st["deflection_missing"] == 1
    assert st["mode"] == "normal"


def test_fault_injection_kinds_and_seeded_delays():
    base = np.ones((50, 3))
    ev = (FaultEvent("nan", "body_acc", 0.001, 0.002), FaultEvent("saturate", "wheel_acc", 0.010, 0.001),
          FaultEvent("stuck", "deflection", 0.020, 0.003), FaultEvent("dropout", "all", 0.030, 0.001),
          FaultEvent("bias", "wheel_acc", 0.040, 0.002, value=0.5))
    stream = base + np.arange(50)[:, None] * 1e-3
    out = inject(stream, FaultSchedule(ev), 1e-3, full_scale=(98.0, 392.0, 0.075))
    assert np.isnan(out[1:3, 0]).all() and not np.isnan(out[3, 0])
    assert out[10, 1] == 392.0
    np.testing.assert_array_equal(out[20:23, 2], stream[20, 2])
    np.testing.assert_array_equal(out[30], 0.0)
    np.testing.assert_allclose(out[40:42, 1], stream[40:42, 1] + 0.5)
    # Seeded delays: the same for the same (seed, road seed), different for another road seed.
    sched = FaultSchedule((FaultEvent("nan", "body_acc", 0.0, 0.01, period=1.0, jitter=0.5),), seed=3)
    runs = []
    for road_seed in (100, 100, 101):
        inj = FaultInjector(sched, 1e-3, [road_seed], (1.0, 1.0, 1.0))
        m = np.zeros((3000, 1, 3))
        for j in range(3000):
            inj.apply(m[j], j)
        runs.append(np.flatnonzero(np.isnan(m[:, 0, 0])))
    assert runs[0].size == 30 and np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])


def test_defaults_are_the_data_sheet_ranges():
    s = SensorSet()
    assert s.body_acc.range_max == pytest.approx(10 * 9.80665)       # ADXL357 +-10 g
    assert s.wheel_acc.range_min == pytest.approx(-40 * 9.80665)     # ADXL357 +-40 g
    assert s.deflection.range_max == 0.075


@pytest.mark.parametrize("text, message", [
    ("[body_acc]\nrange_min = 5.0\nrange_max = 1.0\n", "[body_acc] `range_min` (5) must be below `range_max`"),
    ("[wheel_acc]\nstuck_time = -1\n", "[wheel_acc] `stuck_time` must be non-negative"),
    ("[deflection]\nrate_limt = 1\n", "[deflection] has unknown key(s) ['rate_limt']"),
    ("[health]\ninnovation_sigma = 0\n", "[health] `innovation_sigma` must be positive"),
    ("[health]\nrecovery_samples = 2.5\n", "[health] `recovery_samples` must be a positive integer"),
    ("[health]\nfallback = \"fixed\"\n", "`fallback` 'fixed' needs `fallback_current`"),
    ("[health]\nholdtime = 1\n", "[health] has unknown key(s) ['holdtime']"),
    ("[faults]\n[[faults.event]]\nkind = \"spike\"\nchannel = \"body_acc\"\nstart = 1\nduration = 0.01\n",
     "[faults] event 1: `kind` must be one of"),
    ("[faults]\n[[faults.event]]\nkind = \"nan\"\nchannel = \"body_acc\"\nstart = 1\n",
     "[faults] event 1: missing key(s) ['duration']"),
    ("[faults]\n[[faults.event]]\nkind = \"nan\"\nchannel = \"body_acc\"\nstart = 1\nduration = 0.5\n"
     "period = 0.4\n", "[faults] event 1: `duration` + `jitter` (0.5 s) must not exceed `period`"),
])
def test_sensor_file_fields_are_checked_by_name(tmp_path, text, message, capsys):
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(ParameterError) as err:
        load_sensors(p)
    assert message in str(err.value) and str(p) in str(err.value)
    assert main(["export", "--controller", "skyhook", "--sensors", str(p), "--out", str(tmp_path / "o")]) == 2
    e = capsys.readouterr().err.strip()
    assert message in e and len(e.splitlines()) == 1


def test_example_faults_table_parses():
    sched = parse_faults({"seed": 1, "event": [{"kind": "nan", "channel": "body_acc", "start": 0.5,
                                                "duration": 0.01, "period": 1.0, "jitter": 0.4}]})
    assert sched.events[0].period == 1.0 and sched.seed == 1


def test_sensed_simulation_injects_faults_and_runs_the_runtime_checks():
    """The sensed simulation's hook runs the runtime's checks: fed the (faulted)
    measurements the simulation recorded, the runtime commands what it commanded."""
    from mrsuspension.roads import make_road
    from mrsuspension.sensing.closed_loop import simulate_sensed
    from mrsuspension.simulate import Scenario

    sens = SENS.with_(faults=FaultSchedule((FaultEvent("nan", "body_acc", 0.1, 0.01, period=0.2),)))
    sc = Scenario(controller=make_controller("skyhook"), road=make_road("iso-B", speed=20, seed=100), actuator=ACT,
                  passive_damping=False)
    se = simulate_sensed([sc], sens, t_end=0.45, dt=1e-3, record_sensing=True)
    assert se.status[0]["body_acc_nonfinite"] == 20 and se.status[0]["observer_resets"] == 0
    assert np.isnan(se.measurements[0][100:110, 0]).all()
    rt = Runtime(make_controller("skyhook"), sample_time=1e-3, actuator=ACT, passive_damping=False, sensors=sens)
    np.testing.assert_allclose(rt.run(se.measurements[0]), se.result.current_command[0], rtol=0, atol=1e-12)
    assert np.all(np.isfinite(se.result.current_command[0]))


def test_rate_limit_drops_a_jump_and_allows_the_change_over_a_gap():
    """rate_limit [unit/s]: a reading further than rate_limit * dt * (samples since the last
    used reading) from that reading is dropped."""
    from dataclasses import replace
    sens = SENS.with_(body_acc=replace(SENS.body_acc, rate_limit=1000.0))      # 1 m/s^2 per 1 ms sample
    rt = _runtime("skyhook", sensors=sens, backend="python")
    for y0 in (0.0, 0.5, 0.9):
        rt.step([y0, 0.0, 0.0])
    rt.step([5.0, 0.0, 0.0])               # 4.1 m/s^2 in one sample: dropped
    assert rt.status()["body_acc_rate"] == 1
    rt.step([2.5, 0.0, 0.0])               # 1.6 m/s^2 over two samples since 0.9: used
    assert rt.status()["body_acc_rate"] == 1 and rt.status()["body_acc_nonfinite"] == 0


def test_persistent_innovation_beyond_the_bound_resets_the_observer():
    """The car at rest (sensor noise only), then a plausible but wrong wheel reading (a
    200 m/s^2 step, inside +-40 g): the innovation stays beyond 6 sigma and the 20th such
    sample in a row resets the observer."""
    rt = _runtime("skyhook", backend="python")
    meas = np.random.default_rng(8).standard_normal((200, 3)) * np.sqrt(rt.design.R)
    meas[100:160, 1] += 200.0
    resets = []
    for row in meas:
        rt.step(row)
        resets.append(rt.status()["observer_resets"])
    resets = np.array(resets)
    assert resets[99] == 0 and resets[-1] >= 1
    assert int(np.argmax(resets > 0)) == 100 + SENS.health.innovation_samples - 1
    assert np.all(np.isfinite(rt.estimate))


@pytest.mark.parametrize("fallback", ["skyhook", "fixed"])
def test_sensed_simulation_applies_the_fallback_of_the_runtime(fallback, tmp_path):
    """A stuck stroke sensor (100 ms at 0.15 s) puts the simulated controller in the
    fallback: it commands the fallback's current there, and `runtime replay` of the
    sensor record the simulation produced commands the same currents (to 1e-9 A) in
    the same modes. Fixed fallback: the current is the file's 0.35 A on every
    fallback sample (the settings are the independent reference)."""
    from dataclasses import replace
    from mrsuspension.roads import make_road
    from mrsuspension.runtime import replay
    from mrsuspension.sensing.closed_loop import simulate_sensed
    from mrsuspension.simulate import Scenario

    health = SENS.health if fallback == "skyhook" else replace(
        SENS.health, fallback="fixed", fallback_current=0.35, fallback_source="test value")
    sens = SENS.with_(health=health, faults=FaultSchedule((FaultEvent("stuck", "deflection", 0.15, 0.1),)))
    sc = Scenario(controller=make_controller("clipped_lqr"), road=make_road("iso-B", speed=20, seed=100),
                  actuator=ACT, passive_damping=False)
    se = simulate_sensed([sc], sens, t_end=0.4, dt=1e-3, record_sensing=True)
    cmd, mode = se.result.current_command[0], se.modes[0]
    st = se.status[0]
    stuck = round(SENS.deflection.stuck_time / 1e-3)
    on = np.flatnonzero(mode)
    # Stuck on the `stuck`-th reading equal to the one before (the held reading is sample 150);
    # normal again on the K-th good sample from the fault's end (sample 250).
    assert st["fallback_entries"] == 1 and st["mode"] == "normal" and st["deflection_stuck"] > 0
    assert on[0] == 150 + stuck and on[-1] == 250 + SENS.health.recovery_samples - 2
    assert on.size == on[-1] - on[0] + 1 == st["fallback_samples"]
    if fallback == "fixed":
        assert np.all(cmd[on] == 0.35) and np.mean(cmd[mode == 0] == 0.35) < 0.05
    csv = write_sensor_csv(tmp_path / "sim.csv", se.control_time, se.measurements[0])
    rp = replay(csv, Runtime(make_controller("clipped_lqr"), sample_time=1e-3, actuator=ACT,
                             passive_damping=False, sensors=sens, backend="python"))
    assert rp.success
    np.testing.assert_array_equal(rp.mode, mode)
    assert np.max(np.abs(rp.current - cmd)) <= 1e-9
    assert np.ptp(cmd[on]) > 0.05 if fallback == "skyhook" else True    # the skyhook fallback varies


def test_faulted_row_shares_the_batch_and_counts_the_bursts():
    """The control benchmark's faulted row (sensing_comparison with faults): the faulted
    copies in the batch of the unfaulted estimated run give what a faulted run alone
    gives; one 10-sample NaN burst per seed is counted as 10 dropped readings; its
    unfaulted reference is the estimated run; the JSON row names its units."""
    from mrsuspension._jsonutil import bare_numeric_keys
    from mrsuspension.experiments.control_benchmark import BENCHMARK_FAULTS, FAULT_TARGET
    from mrsuspension.report.control_benchmark import fault_row, fault_row_markdown
    from mrsuspension.roads import make_road
    from mrsuspension.sensing.closed_loop import simulate_sensed
    from mrsuspension.sensing.report import sensing_comparison
    from mrsuspension.simulate import Scenario

    kw = dict(t_end=0.6, metrics_start=0.1, dt=1e-3)
    res = sensing_comparison(("skyhook",), seeds=(100, 101), sensors=SENS, engine="numpy",
                             faults=BENCHMARK_FAULTS, **kw)
    row = res["faults"]["controllers"][0]
    assert row["unfaulted"]["body_acc_rms_m_s2"] == res["controllers"][0]["estimated"]["body_acc_rms_m_s2"]
    assert row["counters_summed_over_seeds"]["body_acc_nonfinite"] == 2 * 10      # bursts at 0.5 s
    assert row["counters_summed_over_seeds"]["fallback_entries"] == 0             # 10 ms < the 20 ms hold
    alone = simulate_sensed([Scenario(controller=make_controller("skyhook"), actuator=Actuator(delay=0.028, max_delay=0.1),
                                      road=make_road("iso-B", speed=20, seed=s), passive_damping=False)
                             for s in (100, 101)], SENS.with_(faults=BENCHMARK_FAULTS), record=False, **kw)
    np.testing.assert_allclose(row["faulted"]["body_acc_rms_m_s2"],
                               np.mean(alone.result.summary["body_acc_rms"]), rtol=1e-12)
    assert row["faulted"]["body_acc_rms_m_s2"] != row["unfaulted"]["body_acc_rms_m_s2"]
    out = fault_row(res, FAULT_TARGET)
    assert bare_numeric_keys(out) == []
    text = fault_row_markdown(out)
    assert "| skyhook | faults |" in text and "within 5 %" in text


def test_sensing_refuses_the_ideal_actuator():
    from mrsuspension.sensing.closed_loop import simulate_sensed
    from mrsuspension.simulate import Scenario

    with pytest.raises(ParameterError, match="ideal_actuator"):
        simulate_sensed([Scenario(ideal_actuator=True)], SENS, t_end=0.01)


def test_the_sensed_simulation_refuses_the_time_varying_filter_it_does_not_run():
    """The sensed sample runs the steady-state gain only; a time-varying observer setting was
    ignored without a word (its commands then differed from the time-varying runtime's, the
    reference for what that filter commands, from the third sample on)."""
    from mrsuspension.roads import make_road
    from mrsuspension.sensing.closed_loop import simulate_sensed
    from mrsuspension.simulate import Scenario

    sc = Scenario(controller=make_controller("skyhook"), road=make_road("iso-B", speed=20, seed=1),
                  actuator=ACT, passive_damping=False)
    with pytest.raises(ParameterError, match="steady-state Kalman gain only"):
        simulate_sensed([sc], SENS, KalmanObserver(kind="time_varying"), t_end=0.01, dt=1e-3)
