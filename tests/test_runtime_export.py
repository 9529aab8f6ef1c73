"""Runtime (measurements -> current), sensor-file replay, and the C export.

The C reference is the Python runtime itself: the export translates the very
functions the runtime runs, and the test compiles it with the system C compiler
and compares every step of a 20 s run at 1e-9 A.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from mrsuspension.control import CONTROLLER_NAMES, make_controller
from mrsuspension.errors import DataFileError, ParameterError
from mrsuspension.export.translate import LIBM_ALLOWED
from mrsuspension.export import TranslationError, Translator, export_c, generate_c
from mrsuspension.params import Actuator
from mrsuspension.runtime import Runtime, read_sensor_csv, replay
from mrsuspension.runtime.replay import write_sensor_csv
from mrsuspension.sensing import KalmanObserver, load_sensors
from mrsuspension.sensing.synthetic import linear_car_record

ROOT = Path(__file__).resolve().parents[1]
CC = shutil.which("cc")
ACT = Actuator(delay=0.028)


def _controller(name):
    kw = {"design_delay": 0.028} if name in ("dd_smc", "smc", "smith") else {}
    return make_controller(name, **kw)


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory):
    """A 20 s sensor record at 1 kHz of the linear car of Eq. 4 (MR damper replacing c_s, a
    force of a skyhook-like 1.5 kN s/m on the true body velocity) on an ISO 8608 class B road
    at 20 m/s, with the sensors of examples/sensors.toml (noise and bias)."""
    sens = load_sensors(ROOT / "examples" / "sensors.toml")
    n = 20001
    meas = linear_car_record(sens, n, seed=2024)
    path = tmp_path_factory.mktemp("run") / "run.csv"
    write_sensor_csv(path, np.arange(n) * 1e-3, meas, comments=["linear car, ISO B, 20 m/s"])
    return path, sens


@pytest.mark.slow
def test_python_and_numba_backends_run_the_same_source(recorded_run):
    path, sens = recorded_run
    rec = read_sensor_csv(path)
    m = rec.measurements[:600]
    a = Runtime(_controller("dd_smc"), sample_time=1e-3, actuator=ACT, passive_damping=False,
                sensors=sens, backend="python").run(m)
    b = Runtime(_controller("dd_smc"), sample_time=1e-3, actuator=ACT, passive_damping=False,
                sensors=sens, backend="numba").run(m)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert 0.0 <= a.min() and a.max() <= 2.0 and a.std() > 0


def test_fixed_current_runtime_returns_its_current():
    rt = Runtime(make_controller("passive_mr", current=0.7), backend="python")
    assert [rt.step([0.1, -0.2, 0.003]) for _ in range(5)] == [0.7] * 5


def test_step_allocates_nothing():
    rt = Runtime(_controller("skyhook"), backend="numba")
    meas = np.array([0.1, 0.2, 1e-3])
    rt.step(meas)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(2000):
        rt.step(meas)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename") if s.size_diff > 0)
    assert grown < 2048, f"{grown} bytes retained over 2000 steps"


def test_replay_matches_run_and_converts_units(recorded_run, tmp_path):
    path, sens = recorded_run
    rec = read_sensor_csv(path)
    rt = Runtime(_controller("skyhook"), sensors=sens, backend="numba")
    res = replay(path, rt)
    assert res.success and res.current.size == rec.time.size
    np.testing.assert_array_equal(res.current, Runtime(_controller("skyhook"), sensors=sens).run(rec.measurements))
    # Same data in g, mm and ms reads back to the same SI values.
    p = tmp_path / "units.csv"
    with p.open("w") as fh:
        fh.write("# units test\ntime (ms);body_acc [g];wheel_acc [m/s^2];deflection [mm]\n")
        for t, row in zip(rec.time[:5], rec.measurements[:5]):
            fh.write(f"{float(t) * 1e3!r};{float(row[0]) / 9.80665!r};{float(row[1])!r};{float(row[2]) * 1e3!r}\n")
    r2 = read_sensor_csv(p)
    np.testing.assert_allclose(r2.measurements, rec.measurements[:5], rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(r2.time, rec.time[:5], rtol=1e-14, atol=1e-18)


@pytest.mark.parametrize("text, message", [
    ("time,body_acc,wheel_acc\n0,1,2\n", r"missing column\(s\) \['deflection'\]"),
    ("time,body_acc,wheel_acc,deflection [mm]\n0,1,2,3\n0.001,1,x,3\n", r"line 3, column 'wheel_acc': 'x' is not a number"),
    ("time,body_acc,wheel_acc,deflection\n0,1,2,3\nnan,1,2,3\n", r"line 3, column 'time': time is 'nan'"),
    ("time,body_acc [furlong],wheel_acc,deflection\n0,1,2,3\n", r"column 'body_acc \[furlong\]' has unit 'furlong'"),
    ("time,body_acc,wheel_acc,deflection\n0,1,2,3\n0.002,1,2,3\n", r"line 3, column 'time': time step 0.002 s differs"),
    ("time,body_acc,wheel_acc,deflection\n0,1,2,3\n0,1,2,3\n", r"line 3, column 'time': time 0 s does not increase"),
])
def test_sensor_csv_errors_name_column_and_row(tmp_path, text, message):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(DataFileError, match=message):
        read_sensor_csv(p, sample_time=1e-3)


def test_runtime_rejects_bad_arguments():
    with pytest.raises(ParameterError, match="`sample_time` must be positive"):
        Runtime(_controller("skyhook"), sample_time=-1.0)
    with pytest.raises(ParameterError, match="`sample_time` = 10 s is implausible"):
        Runtime(_controller("skyhook"), sample_time=10.0)
    with pytest.raises(ParameterError, match="`backend`"):
        Runtime(_controller("skyhook"), backend="fortran")


@pytest.mark.parametrize("name", [n for n in CONTROLLER_NAMES if n not in ("open_loop", "python")])
def test_every_registered_law_translates(name):
    """Every registered controller with a step law exports (open_loop and plain-Python
    laws have none: the simulator supplies their output)."""
    rt = Runtime(_controller(name), sample_time=1e-3, actuator=ACT, backend="python")
    source, header, facts = generate_c(rt)
    code = re.sub(r"/\*.*?\*/", "", source, flags=re.S)
    calls = set(re.findall(r"\b([a-z_][a-z0-9_]*)\s*\(", code)) - set(facts["functions"])
    calls -= {"mrs_min", "mrs_max", "mrs_sign", "mrs_floor", "mrs_fmod", "mrs_imod", "mrs_ifloordiv",
              "mrs_pow2", "mrs_init", "mrs_step", "mrs_status", "if", "for", "return", "double", "int", "sizeof"}
    assert calls <= set(LIBM_ALLOWED), calls
    assert "malloc" not in source and "mrs_step(mrs_state *s, const double meas[3])" in header


def test_open_loop_has_no_law_to_run():
    ctrl = make_controller("open_loop", currents=(0.5, 0.5))
    with pytest.raises(ParameterError, match="has no step function"):
        Runtime(ctrl, backend="python")


def test_translator_names_the_unsupported_construct():
    def uses_sqrt(p, x):
        return np.sqrt(x[0]) * p[0]
    uses_sqrt.__module__ = "mrsuspension.tests_local"
    with pytest.raises(TranslationError, match=r"uses_sqrt \(line \d+\): numpy function 'sqrt'"):
        Translator().entry(uses_sqrt, ["array", "array"])


def _compile_and_replay(rt, csv_path, out_dir) -> np.ndarray:
    export_c(rt, out_dir)
    exe = out_dir / "replay"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I", str(out_dir),
                    str(out_dir / "mrs_controller.c"), str(ROOT / "examples" / "mrs_replay_main.c"), "-lm",
                    "-o", str(exe)], check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe), str(csv_path)], check=True, capture_output=True, text=True).stdout
    return np.loadtxt(out.splitlines()[1:], delimiter=",", ndmin=2)[:, 1]


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="no C compiler `cc` on this machine")
@pytest.mark.parametrize("name, kind", [("skyhook", "steady"), ("dd_smc", "steady"), ("sh_add", "steady"),
                                        ("pred_lqr", "steady"), ("mpc", "steady"), ("skyhook", "time_varying")])
def test_exported_c_matches_the_python_runtime_on_every_step(recorded_run, tmp_path, name, kind):
    path, sens = recorded_run
    rt = Runtime(_controller(name), KalmanObserver(kind=kind), 1e-3, actuator=ACT, passive_damping=False,
                 sensors=sens)
    py = replay(path, rt)
    assert py.success and py.current.size == 20001
    c = _compile_and_replay(rt, path, tmp_path)
    assert c.size == py.current.size
    assert np.max(np.abs(c - py.current)) <= 1e-9
    assert py.current.std() > 0.01           # the run exercises the law, not a constant


@pytest.mark.parametrize("name", ["skyhook", "dd_smc"])
def test_runtime_commands_what_the_sensed_simulation_commanded(name):
    """One observer and one law definition: fed the measurements the simulator's
    sensors produced, the runtime gives the simulator's current commands."""
    from mrsuspension.roads import make_road
    from mrsuspension.sensing.closed_loop import simulate_sensed
    from mrsuspension.simulate import Scenario

    sens = load_sensors(ROOT / "examples" / "sensors.toml")
    sc = Scenario(controller=_controller(name), road=make_road("iso-B", speed=20, seed=100), actuator=ACT,
                  passive_damping=False)
    se = simulate_sensed([sc], sens, t_end=0.5, dt=1e-3, record_sensing=True)
    rt = Runtime(_controller(name), sample_time=1e-3, actuator=ACT, passive_damping=False, sensors=sens)
    commands = rt.run(se.measurements[0])
    np.testing.assert_allclose(commands, se.result.current_command[0], rtol=0, atol=1e-12)
    assert se.result.current_command[0].max() > 0.1


def _preview_run(name, look=0.05, t_end=0.4):
    """A sensed simulation with a preview sensor, its measurements and the windows its law saw."""
    from mrsuspension.control.preview import PREVIEW_AT, write_window
    from mrsuspension.roads import make_road
    from mrsuspension.sensing import PreviewSensor
    from mrsuspension.sensing.closed_loop import simulate_sensed
    from mrsuspension.sensing.preview import preview_track
    from mrsuspension.simulate import Scenario

    sens = load_sensors(ROOT / "examples" / "sensors.toml")
    sensor = PreviewSensor(lookahead_s=look, height_noise_rms_m=1e-3, latency_s=0.01, seed=3)
    road = make_road("iso-B", speed=20, seed=100)
    sc = Scenario(controller=_controller(name), road=road, actuator=ACT, passive_damping=False, preview=sensor)
    se = simulate_sensed([sc], sens, t_end=t_end, dt=1e-3, record_sensing=True)
    # The road a look-ahead past the record, as the simulator scans it.
    n, n_look = round(t_end / 1e-3), round(look / 1e-3)
    z = road.stream(0.5e-3).next(2 * (n + n_look) + 1)[::2]
    tr = preview_track(z, 1e-3, sensor, road_seed=100, n_samples=n + 1)
    w = tr.n_look + 1
    cs = np.zeros(PREVIEW_AT + 1 + 2 * w)
    windows = []
    for j in range(se.measurements[0].shape[0]):
        write_window(cs, PREVIEW_AT, j, tr.heights_m, tr.good, tr.n_look, tr.n_lat, tr.n_ts)
        windows.append((cs[PREVIEW_AT + 1:PREVIEW_AT + 1 + w].copy(), cs[PREVIEW_AT + 1 + w:].copy()))
    return se, sens, windows


@pytest.mark.parametrize("name", ["pred_lqr", pytest.param("mpc", marks=pytest.mark.slow)])
def test_runtime_with_a_preview_window_commands_what_the_simulation_commanded(name):
    """The preview channel in the runtime: fed the measurements and the windows the
    simulator's law saw (a noisy, late preview sensor), the runtime gives the
    simulator's commands; without the windows it does not."""
    se, sens, windows = _preview_run(name)
    w = windows[0][0].size
    rt = Runtime(_controller(name), sample_time=1e-3, actuator=ACT, passive_damping=False, sensors=sens,
                 preview_points=w)
    out = np.array([(rt.set_preview(*windows[j]), rt.step(m))[1] for j, m in enumerate(se.measurements[0])])
    np.testing.assert_allclose(out, se.result.current_command[0], rtol=0, atol=1e-12)
    blind = Runtime(_controller(name), sample_time=1e-3, actuator=ACT, passive_damping=False, sensors=sens)
    assert np.max(np.abs(blind.run(se.measurements[0]) - out)) > 1e-3
    with pytest.raises(ParameterError, match="points"):
        rt.set_preview(np.zeros(w + 1))
    with pytest.raises(ParameterError, match="no preview window"):
        blind.set_preview(np.zeros(w))
    with pytest.raises(ParameterError, match="`preview_points`"):
        Runtime(_controller(name), preview_points=-1)


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="no C compiler `cc` on this machine")
def test_exported_c_with_preview_matches_the_runtime(tmp_path):
    """mrs_set_preview + mrs_step of the exported mpc (-Wall -Wextra -Werror -pedantic)
    against the runtime on the same measurements and windows (one height NaN: held)."""
    se, sens, windows = _preview_run("mpc")
    w = windows[0][0].size
    rt = Runtime(_controller("mpc"), sample_time=1e-3, actuator=ACT, passive_damping=False, sensors=sens,
                 preview_points=w)
    windows[50][0][3] = np.nan
    rows = [np.concatenate([m, h, f]) for m, (h, f) in zip(se.measurements[0], windows)]
    py = np.array([(rt.set_preview(r[3:3 + w], r[3 + w:]), rt.step(r[:3]))[1] for r in rows])
    export_c(rt, tmp_path)
    data = tmp_path / "in.txt"
    np.savetxt(data, np.array(rows), fmt="%.17g")
    main_c = tmp_path / "main.c"
    main_c.write_text(f"""#include <stdio.h>
#include "mrs_controller.h"
int main(void) {{
    static mrs_state s; double m[3], h[MRS_PREVIEW_POINTS], f[MRS_PREVIEW_POINTS]; int i;
    FILE *fp = fopen("{data}", "r");
    if (!fp) return 1;
    mrs_init(&s);
    for (;;) {{
        for (i = 0; i < 3; ++i) if (fscanf(fp, "%lf", &m[i]) != 1) {{ fclose(fp); return 0; }}
        for (i = 0; i < MRS_PREVIEW_POINTS; ++i) if (fscanf(fp, "%lf", &h[i]) != 1) return 2;
        for (i = 0; i < MRS_PREVIEW_POINTS; ++i) if (fscanf(fp, "%lf", &f[i]) != 1) return 2;
        mrs_set_preview(&s, h, f);
        printf("%.17g\\n", mrs_step(&s, m));
    }}
}}
""")
    exe = tmp_path / "run"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I", str(tmp_path),
                    str(tmp_path / "mrs_controller.c"), str(main_c), "-lm", "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    c = np.loadtxt(subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.splitlines())
    assert c.size == py.size and np.max(np.abs(c - py)) <= 1e-9
    assert py.std() > 0.01


def test_the_road_class_option_takes_either_case(tmp_path):
    """`--road-class c` is ISO 8608 class C, as `--road iso-c` is (make_road's case rule):
    the exported controller is the same file as with `--road-class C`."""
    from mrsuspension.cli import main
    for cls in ("c", "C"):
        assert main(["export", "--controller", "skyhook", "--road-class", cls, "--out", str(tmp_path / cls)]) == 0
    files = sorted(p.name for p in (tmp_path / "C").iterdir())
    assert files and files == sorted(p.name for p in (tmp_path / "c").iterdir())
    for name in files:
        assert (tmp_path / "c" / name).read_bytes() == (tmp_path / "C" / name).read_bytes(), name
