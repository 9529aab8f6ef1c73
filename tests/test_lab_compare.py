"""Rig run against simulation (Tables 8-10): replay path, metrics, bad input, CLI."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from mrsuspension.cli import main
from mrsuspension.control import make_controller
from mrsuspension.lab.compare import compare_run, comparison_table, plot_psd
from mrsuspension.lab.io import read_record
from mrsuspension.params import Actuator
from mrsuspension.roads import SampledRoad
from mrsuspension.simulate import Scenario, simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

FS = 500.0
RIG_COLUMNS = ("time", "road", "body_acceleration", "suspension_deflection", "tire_load")


@pytest.fixture(scope="module")
def nominal_run():
    """A 'rig' that is exactly the nominal simulation (dd_smc, 28 ms delay, Table 3)."""
    rng = np.random.default_rng(5)
    n = int(4 * FS) + 1
    t = np.arange(n) / FS
    z = signal.sosfiltfilt(signal.butter(4, 10.0, fs=FS, output="sos"), rng.standard_normal(n))
    z = 3e-3 * (z - z[0]) / z.std()
    res = simulate(Scenario(controller=make_controller("dd_smc"), road=SampledRoad(t, z),
                            actuator=Actuator(delay=0.028)),
                   t_end=float(t[-1]), dt=1e-4, record_every=20, engine="numba")
    assert res.success and res.time.size == n
    return t, z, res


def test_replay_of_the_nominal_car_reproduces_it(nominal_run):
    """Null test: the same car, road and controller replayed -> equal metrics; the test
    column equals an independent numpy RMS about the mean from `start` on."""
    t, z, res = nominal_run
    a, d, load = res.body_acceleration[0], res.suspension_deflection[0], res.tire_load[0]
    run = compare_run(t + 100.0, z + 0.05, a, d, load + 3531.6, start=1.0)   # rig offsets
    assert run.success
    m = t >= 1.0
    ref = {"body_acceleration": np.std(a[m]), "suspension_deflection": 100 * np.std(d[m]),
           "tire_load": 1e-3 * np.std(load[m])}
    for row in run.metrics:
        assert row.test == pytest.approx(ref[row.key], rel=1e-12)
        assert row.simulation == pytest.approx(row.test, rel=1e-9), row.key
    assert [r.table for r in run.metrics] == [8, 9, 10]
    f, pt, ps = run.psd["body_acceleration"]
    np.testing.assert_allclose(ps, pt, rtol=1e-6, atol=1e-12)


def test_tire_load_from_wheel_and_road(nominal_run):
    t, z, res = nominal_run
    zt = z + res.tire_deflection[0]                       # z_t = z_r + (z_t - z_r)
    a = compare_run(t, z, res.body_acceleration[0], res.suspension_deflection[0],
                    wheel_displacement=zt)
    b = compare_run(t, z, res.body_acceleration[0], res.suspension_deflection[0], res.tire_load[0])
    assert a.metrics[2].test == pytest.approx(b.metrics[2].test, rel=1e-9)


def test_heavier_rig_body_accelerates_less_than_the_nominal_simulation():
    """The example rig has a 10 % heavier body (Section VI-B's 'load change of the
    vehicle'); a heavier sprung mass on the same road gives a lower body acceleration,
    so simulation / test > 1 for Table 8, as in the paper's Tables 8-10."""
    rec = read_record(str(EXAMPLES / "rig_run.csv"), required=RIG_COLUMNS)
    run = compare_run(*(rec[c] for c in RIG_COLUMNS), actuator=Actuator.from_response_times(0.021, 0.027))
    body = run.metrics[0]
    assert body.simulation > body.test
    text = comparison_table([run])
    assert "TABLE 8. Sprung mass acceleration (RMS)." in text and "Controller I (dd_smc)" in text


def test_bad_rig_records_are_named(nominal_run):
    t, z, res = nominal_run
    a, d = res.body_acceleration[0], res.suspension_deflection[0]
    with pytest.raises(ValueError, match=r"needs `tire_load` or `wheel_displacement`"):
        compare_run(t, z, a, d)
    tt = t.copy()
    tt[100:] += 0.0005
    with pytest.raises(ValueError, match=r"`time` is not uniformly sampled.*sample 100"):
        compare_run(tt, z, a, d, res.tire_load[0])
    with pytest.raises(ValueError, match=r"fewer than 2 s remain"):
        compare_run(t[:1000], z[:1000], a[:1000], d[:1000], res.tire_load[0][:1000], start=1.0)
    with pytest.raises(ValueError, match=r"unknown `controller` 'nope'"):
        compare_run(t, z, a, d, res.tire_load[0], controller="nope")


def test_plot_psd_writes_png(tmp_path, nominal_run):
    t, z, res = nominal_run
    run = compare_run(t, z, res.body_acceleration[0], res.suspension_deflection[0], res.tire_load[0])
    p = plot_psd([run], tmp_path / "psd.png")
    assert Path(p).read_bytes()[:4] == b"\x89PNG"


def test_cli_compare_on_the_example(capsys):
    assert main(["compare", str(EXAMPLES / "rig_run.csv"), "--controller", "dd_smc", "--lag-ms", "21,27",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["runs"][0]["metrics"]
    assert [r["unit"] for r in rows] == ["m/s^2", "cm", "kN"]
    assert all(r["test"] > 0 and r["simulation"] > 0 for r in rows)
    assert main(["compare", str(EXAMPLES / "rig_run.csv"), str(EXAMPLES / "rig_run.csv"), "--controller", "dd_smc",
                 "--controller", "smc", "--controller", "smith"]) == 2
    assert "`--controller` must be given once or once per file" in capsys.readouterr().err


def test_rig_example_is_reproduced_by_its_script(tmp_path):
    from mrsuspension.lab.compare import rig_example
    new = read_record(rig_example(tmp_path / "rig.csv"), required=RIG_COLUMNS)
    old = read_record(str(EXAMPLES / "rig_run.csv"), required=RIG_COLUMNS)
    assert new.comments == old.comments
    # One unit of each column's last printed digit (the formats of rig_example):
    # fixed-point columns by an absolute step, e-format columns by the mantissa's step.
    tolerance = {"time": (0.0, 1e-4), "road": (1e-4, 1e-12), "body_acceleration": (0.0, 1e-4),
                 "suspension_deflection": (1e-4, 1e-12), "tire_load": (0.0, 0.1)}
    assert set(tolerance) == set(RIG_COLUMNS)
    for q in RIG_COLUMNS:
        rtol, atol = tolerance[q]
        np.testing.assert_allclose(new[q], old[q], rtol=rtol, atol=atol * (1 + 1e-9), err_msg=q)


def test_dead_rig_channels_are_refused_by_name(nominal_run):
    # A constant road replays as a flat road (simulated RMS 0, sim/test 0.00) and a
    # constant response has RMS 0 (sim/test nan): neither is a comparison.
    t, z, res = nominal_run
    a, d, load = res.body_acceleration[0], res.suspension_deflection[0], res.tire_load[0]
    flat = np.full_like(t, 0.01)
    with pytest.raises(ValueError, match=r"`road` is constant"):
        compare_run(t, flat, a, d, load)
    with pytest.raises(ValueError, match=r"`body_acceleration` is constant"):
        compare_run(t, z, np.zeros_like(t), d, load)
    with pytest.raises(ValueError, match=r"`tire_load` is constant"):
        compare_run(t, z, a, d, np.full_like(t, 3531.6))
    with pytest.raises(ValueError, match=r"`wheel_displacement` is constant"):
        compare_run(t, z, a, d, wheel_displacement=np.zeros_like(t))
