"""Frequency-domain benchmark (mrsuspension.optimal.freq).

References:

* analytic: for the linear passive car (c_s alone) the sine-road gain from the
  settled cycles' RMS equals |H(j 2 pi f)| of Eq. 4, computed independently
  here with numpy from model.state_space (H = C (jw I - A)^-1 E + G), for the
  shared-window method and for the default whole-cycle method;
* the long-record method as an independent computation: 5 s from rest, then
  one shared 20 s window on the grid snapped to 1/20 Hz (the method before the
  whole-cycle windows; its code path is unchanged), run in the slow test below
  and compared with the whole-cycle method at every one of its 40 frequencies.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.errors import ParameterError
from mrsuspension.model import state_space
from mrsuspension.optimal.freq import (SineRoad, cycle_windows, frequency_benchmark, frequency_grid,
                                       periodic_start)
from mrsuspension.params import Vehicle
from mrsuspension.simulate.running import ACC_COUNT

WINDOW = 4.0
FREQS = np.array([0.5, 1.25, 2.5, 5.0, 10.0, 14.0, 25.0])


def test_passive_sine_gain_equals_eq4_transfer_function():
    bench = frequency_benchmark(["passive"], [0.0], frequencies=FREQS, settle=4.0, window=WINDOW,
                                engine="numba")
    assert bench.success
    ss = state_space(Vehicle())
    w = 2 * np.pi * FREQS
    # H(jw) = C (jw I - A)^-1 E + G of Eq. 4 with the road as input (u = 0 for the passive car):
    # row 0 the body acceleration, row 2 the tyre deflection.
    H = np.array([(ss.C @ np.linalg.solve(1j * wk * np.eye(4) - ss.A, ss.E) + ss.G)[:, 0] for wk in w])
    h_acc, h_tyre = H[:, 0], H[:, 2]
    kt = Vehicle().tire_stiffness
    # 1 %: the residual transient after 4 s (exp(-2 t) for the body mode) and RK4 at 0.1 ms.
    np.testing.assert_allclose(bench.body_acc_gain[0, 0], np.abs(h_acc), rtol=1e-2)
    np.testing.assert_allclose(bench.tire_load_gain[0, 0], kt * np.abs(h_tyre), rtol=1e-2)


def _eq4_gains(f):
    """|H(j 2 pi f)| of Eq. 4 for the body acceleration [1/s^2] and k_t times the tyre deflection [N/m]."""
    ss = state_space(Vehicle())
    H = np.array([(ss.C @ np.linalg.solve(1j * wk * np.eye(4) - ss.A, ss.E) + ss.G)[:, 0]
                  for wk in 2 * np.pi * np.asarray(f)])
    return np.abs(H[:, 0]), Vehicle().tire_stiffness * np.abs(H[:, 2])


def test_whole_cycles_passive_gain_equals_eq4_transfer_function():
    # Unsnapped frequencies, each over its own whole cycles. Started at the
    # linear periodic state, the passive car has no transient: 0.5 s of settle
    # is enough, and the gains match to RK4 at 0.1 ms and the window's rounding
    # to whole plant steps (< 1e-4 of the window).
    f = np.geomspace(0.5, 25.0, 7)
    bench = frequency_benchmark(["passive"], [0.0, 0.028], frequencies=f, settle=0.5, reference_settle=0.5,
                                min_window=0.5, engine="numba")
    assert bench.success and bench.settings["method"] == "whole cycles per frequency"
    # No MR damper, and the references hold a constant current: the delay changes
    # nothing, so each runs once (7 frequencies x passive, soft, hard) for both delays.
    assert bench.settings["n_scenarios"] == 21
    np.testing.assert_array_equal(bench.body_acc_gain[0, 1], bench.body_acc_gain[0, 0])
    h_acc, h_load = _eq4_gains(f)
    np.testing.assert_allclose(bench.body_acc_gain[0, 0], h_acc, rtol=2e-4)
    np.testing.assert_allclose(bench.tire_load_gain[0, 0], h_load, rtol=2e-4)


def test_periodic_start_is_the_linear_periodic_state():
    # Integrated independently (scipy, tight tolerances) over one period of the
    # sine road, the linear passive car returns to the state it started from.
    from scipy.integrate import solve_ivp
    ss = state_space(Vehicle())
    for amp, fr in ((0.016, 0.5), (0.004, 2.0), (3e-4, 25.0)):
        w = 2 * np.pi * fr
        x0 = np.array(periodic_start(Vehicle(), amp, fr))
        sol = solve_ivp(lambda t, x: ss.A @ x + ss.E[:, 0] * amp * np.sin(w * t), (0.0, 1.0 / fr), x0,
                        method="DOP853", rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(sol.y[:, -1], x0, rtol=0, atol=1e-8 * np.abs(x0).max())


def test_cycle_windows_are_whole_cycles_within_one_span():
    f = frequency_grid(window=None)
    cycles, windows = cycle_windows(f, 1.0)
    assert np.all(cycles >= 1) and np.allclose(windows * f, cycles)
    # 0.5 Hz needs one whole 2 s cycle; that is the span, and no window is shorter than 1 s.
    assert windows.max() == pytest.approx(2.0) and windows.min() >= 1.0
    assert np.all(windows + 1 / f > 2.0)  # one more cycle would not fit in the span
    with pytest.raises(ParameterError, match="min_window"):
        cycle_windows(f, 0.0)


def test_checkpoints_leave_the_simulation_unchanged():
    from dataclasses import replace

    from mrsuspension.control import make_controller
    from mrsuspension.params import Actuator
    from mrsuspension.simulate import Scenario
    from mrsuspension.simulate.engine import run
    from mrsuspension.simulate.kernel import step_chunk_numba
    scs = [Scenario(controller=make_controller(c), road=SineRoad(0.002, 3.0), actuator=Actuator(delay=0.02))
           for c in ("skyhook", "pred_lqr")]
    scs.append(replace(scs[0], x0=(0.001, 0.0, 0.0, 0.01)))
    seen = []
    plain = run(scs, t_end=0.3, record=False, stepper=step_chunk_numba, engine_name="numba")
    split = run(scs, t_end=0.3, record=False, stepper=step_chunk_numba, engine_name="numba",
                checkpoints=[7, 1234, 2999], on_checkpoint=lambda k, st: seen.append((k, st.acc[ACC_COUNT].copy())))
    for key in ("body_acc_rms", "tire_load_rms", "deflection_peak"):
        assert np.array_equal(plain.summary[key], split.summary[key]), key
    # Called at each checkpoint and at the end, with the samples counted so far.
    assert [k for k, _ in seen] == [7, 1234, 2999, 3001]
    assert [c[0] for _, c in seen] == [7, 1234, 2999, 3001]


def test_indices_read_soft_0_and_hard_1():
    bench = frequency_benchmark(["passive_mr"], [0.0], frequencies=FREQS, settle=2.0, window=WINDOW,
                                engine="numba")
    # passive_mr defaults to 0 A: the soft reference itself.
    assert bench.comfort_index[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert bench.road_holding_index[0, 0] == pytest.approx(0.0, abs=1e-12)


def test_grid_snaps_to_whole_cycles_and_refuses_merged_frequencies():
    f = frequency_grid(0.5, 25.0, 40, window=20.0)
    assert f.size == 40 and np.allclose(f * 20.0, np.rint(f * 20.0))
    with pytest.raises(ParameterError, match="merges"):
        frequency_grid(0.5, 25.0, 40, window=2.0)
    with pytest.raises(ParameterError, match="whole multiples"):
        frequency_benchmark(["passive"], [0.0], frequencies=[0.55, 1.0], window=1.0)
    with pytest.raises(ParameterError, match="amplitude"):
        SineRoad(amplitude=-1.0, frequency=1.0)
    # Without a shared window the grid is the plain log-spaced one.
    np.testing.assert_array_equal(frequency_grid(0.5, 25.0, 40, window=None), np.geomspace(0.5, 25.0, 40))


@pytest.mark.parametrize("kw, name", [
    (dict(min_window=0.0), "min_window"), (dict(min_window=float("nan")), "min_window"),
    (dict(reference_settle=-1.0), "reference_settle"), (dict(settle=0.0), "settle"),
    (dict(start="steady"), "start"), (dict(window=-2.0), "window"),
    (dict(window=2.0, min_window=1.0), "min_window"), (dict(engine="gpu"), "engine")])
def test_new_parameters_are_validated_first(kw, name):
    with pytest.raises(ParameterError, match=name) as err:
        frequency_benchmark(["passive"], [0.0], frequencies=[1.0, 2.0], **kw)
    assert "\n" not in str(err.value)


# The band indices are trapezoid integrals over the grid in its given order (an unsorted
# grid gave a wrong comfort integral without a word), and the JSON results are keyed by
# controller name and by delay in ms (a repeated one overwrote the other).
@pytest.mark.parametrize("args, kw, name", [
    ((["passive"], [0.0]), dict(frequencies=[3.0, 2.0, 5.0]), "strictly increasing"),
    ((["passive"], [0.0]), dict(frequencies=[2.0, 2.0, 3.0]), "strictly increasing"),
    ((["passive"], [0.0, 0.0]), dict(frequencies=[2.0, 3.0]), "repeat a delay"),
    ((["skyhook", "skyhook"], [0.0]), dict(frequencies=[2.0, 3.0]), "twice"),
    ((["passive"], ["x"]), dict(frequencies=[2.0, 3.0]), "delays"),
    ((["passive"], [0.0]), dict(frequencies=[2.0, 3.0], control_dt=0.0), "control_dt"),
    ((["passive"], [0.0]), dict(frequencies=[2.0, 3.0], dt=-1e-4), "`dt`")])
def test_bad_grid_delays_and_names_are_refused_in_one_line(args, kw, name):
    with pytest.raises(ParameterError, match=name) as err:
        frequency_benchmark(*args, **kw)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("kw, name", [
    (dict(window=0.0), "`window` must be positive"), (dict(window=float("nan")), "`window`"),
    (dict(settle=-0.5), "`settle` must be non-negative"), (dict(delay=-0.01), "`delay`"),
    (dict(velocity_amplitude=0.0), "`velocity_amplitude`")])
def test_frequency_bound_checks_its_own_windows_before_any_solve(kw, name):
    """frequency_bound, called from Python, refuses a bad window, settle, delay or amplitude
    in one line (only the CLI checked them before: a zero window divided by zero)."""
    from mrsuspension.optimal.freq import frequency_bound
    with pytest.raises(ParameterError, match=name) as err:
        frequency_bound([1.0], **kw)
    assert "\n" not in str(err.value)


def test_low_frequency_gains_approach_the_rigid_car():
    """Below the body mode the car follows the road: a_b = -w^2 z_r and F_t = (m_b + m_t) w^2 z_r
    (Newton's law for the whole car), so both gains vanish as w^2 as f -> 0."""
    v = Vehicle()
    f = np.array([0.05, 0.1])
    bench = frequency_benchmark(["passive"], [0.0], frequencies=f, settle=0.5, min_window=1.0, engine="numba")
    w2 = (2 * np.pi * f) ** 2
    assert np.allclose(bench.body_acc_gain[0, 0] / w2, 1.0, rtol=0.01)
    assert np.allclose(bench.tire_load_gain[0, 0] / w2, v.sprung_mass + v.unsprung_mass, rtol=0.01)


def test_cli_json_keys(capsys):
    rc = main(["freq", "--controller", "passive,skyhook", "--delay-ms", "0,28", "--f-min", "1",
               "--f-max", "4", "--n-frequencies", "3", "--settle", "0.5", "--window", "2", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["frequencies_hz"]) == 3
    for c in ("passive", "skyhook"):
        for d in ("0ms", "28ms"):
            entry = doc["controllers"][c][d]
            assert len(entry["body_acc_gain_1_s2"]) == 3 and len(entry["tire_load_gain_N_m"]) == 3
            assert {"comfort_index", "road_holding_index"} <= set(entry)


def test_cli_whole_cycles_json(capsys):
    rc = main(["freq", "--controller", "passive,skyhook", "--delay-ms", "0,28", "--f-min", "1",
               "--f-max", "4", "--n-frequencies", "3", "--settle", "0.5", "--reference-settle", "0.5",
               "--min-window", "0.5", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(doc["frequencies_hz"], np.geomspace(1.0, 4.0, 3))
    s = doc["settings"]
    assert s["method"] == "whole cycles per frequency" and s["window_s"] is None
    assert np.allclose(np.array(s["windows_s"]) * doc["frequencies_hz"], s["cycles"])
    assert doc["controllers"]["skyhook"]["28ms"]["status"] == "ok"


@pytest.mark.parametrize("argv, name", [(["--min-window", "-1"], "--min-window"),
                                        (["--window", "2", "--min-window", "1"], "--min-window"),
                                        (["--reference-settle", "0"], "--reference-settle")])
def test_cli_refuses_bad_windows(capsys, argv, name):
    assert main(["freq", "--controller", "passive", *argv]) == 2
    assert name in capsys.readouterr().err


def test_cli_refuses_unknown_controller(capsys):
    assert main(["freq", "--controller", "passive,nope"]) == 2
    assert "nope" in capsys.readouterr().err


def test_readme_optimal_commands_parse():
    """The README's commands for bound, tune and freq are accepted by the parser."""
    import re
    import shlex
    from pathlib import Path

    from mrsuspension.cli import build_parser
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    sec = text.split("## The optimal bound, tuning and the frequency benchmark", 1)[1].split("\n## ", 1)[0]
    block = re.findall(r"```\n(.*?)```", sec, flags=re.S)[0]
    cmds = [re.sub(r"\[[^\]]*\]", "", ln) for ln in block.splitlines() if ln.startswith("mrsuspension ")]
    assert len(cmds) == 5
    parser = build_parser()
    for cmd in cmds:
        assert callable(parser.parse_args(shlex.split(cmd)[1:]).func), cmd


@pytest.mark.slow
def test_report_section_writes_markdown_json_and_figures(tmp_path):
    from mrsuspension.report.optimal import bound_section, frequency_section, write_optimal_section
    b = bound_section(t_end=0.1, controllers=["skyhook", "passive"], engine="numpy")
    f = frequency_section(["passive"], (0.0,), frequencies=np.array([1.0, 2.0]), settle=0.5, window=1.0)
    paths = write_optimal_section(tmp_path, bound=b, frequency=f)
    md = (tmp_path / "optimal.md").read_text()
    assert "| skyhook |" in md and "comfort index" in md
    for key in ("bound_figure", "frequency_figure", "json"):
        assert (tmp_path / paths[key]).exists()
    gap = {r["controller"]: r["gap_body_acc_rms_m_s2"] for r in b["gap"]}
    assert gap["skyhook"] >= 0.0


#: Tolerances of the whole-cycle method against the long-record method, relative,
#: per gain: the passive car is linear (the two agree to the windows' rounding);
#: the laws without delay settle within 0.1 %; with 28 ms the laws' responses are
#: not exactly periodic (the delayed switching beats against the sine above about
#: 3 Hz), so a window of about 2 s scatters by up to about 2 % around the 20 s
#: average; below 3 Hz they stay within 0.2 %.
LONG_RECORD_RTOL = {("passive", 0.0): 1e-4, ("passive", 0.028): 1e-4, ("skyhook", 0.0): 2e-3,
                    ("skyhook", 0.028): 3e-2, ("pred_lqr", 0.0): 2e-3, ("pred_lqr", 0.028): 3e-2}


@pytest.mark.slow
def test_whole_cycles_agree_with_the_long_record_at_every_grid_point():
    names, delays = ["passive", "skyhook", "pred_lqr"], [0.0, 0.028]
    # Reference: the long-record method (5 s from rest, one shared 20 s window),
    # an independent computation on the 40-point grid snapped to 1/20 Hz.
    long = frequency_benchmark(names, delays, window=20.0, settle=5.0, start="rest", engine="numba")
    new = frequency_benchmark(names, delays, frequencies=long.frequencies_hz, engine="numba")
    assert long.success and new.success and long.frequencies_hz.size == 40
    low = long.frequencies_hz < 3.0
    for i, c in enumerate(names):
        for j, d in enumerate(delays):
            for gain in ("body_acc_gain", "tire_load_gain"):
                a, b = getattr(long, gain)[i, j], getattr(new, gain)[i, j]
                np.testing.assert_allclose(b, a, rtol=LONG_RECORD_RTOL[c, d], err_msg=f"{c} {d} {gain}")
                np.testing.assert_allclose(b[low], a[low], rtol=2e-3, err_msg=f"{c} {d} {gain} < 3 Hz")
    # The comfort index (normalised by the soft and hard references, which the
    # whole-cycle method runs once with an 8 s settle) moves by less than 0.001
    # without delay and by less than 0.003 at 28 ms (the laws' scatter above).
    np.testing.assert_allclose(new.comfort_index[:, 0], long.comfort_index[:, 0], rtol=0, atol=1e-3)
    np.testing.assert_allclose(new.comfort_index[:, 1], long.comfort_index[:, 1], rtol=0, atol=3e-3)


@pytest.mark.slow
def test_whole_cycle_settle_is_long_enough():
    # Doubling both settles (3 s -> 6 s for the laws, 8 s -> 16 s for the soft /
    # hard references, whose slowest mode is the hard damper's pre-yield creep at
    # about 0.5 /s) changes the soft car's gains (passive_mr at 0 A, a periodic
    # response) and the laws' gains below 3 Hz (where the body-mode transient
    # would show) by less than 0.1 %, and the comfort index (which holds the
    # hard reference) of passive_mr and clipped_lqr by less than 5e-4: the
    # transient is gone, not just small. Near the wheel hop skyhook's response is
    # not exactly periodic even without delay (its gains near 9 Hz differ by about
    # 0.9 % between two windows, which moves its comfort index by about 0.002), so
    # there the bounds are 1.5 % and 0.003.
    names = ["passive_mr", "skyhook", "clipped_lqr"]
    f = frequency_grid(0.5, 25.0, 20, window=None)
    base = frequency_benchmark(names, [0.0], frequencies=f, engine="numba")
    longer = frequency_benchmark(names, [0.0], frequencies=f, settle=6.0, reference_settle=16.0,
                                 engine="numba")
    low = f < 3.0
    for gain in ("body_acc_gain", "tire_load_gain"):
        a, b = getattr(base, gain)[:, 0], getattr(longer, gain)[:, 0]
        np.testing.assert_allclose(b[0], a[0], rtol=1e-3, err_msg=gain)
        np.testing.assert_allclose(b[:, low], a[:, low], rtol=1e-3, err_msg=gain)
        np.testing.assert_allclose(b, a, rtol=1.5e-2, err_msg=gain)
    np.testing.assert_allclose(longer.comfort_index[[0, 2]], base.comfort_index[[0, 2]], rtol=0, atol=5e-4)
    np.testing.assert_allclose(longer.comfort_index[1], base.comfort_index[1], rtol=0, atol=3e-3)
