"""Actuator dynamics in the simulator: transport delay, time-varying delay,
asymmetric lag, the delayed-force reading, and their bad input.

Reference sources:

* A transport delay d on the current command is I_applied(t) = I_cmd(t - d)
  by definition; on the plant grid, a shift of round(d / dt) steps (within one step).
* The first-order lag dI/dt = (I_target - I)/T reaches 95 % of a step change
  after T ln 20 (analytic; docs/errata.md §3, Koo et al.'s 95 % definition of
  response time, Tables 1-2 of the paper: about 21 ms rise and 27 ms fall).
* The paper's Eq. 3 literally: F_MRD(t - tau) sgn(dz_b - dz_t), the force
  magnitude from tau ago with the present direction (docs/errata.md §2).

The commands come from the continuous skyhook law (its current varies
continuously through the inverse model, so a wrong shift cannot match) or the
on-off skyhook (clean current steps 0 <-> 2 A).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from mrsuspension import Actuator, roads
from mrsuspension.actuator import lag_gains, random_delay_profile
from mrsuspension.control import make_controller
from mrsuspension.damper import sigmoid_force
from mrsuspension.params import LN20
from mrsuspension.simulate import Scenario, simulate

DT = 1e-4
CONTROL_DT = 1e-3
KW = dict(dt=DT, control_dt=CONTROL_DT)
BUMP = roads.Bump()
PD = Scenario().damper.plant_array()  # what the simulator uses (f0 as a preload, docs/errata.md §2)

# Commands and applied currents agree to rounding only: the lag step with gain 1
# computes I + (target - I), which can differ from target by one ulp.
ULP_TOL = dict(rtol=1e-15, atol=1e-15)


def _shift_matches(applied: np.ndarray, command: np.ndarray, m: int) -> bool:
    n = command.size
    return bool(np.allclose(applied[m:], command[: n - m], **ULP_TOL)) and bool(np.all(applied[:m] == 0.0))


@pytest.fixture(scope="module")
def delayed_skyhook():
    delays = (0.0, 0.005, 0.028, 0.02834)       # the last is not a whole number of plant steps
    sc = [Scenario(controller=make_controller("skyhook"), road=BUMP, actuator=Actuator(delay=d))
          for d in delays]
    return delays, simulate(sc, t_end=0.3, **KW)


@pytest.mark.slow
def test_transport_delay_shifts_applied_current_by_d_within_one_step(delayed_skyhook):
    delays, res = delayed_skyhook
    assert res.success
    for i, d in enumerate(delays):
        cmd, app = res.current_command[i], res.current_applied[i]
        assert np.unique(cmd).size > 100                          # a varying command: the test can fail
        matching = [m for m in range(0, 400) if _shift_matches(app, cmd, m)]
        assert len(matching) == 1, (d, matching)
        assert abs(matching[0] * DT - d) <= DT
        if abs(d / DT - round(d / DT)) < 1e-9:
            assert matching[0] == round(d / DT)                  # exact for whole steps


@pytest.mark.slow
def test_time_varying_delay_profile_is_honoured():
    """Fig. 9: a random delay up to 30 ms, held 10 ms, one value per controller sample.
    At plant step k the command issued tau(t_k) earlier is applied."""
    t_end = 0.3
    n_ctrl = int(round(t_end / CONTROL_DT)) + 1
    prof = random_delay_profile(0.03, (n_ctrl + 1) * CONTROL_DT, CONTROL_DT, seed=7)
    assert prof.min() >= 0.0 and prof.max() <= 0.03 and np.unique(prof).size > 10
    res = simulate(Scenario(controller=make_controller("skyhook"), road=BUMP, delay_profile=prof),
                   t_end=t_end, **KW)
    cmd, app = res.current_command[0], res.current_applied[0]
    k = np.arange(res.time.size)
    shift = np.rint(prof[k // round(CONTROL_DT / DT)] / DT).astype(int)
    src = k - shift
    expected = np.where(src >= 0, cmd[np.maximum(src, 0)], 0.0)
    np.testing.assert_allclose(app, expected, **ULP_TOL)
    # A constant delay at the profile's mean would not do: the profile matters.
    const = np.rint(prof.mean() / DT).astype(int)
    assert not np.allclose(app[const:], cmd[: cmd.size - const], **ULP_TOL)


def test_delay_at_the_buffer_limit_is_exact():
    """A delay equal to ``max_delay`` (constant, and as a profile jumping between 0 and
    the limit) must not wrap the ring buffer onto newer commands."""
    limit = 0.03
    m = round(limit / DT)
    t_end = 0.2
    n_ctrl = int(round(t_end / CONTROL_DT)) + 1
    jumping = np.where((np.arange(n_ctrl) // 20) % 2 == 0, limit, 0.0)
    sc = [Scenario(controller=make_controller("skyhook"), road=BUMP,
                   actuator=Actuator(delay=limit, max_delay=limit)),
          Scenario(controller=make_controller("skyhook"), road=BUMP, actuator=Actuator(max_delay=limit),
                   delay_profile=jumping)]
    res = simulate(sc, t_end=t_end, **KW)
    assert _shift_matches(res.current_applied[0], res.current_command[0], m)
    cmd, app = res.current_command[1], res.current_applied[1]
    k = np.arange(res.time.size)
    src = k - np.rint(jumping[k // round(CONTROL_DT / DT)] / DT).astype(int)
    np.testing.assert_allclose(app, np.where(src >= 0, cmd[np.maximum(src, 0)], 0.0), **ULP_TOL)


def test_random_delay_profile_is_bounded_and_seeded():
    a = random_delay_profile(0.03, 1.0, 1e-3, seed=3)
    assert a.shape == (1000,) and a.min() >= 0.0 and a.max() <= 0.03
    np.testing.assert_array_equal(a, random_delay_profile(0.03, 1.0, 1e-3, seed=3))
    assert not np.array_equal(a, random_delay_profile(0.03, 1.0, 1e-3, seed=4))
    # held for `hold` = 10 ms = 10 samples
    assert np.all(a.reshape(-1, 10) == a.reshape(-1, 10)[:, :1])


def _t95(app: np.ndarray, k_switch: int, target: float) -> float:
    """Time from the first step on the new command until 95 % of the change is done."""
    start = app[k_switch - 1] if k_switch > 0 else 0.0
    done = np.abs(app[k_switch:] - start) >= 0.95 * abs(target - start) * (1 - 1e-12)
    return (int(np.argmax(done)) + 1) * DT    # +1: the step at k_switch already moves


def test_lag_rise_reaches_95_percent_at_t95():
    """Fixed 2 A from t = 0 through a lag with rise t95 = 21 ms (Table 1)."""
    act = Actuator.from_response_times(0.021, 0.027)
    assert act.rise_time_constant == pytest.approx(0.021 / math.log(20.0), rel=1e-15)
    assert LN20 == pytest.approx(2.995732, abs=1e-6)
    res = simulate(Scenario(controller=make_controller("passive_mr", current=2.0), road=BUMP,
                            actuator=act), t_end=0.05, **KW)
    app = res.current_applied[0]
    np.testing.assert_array_equal(res.current_command[0], 2.0)
    assert abs(_t95(app, 0, 2.0) - 0.021) <= DT
    # and the whole curve is 2 (1 - e^{-t/T}) sampled after each step
    k = np.arange(app.size)
    np.testing.assert_allclose(app, 2.0 * -np.expm1(-(k + 1) * DT / act.rise_time_constant), rtol=1e-12)


@pytest.mark.slow
def test_lag_rise_and_fall_in_switching_commands_with_a_delay():
    """On-off skyhook through 10 ms of delay and the asymmetric lag (21 / 27 ms): every
    clean step of the delayed command reaches 95 % after its own t95, within a step."""
    act = Actuator.from_response_times(0.021, 0.027, delay=0.01)
    res = simulate(Scenario(controller=make_controller("skyhook_onoff"), road=BUMP, actuator=act),
                   t_end=0.4, **KW)
    cmd, app = res.current_command[0], res.current_applied[0]
    m = round(0.01 / DT)
    target = np.concatenate([np.zeros(m), cmd[: cmd.size - m]])     # the delayed command
    # The lag recursion, exact discretisation, rise or fall by direction:
    g_rise, g_fall = lag_gains(act.rise_time_constant, act.fall_time_constant, DT)
    prev = np.concatenate([[0.0], app[:-1]])
    gain = np.where(target > prev, g_rise, g_fall)
    np.testing.assert_allclose(app, prev + gain * (target - prev), rtol=1e-14, atol=1e-15)
    switches = np.flatnonzero(np.diff(target) != 0) + 1
    checked = {"rise": 0, "fall": 0}
    for i, k in enumerate(switches):
        end = switches[i + 1] if i + 1 < len(switches) else target.size
        t95 = 0.021 if target[k] > target[k - 1] else 0.027
        if (end - k) * DT < t95 + 2 * DT:
            continue                                                  # not held long enough
        assert abs(_t95(app, k, target[k]) - t95) <= DT
        checked["rise" if t95 == 0.021 else "fall"] += 1
    assert checked["rise"] >= 1 and checked["fall"] >= 1, checked


def test_force_reading_delays_the_force_magnitude():
    """reading="force": F(t) = |F_MRD(I, x)|(t - tau) sgn(v(t)) (Eq. 3 as printed);
    the current itself is not delayed."""
    d = 0.01
    m = round(d / DT)
    res = simulate(Scenario(controller=make_controller("skyhook"), road=BUMP,
                            actuator=Actuator(delay=d, reading="force")), t_end=0.2, **KW)   # the bump: 0.18 s
    x = res.states[0]
    cur = res.current_applied[0]
    np.testing.assert_allclose(cur, res.current_command[0], **ULP_TOL)   # no delay on the current
    magnitude = np.abs(sigmoid_force(cur, x[:, 1], x[:, 3], PD))
    expected = magnitude[: cur.size - m] * np.sign(x[m:, 3])
    np.testing.assert_allclose(res.damper_force[0, m:], expected, rtol=1e-13, atol=1e-10)
    # Not the undelayed force: the reading makes a difference.
    undelayed = magnitude[m:] * np.sign(x[m:, 3])
    assert np.abs(res.damper_force[0, m:] - undelayed).max() > 10.0   # N


def test_current_reading_uses_the_present_stroke():
    """reading="current": F(t) = F_MRD(I(t - tau), x(t), v(t)) with the semi-active clip."""
    res = simulate(Scenario(controller=make_controller("skyhook"), road=BUMP,
                            actuator=Actuator(delay=0.01)), t_end=0.2, **KW)
    x = res.states[0]
    f = sigmoid_force(res.current_applied[0], x[:, 1], x[:, 3], PD)
    expected = f * (f * x[:, 3] >= 0)
    np.testing.assert_allclose(res.damper_force[0], expected, rtol=1e-13, atol=1e-10)


# ---------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------
def test_negative_delay_is_rejected():
    with pytest.raises(ValueError, match=r"`delay` must be non-negative \(got -0.01 s\)"):
        Actuator(delay=-0.01)


def test_delay_beyond_buffer_is_rejected():
    with pytest.raises(ValueError, match=r"`delay` = 0.2 s is beyond the buffer \(`max_delay` = 0.1 s\)"):
        Actuator(delay=0.2)
    with pytest.raises(ValueError, match=r"beyond the buffer"):
        Actuator(delay=0.03, max_delay=0.02)
    assert Actuator(delay=0.2, max_delay=0.25).delay == 0.2          # raising the buffer is the fix


def test_delay_profile_beyond_buffer_or_negative_is_rejected():
    with pytest.raises(ValueError, match=r"`delay_profile` must stay within \[0, actuator.max_delay"):
        Scenario(delay_profile=np.full(10, 0.2))
    with pytest.raises(ValueError, match=r"`delay_profile` must stay within"):
        Scenario(delay_profile=np.full(10, -0.001))
    with pytest.raises(ValueError, match=r"`delay_profile` must contain only finite numbers"):
        Scenario(delay_profile=np.array([0.01, math.nan]))
    with pytest.raises(ValueError, match=r"`delay_profile` must be one-dimensional"):
        Scenario(delay_profile=np.zeros((3, 3)))


def test_bad_actuator_fields_are_rejected():
    with pytest.raises(ValueError, match=r"`delay` must be finite"):
        Actuator(delay=math.nan)
    with pytest.raises(ValueError, match=r"`reading` must be 'current' or 'force'"):
        Actuator(reading="voltage")
    with pytest.raises(ValueError, match=r"`rise_time_constant` must be non-negative"):
        Actuator(rise_time_constant=-1e-3)
    with pytest.raises(ValueError, match=r"`fall_t95` must be non-negative"):
        Actuator.from_response_times(0.02, -0.02)
    with pytest.raises(ValueError, match=r"`max_delay` must be positive"):
        Actuator(max_delay=0.0)
    with pytest.raises(ValueError, match=r"`max_delay` must be positive"):
        random_delay_profile(0.0, 1.0, 1e-3)
