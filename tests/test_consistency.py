"""One convention at every door: readings, errors, units, computed report numbers.

Reference sources:

* The offset force at rest (docs/errata.md §2): Eq. 1 at zero stroke and
  stroke rate gives F = f0 = 6.99 N (Table 3); in deviation coordinates the
  body then accelerates by D f0 = -f0 / m_b = -6.99 / 320 m/s^2 (Eq. 4 with
  the corrected D), an analytic number.
* The quoted numbers of the report are independent computations from Eq. 1-4
  and Eq. 11 with numpy (H B, H E, the damper force at 2 A and 1 m/s).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mrsuspension.control import make_controller
from mrsuspension.params import SigmoidDamper, Vehicle
from mrsuspension.roads import make_road
from mrsuspension.simulate import Scenario, simulate

AT_REST_CONTROLLERS = ("passive", "passive_mr", "skyhook", "groundhook", "dd_smc", "smc", "smith")


def _at_rest(damper: SigmoidDamper, t_end: float = 0.2):
    scs = [Scenario(controller=make_controller(n), road=make_road("zero"), damper=damper)
           for n in AT_REST_CONTROLLERS]
    return simulate(scs, t_end=t_end)


# ---------------------------------------------------------------- f0 at rest


def test_car_at_rest_stays_at_rest_under_the_default():
    """Flat road, zero initial state, default damper: every state stays exactly 0."""
    assert SigmoidDamper().offset == "preload"
    res = _at_rest(SigmoidDamper())
    assert res.success
    assert np.all(res.states == 0.0)
    assert np.all(res.damper_force == 0.0)


def test_offset_force_reading_gives_the_printed_step():
    """``offset="force"``: Eq. 1 as printed, f0 = 6.99 N acts at t = 0 on every car with
    the MR damper, a body acceleration of -f0 / m_b (analytic)."""
    d = SigmoidDamper(offset="force")
    res = _at_rest(d, t_end=0.05)      # the step is at t = 0; the passive car's rest over 50 ms
    with_damper = [i for i, n in enumerate(AT_REST_CONTROLLERS) if n != "passive"]
    np.testing.assert_allclose(res.damper_force[with_damper, 0], d.f0, rtol=1e-12)
    np.testing.assert_allclose(res.body_acceleration[with_damper, 0], -d.f0 / Vehicle().sprung_mass,
                               rtol=1e-12)
    assert np.all(res.states[0] == 0.0)  # the passive car (c_s alone) has no f0


def test_offset_reading_keeps_f0_for_rig_data_and_round_trips(tmp_path):
    from mrsuspension.lab.io import load_damper, save_damper

    d = SigmoidDamper()
    assert d.as_array()[2] == pytest.approx(6.99)      # the rig sees the absolute force
    assert d.plant_array()[2] == 0.0                   # the simulator: absorbed in equilibrium
    assert SigmoidDamper(offset="force").plant_array()[2] == pytest.approx(6.99)
    for suffix in (".json", ".toml"):
        f = save_damper(SigmoidDamper(offset="force", f0=3.0), tmp_path / f"d{suffix}")
        assert load_damper(f) == SigmoidDamper(offset="force", f0=3.0)
    with pytest.raises(ValueError, match=r"`offset` must be 'preload'"):
        SigmoidDamper(offset="gas")


# ---------------------------------------------------------------- report numbers from the setup


def _independent_numbers(vehicle: Vehicle, damper: SigmoidDamper) -> dict:
    """Eq. 3-4 by hand (corrected B and E) and Eq. 1-2 at I_max, 1 m/s, zero stroke."""
    H = np.array([14.28, -1.25, 0.0, 35.6])                      # the paper's H (Section V)
    mb, mt, kt = vehicle.sprung_mass, vehicle.unsprung_mass, vehicle.tire_stiffness
    B = np.array([0.0, 0.0, -1.0 / mb, -(1.0 / mb + 1.0 / mt)])
    E = np.array([0.0, 0.0, 0.0, -kt / mt])
    hb, he = H @ B, H @ E
    i = damper.max_current
    force = (damper.b1 * i + damper.c1) * np.tanh(0.5 * damper.a * 1.0) + (damper.b2 * i + damper.c2) * 1.0
    if damper.offset == "force":
        force += damper.f0
    return {"HB": hb, "HE_N_per_m": he, "feedforward_N_per_m": he / hb, "max_damper_force_N": force}


OTHER_SETUP = dict(damper=SigmoidDamper(b2=900.0, c2=300.0, c1=60.0, max_current=1.5, f0=3.0),
                   vehicle=Vehicle(sprung_mass=400.0, unsprung_mass=50.0, tire_stiffness=250_000.0))


def test_report_quotes_numbers_of_its_own_setup():
    """The report's physics numbers follow the run's damper and vehicle (independent
    hand computation above), and the prose changes with them."""
    from mrsuspension.experiments.setup import Setup
    from mrsuspension.report.render import quoted_numbers, readings_text, saturation_text

    default, other = Setup(), Setup(**OTHER_SETUP)
    q0, q1 = quoted_numbers(default), quoted_numbers(other)
    for setup, q in ((default, q0), (other, q1)):
        ref = _independent_numbers(setup.vehicle, setup.damper)
        for key, value in ref.items():
            assert q[key] == pytest.approx(value, rel=1e-12), key
        assert q["feedforward_on_bump_N"] == pytest.approx(0.06 * q["feedforward_N_per_m"], rel=1e-12)
    # Table 3: H.B = -1.00125 and H.E = -195 800 N/m (docs/errata.md §1, §4), ~1.34 kN at 2 A, 1 m/s
    assert q0["HB"] == pytest.approx(-1.00125, rel=1e-12)
    assert q0["HE_N_per_m"] == pytest.approx(-195_800.0, rel=1e-12)
    for key in ("HB", "HE_N_per_m", "feedforward_N_per_m", "max_damper_force_N", "road_term_body_m_s2_per_m"):
        assert q0[key] != pytest.approx(q1[key], rel=1e-3), key
    t0, t1 = saturation_text(default), saturation_text(other)
    assert "196 kN" in t0 and "11.7 kN" in t0 and "1.34 kN" in t0
    assert f"{abs(q1['feedforward_N_per_m']) / 1000:.3g} kN" in t1
    assert f"{q1['max_damper_force_N'] / 1000:.3g} kN at 1.5 A" in t1
    assert "196 kN" not in t1 and "1.34 kN" not in t1
    r0, r1 = readings_text(default), readings_text(other)
    assert "H·B = -1.00125" in r0 and f"H·B = {q1['HB']:.6g}" in r1 and "f0 = 3 N" in r1


# ---------------------------------------------------------------- one error convention


def test_validators_raise_parameter_errors_with_the_name():
    from mrsuspension.errors import MrSuspensionError, ParameterError, ParameterTypeError
    from mrsuspension.params import Actuator

    with pytest.raises(ParameterTypeError, match=r"`sprung_mass` must be a real number, not a string"):
        Vehicle(sprung_mass="320")
    with pytest.raises(ParameterError, match=r"`delay` = 28 s is implausible.*0.028 for 28 ms"):
        Actuator(delay=28)
    with pytest.raises(ParameterError, match=r"`max_delay` = 1e\+06 s is beyond"):
        Actuator(max_delay=1e6)
    with pytest.raises(ParameterError, match=r"`metrics_start` = 2 s is not before `t_end` = 1 s"):
        simulate(Scenario(road=make_road("zero")), t_end=1.0, metrics_start=2.0)
    assert issubclass(ParameterTypeError, TypeError) and issubclass(ParameterError, MrSuspensionError)


def _cli(argv, capsys):
    from mrsuspension.cli import main

    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_bad_input_and_os_errors_are_one_line_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("MRSUSPENSION_DEBUG", raising=False)
    afile = tmp_path / "a.txt"
    afile.write_text("x")
    cases = [
        (["simulate", "--delay-ms", "1e9"], "`--delay-ms` = 1e+09 ms is implausible"),
        (["simulate", "--speed", "1e6"], "`--speed` = 1e+06 m/s"),
        (["simulate", "--out", str(afile)], "is an existing file; it must be a directory"),
        (["simulate", "--out", str(afile / "sub")], "is a file, not a directory"),
        (["damper", "fit", str(tmp_path / "missing.csv")], "missing.csv"),
        (["damper", "response", str(tmp_path)], "is a directory"),
        (["damper", "fit", str(tmp_path / "x.csv"), "--plot", str(tmp_path)], "`--plot`"),
        (["damper", "fit", str(tmp_path / "x.csv"), "--save", str(tmp_path / "d.yaml")], "`--save` must end in"),
        (["compare", str(tmp_path / "x.csv"), "--plot", str(tmp_path / "p.txt")], "`--plot`"),
        (["reproduce", "--out", str(afile)], "is an existing file"),
    ]
    for argv, message in cases:
        code, out, err = _cli(argv, capsys)
        assert code == 2, argv
        assert message in err, (argv, err)
        assert err.count("\n") == 1 and "Traceback" not in err, err


def test_cli_lets_a_type_error_of_the_code_show_as_a_bug(monkeypatch):
    """A TypeError raised inside the package is a bug: it propagates (traceback)."""
    import mrsuspension.cli.margin as margin

    def broken(*args, **kwargs):
        raise TypeError("internal bug")

    monkeypatch.setattr(margin, "margin_report", broken)
    from mrsuspension.cli import main
    with pytest.raises(TypeError, match="internal bug"):
        main(["margin", "--A", "[[0,1],[-1,-1]]", "--Ad", "[[0,0],[-1,0]]", "--json"])


TINY_STUDY = """
[study]
name = "tiny"
t_end_s = 0.2
dt_ms = 0.5
engine = "numpy"
chunk_size = 2
[base.controller]
name = "skyhook"
[base.road]
type = "bump"
[axes]
actuator.delay_ms = [0, 10, 20]
"""


def test_unreachable_scheduler_fails_fast_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    from mrsuspension.sweep import runner
    # A 1 s connect timeout instead of runner.CONNECT_TIMEOUT_S (5 s): the same refusal, a shorter wait.
    monkeypatch.setattr(runner._connect, "__defaults__", (1.0,))
    study = tmp_path / "s.toml"
    study.write_text(TINY_STUDY)
    out = tmp_path / "sweep"
    code, _, err = _cli(["sweep", str(study), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"], capsys)
    assert code == 2 and "`--scheduler` 'tcp://127.0.0.1:9': no dask scheduler answered" in err
    assert not out.exists()


def test_ctrl_c_marks_the_sweep_interrupted_and_says_how_to_resume(tmp_path, capsys, monkeypatch):
    pytest.importorskip("pyarrow")
    import json

    import mrsuspension.sweep.runner as runner

    real = runner.run_chunk

    def interrupted_after_one(study, chunk, *args, **kwargs):
        if chunk >= 1:
            raise KeyboardInterrupt
        return real(study, chunk, *args, **kwargs)

    monkeypatch.setattr(runner, "run_chunk", interrupted_after_one)
    study = tmp_path / "s.toml"
    study.write_text(TINY_STUDY)
    out = tmp_path / "sweep"
    code, _, err = _cli(["sweep", str(study), "--out", str(out), "--workers", "1", "--quiet"], capsys)
    assert code == 130
    assert "sweep interrupted: 2 of 3 scenarios (1 of 2 chunks)" in err and "--resume" in err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["state"] == "interrupted" and manifest["completed"] == [0]
    monkeypatch.setattr(runner, "run_chunk", real)
    code, stdout, _ = _cli(["sweep", str(out / "study.toml"), "--out", str(out), "--resume", "--workers", "1",
                            "--quiet"], capsys)
    assert code == 0 and json.loads(stdout)["n_skipped"] == 2


# ---------------------------------------------------------------- unit-named keys


def test_the_unit_key_check_flags_bare_numbers():
    from mrsuspension._jsonutil import bare_numeric_keys

    assert bare_numeric_keys({"margin": 1.5, "n": 3, "delay_s": 0.028, "lmi_margin_s": {"jensen": 1.4},
                              "rows": [{"unit": "N", "test": 1.0}], "gain": [1.0, 2.0]}) == ["margin", "gain"]


@pytest.mark.slow
def test_every_subcommand_json_names_its_units(tmp_path, capsys):
    """Walk the JSON of every subcommand (and the sweep's files) for bare numeric keys."""
    import json

    from mrsuspension._jsonutil import bare_numeric_keys

    examples = Path(__file__).resolve().parents[1] / "examples"
    study = tmp_path / "s.toml"
    study.write_text(TINY_STUDY)
    short_rig = tmp_path / "rig.csv"          # the example's first 3.5 s (1750 rows at 500 Hz)
    lines = (examples / "rig_run.csv").read_text().splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("time"))
    short_rig.write_text("\n".join(lines[: head + 1751]) + "\n")
    runs = {
        "simulate": ["simulate", "--controller", "passive,skyhook", "--t-end", "0.5", "--engine", "numpy",
                     "--json"],
        "margin": ["margin", "--A", "[[0,1],[-1,-1]]", "--Ad", "[[0,0],[-1,0]]", "--json"],
        "design": ["design", "--json"],
        "design --table": ["design", "--table", "--json"],
        "damper response": ["damper", "response", str(examples / "damper_steps.csv"), "--json"],
        "damper fit": ["damper", "fit", str(examples / "damper_loops.csv"), "--json"],
        "compare": ["compare", str(short_rig), "--json"],
        "sweep --dry-run": ["sweep", str(study), "--out", str(tmp_path / "dry"), "--dry-run"],
        "sweep": ["sweep", str(study), "--out", str(tmp_path / "sw"), "--workers", "1", "--quiet"],
        "sweep-report": ["sweep-report", str(tmp_path / "sw"), "--no-plots"],
    }
    for name, argv in runs.items():
        code, out, _ = _cli(argv, capsys)
        assert code in (0, 1), name
        doc = json.loads(out)
        assert bare_numeric_keys(doc) == [], name
    for f in ("manifest.json", "report/report.json"):
        assert bare_numeric_keys(json.loads((tmp_path / "sw" / f).read_text())) == [], f
    import pyarrow.parquet as pq
    table = pq.read_table(tmp_path / "sw" / "results.parquet")
    for field in table.schema:
        if field.type in ("double", "float"):
            assert field.name.endswith(("_s", "_ms", "_m", "_m_s2", "_N")) and field.metadata, field.name


def test_diverged_runs_carry_null_metrics():
    """A scenario that starts beyond the divergence bounds is marked diverged at once;
    its metrics are None (null in JSON), never its partial sums."""
    from mrsuspension.summary import RUNNING_METRICS, scenario_metrics

    bad = Scenario(road=make_road("zero"), x0=(2.0, 0.0, 0.0, 0.0))
    good = Scenario(road=make_road("zero"), x0=(0.01, 0.0, 0.0, 0.0))
    res = simulate([bad, good], t_end=0.1)
    assert res.status == ("diverged", "ok")
    m_bad, m_good = scenario_metrics(res, 0), scenario_metrics(res, 1)
    for key in RUNNING_METRICS:
        assert m_bad[key] is None and m_good[key] is not None, key
    assert m_bad["body_acc_settling_time_s"] is None and m_bad["tire_load_peak_N"] is None
    assert res.metrics(0)["body_acc_rms_m_s2"] is None
    assert res.metrics(1)["body_acc_rms_m_s2"] == pytest.approx(float(res.summary["body_acc_rms"][1]))


# ---------------------------------------------------------------- loops against laws


def test_ideal_actuator_loops_decay_below_and_grow_above_each_exact_margin():
    """The simulator, with an ideal force actuator, against each finite exact margin of the
    controllers' linearised loops (design.summary.controller_margins, Chen-Gu-Nett): at
    0.95x the margin a small disturbance decays, at 1.05x it grows. x0 = 10 nm keeps the
    sliding variable |s| far inside the boundary layer mu = 0.01, where the law is linear.
    For Controller II the envelope's growth per second above the margin also matches
    exp(Re lambda) of the rightmost root from pseudospectral collocation (design.spectral,
    an independent method), and below it nothing decays slower than that root allows."""
    from mrsuspension.design.loops import controller_loop
    from mrsuspension.design.spectral import rightmost_roots
    from mrsuspension.design.summary import PAPER_PARAMETERS, controller_margins
    from mrsuspension.params import Actuator

    margins = controller_margins()
    finite = {k: v.margin for k, v in margins.items() if v.margin is not None and np.isfinite(v.margin)}
    assert set(finite) == {"smc", "dd_smc_fixed"}          # the others are delay-independent
    cases = []
    for name, tau in finite.items():
        ctrl = make_controller("smc") if name == "smc" else make_controller("dd_smc", design_delay=0.028)
        for factor in (0.95, 1.05):
            cases.append((name, factor, Scenario(controller=ctrl, road=make_road("zero"), ideal_actuator=True,
                                                 actuator=Actuator(delay=factor * tau, max_delay=0.2),
                                                 x0=(1e-8, 0.0, 0.0, 0.0))))
    res = simulate([c[2] for c in cases], t_end=6.0, dt=1e-4, control_dt=1e-4, engine="numba",
                   record_every=10)
    assert res.success
    t = res.time
    H = np.asarray(PAPER_PARAMETERS["H"])
    A0, A1 = controller_loop("smc", design_delay=0.0, plant_delay=0.0, **PAPER_PARAMETERS).matched()
    for i, (name, factor, _) in enumerate(cases):
        z = np.abs(res.states[i, :, 0])
        assert np.abs(res.states[i] @ H).max() < 0.01 * PAPER_PARAMETERS["mu"]
        growth = z[(t > 5.0) & (t <= 6.0)].max() / z[(t > 4.0) & (t <= 5.0)].max()   # per second
        if factor < 1:
            assert growth < 1.0, (name, factor, growth)
        else:
            assert growth > 1.0, (name, factor, growth)
        if name == "smc":
            rate = rightmost_roots(A0, [(A1, factor * finite[name])]).rightmost.real
            if factor > 1:   # the unstable root dominates the envelope
                assert growth == pytest.approx(np.exp(rate), rel=0.25), (factor, growth, np.exp(rate))
            else:            # no component decays slower than the rightmost root allows
                assert growth <= 1.25 * np.exp(rate), (factor, growth, np.exp(rate))


# ---------------------------------------------------------------- damper lab files


def test_damper_fit_takes_one_file_per_current_and_restarting_time(tmp_path, capsys):
    """Splitting the example loops into one file per current, or restarting the time in
    each block, gives the fit of the single file (same samples, same velocities)."""
    import json

    from mrsuspension.lab.io import read_record, write_record

    examples = Path(__file__).resolve().parents[1] / "examples"
    cols = ("time", "displacement", "velocity", "current", "force")
    rec = read_record(examples / "damper_loops.csv", required=cols)
    levels = np.unique(np.round(rec["current"], 2))
    files, restarted = [], {c: [] for c in cols}
    for j, level in enumerate(levels):
        keep = np.round(rec["current"], 2) == level
        block = {c: rec[c][keep] for c in cols}
        block["time"] = block["time"] - block["time"][0]            # each block restarts at 0 s
        files.append(write_record(tmp_path / f"loops_{j}.csv", block, digits=12))
        for c in cols:
            restarted[c].append(block[c])
    one = write_record(tmp_path / "restarted.csv", {c: np.concatenate(v) for c, v in restarted.items()},
                       digits=12)
    fits = {}
    for label, argv in (("single", [str(examples / "damper_loops.csv")]), ("per-current", [str(f) for f in files]),
                        ("restarted", [str(one)])):
        code, out, err = _cli(["damper", "fit", *argv, "--json"], capsys)
        assert code == 0, (label, err)
        fits[label] = json.loads(out)["damper"]
    for label in ("per-current", "restarted"):
        for key, value in fits["single"].items():
            if key != "offset":
                assert fits[label][key] == pytest.approx(value, rel=1e-6), (label, key)


def test_a_damper_fit_on_mislabelled_units_warns():
    """Forces 1000x too large (mN labelled N) lie far outside a car damper's range
    (Table 3 at 2 A and 0.16 m/s gives about 450 N); the fit warns and names the fix."""
    from mrsuspension.lab.identify import fit_sigmoid
    from mrsuspension.lab.synthetic import sigmoid_loops

    rec = sigmoid_loops(seed=0)
    with pytest.warns(UserWarning, match=r"`force` peaks at 4\.\d+e\+05 N, outside .*--unit force="):
        fit_sigmoid(rec.displacement, rec.velocity, 1000.0 * rec.force, rec.current)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit_sigmoid(rec.displacement, rec.velocity, rec.force, rec.current)
