"""Model mismatch: the laws design and predict with ``Scenario.model_vehicle`` /
``model_damper`` while the plant keeps its own; the benchmark's robustness and
plant-fidelity runs.

References: the LQR gain of the model is :func:`mrsuspension.control.lqr.lqr_gain`
on the model's Eq. 4 matrices (independent computation, scipy's Riccati
solver inside); a damper whose Eq. 1-2 coefficients f0, b1, b2, c1, c2 are
scaled by k gives k times the force (Eq. 1-2 are linear in them).
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mrsuspension.control import make_controller
from mrsuspension.control.predict import PRED_LAYOUT
from mrsuspension.damper import damper_force
from mrsuspension.experiments import control_benchmark as cb
from mrsuspension.model import state_space
from mrsuspension.params import Actuator, SigmoidDamper, Vehicle
from mrsuspension.simulate import Scenario
from mrsuspension.simulate.scenario import make_grid, pack_batch


def _gain(sc):
    b = pack_batch([sc], make_grid(0.01, 1e-4, 1e-3, 1))
    return -b.params[PRED_LAYOUT["g"]:PRED_LAYOUT["g"] + 4, 0]


def test_pred_lqr_gain_comes_from_the_model_not_the_plant():
    law = make_controller("pred_lqr")
    heavy = Vehicle(sprung_mass=384.0)
    act = Actuator(delay=0.028)
    nominal_gain = law.gain(state_space(Vehicle().with_(passive_damping=0.0)))[0]
    plant_gain = law.gain(state_space(heavy.with_(passive_damping=0.0)))[0]
    got = _gain(Scenario(controller=law, vehicle=heavy, model_vehicle=Vehicle(), passive_damping=False,
                         actuator=act))
    assert np.array_equal(got, nominal_gain) and not np.allclose(got, plant_gain)
    # Without a model the gain is the plant's (a perfect model).
    assert np.array_equal(_gain(Scenario(controller=law, vehicle=heavy, passive_damping=False, actuator=act)),
                          plant_gain)
    # The controller's own model_vehicle sets the gain too (it used to set only the predictor).
    own = make_controller("pred_lqr", model_vehicle=Vehicle().with_(passive_damping=0.0))
    assert np.array_equal(_gain(Scenario(controller=own, vehicle=heavy, passive_damping=False, actuator=act)),
                          nominal_gain)


def test_model_damper_feeds_the_inverse_model_and_plant_keeps_its_own():
    strong = cb._scaled_damper(SigmoidDamper(), 1.2)
    x, v = 0.01, 0.3
    for i in (0.0, 0.7, 2.0):
        assert damper_force(i, x, v, strong.plant_array()) == pytest.approx(
            1.2 * damper_force(i, x, v, SigmoidDamper().plant_array()), rel=1e-12)
    b = pack_batch([Scenario(controller=make_controller("skyhook"), damper=strong, model_damper=SigmoidDamper())],
                   make_grid(0.01, 1e-4, 1e-3, 1))
    assert np.array_equal(b.pd[:8, 0], strong.plant_array())
    assert np.array_equal(b.pd[8:, 0], SigmoidDamper().plant_array())


def test_robustness_and_fidelity_runs_are_reported():
    from mrsuspension.experiments.setup import Setup
    from mrsuspension.report.control_benchmark import _fidelity, _robustness
    setup = Setup()
    cases = (cb.ROBUSTNESS_CASES[0], cb.ROBUSTNESS_CASES[4], cb.ROBUSTNESS_CASES[7])
    rows = cb.run_robustness(setup, seeds=(100,), t_end=0.3, metrics_start=0.1,
                             controllers=("passive", "skyhook"), cases=cases)
    assert [r["case"] for r in rows] == ["nominal", "nominal", "damper force x1.2", "damper force x1.2",
                                         "plant delay 45 ms", "plant delay 45 ms"]
    assert rows[0]["body_acc_rms_over_nominal"] == 1.0
    # passive has no controllable damper: a stronger MR damper or a longer delay cannot change it
    assert rows[2]["body_acc_rms_m_s2"]["mean"] == rows[0]["body_acc_rms_m_s2"]["mean"]
    assert rows[3]["body_acc_rms_m_s2"]["mean"] != rows[1]["body_acc_rms_m_s2"]["mean"]
    text = "\n".join(_robustness(SimpleNamespace(robustness=rows)))
    assert "damper force x1.2" in text and "Robustness" in text
    fid = cb.run_plant_fidelity(setup, seeds=(100,), t_end=0.3, metrics_start=0.1,
                                controllers=("passive", "skyhook"))
    assert [(r["tyre"], r["controller"]) for r in fid] == [("linear", "passive"), ("linear", "skyhook"),
                                                         ("unilateral", "passive"), ("unilateral", "skyhook")]
    for r in fid:
        assert 0.0 <= r["lift_off_time_fraction"]["mean"] <= 1.0
        assert 0.0 <= r["stop_contact_time_fraction"]["mean"] <= 1.0
        if r["tyre"] == "unilateral":
            assert r["tire_force_min_N"]["min"] >= 0.0
    assert "lift-off" in "\n".join(_fidelity(SimpleNamespace(plant_fidelity=fid)))


def test_export_of_a_delay_aware_law_needs_delay_and_layout(tmp_path, capsys):
    from mrsuspension.cli import main
    assert main(["export", "--controller", "pred_lqr", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--delay-ms and --layout" in err[0]
    assert main(["export", "--controller", "pred_lqr", "--delay-ms", "28", "--out", str(tmp_path / "b")]) == 2
    assert "--layout" in capsys.readouterr().err
    f = tmp_path / "law.toml"
    f.write_text('controller = "pred_lqr"\ndelay_ms = 28.0\nlayout = "replace"\n')
    assert main(["export", "--controller-file", str(f), "--out", str(tmp_path / "c")]) == 0
    head = (tmp_path / "c" / "mrs_controller.c").read_text().split("*/")[0]
    for text in ("28 ms", "Layout: replace", "Damper (Eq. 1-2, Table 3)", "Vehicle: m_b 320 kg",
                 "c_s 0 N s/m", "q_tire 350", "State-feedback gain"):
        assert text in head, text
