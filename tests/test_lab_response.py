"""Response time of current steps (Section IV, Tables 1-2).

References: the first-order lag's 95 % time T ln 20 and 63.2 % time T are
analytic; a pure transport delay reaches every level at its delay. Sampling
convention of the synthetic records: the command edge is the sample k at which
the command first shows its new level, and the lagged current follows
I(t_k + m dt) = I_new + (I_old - I_new) exp(-m dt / T) exactly
(:func:`mrsuspension.lab.synthetic.asymmetric_lag`).
"""
from __future__ import annotations

from pathlib import Path

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from mrsuspension.cli import main
from mrsuspension.lab.response import analyze_response, detect_steps
from mrsuspension.lab.synthetic import (PAPER_FALL_T95, PAPER_RISE_T95, asymmetric_lag,
                                        current_step_record)
from mrsuspension.params import LN20, SigmoidDamper

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

DT = 1e-3


def _tol(level):
    """Four standard deviations of the fitted t95 under 3 N noise: sigma = 0.55 ms x (1 A / I),
    measured over 100 seeds at 0.5, 1 and 2 A (1.10, 0.50, 0.27 ms) on the 25 mm / 0.4 Hz
    triangle record; the relative noise, hence the scatter, falls as 1 / I."""
    return 4 * 0.55e-3 / level


def _single(T_rise, T_fall, *, delay=0.0, noise=0.0, drift=0.0, seed=0, level=1.0):
    return current_step_record(levels=(level,), rise_t95=T_rise * LN20, fall_t95=T_fall * LN20,
                               delay=delay, noise=noise, drift=drift, seed=seed)


@pytest.mark.parametrize("T", [0.004, 0.0075, 0.012])
def test_first_order_lag_t95_is_T_ln20_within_one_sample(T):
    rec = _single(T, 1.3 * T)
    res = analyze_response(rec.time, rec.force, rec.current, method="baseline")
    rise, fall = res.steps
    for step, Tk in ((rise, T), (fall, 1.3 * T)):
        assert step.success
        assert abs(step.t95_crossing - Tk * LN20) <= DT           # analytic, one sample
        assert abs(step.t63_crossing - Tk) <= DT
        assert abs(step.t95 - Tk * LN20) <= DT
        assert abs(step.time_constant - Tk) / Tk < 1e-3       # exact data: exact fit
    assert rise.direction == "rise" and fall.direction == "fall"


@pytest.mark.parametrize("delay", [0.010, 0.028])
def test_pure_delay_gives_its_delay(delay):
    rec = _single(0.0, 0.0, delay=delay)
    res = analyze_response(rec.time, rec.force, rec.current, method="baseline")
    for step in res.steps:
        assert abs(step.t95 - delay) <= DT and abs(step.t63 - delay) <= DT
        assert abs(step.t95_crossing - delay) <= DT
    assert res.recommended.delay == pytest.approx(delay, abs=DT)
    assert not res.recommended.has_lag
    assert "pure transport delay" in res.recommendation


def test_delay_plus_asymmetric_lag_is_recommended_as_both():
    rec = _single(0.007, 0.009, delay=0.012)
    res = analyze_response(rec.time, rec.force, rec.current, method="baseline")
    a = res.recommended
    assert a.delay == pytest.approx(0.012, abs=DT)
    assert a.rise_time_constant == pytest.approx(0.007, rel=0.02)
    assert a.fall_time_constant == pytest.approx(0.009, rel=0.02)
    assert "transport delay" in res.recommendation and "asymmetric lag" in res.recommendation


def test_paper_tables_1_2_setup_recovered_with_noise_and_drift():
    """Section IV's setup: 25 mm / 0.4 Hz triangle, steps 0<->0.5..2 A, true 95 %
    times = Tables 1-2; 3 N noise and 2 N/s drift; tolerance :func:`_tol`."""
    rec = current_step_record(seed=7)
    res = analyze_response(rec.time, rec.force, rec.current, rec.displacement, rec.velocity)
    assert res.method == "sigmoid" and res.success
    truth = [t for pair in zip(PAPER_RISE_T95, PAPER_FALL_T95) for t in pair]
    for s, t95 in zip(res.steps, truth):
        assert abs(s.t95 - t95) < _tol(max(s.from_current, s.to_current))
    a = res.recommended
    assert a.delay == 0.0
    assert a.rise_time_constant * LN20 == pytest.approx(np.mean(PAPER_RISE_T95), abs=0.001)
    assert a.fall_time_constant * LN20 == pytest.approx(np.mean(PAPER_FALL_T95), abs=0.001)
    assert res.worst_case.delay == pytest.approx(max(PAPER_FALL_T95), abs=0.002)


def test_sigmoid_method_removes_a_changing_velocity():
    """Steps made while the stroke is sinusoidal (velocity changing): timing on the
    effective current of Eq. 1-2 stays exact; straight-line baselines do not."""
    fs, f, A, T = 1000.0, 1.0, 0.025, 0.008
    t = np.arange(0, 3.0, 1 / fs)
    x = A * np.sin(2 * np.pi * f * (t - 0.05))
    v = 2 * np.pi * f * A * np.cos(2 * np.pi * f * (t - 0.05))
    cmd = np.zeros_like(t)
    for k in range(3):          # on while v > 0 rises past its peak, off before it reverses
        cmd[(t >= k + 0.85) & (t < k + 1.08)] = 1.5
    cur = asymmetric_lag(cmd, 1 / fs, T, T)
    d = SigmoidDamper()
    from mrsuspension.damper import sigmoid_force
    force = sigmoid_force(cur, x, v, d.as_array())
    kw = dict(settle_window=(0.07, 0.12), pre_window=0.06)
    sig = analyze_response(t, force, cmd, x, v, method="sigmoid", damper=d, **kw)
    fitted = analyze_response(t, force, cmd, x, v, method="sigmoid", **kw)
    base = analyze_response(t, force, cmd, method="baseline", **kw)
    for s in sig.steps + fitted.steps:
        assert abs(s.t95 - T * LN20) <= DT
    err_base = max(abs(s.t95 - T * LN20) for s in base.steps)
    assert err_base > max(abs(s.t95 - T * LN20) for s in sig.steps)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), level=st.sampled_from([0.5, 1.0, 2.0]))
def test_noisy_records_give_stable_estimates(seed, level):
    """3 N noise and 2 N/s drift: fitted t95 within :func:`_tol` of the truth for any seed."""
    rec = _single(0.021 / LN20, 0.027 / LN20, noise=3.0, drift=2.0, seed=seed, level=level)
    res = analyze_response(rec.time, rec.force, rec.current, method="baseline")
    assert res.success
    for step, (_, _, _, truth) in zip(res.steps, rec.steps):
        assert abs(step.t95 - truth) < _tol(level)


def test_no_step_and_bad_arguments_are_named():
    t = np.arange(0, 1, DT)
    with pytest.raises(ValueError, match=r"no command step larger than `min_step` = 0.05 A in `current`"):
        analyze_response(t, 100 + t, np.ones_like(t))
    with pytest.raises(ValueError, match=r"`time` must increase strictly"):
        analyze_response(t[::-1], t, t)
    with pytest.raises(ValueError, match=r"`method='sigmoid'` needs the `displacement`"):
        analyze_response(t, t, (t > 0.5).astype(float), method="sigmoid")
    with pytest.raises(ValueError, match=r"`settle_window` must be \(start, end\)"):
        analyze_response(t, t, (t > 0.5).astype(float), settle_window=(0.2, 0.1))
    with pytest.raises(ValueError, match=r"`force` must contain only finite"):
        analyze_response(t, np.full_like(t, np.nan), t)
    # A dead force channel: each step was reported untimed ("fewer than 5 usable
    # samples") and the worst case read 0 ms; it is refused by name.
    with pytest.raises(ValueError, match=r"`force` is constant"):
        analyze_response(t, np.zeros_like(t), (t > 0.5).astype(float))


def test_nothing_timed_gives_no_worst_case_rather_than_0_ms():
    """A record whose only step is too close to its end to be timed: no step reaches its
    t95, so there is no worst-case delay (None, null in JSON); it read 0 ms before, a
    delay-free actuator that looks like a measurement."""
    t = np.arange(0, 1, 1e-4)
    cur = (t >= t[-3]).astype(float)          # the last 3 samples of 1 A
    res = analyze_response(t, 100 + 1000 * cur, cur)
    assert not res.success and [s.status for s in res.steps] == ["too_short"]
    assert res.worst_case is None and res.to_dict()["worst_case"] is None


def test_detect_steps_merges_a_ramped_edge():
    t = np.arange(0, 1, DT)
    c = np.clip((t - 0.5) / 0.003, 0, 1) * 2.0       # 3 ms ramp 0 -> 2 A in 0.7 A steps
    edges = detect_steps(t, c, min_step=0.05)
    assert len(edges) == 1 and edges[0][1] == 0.0 and edges[0][2] == 2.0


def test_cli_response_on_the_example(capsys):
    assert main(["damper", "response", str(EXAMPLES / "damper_steps.csv"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    truth = [t for pair in zip(PAPER_RISE_T95, PAPER_FALL_T95) for t in pair]
    for s, t95 in zip(out["steps"], truth):
        assert abs(s["t95_s"] - t95) < _tol(max(s["from_current_A"], s["to_current_A"]))
    assert out["recommended"]["delay_s"] == 0.0
    assert math.isclose(out["recommended"]["rise_time_constant_s"] * LN20, np.mean(PAPER_RISE_T95),
                        abs_tol=0.001)
