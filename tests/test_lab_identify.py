"""Sigmoid identification (Eq. 1-2): round trip, cross-model (Spencer Bouc-Wen), bad input, CLI.

Round-trip truth: Table 3 of the paper (``SigmoidDamper()`` defaults). Cross-model
truth: Spencer, Dyke, Sain & Carlson (1997), Table 1 (``SpencerBoucWen()``).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import trapezoid

from mrsuspension.cli import main
from mrsuspension.lab.boucwen import SpencerBoucWen, simulate_bouc_wen
from mrsuspension.lab.identify import JOINT_PARAMETERS, fit_sigmoid, group_currents, plot_loops
from mrsuspension.lab.io import load_damper
from mrsuspension.lab.synthetic import bouc_wen_loops, sigmoid_loops
from mrsuspension.params import SIGMOID_FIELDS
from mrsuspension.params import SigmoidDamper

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

TABLE3 = dict(zip(SIGMOID_FIELDS, SigmoidDamper().as_array()))


@pytest.fixture(scope="module")
def round_trips():
    out = []
    for seed in range(5):
        rec = sigmoid_loops(seed=seed, noise=5.0)
        out.append(fit_sigmoid(rec.displacement, rec.velocity, rec.force, rec.current))
    return out


@pytest.fixture(scope="module")
def cross_model():
    rec = bouc_wen_loops()          # Spencer's test motion: 1.5 cm at 2.5 Hz, 0-2 A -> 0-2 V
    return fit_sigmoid(rec.displacement, rec.velocity, rec.force, rec.current)


def test_round_trip_recovers_table3_within_confidence_intervals(round_trips):
    """White noise, exact model: 95 % intervals must cover the truth about 95 % of the
    time. Over 5 seeds x 7 parameters, fewer than 28 of 35 covered has probability
    < 1e-3 for a correct interval (binomial), and no |z| may exceed 4."""
    covered = 0
    for res in round_trips:
        assert res.success and res.best == "joint"
        for name in JOINT_PARAMETERS:
            e = res.joint.estimates[name]
            covered += e.ci_low <= TABLE3[name] <= e.ci_high
            assert abs(e.value - TABLE3[name]) / e.stderr < 4, name
        assert not res.joint.mismatch and abs(res.joint.rho1) < 0.1
    assert covered >= 28


def test_two_stage_agrees_and_joint_is_not_worse(round_trips):
    for res in round_trips:
        assert res.joint.rmse <= res.two_stage.rmse * (1 + 1e-9)
        for name in JOINT_PARAMETERS:
            j, t = res.joint.estimates[name], res.two_stage.estimates[name]
            assert abs(j.value - t.value) < 3 * max(j.stderr, t.stderr), name
        # stage one: per-current F0 = b1 I + c1 (Eq. 2) at the truth
        for c in res.two_stage.per_current:
            F0 = TABLE3["b1"] * c.current + TABLE3["c1"]
            assert abs(c.estimates["F0"].value - F0) < 4 * c.estimates["F0"].stderr


def test_fit_quality_per_current_with_noise(round_trips):
    """5 N white noise: RMSE equals the noise (chi-square, 5000 samples: +-3 %)."""
    res = round_trips[0]
    assert res.joint.rmse == pytest.approx(5.0, rel=0.03)
    assert len(res.joint.quality) == 5
    for q in res.joint.quality:
        assert q["r2"] > 0.99 and q["nrmse"] < 0.05


def test_cross_model_bouc_wen_fit_is_sensible_and_flags_the_mismatch(cross_model):
    """The Sigmoid model cannot make the Bouc-Wen roll-off at low velocity, so the fit
    is approximate. Bound stated before fitting: NRMSE (RMSE / force range) <= 5 % at
    every current and R^2 >= 0.98 -- the accuracy at which a phenomenological damper
    model is usually called adequate. The residuals are then structure, not noise:
    the fit must say so (rho1 > 0.5, intervals flagged as too narrow)."""
    fit = cross_model.joint
    assert cross_model.success
    for q in fit.quality:
        assert q["nrmse"] <= 0.05 and q["r2"] >= 0.98, q
    assert fit.mismatch and fit.rho1 > 0.5 and fit.ci_inflation > 3
    assert "strongly correlated" in fit.message
    # Force rises with current, as in Spencer's damper (alpha_b, c0b, c1b > 0).
    assert fit.damper.b1 > 0 and fit.damper.b2 > 0


def test_bouc_wen_model_properties():
    """Analytic properties of the Bouc-Wen model (Spencer et al. 1997, Eqs. 11-14):
    with z(0) = 0, |z| stays below (A / (beta + gamma))^(1/n); the loop dissipates
    (cycle work of the force on the stroke > 0); force grows with voltage."""
    p = SpencerBoucWen()
    t = np.arange(0, 0.8, 1e-3)
    w = 2 * np.pi * 2.5
    x, v = 0.015 * np.sin(w * t), 0.015 * w * np.cos(w * t)
    peaks, works = [], []
    for volts in (0.0, 1.0, 2.0):
        r = simulate_bouc_wen(t, x, v, volts, model=p)
        assert r.success
        last = t >= 0.4             # the last full cycle (one period = 0.4 s)
        works.append(trapezoid(r.force[last] * v[last], t[last]))
        peaks.append(np.ptp(r.force[last]))
    assert all(wk > 0 for wk in works)
    assert peaks[0] < peaks[1] < peaks[2]
    with pytest.raises(ValueError, match=r"`voltage` must be non-negative"):
        simulate_bouc_wen(t, x, v, -1.0)


@pytest.mark.filterwarnings("ignore:`(force|displacement)` peaks at")   # degenerate data on purpose
def test_bad_input_is_named():
    rec = sigmoid_loops(currents=(1.0,), seed=0)
    with pytest.raises(ValueError, match=r"single level \(1 A\).*two or more currents"):
        fit_sigmoid(rec.displacement, rec.velocity, rec.force, rec.current)
    with pytest.raises(ValueError, match=r"`current` must be non-negative"):
        fit_sigmoid([0, 1, 2], [1, 0, -1], [1, 2, 3], [-1, 0, 1])
    with pytest.raises(ValueError, match=r"one length"):
        fit_sigmoid([0, 1], [1, 0, -1], [1, 2, 3], [0, 0, 1])
    with pytest.raises(ValueError, match=r"fewer than 20 samples"):
        fit_sigmoid(np.zeros(30), np.linspace(-1, 1, 30), np.linspace(0, 1, 30), np.r_[np.zeros(25), np.ones(5)])
    with pytest.raises(ValueError, match=r"`force` has zero variance"):     # NRMSE, R^2 undefined
        fit_sigmoid(np.zeros(30), np.linspace(-1, 1, 30), np.zeros(30), np.r_[np.zeros(15), np.ones(15)])


def test_group_currents_clusters_levels():
    levels, labels = group_currents(np.array([0.0, 0.501, 0.499, 1.0, 0.01]), tolerance=0.02)
    np.testing.assert_allclose(levels, [0.005, 0.5, 1.0])
    assert list(labels) == [0, 1, 1, 2, 0]


def test_plot_writes_png(tmp_path, round_trips):
    p = plot_loops(round_trips[0], tmp_path / "loops.png")
    assert Path(p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_fit_on_the_example_saves_a_damper(tmp_path, capsys):
    out = tmp_path / "fitted.toml"
    assert main(["damper", "fit", str(EXAMPLES / "damper_loops.csv"), "--json", "--save", str(out)]) == 0
    res = json.loads(capsys.readouterr().out)
    d = load_damper(out)
    saved = d.to_dict()
    assert saved.pop("offset") == res["damper"].pop("offset") == "preload"
    assert saved == pytest.approx(res["damper"])
    for name in JOINT_PARAMETERS:      # the example is Table 3 + 5 N noise
        e = res["joint"]["estimates"][name]
        assert abs(e["value"] - TABLE3[name]) < 4 * e["stderr"], name


def test_examples_are_reproduced_by_their_script(tmp_path):
    """The committed example CSVs are what examples/make_lab_examples.py writes (to the
    last printed digit: 0.01 N, 1 um, 1 mA, 1 ms)."""
    from mrsuspension.lab.io import read_record
    import importlib.util
    spec = importlib.util.spec_from_file_location("mk", str(EXAMPLES / "make_lab_examples.py"))
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    for name, fn in (("damper_steps.csv", mk.steps_example), ("damper_loops.csv", mk.loops_example)):
        cols = ("time", "displacement", "velocity", "current", "force")
        new = read_record(fn(tmp_path), required=cols)
        old = read_record(EXAMPLES / name, required=cols)
        assert new.comments == old.comments
        for q, last_digit in zip(cols, (1e-3, 1e-6, 1e-4, 1e-3, 1e-2)):
            np.testing.assert_allclose(new[q], old[q], rtol=0, atol=1.01 * last_digit, err_msg=name)


def test_cli_fit_differentiates_displacement_when_velocity_is_missing(tmp_path, capsys):
    """No velocity column: the CLI differentiates the displacement (np.gradient; its
    error on a 1 Hz sine at 500 Hz is (omega h)^2 / 6 ~ 3e-5 relative)."""
    from mrsuspension.lab.io import write_record
    rec = sigmoid_loops(seed=11, noise=5.0)
    p = write_record(tmp_path / "loops.csv", {"time": rec.time, "displacement": rec.displacement,
                                              "current": rec.current, "force": rec.force})
    assert main(["damper", "fit", str(p), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    for name in ("b1", "b2", "c1", "c2"):
        e = res["joint"]["estimates"][name]
        assert abs(e["value"] - TABLE3[name]) < 4 * e["stderr"], name
    q = tmp_path / "noforce.csv"
    q.write_text("time [s],displacement [m],current [A]\n0,0,0\n1,1,0\n2,2,1\n")
    assert main(["damper", "fit", str(q)]) == 2
    assert "missing column(s) ['force']" in capsys.readouterr().err


@pytest.mark.filterwarnings("ignore:`displacement` peaks at")
def test_constant_displacement_is_refused_not_given_a_point_interval():
    # Eq. 1 sees x only through w = xdot + k0 x: with x = 0 k0 has no effect on the
    # model (a zero Jacobian column), yet the fit reported k0 with a zero-width interval.
    rec = sigmoid_loops(seed=1)
    with pytest.raises(ValueError, match=r"`displacement` has zero variance.*k0"):
        fit_sigmoid(np.zeros_like(rec.displacement), rec.velocity, rec.force, rec.current)


def test_unconstrained_parameter_gets_an_infinite_standard_error():
    # Linear least squares: a parameter whose Jacobian column is zero (or a copy of
    # another's) is not determined by the data; its variance is unbounded, not 0.
    from mrsuspension.lab.identify import PER_CURRENT_PARAMETERS, _estimates
    rng = np.random.default_rng(0)
    jac = rng.standard_normal((50, 5))
    jac[:, 1] = 0.0
    est, _ = _estimates(PER_CURRENT_PARAMETERS, np.ones(5), jac, rng.standard_normal(50), 0.95)
    assert np.isinf(est[PER_CURRENT_PARAMETERS[1]].stderr)
    assert all(np.isfinite(est[p].stderr) for i, p in enumerate(PER_CURRENT_PARAMETERS) if i != 1)
    jac[:, 1] = 2.0 * jac[:, 3]
    est, _ = _estimates(PER_CURRENT_PARAMETERS, np.ones(5), jac, rng.standard_normal(50), 0.95)
    assert np.isinf(est[PER_CURRENT_PARAMETERS[1]].stderr) and np.isinf(est[PER_CURRENT_PARAMETERS[3]].stderr)
    assert np.isfinite(est[PER_CURRENT_PARAMETERS[0]].stderr)
