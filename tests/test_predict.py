"""The state predictor of the delay-aware laws (control/predict.py).

Reference: the plant itself. With the predictor's model equal to the plant,
its RK4 substep equal to the plant step, a delay that is a whole number of
controller samples and a road whose velocity is known and constant over the
horizon, integrating the same equations over the same steps with the same
inputs (the in-flight currents and the lag) must land on the plant's state
one delay later, to rounding. Any missing ingredient -- the in-flight
currents, the lag, the nonlinear damper, the road extrapolation -- shows as
an error of order 1e-3 or more of the state's scale.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

from mrsuspension import Actuator, SigmoidDamper, Vehicle, roads
from mrsuspension.control import laws, make_controller
from mrsuspension.control.predict import PRED_LAYOUT, PRED_STATE, predict_over_delay
from mrsuspension.model import state_space
from mrsuspension.simulate import Scenario, simulate

DT, CDT, TAU = 1e-4, 1e-3, 0.028
N = round(TAU / CDT)
SUB = round(CDT / DT)


def _run(road, x0=(0.0, 0.0, 0.0, 0.0), t_end=0.4, engine="numpy"):
    act = Actuator.from_response_times(0.021, 0.027, delay=TAU)
    ctrl = make_controller("pred_lqr", substeps=SUB)
    sc = Scenario(controller=ctrl, road=road, actuator=act, passive_damping=False, x0=x0)
    res = simulate(sc, t_end=t_end, dt=DT, control_dt=CDT, engine=engine)
    packed = ctrl.pack(state_space(sc.plant_vehicle), sc.damper, CDT, act)
    return res, packed


@functools.cache
def _free_response(engine):
    """The flat-road free response from a displaced body (the record of the first test
    and of the in-flight test below): one run per engine for the module. The tests
    only read it."""
    return _run(roads.ZeroRoad(), x0=(0.03, 0.02, 0.0, 0.0), engine=engine)


def _predict_at(res, packed, j, road_velocity):
    """Rebuild the law's state at controller sample j from the record and predict."""
    p = packed.params
    cs = np.zeros(laws.S_MAX)
    cmd = res.current_command[0, ::SUB]              # the command of every controller sample
    cs[PRED_STATE:PRED_STATE + N] = [cmd[m] if m >= 0 else 0.0 for m in range(j - N, j)]
    cs[0] = 0.0                                      # oldest first from position 0
    cs[1] = res.current_applied[0, j * SUB - 1]      # applied current before step j*SUB
    cs[2] = road_velocity
    x = res.states[0, j * SUB]
    out = predict_over_delay(p, cs, x, res.road[0, j * SUB])
    return np.array(out[:4]), x


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_prediction_equals_the_plant_one_delay_later_free_response(engine):
    """Flat road, body displaced: the law commands currents that are in flight
    while the lagged actuator and the nonlinear damper act."""
    res, packed = _free_response(engine)
    assert res.success
    cmd = res.current_command[0, ::SUB]
    assert np.ptp(cmd[: 200]) > 0.5                  # the in-flight currents differ
    assert np.ptp(res.current_applied[0]) > 0.5      # and the lag is active
    scale = np.abs(res.states[0]).max(axis=0)
    worst = 0.0
    for j in range(N + 1, 300, 7):
        xp, _ = _predict_at(res, packed, j, 0.0)
        future = res.states[0, (j + N) * SUB]
        worst = max(worst, float(np.max(np.abs(xp - future) / scale)))
    assert worst <= 1e-9, worst


@pytest.mark.slow
def test_prediction_with_a_constant_velocity_road():
    """A ramp z_r = v t: the extrapolation z_r + v s is exact."""
    t = np.arange(0.0, 0.6, 1e-4)
    v = 0.05
    res, packed = _run(roads.SampledRoad(t, v * t))
    scale = np.abs(res.states[0]).max(axis=0)
    for j in range(N + 1, 300, 13):
        xp, _ = _predict_at(res, packed, j, v)
        future = res.states[0, (j + N) * SUB]
        assert np.all(np.abs(xp - future) <= 1e-9 * scale)


@pytest.mark.slow
def test_ignoring_the_in_flight_currents_is_visibly_wrong():
    """The same prediction with the ring buffer emptied misses by far more than
    rounding: the test above would catch a predictor that forgot them. (The same
    record as the test above's numpy run, computed once.)"""
    res, packed = _free_response("numpy")
    scale = np.abs(res.states[0]).max(axis=0)
    j = 60
    p = packed.params
    cs = np.zeros(laws.S_MAX)
    cs[1] = res.current_applied[0, j * SUB - 1]
    out = predict_over_delay(p, cs, res.states[0, j * SUB], 0.0)
    future = res.states[0, (j + N) * SUB]
    assert np.max(np.abs(np.array(out[:4]) - future) / scale) > 1e-4


@pytest.mark.slow
def test_law_tracks_the_applied_current():
    """The law's own estimate of the applied current (its state cs[1]) equals
    the engine's lagged current, so the prediction starts from the truth."""
    act = Actuator.from_response_times(0.021, 0.027, delay=TAU)
    ctrl = make_controller("pred_skyhook", substeps=SUB)
    sc = Scenario(controller=ctrl, road=roads.Bump(), actuator=act, passive_damping=False)
    from mrsuspension.simulate.engine import _new_state, step_chunk_numpy
    from mrsuspension.simulate.scenario import make_grid, pack_batch
    grid = make_grid(0.5, DT, CDT, 1)
    b = pack_batch([sc], grid)
    st = _new_state(b)
    stream = sc.road.stream(0.5 * DT)
    Z = stream.next(2 * grid.n_steps + 1)[:, None]
    step_chunk_numpy(0, 4000, grid.n_steps, Z, grid, 0, b, st, None, None)
    # After the last controller sample (k = 3990) the law predicted the applied
    # current at the next sample (k = 4000 - 1 is the last stepped lag).
    assert abs(st.cs[1, 0] - st.io[0, 0]) <= 1e-12 * max(1.0, abs(st.io[0, 0]))


def test_predictor_model_mismatch_is_a_parameter():
    """The predictor's car and damper are the controller's own (model_vehicle,
    model_damper): a 20 % heavier model body changes the commands.

    0.3 s (was 1.0 s): the wheel crosses the whole bump (0.18 s at 40 km/h) and the
    rebound starts; the commands already differ by the full 2 A within the first
    0.1 s (measured on both records), far above the 0.05 A asserted."""
    road = roads.Bump()
    act = Actuator(delay=TAU)
    runs = []
    for veh in (None, Vehicle(sprung_mass=384.0, passive_damping=0.0)):
        ctrl = make_controller("pred_lqr", model_vehicle=veh)
        runs.append(simulate(Scenario(controller=ctrl, road=road, actuator=act, passive_damping=False),
                             t_end=0.3, engine="numpy"))
    diff = np.abs(runs[0].current_command - runs[1].current_command).max()
    assert diff > 0.05
    assert PRED_LAYOUT["pv"] + 5 <= PRED_LAYOUT["pd"]


def test_horizon_beyond_the_ring_is_refused():
    with pytest.raises(ValueError, match="horizon"):
        make_controller("pred_lqr", horizon=0.5).pack(state_space(), SigmoidDamper(), 1e-3, Actuator())


@pytest.mark.parametrize("name", ["pred_lqr", "mpc"])
def test_a_horizon_under_half_a_sample_is_refused_not_rounded_to_none(name):
    """A positive horizon that rounds to 0 controller samples would predict nothing
    without a word: refused by name; 0 (no prediction, on purpose) and one sample are kept."""
    pack = lambda h: make_controller(name, horizon=h).pack(state_space(), SigmoidDamper(), 1e-3, Actuator())
    for h in (4e-4, 5e-4):
        with pytest.raises(ValueError, match=f"`horizon` = {h:g} s rounds to no controller sample"):
            pack(h)
    assert pack(0.0).params is not None and pack(1e-3).params is not None


def test_default_predictor_substep_is_not_exact():
    """The default (one RK4 substep per 1 ms sample) is not the plant's step, so
    the prediction is only close: the README's exactness condition. Same free
    response as above, same check, predictor with substeps = 1."""
    act = Actuator.from_response_times(0.021, 0.027, delay=TAU)
    ctrl = make_controller("pred_lqr")
    assert ctrl.substeps == 1
    sc = Scenario(controller=ctrl, road=roads.ZeroRoad(), actuator=act, passive_damping=False,
                  x0=(0.03, 0.02, 0.0, 0.0))
    res = simulate(sc, t_end=0.4, dt=DT, control_dt=CDT, engine="numpy")
    packed = ctrl.pack(state_space(sc.plant_vehicle), sc.damper, CDT, act)
    scale = np.abs(res.states[0]).max(axis=0)
    worst = 0.0
    for j in range(N + 1, 300, 7):
        xp, _ = _predict_at(res, packed, j, 0.0)
        worst = max(worst, float(np.max(np.abs(xp - res.states[0, (j + N) * SUB]) / scale)))
    print(f"worst relative prediction error with 1 substep: {worst:.3g}")
    assert 1e-3 < worst < 1e-2, worst


def test_prediction_with_a_preview_window_is_exact_on_a_varying_road():
    """A road that is piecewise linear on the controller grid (a random walk of its
    1 ms samples, linear in between: the window's own interpolation) whose velocity
    changes every sample. With the noise-free preview window the prediction lands on the
    plant's state one delay later to rounding; the velocity extrapolation of the same
    law without the window misses by more than 1e-4 of the state's scale."""
    from mrsuspension.control.preview import PREVIEW_AT
    from mrsuspension.control.preview import write_window
    from mrsuspension.sensing.preview import PreviewSensor, preview_track

    tc = np.arange(0.0, 0.6 + CDT / 2, CDT)
    zc = np.cumsum(np.random.default_rng(3).normal(0.0, 2e-4, tc.size))
    res, packed = _run(roads.SampledRoad(tc, zc), t_end=0.25)
    tr = preview_track(zc, CDT, PreviewSensor(lookahead_s=0.04))
    scale = np.abs(res.states[0]).max(axis=0)
    for j in range(tr.n_look, 250 - N - 1, 13):   # the sensor has scanned every point from then on
        cs = np.zeros(PREVIEW_AT + 1 + 2 * (tr.n_look + 1))
        cmd = res.current_command[0, ::SUB]
        cs[PRED_STATE:PRED_STATE + N] = [cmd[m] for m in range(j - N, j)]
        cs[1] = res.current_applied[0, j * SUB - 1]
        write_window(cs, PREVIEW_AT, j, tr.heights_m, tr.good, tr.n_look, tr.n_lat, tr.n_ts)
        x = res.states[0, j * SUB]
        with_window = np.array(predict_over_delay(packed.params, cs, x, res.road[0, j * SUB])[:4])
        future = res.states[0, (j + N) * SUB]
        assert np.all(np.abs(with_window - future) <= 1e-9 * scale), j
        cs[PREVIEW_AT] = 0.0                               # the same law without the window
        cs[2] = (zc[j] - zc[j - 1]) / CDT
        blind = np.array(predict_over_delay(packed.params, cs, x, res.road[0, j * SUB])[:4])
        assert np.max(np.abs(blind - future) / scale) > 1e-4, j


def test_lane_group_prediction_is_the_scalar_prediction_bit_for_bit():
    """The compiled kernel predicts a lane group of predictor laws at once (one vector
    instruction per operation for eight scenarios) when the group shares one horizon
    and has no preview window, and lane by lane otherwise. Both must give the same
    bits: seven predictor scenarios (three laws, lags, both layouts) run as a group of
    their own (lanes) and beside an eighth, non-predictive scenario in the same group
    (lane by lane); every series is equal."""
    act = Actuator.from_response_times(0.021, 0.027, delay=0.028)
    names = ("pred_lqr", "pred_skyhook", "pred_sh_add", "pred_lqr", "pred_skyhook", "pred_sh_add", "pred_lqr")
    scs = [Scenario(controller=make_controller(c), road=roads.make_road("iso-B", speed=20.0, seed=s),
                    actuator=act, passive_damping=bool(s % 2)) for s, c in enumerate(names)]
    grouped = simulate(scs, t_end=0.3, engine="numba")
    mixed = simulate(scs + [Scenario(controller=make_controller("skyhook"), actuator=act)], t_end=0.3,
                     engine="numba")
    for attr in ("states", "current_command", "current_applied", "damper_force"):
        np.testing.assert_array_equal(getattr(grouped, attr), getattr(mixed, attr)[:7], err_msg=attr)


def test_lane_groups_predict_at_once_with_windows_and_mpc_to_the_bit():
    """The compiled kernel predicts a lane group of predictor laws at once, ``mpc``
    included, with and without a preview window in the same group (each lane's road
    over the delay from :func:`~mrsuspension.control.predict.road_ahead`); each lane
    must round as the numpy reference's scalar prediction does: every channel and
    metric equal to the last bit. Group 1 mixes the four predictor laws, windows of
    two look-aheads (one with noise, latency and dropouts) and none; group 2 is a
    partial group (pad lanes) of mpc and pred_lqr; group 3 mixes in a row law, so it
    predicts lane by lane."""
    from mrsuspension.preview_sensor import PreviewSensor
    near = PreviewSensor(lookahead_s=0.05)
    far = PreviewSensor(lookahead_s=0.12, height_noise_rms_m=1e-3, latency_s=0.01, dropout_rate_per_s=20.0, seed=3)
    act = Actuator(delay=0.028)
    plan = [("pred_lqr", None), ("mpc", near), ("pred_skyhook", far), ("mpc", None), ("pred_sh_add", near),
            ("pred_lqr", far), ("mpc", far), ("pred_lqr", None),
            ("mpc", near), ("mpc", None), ("pred_lqr", near), ("pred_lqr", None),
            ("skyhook", None), ("mpc", near), ("pred_lqr", far), ("mpc", None)]
    scs = [Scenario(controller=make_controller(name), road=roads.make_road("iso-B", seed=s, speed=20.0),
                    actuator=act, preview=pv, label=f"{name} {s}") for s, (name, pv) in enumerate(plan)]
    # 0.2 s: seven delays, about four of the far sensor's dropouts (20 per s); the numpy engine
    # runs these scalar laws row by row: 2.1 s for 0.2 s here instead of 3.4 s for 0.3 s.
    ref = simulate(scs, t_end=0.2, engine="numpy")
    fast = simulate(scs, t_end=0.2, engine="numba")
    assert ref.status == fast.status and all(s == "ok" for s in ref.status)
    for name in ("states", "body_acceleration", "tire_load", "current_command", "current_applied", "damper_force"):
        a, b = getattr(ref, name), getattr(fast, name)
        bad = [scs[i].label for i in range(len(scs)) if not np.array_equal(a[i], b[i])]
        assert bad == [], f"{name}: {bad}"
    for key, v in ref.summary.items():
        assert np.array_equal(fast.summary[key], v), key
    assert np.std(ref.current_command[1]) > 0.01        # the laws act
