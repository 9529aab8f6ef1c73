"""Sensor models and the Kalman observer.

References: the filter's consistency is checked against its own theory (the
NEES of a consistent filter is chi-square with n_x degrees of freedom; Bar-Shalom,
Li & Kirubarajan, *Estimation with Applications to Tracking and Navigation*,
2001, Sec. 5.4) on the linear car, simulated exactly in discrete time; the
steady covariance against the Riccati recursion iterated with numpy.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from mrsuspension.errors import ParameterError
from mrsuspension.params import Actuator, Vehicle
from mrsuspension.sensing import (ADXL357_NOISE_DENSITY, Sensor, SensorSet, design_observer,
                                  load_sensors)
from mrsuspension.estimation import observer as ob
from mrsuspension.sensing.closed_loop import simulate_sensed
from mrsuspension.estimation.observer import observer_correct

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def design():
    return design_observer(Vehicle(passive_damping=0.0), SensorSet())


def _sqrtm_psd(M):
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


def _linear_run(d, n_steps, n_runs, rng, x0=None, bias=None):
    """Exact discrete-time truth of the observer's own model: xi+ = Phi xi + Gamma u + w,
    y = C xi + D u + v, with w ~ N(0, Q), v ~ N(0, R) and a known force u = 300 sin(2 pi 1.3 t) N."""
    T = d.sample_time
    Lq = _sqrtm_psd(d.Q)
    xi = np.zeros((n_runs, ob.NX)) if x0 is None else np.array(x0, dtype=float)
    if bias is not None:
        xi[:, 5:7] = bias
    t = np.arange(n_steps) * T
    u = 300.0 * np.sin(2 * math.pi * 1.3 * t)
    X = np.empty((n_steps, n_runs, ob.NX))
    Y = np.empty((n_steps, n_runs, ob.NY))
    for k in range(n_steps):
        X[k] = xi
        Y[k] = xi @ d.C.T + d.D * u[k] + rng.standard_normal((n_runs, ob.NY)) * np.sqrt(d.R)
        w = rng.standard_normal((n_runs, ob.NX)) @ Lq.T
        if bias is not None:
            w[:, 5:7] = 0.0              # a constant bias: a random walk with no increments
        xi = xi @ d.Phi.T + d.Gamma * u[k] + w
    return X, Y, u


def _correct_rows(op, os, meas, u, w):
    """The plain Kalman update (every channel in use) for every row: the filter
    itself, without the plausibility and health checks of the simulator's hook."""
    for i in range(op.shape[0]):
        observer_correct(op[i], os[i], meas[i], u[i], w[i])


def _predict_rows(op, os, u):
    """The observer's time update for every row."""
    for i in range(op.shape[0]):
        ob.observer_predict(op[i], os[i], u[i])


def _tv_functions():
    try:
        from mrsuspension.simulate.kernel import compiled
    except ImportError:
        return ob.kalman_gain, ob.covariance_predict, _correct_rows, _predict_rows
    return (compiled(ob.kalman_gain), compiled(ob.covariance_predict), compiled(_correct_rows),
            compiled(_predict_rows))


def _filter(d, Y, u, x0_hat=None, time_varying=False):
    """Run the elementwise observer (compiled batch form of the simulator) over Y; posteriors."""
    gain, cov_predict, correct, predict = _tv_functions()
    n_steps, n_runs, _ = Y.shape
    w = np.ones((n_runs, 6))
    op = np.tile(d.packed(), (n_runs, 1))
    os = np.zeros((n_runs, ob.OS_LEN))
    if x0_hat is not None:
        os[:, :ob.NX] = x0_hat
    post = np.empty((n_steps, n_runs, ob.NX))
    cov = d.initial_covariance()
    cq = d.packed_noise()
    Ppost = []
    for k in range(n_steps):
        uk = np.full(n_runs, u[k])
        if time_varying:
            gain(op[0], cov, cq, w[0])
            op[:] = op[0]
            Ppost.append(cov[:ob.NX * ob.NX].reshape(ob.NX, ob.NX).copy())
        w[:, :3] = 1.0
        correct(op, os, Y[k].copy(), uk, w)
        post[k] = os[:, :ob.NX]
        predict(op, os, uk)
        if time_varying:
            cov_predict(op[0], cov, cq)
    return post, Ppost


def test_example_sensor_file_reads_the_datasheet_density():
    s = load_sensors(EXAMPLES / "sensors.toml")
    # ADXL357 data sheet Rev. A: 75 ug/sqrt(Hz), g = 9.80665 m/s^2 (4 significant digits in the file).
    assert s.body_acc.noise_density == pytest.approx(ADXL357_NOISE_DENSITY, rel=1e-3)
    assert ADXL357_NOISE_DENSITY == pytest.approx(75e-6 * 9.80665, rel=1e-15)
    assert s.sample_time == 1e-3 and s.body_acc.bias == 0.07


def test_noise_std_is_density_times_root_noise_bandwidth():
    # First-order filter: noise-equivalent bandwidth pi/2 f_c; capped at Nyquist 1/(2T).
    assert Sensor(2.0, 0.0, 100.0).noise_std(1e-3) == pytest.approx(2.0 * math.sqrt(math.pi / 2 * 100.0))
    assert Sensor(2.0, 0.0, 1000.0).noise_std(1e-3) == pytest.approx(2.0 * math.sqrt(500.0))
    assert Sensor(2.0, 0.0, 0.0).noise_std(1e-3) == pytest.approx(2.0 * math.sqrt(500.0))


def test_sensor_file_errors_name_the_key(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[body_acc]\nnoise_density = 1e-3\ngain = 2\n")
    with pytest.raises(ParameterError, match=r"\[body_acc\] has unknown key\(s\) \['gain'\]"):
        load_sensors(p)
    p.write_text("[wheel_acc]\nnoise_density = -1\n")
    with pytest.raises(ParameterError, match=r"\[wheel_acc\] `noise_density` must be non-negative"):
        load_sensors(p)
    p.write_text("sample_time = 0.002\n")
    with pytest.raises(ParameterError, match="differs from the controller sample time"):
        design_observer(Vehicle(), load_sensors(p), sample_time=1e-3)


@pytest.mark.slow
def test_steady_covariance_is_the_limit_of_the_riccati_recursion(design):
    d = design
    assert d.dare_residual < 1e-9 and d.spectral_radius < 1.0
    assert np.all(np.linalg.eigvalsh(d.P_prior) > 0)
    # Independent: iterate P <- Phi (P - P C'(C P C' + R)^-1 C P) Phi' + Q from P0 (numpy, symmetrised).
    P = d.P0.copy()
    R = np.diag(d.R)
    for _ in range(60000):
        K = np.linalg.solve(d.C @ P @ d.C.T + R, d.C @ P).T
        P = d.Phi @ (P - K @ d.C @ P) @ d.Phi.T + d.Q
        P = 0.5 * (P + P.T)
    scale = np.sqrt(np.outer(np.diag(d.P_prior), np.diag(d.P_prior)))
    assert np.max(np.abs(P - d.P_prior) / scale) < 1e-6


def test_nees_in_the_95_percent_band_on_the_linear_car(design):
    d = design
    rng = np.random.default_rng(12)
    n_runs, n_steps = 50, 400
    # Start consistent with the filter: x0 ~ N(0, P_prior) and a zero estimate.
    x0 = rng.standard_normal((n_runs, ob.NX)) @ _sqrtm_psd(d.P_prior).T
    X, Y, u = _linear_run(d, n_steps, n_runs, rng, x0=x0)
    post, _ = _filter(d, Y, u)
    e = post - X
    Pinv = np.linalg.inv(d.P_post)
    nees = np.einsum("kri,ij,krj->kr", e, Pinv, e)           # (steps, runs)
    avg = nees.mean(axis=1)
    lo, hi = chi2.ppf([0.025, 0.975], n_runs * ob.NX) / n_runs
    inside = np.mean((avg >= lo) & (avg <= hi))
    # A consistent filter puts 95 % of the run-averaged NEES values in the band. The z_b and
    # road errors stay correlated for seconds, so the 400 samples are few independent ones
    # (seeds 12-14 give 86 %, 98 %, 99 %); we require 80 %.
    assert inside >= 0.80, f"only {inside:.1%} of the samples inside [{lo:.2f}, {hi:.2f}]"
    # Runs are independent: the mean NEES is n_x within 3 standard errors of the run means.
    per_run = nees.mean(axis=0)
    se = per_run.std(ddof=1) / math.sqrt(n_runs)
    assert abs(per_run.mean() - ob.NX) < 3 * se


def test_time_varying_gain_converges_to_the_steady_one(design):
    d = design
    rng = np.random.default_rng(3)
    X, Y, u = _linear_run(d, 3000, 1, rng)
    _, Ppost = _filter(d, Y, u, time_varying=True)
    fast = [1, 3]    # deflection and its rate converge within the run; z_b and z_r take seconds
    err = np.abs(np.diag(Ppost[-1])[fast] - np.diag(d.P_post)[fast]) / np.diag(d.P_post)[fast]
    assert np.all(err < 1e-3)


@pytest.mark.parametrize("time_varying", [False, True])
def test_estimate_converges_from_a_wrong_initial_state(design, time_varying):
    """Started at zero while the car is 5 cm / 0.3 m/s away, the estimate joins the one
    started at the truth. For the steady gain their difference is exactly the error map
    M = (I - K C) Phi applied k times (linear algebra); its slowest modes (|lambda| =
    0.99967, the body height / road / bias coupling) need about 20 s."""
    d = design
    rng = np.random.default_rng(5)
    x0 = np.array([[0.05, 0.02, 0.3, -0.2, -0.03, 0.0, 0.0]])
    n = 25000
    X, Y, u = _linear_run(d, n, 1, rng, x0=x0)
    wrong, _ = _filter(d, Y, u, time_varying=time_varying)
    right, _ = _filter(d, Y, u, x0_hat=x0, time_varying=time_varying)
    sd = np.sqrt(np.diag(d.P_post))
    gap = (wrong[:, 0] - right[:, 0]) / sd
    assert np.abs(gap[0]).max() > 3.0                    # starts far outside the steady band
    assert np.abs(gap[-1]).max() < 0.05, gap[-1]          # lost in the noise after 25 s
    if not time_varying:
        M = (np.eye(ob.NX) - d.K @ d.C) @ d.Phi
        g = (wrong[0, 0] - right[0, 0])
        for _ in range(12000):
            g = M @ g
        np.testing.assert_allclose(wrong[12000, 0] - right[12000, 0], g, atol=1e-9 * np.abs(gap[0]).max())


def test_constant_accelerometer_bias_is_estimated_and_removed(design):
    """The filter carries both accelerometer biases as random-walk states: a constant
    bias is learnt and no longer biases the state estimate."""
    d = design
    rng = np.random.default_rng(8)
    bias = np.array([0.2, -0.15])                   # m/s^2: 20 mg and 15 mg
    X, Y, u = _linear_run(d, 12000, 1, rng, bias=bias)
    post, _ = _filter(d, Y, u)
    sd = np.sqrt(np.diag(d.P_post))
    late = post[-2000:, 0]
    assert np.all(np.abs(late[:, 5] - bias[0]) < 4 * sd[5])
    assert np.all(np.abs(late[:, 6] - bias[1]) < 4 * sd[6])
    e = np.abs(late[:, :5] - X[-2000:, 0, :5])
    assert np.all(e < 4 * sd[:5])


@pytest.mark.slow
def test_closed_loop_sensing_is_seeded_and_tracks_the_stroke():
    from mrsuspension.control import make_controller
    from mrsuspension.roads import make_road
    from mrsuspension.simulate import Scenario, simulate

    sens = load_sensors(EXAMPLES / "sensors.toml")
    sc = Scenario(controller=make_controller("skyhook"), road=make_road("iso-B", speed=20, seed=101),
                  actuator=Actuator(delay=0.028), passive_damping=False)
    kw = dict(t_end=1.0, dt=1e-3, record_sensing=True, engine="numpy")
    a = simulate_sensed([sc], sens, **kw)
    b = simulate_sensed([sc], sens, **kw)
    truth = simulate([sc], t_end=1.0, dt=1e-3)
    assert a.success and a.result.engine == "numpy+sensing"
    np.testing.assert_array_equal(a.measurements, b.measurements)       # same seeds, same noise
    assert not np.array_equal(a.result.body_acceleration, truth.body_acceleration)
    x = a.result.states[0]
    est = a.estimates[0]
    # Stroke estimate within 0.3 mm rms after 0.2 s (sensor noise 11 um, 1 kHz corner lag ~ 0.2 mm at 0.2 m/s).
    err = est[200:, 1] - x[200:1001, 1]
    assert np.sqrt(np.mean(err ** 2)) < 3e-4


@pytest.mark.parametrize("engine", [pytest.param("numpy", marks=pytest.mark.slow), "numba"])   # numpy: 7 s
def test_accelerometers_read_the_plants_accelerations_with_contact_damping_and_stops(engine):
    """Noise-free sensors without low-pass read the plant's own signals: at each
    controller sample j (the signals of plant step j*sub - 1) the body accelerometer
    is the recorded body acceleration (the plant's outputs, stop force included) and
    the wheel accelerometer the wheel's ddz_t = (-m_b ddz_b - F_tyre) / m_t from the
    recorded dynamic tyre load, on a car with tyre damping, a unilateral tyre (two
    lift-offs) and stops (hit), to 1e-9 of scale (the stroke sensor to 1 nm). (The quarter car's sensors read the
    linear Eq. 3 before, without c_t, contact or stops: 92 % and 100 % of scale off.)"""
    from mrsuspension.control import make_controller
    from mrsuspension.params import TravelStops
    from mrsuspension.roads import Bump
    from mrsuspension.simulate import Scenario
    car = Vehicle(tire_damping=300.0, tire_contact="unilateral", stops=TravelStops(0.01, 0.01, 2e5, 1e8))
    exact = SensorSet(body_acc=Sensor(1e-12, 0.0, 0.0), wheel_acc=Sensor(1e-12, 0.0, 0.0),
                      deflection=Sensor(1e-12, 0.0, 0.0))
    sc = Scenario(controller=make_controller("skyhook"), road=Bump(height=0.12, length=0.5), vehicle=car,
                  actuator=Actuator(delay=0.01))
    r = simulate_sensed(sc, exact, t_end=0.3, record_sensing=True, engine=engine)
    res = r.result
    assert res.running["lift_off_count"][0] == 2 and res.running["stop_contact_time_s"][0] > 0.2
    k = np.rint(r.control_time / (res.time[1] - res.time[0])).astype(int)[1:] - 1
    acc_b = res.body_acceleration[0]
    acc_t = (-car.sprung_mass * acc_b - res.tire_load[0]) / car.unsprung_mass
    m = r.measurements[0, 1:]
    assert np.abs(m[:, 0] - acc_b[k]).max() <= 1e-9 * np.abs(acc_b).max()
    assert np.abs(m[:, 1] - acc_t[k]).max() <= 1e-9 * np.abs(acc_t).max()
    assert np.abs(m[:, 2] - res.suspension_deflection[0, k]).max() <= 1e-9     # [m]; the 1e-12 noise density


def test_sensing_needs_the_controller_sample_time():
    from mrsuspension.simulate import Scenario
    with pytest.raises(ParameterError, match="sample time"):
        simulate_sensed([Scenario()], SensorSet(sample_time=2e-3), t_end=0.01)


@pytest.mark.parametrize("kw, match", [
    (dict(scenarios=None), r"`scenarios` must be a Scenario or a sequence of them"),
    (dict(scenarios=["x"]), r"`scenarios\[0\]` must be a Scenario \(got str\)"),
    (dict(progress=5), r"`progress` must be None or a callable"),
    (dict(record="no"), r"`record` must be True or False"),
    (dict(record_sensing=1), r"`record_sensing` must be True or False \(got 1\)"),
    (dict(record_every=2.5), r"`record_every` must be a positive integer \(got 2.5\)"),
])
def test_sensed_loop_refuses_bad_run_arguments_by_name(kw, match):
    from mrsuspension.simulate import Scenario
    kw = dict(kw)
    scs = kw.pop("scenarios", [Scenario()])
    with pytest.raises(ParameterError, match=match):
        simulate_sensed(scs, SensorSet(), t_end=0.01, engine="numpy", **kw)


def test_quarter_car_refuses_the_vehicle_corners_body_velocity_filter():
    """The complementary body-velocity filter is the vehicle corners' (run_vehicles);
    the quarter car's sensed loop read the observer's velocity whatever it was set to,
    so it is refused by name instead of ignored."""
    from mrsuspension.sensing import KalmanObserver
    from mrsuspension.simulate import Scenario
    with pytest.raises(ParameterError, match="`body_velocity_crossover` = 0.6 Hz .* leave it None"):
        simulate_sensed([Scenario()], SensorSet(), KalmanObserver(body_velocity_crossover=0.6), t_end=0.01)


def test_report_data_puts_estimated_beside_true():
    from mrsuspension.sensing.report import sensing_comparison
    out = sensing_comparison(("skyhook",), seeds=(100,), t_end=0.4, metrics_start=0.1, dt=1e-3,
                             engine="numpy")
    row = out["controllers"][0]
    assert out["best"] == "skyhook" and out["settings"]["seeds"] == [100]
    for side in ("true", "estimated"):
        assert row[side]["status"] == "ok" and row[side]["body_acc_rms_m_s2"] > 0
    g_true = row["true"]["gain_over_passive_fraction"]
    a_pass = out["passive"]["body_acc_rms_m_s2"]
    assert g_true == pytest.approx((a_pass - row["true"]["body_acc_rms_m_s2"]) / a_pass)


@pytest.mark.slow
def test_sensed_kernel_matches_the_numpy_reference_with_faults_and_fallback():
    """The sensed variant of the compiled kernel against the numpy reference
    (one definition of the sensed sample, two drivers): a current law, a force
    law and a predictor law on ISO B, one copy of each with a NaN burst, a stuck
    stroke sensor (fallback entered and left) and a bias step. The engines agree
    to rounding on the plant, the readings, the estimates, the modes and the
    fault counters. Slow: it compiles the sensed kernel variant (about 20 s from a cold
    cache); the default suite checks the sensed vehicle kernel
    (tests/test_vehicle_sensing.py), which runs the same sensed sample."""
    from mrsuspension.control import make_controller
    from mrsuspension.roads import make_road
    from mrsuspension.sensing.faults import FaultEvent, FaultSchedule
    from mrsuspension.simulate import Scenario

    sens = load_sensors(EXAMPLES / "sensors.toml")
    act = Actuator(delay=0.028, max_delay=0.1)
    scs = [Scenario(controller=make_controller(c), road=make_road("iso-B", speed=20, seed=s), actuator=act,
                    passive_damping=False)
           for c in ("skyhook_onoff", "skyhook", "pred_lqr") for s in (100, 101)]
    sched = FaultSchedule((FaultEvent("nan", "body_acc", start=0.1, duration=0.01, period=0.2),
                           FaultEvent("stuck", "deflection", start=0.25, duration=0.15),
                           FaultEvent("bias", "wheel_acc", start=0.3, duration=0.1, value=0.5)))
    faults = [None] * len(scs) + [sched] * len(scs)
    kw = dict(t_end=0.6, record_sensing=True, faults=faults, record_every=10)
    a = simulate_sensed(scs + scs, sens, engine="numpy", **kw)
    b = simulate_sensed(scs + scs, sens, engine="numba", **kw)
    assert a.result.engine == "numpy+sensing" and b.result.engine == "numba+sensing"
    np.testing.assert_allclose(b.result.body_acceleration, a.result.body_acceleration, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.result.current_command, a.result.current_command, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.isnan(b.measurements), np.isnan(a.measurements))
    np.testing.assert_allclose(np.nan_to_num(b.measurements), np.nan_to_num(a.measurements), rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.estimates, a.estimates, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(b.modes, a.modes)
    assert b.status == a.status
    faulted = a.status[len(scs):]
    assert all(s["body_acc_nonfinite"] == 30 and s["fallback_entries"] == 1 for s in faulted)
    assert a.modes[len(scs):].any() and not a.modes[:len(scs)].any()


def test_sensor_noise_is_a_function_of_the_seeds_only():
    """The readings' noise of a scenario does not depend on the batch it shares or
    on the chunks: the same road seed alone and beside another scenario reads the
    same stream; another sensor seed reads another (the engines' agreement is the
    slow test above's). At rest
    (a flat road), a reading is the bias plus noise of the channel's standard
    deviation (sample statistics over 500 samples: 4 standard errors of that sample size)."""
    from mrsuspension.roads import Bump, make_road
    from mrsuspension.simulate import Scenario

    sens = SensorSet(body_acc=Sensor(1e-3, 0.07, 1000.0), wheel_acc=Sensor(1e-3, -0.05, 1000.0),
                     deflection=Sensor(1e-5, 0.0, 1000.0))
    flat = Scenario(road=Bump(start=10.0))   # flat until 10 s
    other = Scenario(road=make_road("iso-C", speed=10, seed=3))
    kw = dict(t_end=0.5, dt=1e-3, record_sensing=True, record=False)
    alone = simulate_sensed([flat], sens, engine="numpy", **kw)
    shared = simulate_sensed([other, flat], sens, engine="numpy", **kw)
    np.testing.assert_allclose(shared.measurements[1], alone.measurements[0], rtol=0, atol=1e-12)
    m = alone.measurements[0, 1:]
    std = np.array(sens.noise_std())
    bias = np.array(sens.biases())
    n = m.shape[0]
    assert np.all(np.abs(m.mean(axis=0) - bias) < 4 * std / np.sqrt(n))
    assert np.all(np.abs(m.std(axis=0) / std - 1) < 4 / np.sqrt(2 * n))
    reseeded = simulate_sensed([flat], sens.with_(seed=sens.seed + 1), engine="numpy", **kw)
    assert not np.allclose(reseeded.measurements[0, 1:], m)


def test_auto_engine_runs_a_sensed_python_law_on_numpy():
    """``engine="auto"``: a sensed batch beyond the numpy limit (AUTO_NUMPY_STEPS) goes to
    the kernel, except one with a plain-Python law, which only the numpy reference runs
    (the kernel refuses it)."""
    from mrsuspension.control import PythonLaw
    from mrsuspension.sensing.closed_loop import AUTO_NUMPY_STEPS
    from mrsuspension.simulate import Scenario

    t_end = 1.2 * AUTO_NUMPY_STEPS * 1e-4          # beyond the limit for one scenario
    law = PythonLaw(lambda t, x, zr, memory: 0.5, output="current")
    res = simulate_sensed([Scenario(controller=law)], SensorSet(), t_end=t_end, record=False)
    assert res.success and res.result.engine == "numpy+sensing"


def test_a_sensor_seed_that_would_repeat_another_corners_noise_is_refused():
    """Corner k's noise stream is keyed by k * 2**24 + seed: seed 2**24 on the front left
    corner drew the front right corner's noise of seed 0."""
    with pytest.raises(ParameterError, match=r"`seed` must be below 2\*\*24"):
        SensorSet(seed=2 ** 24)
    assert SensorSet(seed=2 ** 24 - 1).seed == 2 ** 24 - 1
