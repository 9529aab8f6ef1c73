"""The controller registry, user laws, plain-Python laws, open-loop replay,
the CLI's --param / --controller-file / --current-file, and Eq. 11's road
feed-forward.

Reference sources:

* A user-registered skyhook law and a plain-Python skyhook compute the same
  arithmetic as the built-in skyhook (u = c_sky dz_b, Karnopp et al. 1974),
  so the simulations must agree bit for bit (compiled arithmetic) or to
  rounding (Python).
* Open-loop replay: feeding a run's own commanded currents back as an
  open-loop sequence must reproduce the run exactly (the plant is
  deterministic).
* Eq. 11 of Zhu et al. (2022): u = K x - (HB)^-1 [H E z_r + alpha sat(s/mu)
  + beta s]; with the state and s held, the output's dependence on the road
  is exactly -(H E)/(H B) z_r, with E and B from Eq. 4 (model.state_space).
"""
from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import numpy as np
import pytest

from mrsuspension import Actuator, roads
from mrsuspension.cli import main
from mrsuspension.control import (PAPER_H, Controller, PackedLaw, PythonLaw, laws, make_controller,
                                  register_controller, register_law)
from mrsuspension.errors import ParameterError
from mrsuspension.model import state_space
from mrsuspension.simulate import Scenario, simulate

BUMP = roads.Bump()
ACT = Actuator(delay=0.028)


def my_skyhook_law(p, cs, x, zr, u_old):
    """A user's skyhook: desired force c_sky dz_b [N]."""
    return p[0] * x[2]


MY_KIND = register_law("my_skyhook", my_skyhook_law)


@register_controller("my_skyhook")
@dataclass(frozen=True)
class MySkyhook(Controller):
    sky_damping: float = 2500.0
    name = "my_skyhook"

    def pack(self, plant, damper, control_dt, actuator=None):
        return PackedLaw(MY_KIND, np.array([self.sky_damping]))


@functools.cache
def _builtin_skyhook(engine):
    """The built-in skyhook over the bump, 0.5 s, 28 ms (the reference of the user law below
    and of the CLI's open-loop replay): one run per engine for the module; the tests only
    read it."""
    return simulate(Scenario(controller=make_controller("skyhook"), road=BUMP, actuator=ACT), t_end=0.5,
                    engine=engine)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_user_law_equals_the_builtin_skyhook(engine):
    a = _builtin_skyhook(engine)
    b = simulate(Scenario(controller=make_controller("my_skyhook"), road=BUMP, actuator=ACT), t_end=0.5,
                 engine=engine)
    assert MY_KIND >= 100
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.current_command, b.current_command)


@pytest.mark.slow
def test_python_law_equals_the_builtin_skyhook():
    def skyhook(t, state, road, memory):
        memory["calls"] = memory.get("calls", 0) + 1
        return 2500.0 * state[2]

    ctrl = PythonLaw(skyhook, output="force")
    a = simulate(Scenario(controller=make_controller("skyhook"), road=BUMP, actuator=ACT), t_end=0.5)
    b = simulate(Scenario(controller=ctrl, road=BUMP, actuator=ACT), t_end=0.5)
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="numpy engine only"):
        simulate(Scenario(controller=ctrl, road=BUMP), t_end=0.01, engine="numba")


def test_python_current_law_is_clipped_to_the_damper_range():
    ctrl = PythonLaw(lambda t, x, zr, mem: 5.0, output="current")
    res = simulate(Scenario(controller=ctrl, road=BUMP), t_end=0.05)
    assert res.current_command.max() == 2.0


def test_unknown_law_kind_is_refused():
    @dataclass(frozen=True)
    class Ghost(Controller):
        def pack(self, plant, damper, control_dt, actuator=None):
            return PackedLaw(42, np.zeros(1))

    for engine in ("numpy", "numba"):
        with pytest.raises(ParameterError, match="unknown law kind 42"):
            simulate(Scenario(controller=Ghost(), road=BUMP), t_end=0.01, engine=engine)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_open_loop_replays_a_run_exactly(engine):
    """0.5 s (was 1.0 s: the two 1 s records took 19 s on the numpy engine, whose
    predictor law runs in Python): the wheel crosses the whole bump (0.18 s) and the body rebounds, the
    commands switch through the 28 ms delay (28 samples) and the lag; a replay that
    is exact over these 500 samples is exact, and the refusal below is unchanged."""
    act = Actuator.from_response_times(0.021, 0.027, delay=0.028)
    ref = simulate(Scenario(controller=make_controller("pred_skyhook"), road=BUMP, actuator=act,
                            passive_damping=False), t_end=0.5, engine=engine)
    cmd = ref.current_command[0, ::10]        # one command per controller sample (1 ms / 0.1 ms)
    assert np.ptp(cmd) > 0.5                  # the law switches (0 to 2 A here): not a constant replay
    rep = simulate(Scenario(controller=make_controller("open_loop", currents=cmd), road=BUMP, actuator=act,
                            passive_damping=False), t_end=0.5, engine=engine)
    np.testing.assert_array_equal(rep.states, ref.states)
    with pytest.raises(ValueError, match="needs 1002"):
        simulate(Scenario(controller=make_controller("open_loop", currents=cmd[:500]), road=BUMP),
                 t_end=1.001, engine=engine)


def test_eq11_road_feed_forward_with_a_nonzero_road():
    """Controller I's output changes with the road by exactly -(HE)/(HB) dz_r
    (Eq. 11), with E, B of Eq. 4 computed here from the vehicle."""
    ss = state_space()
    H = np.asarray(PAPER_H)
    expected_slope = -float(H @ ss.E[:, 0]) / float(H @ ss.B[:, 0])     # N per m of road
    packed = make_controller("dd_smc", design_delay=0.028).pack(ss, None, 1e-3)
    x = np.array([0.01, -0.004, 0.2, -0.1])
    outs = []
    for zr in (0.0, 0.015):
        cs = np.zeros(laws.S_MAX)
        outs.append(laws.apply_law(laws.KIND_SMC, packed.params, cs, x, zr, 0.0))
    assert abs(expected_slope) > 1e5                    # ~196 kN/m: the feed-forward is large
    np.testing.assert_allclose((outs[1] - outs[0]) / 0.015, expected_slope, rtol=1e-12)


# ---------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------
def _json(capsys, argv):
    rc = main(argv)
    out = capsys.readouterr().out
    return rc, (json.loads(out) if out.strip() else None)


@pytest.mark.slow
def test_cli_param_and_controller_file(tmp_path, capsys):
    f = tmp_path / "soft_sky.toml"
    f.write_text('controller = "skyhook"\n[params]\nsky_damping = 1200.0\n')
    rc, doc = _json(capsys, ["simulate", "--controller", "skyhook", "--param", "sky_damping=3100",
                             "--controller-file", str(f), "--t-end", "0.3", "--engine", "numpy", "--json"])
    assert rc == 0
    rows = doc["scenarios"]
    assert [r["controller"] for r in rows] == ["skyhook", "soft_sky"]
    assert rows[0]["params"] == {"sky_damping": 3100}
    assert rows[1]["params"] == {"sky_damping": 1200.0} and rows[1]["controller_file"] == str(f)
    direct = simulate(Scenario(controller=make_controller("skyhook", sky_damping=1200.0), road=BUMP),
                      t_end=0.3)
    assert rows[1]["metrics"]["body_acc_rms_m_s2"] == pytest.approx(float(direct.summary["body_acc_rms"][0]),
                                                                    rel=1e-12)


@pytest.mark.parametrize("argv, message", [
    (["--controller", "skyhook", "--param", "gain=3"], "no listed controller (skyhook) has a parameter 'gain'"),
    (["--controller", "skyhook", "--param", "gain"], "must look like NAME=VALUE"),
    (["--controller", "open_loop"], "needs --current-file"),
    (["--controller", "skyhook", "--current-file", "x.csv"], "is for --controller open_loop"),
    (["--controller", "fuzzy"], "unknown `controller` 'fuzzy'"),
    (["--controller-file", "missing.toml"], "is not a file"),
])
def test_cli_controller_errors_are_one_line(argv, message, capsys):
    rc = main(["simulate", *argv, "--t-end", "0.1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_cli_controller_file_errors(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('controller = "skyhook"\n[params]\nsky = 1.0\n')
    assert main(["simulate", "--controller-file", str(f)]) == 2
    assert "has no parameter 'sky'" in capsys.readouterr().err
    f.write_text('controller = "skyhook"\ngains = 1\n')
    assert main(["simulate", "--controller-file", str(f)]) == 2
    assert "unknown key 'gains'" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_open_loop_current_file(tmp_path, capsys):
    ref = _builtin_skyhook("numpy")       # the same run as the user-law test's reference
    t = np.arange(501) * 1e-3
    f = tmp_path / "current.csv"
    np.savetxt(f, np.column_stack([t, ref.current_command[0, ::10]]), delimiter=",",
               header="time [s],current [A]", comments="")
    rc, doc = _json(capsys, ["simulate", "--controller", "open_loop", "--current-file", str(f),
                             "--delay-ms", "28", "--t-end", "0.5", "--engine", "numpy", "--json"])
    assert rc == 0
    assert doc["scenarios"][0]["metrics"]["body_acc_rms_m_s2"] == pytest.approx(
        float(ref.summary["body_acc_rms"][0]), rel=1e-12)


def test_reproduce_param_reaches_the_benchmark_controllers(capsys, tmp_path):
    """`reproduce --param pred_lqr.NAME=...` names a benchmark controller; a parameter no
    controller of the report has is refused in one line before anything runs."""
    rc = main(["reproduce", "--quick", "--out", str(tmp_path / "r"), "--param", "pred_lqr.gain=1"])
    err = capsys.readouterr().err
    assert rc == 2 and "has a parameter 'gain'" in err and "pred_lqr" in err
    assert not (tmp_path / "r" / "results.json").exists()
