"""The bad-input table: every subcommand and file format, each defect refused
by name (exit 2, one line naming the option or the file and the fix) before
any computation, within a time limit.

Every row runs in process through ``mrsuspension.cli.main`` (stderr captured,
``SystemExit`` caught), so the whole table costs seconds. The heavy imports
(casadi, scipy, matplotlib, the engines) are made once by the ``warm`` fixture
so that a row's time limit measures the refusal, not an import.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from mrsuspension.cli import main

UNWRITABLE = "/proc/nonexistent/out"     # creating it fails, also for root

VEHICLE = """\
[vehicle]
kind = "half"
sprung_mass_kg = {mass}
pitch_inertia_kg_m2 = 2400.0
front_axle_to_cg_m = {front}
rear_axle_to_cg_m = 1.5
seat_x_m = {seat}

[front]
unsprung_mass_kg = 40.0
spring_N_m = {spring}
damping_N_s_m = 1500.0
tire_N_m = 200000.0

[rear]
unsprung_mass_kg = 35.0
spring_N_m = 25000.0
damping_N_s_m = 1400.0
tire_N_m = 200000.0
"""

STUDY = """\
[study]
name = "bad"
t_end_s = {t_end}
dt_ms = 1.0
control_dt_ms = 1.0

[base.controller]
name = "passive"

[base.road]
type = "bump"
speed_km_per_h = {speed}

[base.vehicle]
sprung_mass_kg = {mass}

[axes]
actuator.delay_ms = {delays}
"""

TUNE = """\
controller = "skyhook"
objectives = ["body_acc", "tire_load"]

[params]
sky_damping = {bounds}

[training]
roads = ["iso-B"]
speeds = [20.0]
seeds = [0]

[test]
roads = ["iso-B"]
speeds = [20.0]
seeds = [100]

[run]
generations = 1
population = 2
t_end = {t_end}
dt = {dt}
"""


def _vehicle(mass=1400.0, front=1.2, seat=0.1, spring=25000.0) -> str:
    return VEHICLE.format(mass=mass, front=front, seat=seat, spring=spring)


def _study(t_end=1.0, speed=72, mass=320, delays="[0, 28]") -> str:
    return STUDY.format(t_end=t_end, speed=speed, mass=mass, delays=delays)


def _tune(bounds="[100.0, 5000.0]", t_end=1.0, dt=1e-4) -> str:
    return TUNE.format(bounds=bounds, t_end=t_end, dt=dt)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Every file a row refers to, by name."""
    d = tmp_path_factory.mktemp("bad")
    latin1 = "# caf\xe9\n".encode("latin-1")      # not UTF-8
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 1.0, 1e-3)
    f = {}

    def put(name, text):
        p = d / name
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
        f[name.replace(".", "_")] = str(p)

    put("blocker", "a file where a directory is wanted\n")
    put("latin1.toml", latin1 + b'controller = "skyhook"\n')
    put("latin1.json", latin1)
    put("latin1.csv", latin1 + b"time,force,current\n0,1,0\n")
    put("broken.toml", 'controller = "skyhook"\n[params\nsky_damping = 1\n')
    put("vehicle_ok.toml", _vehicle())
    put("delay_short.csv", "time [s],delay [ms]\n0,10\n0.5,20\n")
    put("delay_late.csv", "time [s],delay [ms]\n0.1,10\n5,20\n")
    put("vehicle_mass.toml", _vehicle(mass=1e12))
    put("vehicle_front.toml", _vehicle(front=1e6))
    put("vehicle_seat.toml", _vehicle(seat=1e9))
    put("vehicle_seat_text.toml", _vehicle(seat='"abc"'))
    quarter = ('[vehicle]\nkind = "quarter"\nsprung_mass_kg = 320.0\n[front]\nunsprung_mass_kg = 40.0\n'
               'spring_N_m = 22000.0\ndamping_N_s_m = 1317.0\ntire_N_m = 200000.0\n')
    put("vehicle_quarter_rear.toml", quarter + "[rear]\nunsprung_mass_kg = 35.0\n")
    put("vehicle_quarter.toml", quarter)
    put("sensors_noise.toml", "sample_time = 0.001\n[body_acc]\nnoise_density = 1e300\n")
    for name, line in (("preview_noise.toml", "height_noise_rms_m = 1e300"), ("preview_bias.toml", "bias_m = -5.0"),
                       ("preview_scan.toml", "sample_time_s = 1e6")):
        put(name, f"[preview]\nlookahead_s = 0.25\n{line}\n")
    put("vehicle_quarter_pitch.toml", quarter.replace("sprung_mass_kg = 320.0\n",
                                                      "sprung_mass_kg = 320.0\npitch_inertia_kg_m2 = -5.0\n"))
    put("vehicle_half_roll.toml", _vehicle().replace("pitch_inertia_kg_m2", "roll_inertia_kg_m2 = 500.0\n"
                                                     "pitch_inertia_kg_m2", 1))
    put("vehicle_spring.toml", _vehicle(spring=1e15))
    put("vehicle_tyre.toml", _vehicle().replace("seat_x_m", 'tyre = "soft"\nseat_x_m'))
    put("vehicle_stops.toml", _vehicle() + "\n[stops]\nfree_travel_compression_m = 70.0\n"
        "free_travel_rebound_m = 0.05\nstiffness_N_m = 1e5\n")
    put("study_ok.toml", _study())
    put("study_speed.toml", _study(speed=3.6e9))
    put("study_mass.toml", _study(mass=1e12))
    put("study_long.toml", _study(t_end=1e9))
    put("study_cdt.toml", _study().replace("control_dt_ms = 1.0", "control_dt_ms = 1e300"))
    put("study_dt2.toml", _study().replace("\ndt_ms = 1.0", "\ndt_ms = 2.0"))
    put("study_delay_huge.toml", _study(delays="[0, 1e9]"))
    put("study_huge.toml", _study(delays="{start = 0, stop = 40, num = 100000000}"))
    put("study_wide.toml", _study(t_end=200.0, delays="{start = 0, stop = 40, num = 100}").replace(
        "[axes]\n", "[axes]\nvehicle.sprung_mass_kg = {start = 200, stop = 400, num = 100}\n"))
    put("study_grid.toml", _study(delays="{start = 0, stop = 40, num = 10000}").replace(
        "[axes]\n", "[axes]\nvehicle.sprung_mass_kg = {start = 200, stop = 400, num = 10000}\n"))
    put("tune_ok.toml", _tune())
    put("tune_text_bounds.toml", _tune(bounds='["a", "b"]'))
    put("tune_t_end0.toml", _tune(t_end=0.0))
    put("tune_dt_neg.toml", _tune(dt=-1e-4))
    put("tune_long.toml", _tune(t_end=1e7))
    put("tune_t_end_tiny.toml", _tune(t_end=1e-300))
    put("sensors_latin1.toml", latin1)
    put("damper_latin1.json", latin1)
    put("damper_broken.toml", "[damper\nb1 = 1\n")
    put("matrix_object.json", '{"a": 1}')
    put("matrix_empty.csv", "")
    put("matrix_big.json", str(np.eye(31).tolist()))
    lines = "\n".join(f"{x:.3f},{0.0},{0.0},{0.0},3500.0" for x in t)
    put("rig.csv", "time [s],road [m],body_acceleration [m/s^2],suspension_deflection [m],tire_load [N]\n"
        + lines + "\n")
    put("steps.csv", "time [s],force [N],current [A]\n" + "\n".join(
        f"{x:.3f},{100 + 300 * (x > 0.5):.1f},{2.0 * (x > 0.5):.1f}" for x in t) + "\n")
    x = 0.025 * np.sin(2 * np.pi * t)
    put("loops_zero.csv", "time [s],displacement [m],current [A],force [N]\n" + "\n".join(
        f"{a:.4f},{b:.6f},{c:.1f},0.0" for a, b, c in zip(t, x, np.repeat([0.0, 1.0], t.size // 2))) + "\n")
    put("loops_huge.csv", "time [s],displacement [m],current [A],force [N]\n" + "\n".join(
        f"{a:.4f},{b * 1e300:.6g},{c:.1f},{1e300 * (1 + b)}" for a, b, c in zip(t, x, np.repeat([0.0, 1.0], t.size // 2))) + "\n")
    put("loops.csv", "time [s],displacement [m],current [A],force [N]\n" + "\n".join(
        f"{a:.4f},{b:.6f},{c:.1f},{e:.3f}" for a, b, c, e in
        zip(t, x, np.repeat([0.0, 1.0], t.size // 2), 500 * np.sign(np.cos(2 * np.pi * t))
            + rng.normal(0, 5, t.size))) + "\n")
    put("sensors.csv", "time,body_acc,wheel_acc,deflection\n" + "\n".join(
        f"{a:.3f},0.0,0.0,0.0" for a in t[:50]) + "\n")
    put("preview_text.toml", "[preview]\nlookahead_s = \"0.25\"\n")
    put("preview_frac.toml", "[preview]\nlookahead_s = 0.2505\n")
    put("lm_exit.py", "import sys\nsys.exit(0)\n")
    full = (Path(__file__).resolve().parents[1] / "examples" / "vehicle_full.toml").read_text()
    put("vehicle_arb.toml", full.replace("anti_roll_N_m = 12000.0", "anti_roll_N_m = 1e30"))
    put("vehicle_rise.toml", _vehicle().replace("tire_N_m = 200000.0", "tire_N_m = 200000.0\nrise_t95_ms = 1e9", 1))
    put("delay_huge.csv", "time [s],delay [ms]\n0,5000\n5,5000\n")
    rows = lambda t0, dt, n, i: "time [s],current [A]\n" + "".join(f"{t0 + k * dt:.4f},{i}\n" for k in range(n))
    put("current_late.csv", rows(1.0, 1e-3, 1000, 1.0))
    put("current_short.csv", rows(0.0, 1e-3, 100, 1.0))
    put("current_coarse.csv", rows(0.0, 1e-2, 100, 1.0))
    put("current_high.csv", rows(0.0, 1e-3, 1000, 1e9))
    put("current_neg.csv", rows(0.0, 1e-3, 1000, -5.0))
    put("study_late.toml", _study().replace("control_dt_ms = 1.0\n", "control_dt_ms = 1.0\nmetrics_start_s = 5.0\n"))
    put("tune_fast.toml", _tune().replace("speeds = [20.0]", "speeds = [1e6]", 1))
    put("tune_seed.toml", _tune().replace("[run]\n", "[run]\nseed = -1\n"))
    put("tune_speed_text.toml", _tune().replace("speeds = [20.0]", 'speeds = ["fast"]', 1))
    put("tune_speed_neg.toml", _tune().replace("speeds = [20.0]", "speeds = [-20.0]", 1))
    put("tune_bump_text.toml", _tune().replace("[test]\n", '[test]\nbump = "yes"\n'))
    put("tune_dt_big.toml", _tune(dt=0.5))
    put("sensors_text.toml", 'sample_time = "0.001"\n')
    put("sensors_bool.toml", "sample_time = 0.001\n[body_acc]\nbias = true\n")
    put("ctrl_ok.toml", 'controller = "skyhook"\n[params]\nsky_damping = 2000.0\n')
    put("tune_dup_objective.toml", _tune().replace('["body_acc", "tire_load"]', '["body_acc", "body_acc"]', 1))
    put("tune_passive.toml", _tune().replace('controller = "skyhook"', 'controller = "passive"', 1))
    put("tune_training_list.toml", 'training = ["iso-B"]\n' + _tune().replace(
        '[training]\nroads = ["iso-B"]\nspeeds = [20.0]\nseeds = [0]\n', ""))
    put("sensors_2ms.toml", "sample_time = 0.002\n")
    put("stops_typo.toml", "[stops]\nfree_travel_compression_m = 0.02\nfree_travel_rebound_m = 0.08\n"
        "stiffnes_N_m = 1e5\n")
    put("stops_neg.toml", "[stops]\nfree_travel_compression_m = -0.02\nfree_travel_rebound_m = 0.08\n"
        "stiffness_N_m = 1e5\n")
    put("ctrl_replace.toml", 'controller = "pred_lqr"\ndelay_ms = 28.0\nlayout = "replace"\n')
    put("ctrl_layout_typo.toml", 'controller = "skyhook"\nlayout = "replce"\n')
    for name, delay in (("ctrl_delay_text.toml", '"28"'), ("ctrl_delay_huge.toml", "1e9")):
        put(name, f'controller = "skyhook"\ndelay_ms = {delay}\n[params]\nsky_damping = 100.0\n')
    for name, text in (("sweep_list", b"[1, 2]"), ("sweep_latin1", latin1)):
        (d / name).mkdir()
        (d / name / "manifest.json").write_bytes(text)
        f[name] = str(d / name)
    (d / "sweep_dir").mkdir()
    f["sweep_dir"] = str(d / "sweep_dir")
    f["dir"] = str(d)
    f["examples"] = str(Path(__file__).resolve().parents[1] / "examples")
    return f


@pytest.fixture(scope="module")
def warm():
    """Import what the subcommands import, once (a row's limit is for its refusal)."""
    import importlib
    for m in ("mrsuspension.simulate", "mrsuspension.vehicle", "mrsuspension.optimal.bound",
              "mrsuspension.optimal.freq", "mrsuspension.optimal.tune", "mrsuspension.lab",
              "mrsuspension.lab.identify", "mrsuspension.lab.response", "mrsuspension.lab.compare",
              "mrsuspension.sweep", "mrsuspension.runtime", "mrsuspension.export",
              "mrsuspension.sensing", "matplotlib.backend_bases", "mrsuspension.experiments.reproduce", "mrsuspension.report.render"):
        importlib.import_module(m)


# ----------------------------------------------------------------------------- the table
# (argv, expected exit code, words the message must contain, time limit [s]);
# "{name}" in argv is a file of the `files` fixture.
ROWS: list[tuple[list[str], int, tuple[str, ...], float]] = []


def row(argv, words, rc=2, limit=5.0):
    ROWS.append((argv.split() if isinstance(argv, str) else argv, rc, tuple(words), limit))


# 1. Every float option: NaN, inf and text refused by the one number parser, option named.
FLOAT_OPTIONS = [
    ("simulate", ["--t-end", "--dt", "--control-dt", "--speed"]),
    ("bound", ["--t-end", "--dt", "--control-dt", "--substep", "--speed", "--delay-ms"]),
    ("freq", ["--settle", "--window", "--velocity", "--f-min", "--f-max", "--dt", "--bound-window"]),
    ("design", ["--delay", "--tau-max", "--tol", "--gamma"]),
    ("margin --A [[-1]] --Ad [[0]]", ["--tau"]),
    ("compare {rig_csv}", ["--start", "--delay-ms", "--design-delay-ms"]),
    ("damper response {steps_csv}", ["--min-step", "--pre-window", "--smooth"]),
    ("damper fit {loops_csv}", ["--confidence", "--current-tolerance"]),
    ("runtime replay {sensors_csv} --controller skyhook", ["--sample-time", "--speed", "--delay-ms"]),
    ("export --controller skyhook --out {dir}/exp", ["--sample-time", "--speed", "--delay-ms"]),
    ("tune {tune_ok_toml} --out {dir}/t", ["--t-end"]),
]
for cmd, options in FLOAT_OPTIONS:
    for opt in options:
        for bad, word in (("nan", "finite"), ("inf", "finite"), ("abc", "number")):
            row(f"{cmd} {opt} {bad}", (opt, word))

# 2. Every int option: integers stay integers (1.5 and 1e3 refused, option named).
INT_OPTIONS = [("bound", "--seed"), ("bound", "--max-iter"), ("bound", "--workers"),
               ("freq", "--n-frequencies"), ("sweep {study_ok_toml} --out {dir}/s", "--workers"),
               ("sweep-report {sweep_dir}", "--top"), ("tune {tune_ok_toml} --out {dir}/t", "--generations"),
               ("tune {tune_ok_toml} --out {dir}/t", "--population")]
for cmd, opt in INT_OPTIONS:
    for bad in ("1.5", "1e3"):
        row(f"{cmd} {opt} {bad}", (opt, "integer"))

# 3. One output pre-check that really tries: unwritable, a file where a directory is
#    wanted, a bad plot suffix; every subcommand with --out, --save or --plot.
OUT_DIRS = ["simulate", "simulate --vehicle {vehicle_ok_toml}", "reproduce --quick", "bound",
            "sweep {study_ok_toml}", "tune {tune_ok_toml}", "export --controller skyhook"]
for cmd in OUT_DIRS:
    row(f"{cmd} --out {UNWRITABLE}", ("--out", "/proc/nonexistent", "cannot create"))
    row(f"{cmd} --out {{blocker}}", ("--out", "existing file"))
    row(f"{cmd} --out {{blocker}}/sub", ("--out", "not a directory"))
row(f"sweep-report {{sweep_dir}} --out {UNWRITABLE}", ("--out", "cannot create"))
row("sweep-report {sweep_dir} --out {blocker}", ("--out", "existing file"))
OUT_FILES = [("runtime replay {sensors_csv} --controller skyhook --out", ".csv"),
             ("damper fit {loops_csv} --save", ".json")]
PLOTS = ["compare {rig_csv}", "freq", "damper response {steps_csv}", "damper fit {loops_csv}"]
for cmd, sfx in OUT_FILES + [(p + " --plot", ".png") for p in PLOTS]:
    opt = cmd.split()[-1]
    row(f"{cmd} {UNWRITABLE}/x{sfx}", (opt, "cannot create"))
    row(f"{cmd} {{blocker}}/x{sfx}", (opt, "not a directory"))
    row(f"{cmd} {{dir}}", (opt, "is a directory"))
for cmd in PLOTS:
    row(f"{cmd} --plot {{dir}}/plot.txt", ("--plot", "matplotlib cannot write", ".png"))
    row(f"{cmd} --plot {{dir}}/plot", ("--plot", "without a suffix"))
row("damper fit {loops_csv} --save {dir}/model.yaml", ("--save", ".json", ".toml"))

# 4. Resource bounds before allocation: the number and the flag that raises it.
row("simulate --t-end 1e9", ("1e+13 plant steps", "--max-steps"))
row("simulate --dt 1e-9", ("plant steps", "--max-steps"))
row("simulate --t-end 100 --seeds 100000", ("plant steps", "--max-steps"))
row("simulate --t-end 1e9 --vehicle {vehicle_ok_toml}", ("plant steps", "--max-steps"))
row("simulate --t-end 300 --seeds 200 --record-every 1 --max-steps 1e12", ("memory", "--max-memory"))
row("simulate --t-end 1 --max-memory 0", ("--max-memory", "positive size"))
row("simulate --max-steps nan", ("--max-steps", "finite"))
row("simulate --seeds 1e9", ("--seeds", "count N"))
row("simulate --seeds 1000000000", ("--seeds", "100000"))
row("freq --settle 1e9", ("plant steps", "--max-steps"))
row("freq --window 1e9", ("plant steps", "--max-steps"))
row("bound --t-end 1e9", ("plant steps", "--max-steps"))
row("sweep {study_long_toml} --out {dir}/sl", ("plant steps", "--max-steps"))
row("sweep {study_huge_toml} --out {dir}/sh --dry-run", ("axes.actuator.delay_ms.num", "values"))
row("sweep {study_grid_toml} --out {dir}/sg --dry-run", ("1e+08 scenarios", "more than"))
row("sweep {study_wide_toml} --out {dir}/sw --dry-run", ("10000 scenarios", "plant steps", "--max-steps"),
    limit=15.0)
row("tune {tune_long_toml} --out {dir}/tl", ("plant steps", "--max-steps"))
row("tune {tune_ok_toml} --out {dir}/tl --t-end 1e7", ("plant steps", "--max-steps"))

# 5. Plausibility from one table (simulate, vehicle files, studies, bound, runtime, export).
for cmd in ("simulate", "bound", "runtime replay {sensors_csv} --controller skyhook",
            "export --controller skyhook --out {dir}/e2"):
    row(f"{cmd} --speed 1e6", ("--speed", "implausible", "km/h"))
    row(f"{cmd} --speed -3", ("--speed", "above 0"))
for cmd in ("bound", "compare {rig_csv}", "runtime replay {sensors_csv} --controller skyhook",
            "export --controller skyhook --out {dir}/e3"):
    row(f"{cmd} --delay-ms 28000", ("--delay-ms", "28000 ms", "milliseconds"))
row("simulate --delay-ms 28000", ("--delay-ms", "28000 ms", "milliseconds"))
row("simulate --design-delay-ms 28000", ("--design-delay-ms", "milliseconds"))
row("simulate --delay-ms -5", ("--delay-ms", "at least 0"))
row("simulate --vehicle {vehicle_mass_toml}", ("vehicle_mass.toml", "sprung_mass", "implausible"))
row("simulate --preview-sensor {preview_noise_toml}", ("preview_noise.toml", "height_noise_rms_m", "implausible"))
row("simulate --preview-sensor {preview_bias_toml}", ("preview_bias.toml", "bias_m", "implausible"))
row("simulate --preview-sensor {preview_scan_toml}", ("preview_scan.toml", "sample_time_s", "implausible"))
row("simulate --sensing estimated --sensors {sensors_noise_toml}", ("sensors_noise.toml", "noise_density", "implausible"))
row("simulate --vehicle {dir}", ("vehicle file", "is a directory"))
row("simulate --sensing estimated --sensors {dir}", ("sensor file", "is a directory"))
row("simulate --damper {dir}", ("--damper", "is a directory"))
row("simulate --vehicle {vehicle_quarter_rear_toml}", ("vehicle_quarter_rear.toml", "[rear]", "quarter"))
row("simulate --vehicle {vehicle_quarter_pitch_toml}", ("vehicle_quarter_pitch.toml", "pitch_inertia_kg_m2", "quarter"))
row("simulate --vehicle {vehicle_quarter_toml} --controller pred_lqr --preview", ("`--preview`", "half or full car",
                                                                              "--preview-sensor"))
row("simulate --vehicle {vehicle_half_roll_toml}", ("vehicle_half_roll.toml", "roll_inertia_kg_m2", "full"))
row("simulate --vehicle {vehicle_front_toml}", ("vehicle_front.toml", "front_axle_to_cg", "implausible"))
row("simulate --vehicle {vehicle_seat_toml}", ("vehicle_seat.toml", "seat_position", "implausible"))
row("simulate --vehicle {vehicle_spring_toml}", ("vehicle_spring.toml", "spring_stiffness", "implausible"))
row("simulate --vehicle {vehicle_seat_text_toml}", ("vehicle_seat_text.toml", "seat_x_m", "number"))
row("simulate --vehicle {vehicle_tyre_toml}", ("vehicle_tyre.toml", "tyre", "unilateral"))
row("simulate --vehicle {vehicle_stops_toml}", ("vehicle_stops.toml", "[stops]", "metres"))
row("simulate --vehicle {vehicle_ok_toml} --tire-damping -1", ("--tire-damping", "non-negative"))
row("simulate --vehicle {vehicle_ok_toml} --stops {dir}/none.toml", ("--stops", "does not exist"))
row("simulate --vehicle {examples}/vehicle_full.toml --model-vehicle {vehicle_ok_toml}", ("--model-vehicle", "full car"))
row("simulate --design-delay-ms 10 --controller skyhook", ("`--design-delay-ms`", "(skyhook)"))   # was ignored
row("simulate --vehicle {examples}/vehicle_full.toml --design-delay-ms 10 --controller modal_skyhook",
    ("`--design-delay-ms`", "(modal_skyhook)"))
row("simulate --design-delay-ms 10 --controller dd_smc --param design_delay=0.01", ("`--design-delay-ms`", "(dd_smc)"))
row("simulate --preview --t-end 0.05", ("`--preview`", "needs --vehicle", "--preview-sensor"))   # was ignored
row("export --controller open_loop --out {dir}/e11", ("open_loop", "simulator only"))   # asked for an absent option
row("runtime replay {sensors_csv} --controller open_loop", ("open_loop", "simulator only"))
# A delay-aware law was replayed at 0 ms and the parallel layout without a word (export refuses it).
row("runtime replay {sensors_csv} --controller pred_lqr --delay-ms 28", ("`pred_lqr` is delay-aware", "--layout"))
row("simulate --vehicle {vehicle_ok_toml} --model-damper {dir}/none.json", ("--model-damper", "does not exist"))
row("simulate --delay-file {dir}/none.csv", ("--delay-file", "none.csv"))
row("simulate --delay-file {delay_short_csv} --t-end 1", ("--delay-file", "ends at", "t_end"))
row("simulate --vehicle {vehicle_ok_toml} --delay-file {delay_short_csv} --t-end 1", ("--delay-file", "ends at"))
row("simulate --delay-file {delay_late_csv}", ("--delay-file", "must start at 0"))
row("sweep {study_speed_toml} --out {dir}/s1", ("speed_km_per_h", "implausible"))
row("sweep {study_mass_toml} --out {dir}/s2 --dry-run", ("sprung_mass_kg", "implausible"))
row("design --tau-max 1e9", ("--tau-max", "(0, 10]"))
row("design --tau-max 0", ("--tau-max",))
row("design --tol 1", ("--tol",))
row("design --delay 5", ("--delay",))
row("design --tol 1e-300", ("`--tol`", "finer than 1e-09", "scan end"))   # bisected for ever

# 6. Every error names its source: files carry the path (and the TOML line), options the option.
row("simulate --controller-file {latin1_toml}", ("latin1.toml", "UTF-8"))
row("simulate --vehicle {latin1_toml}", ("latin1.toml", "UTF-8"))
row("simulate --sensing estimated --sensors {sensors_latin1_toml}", ("sensors_latin1.toml", "UTF-8"))
row("simulate --damper {damper_latin1_json}", ("damper_latin1.json", "UTF-8"))
row("simulate --damper {damper_broken_toml}", ("damper_broken.toml", "line 1"))
row("sweep {latin1_toml} --out {dir}/s3", ("latin1.toml", "UTF-8"))
row("tune {latin1_toml} --out {dir}/t3", ("latin1.toml", "UTF-8"))
row("tune {broken_toml} --out {dir}/t3", ("broken.toml", "line 2"))
row("simulate --controller-file {broken_toml}", ("broken.toml", "line 2"))
row("simulate --vehicle {broken_toml}", ("broken.toml", "line 2"))
row("sweep {broken_toml} --out {dir}/s4", ("broken.toml", "line 2"))
row("margin --A {latin1_json} --Ad [[0]]", ("--A", "latin1.json", "UTF-8"))
row("margin --A {matrix_object_json} --Ad [[0]]", ("--A", "matrix_object.json"))
row(["margin", "--A", '{{"a": 1}}', "--Ad", "[[0]]"], ("--A", "JSON matrix"))
row(["margin", "--A", "[[true]]", "--Ad", "[[0.5]]", "--no-lmi"], ("--A", "numbers"))
row("freq --controller passive --velocity 1e9", ("--velocity", "implausible"))
row(["margin", "--A", "[[-1]]", "--Ad", '[["0.5"]]', "--no-lmi"], ("--Ad", "numbers"))
row(["margin", "--A", "[[1e300]]", "--Ad", "[[0.5]]", "--no-lmi"], ("--A", "implausible"))
row("compare {latin1_csv}", ("latin1.csv", "UTF-8"))
row("damper response {latin1_csv}", ("latin1.csv", "UTF-8"))
row("damper fit {latin1_csv}", ("latin1.csv", "UTF-8"))
row("runtime replay {latin1_csv} --controller skyhook", ("latin1.csv", "UTF-8"))
row("tune {tune_text_bounds_toml} --out {dir}/t4", ("params.sky_damping", "numbers"))
row("compare {rig_csv} --lag-ms abc", ("--lag-ms",))
row("compare {rig_csv} --lag-ms 21", ("--lag-ms", "RISE,FALL"))
row("compare {rig_csv} --controller skyhook --design-delay-ms 10", ("`--design-delay-ms`", "(skyhook)"))  # was ignored
row("compare {rig_csv} --controller nosuch", ("`--controller` 'nosuch'", "closed-loop"))   # named the file
row("compare {rig_csv} --damper {steps_csv}", ("`--damper`", "steps.csv"))
row("runtime replay {sensors_csv} --controller skyhook --sample-time 0", ("--sample-time", "positive"))
# A number written as text or a boolean in a sensor file was read as one ("0.001" -> 0.001, true -> 1.0).
row("runtime replay {sensors_csv} --controller skyhook --sensors {sensors_text_toml}", ("sensors_text.toml", "`sample_time`", "string"))
row("simulate --sensing estimated --sensors {sensors_bool_toml}", ("sensors_bool.toml", "[body_acc] `bias`", "boolean"))
row("runtime replay {sensors_csv} --controller skyhook --damper {steps_csv}", ("`--damper`", "steps.csv", ".json or .toml"))
row("damper fit {loops_csv} --save {loops_csv}", ("`--save`", "is the input file"))
row("export --controller skyhook --out {dir}/e4 --sample-time 0", ("--sample-time", "positive"))
row("freq --bound-window 0", ("--bound-window", "positive"))
row("freq --settle -1", ("--settle",))
row("freq --n-frequencies 0", ("--n-frequencies",))
row("damper response {steps_csv} --smooth 1e6", ("--smooth", "steps.csv"))
row("damper response {steps_csv} --smooth -1", ("--smooth", "non-negative"))
# The lab's own parameter names (`min_step`, `settle_window`) in place of the options, a reversed
# window refused only after reading the record, and a damper file's error naming no option.
row("damper response {steps_csv} --min-step 1e300", ("`--min-step`", "steps.csv", "lower `--min-step`"))
row("damper response {steps_csv} --settle-window 0.25,0.1", ("`--settle-window`", "START < END"))
row("damper response {steps_csv} --settle-window=-0.1,0.2", ("`--settle-window`", "0 <= START"))
row("damper response {steps_csv} --damper {damper_broken_toml}", ("`--damper`", "damper_broken.toml"))
# Values whose squares overflow: a page of numpy warnings, then scipy's "array must not contain infs".
row("damper fit {loops_huge_csv}", ("loops_huge.csv", "`force` peaks at", "corrupt"))
row("damper fit {loops_csv} --confidence 1.5", ("--confidence", "(0, 1)"))
row("damper fit {loops_zero_csv}", ("loops_zero.csv", "force", "variance"))
row("simulate --param sky_damping=true --controller skyhook", ("sky_damping", "boolean"))
row("simulate --t-end 0", ("--t-end", "positive"))
row("simulate --dt=-1e-4", ("--dt", "positive"))
row("simulate --control-dt 0", ("--control-dt", "positive"))
row("simulate --delay-ms abc", ("--delay-ms",))
row("simulate --delay-ms 0:1e9:1e-3", ("--delay-ms", "values"))
row("simulate --sensors {latin1_toml}", ("--sensors", "--sensing estimated"))
row("tune {tune_t_end0_toml} --out {dir}/t5", ("run.t_end", "positive"))
row("tune {tune_dt_neg_toml} --out {dir}/t6", ("run.dt", "positive"))
row("tune {tune_ok_toml} --out {dir}/t7 --generations 0", ("--generations",))
row("sweep {study_ok_toml} --out {dir}/s5 --workers 0", ("--workers",))
row("sweep-report {sweep_dir} --top 0", ("--top",))
row("bound --seed -1", ("--seed",))
row("bound --t-end 0", ("--t-end", "positive"))
row("bound --gap-controllers nosuch", ("--gap-controllers", "nosuch"))
# Each ran a whole solve: a wrapped iteration limit (0 iterations), a gap list --no-gap drops,
# a road that leaves the car at rest (its replay check failed after the solve).
row("bound --max-iter 100000000000000000000000", ("`--max-iter`", "32-bit", "at most 2147483647"))
row("bound --no-gap --gap-controllers skyhook", ("`--gap-controllers`", "`--no-gap`"))
row("bound --road zero", ("`--road zero`", "at rest"))

# 7. One seed vocabulary.
row("simulate --seeds 1.5,", ("--seeds", "1.5,"))
row("simulate --seeds 0", ("--seeds", "at least 1"))
row("simulate --seeds 2,-1", ("--seeds",))
row("simulate --seeds 5:2", ("--seeds",))
row("simulate --seed 1.5", ("--seed", "integer seed"))
row("simulate --seed 3 --seeds 2", ("--seed", "--seeds", "not both"))
row("bound --seed 1.5", ("--seed", "integer"))
# An empty entry inside a list (a value lost, e.g. an empty shell variable) was skipped silently;
# a trailing comma ("100,") is still the list [100].
for opt, text in (("--seeds", "100,,101"), ("--seeds", ",100"), ("--delay-ms", "0,,28"), ("--controller", "skyhook,,passive")):
    row(["simulate", opt, text], (f"`{opt}` has an empty entry", text))
row("simulate --vehicle {vehicle_ok_toml} --controller skyhook,,passive", ("`--controller` has an empty entry",))
row("freq --controller passive,,skyhook", ("`--controller` has an empty entry",))
row("bound --starts skyhook,,pred_lqr", ("`--starts` has an empty entry",))
row("bound --gap-controllers skyhook,,pred_lqr", ("`--gap-controllers` has an empty entry",))
# The same scenario twice (twice the work, a duplicated row) or a file's data read twice.
for cmd, word in (("simulate --seeds 1,01", "`--seeds` lists 1 twice"), ("simulate --delay-ms 0,0.0", "`--delay-ms` lists 0.0"),
                  ("simulate --controller skyhook,skyhook", "`--controller` lists 'skyhook'"),
                  ("simulate --vehicle {vehicle_ok_toml} --controller skyhook,skyhook", "`--controller` lists"),
                  ("freq --delay-ms 0,0", "`--delay-ms` lists"), ("bound --starts skyhook,skyhook", "`--starts` lists"),
                  ("simulate --controller-file {ctrl_ok_toml} --controller-file {dir}/./ctrl_ok.toml", "same file"),
                  ("damper fit {loops_csv} {dir}/./loops.csv", "same file"),
                  ("compare {rig_csv} {dir}/./rig.csv", "given twice")):
    row(cmd, (word,))

# 8. Files and options whose defects got through: a traceback, exit 0 or a message naming
#    an internal name instead of the option or the file.
row("simulate --preview-sensor {preview_text_toml}", ("preview_text.toml", "lookahead_s", "number"))
row("simulate --preview-sensor {latin1_toml}", ("latin1.toml", "UTF-8"))
row("simulate --preview-sensor {preview_frac_toml}", ("--preview-sensor", "lookahead_s", "whole number"))
row("simulate --stops {latin1_toml}", ("--stops", "latin1.toml", "UTF-8"))
row("simulate --t-end 0.05 --record-every 600", ("--record-every", "at most 500"))
row("simulate --max-steps 0", ("--max-steps", "positive"))
row("bound --max-steps 0", ("--max-steps", "positive"))
row(["simulate", "--controller", ""], ("--controller", "names no controller"))
row(["simulate", "--vehicle", "{vehicle_ok_toml}", "--controller", ","], ("--controller", "names no controller"))
row("simulate --law-module {lm_exit_py}", ("--law-module", "sys.exit"))
row("simulate --vehicle {vehicle_arb_toml}", ("vehicle_arb.toml", "anti_roll", "implausible"))
row("simulate --vehicle {vehicle_rise_toml}", ("vehicle_rise.toml", "rise_t95_ms", "implausible"))
row("simulate --delay-file {delay_huge_csv} --t-end 1", ("--delay-file", "implausible", "delay [ms]"))
row("simulate --controller open_loop --current-file {current_late_csv} --t-end 0.5",
    ("--current-file", "must start at 0"))
row("simulate --controller open_loop --current-file {current_short_csv}", ("--current-file", "--t-end"))
row("simulate --controller open_loop --current-file {current_coarse_csv} --t-end 0.5",
    ("--current-file", "--control-dt 0.01"))
row("simulate --controller open_loop --current-file {current_high_csv} --t-end 0.5",
    ("--current-file", "max_current"))
row("simulate --vehicle {vehicle_ok_toml} --controller open_loop --current-file {current_high_csv} --t-end 0.5",
    ("--current-file", "max_current"))
row("simulate --controller open_loop --current-file {current_neg_csv} --t-end 0.5",
    ("--current-file", "non-negative"))
row("simulate --tire-damping 1e12", ("--tire-damping", "implausible"))
row("simulate --control-dt 10 --t-end 1", ("--control-dt", "--t-end"))
row("simulate --sensing estimated --sensors {sensors_2ms_toml}", ("--sensors", "sample_time"))
row(["simulate", "--out", ""], ("--out", "is empty"))
# An empty input option (an unset shell variable) ran with the default instead.
for opt in ("--damper", "--sensors", "--stops", "--vehicle", "--model-vehicle", "--model-damper", "--preview-sensor"):
    row(["simulate", opt, ""], (f"`{opt}` is empty", "leave the option out"))
row(["simulate", "--delay-file", ""], ("`--delay-file` is empty",))      # was "lab file '.' is a directory"
row(["runtime", "replay", "{sensors_csv}", "--controller", "skyhook", "--sensors", ""], ("`--sensors` is empty",))
row(["export", "--controller", "skyhook", "--out", "{dir}/e13", "--damper", ""], ("`--damper` is empty",))
row(["damper", "response", "{steps_csv}", "--damper", ""], ("`--damper` is empty",))
row(["sweep", "{study_ok_toml}", "--out", "{dir}/s11", "--scheduler", ""], ("`--scheduler` is empty",))
row(["sweep", "{study_ok_toml}", "--out", ""], ("--out", "is empty"))
row("simulate --vehicle {vehicle_ok_toml} --speed 1e-9", ("--speed", "implausible", "limit 0.001 m/s"))
row("bound --speed 1e-300 --t-end 0.5", ("--speed", "implausible", "limit 0.001 m/s"))
row("simulate --vehicle {vehicle_ok_toml} --road zero", ("--road zero", "--speed"))
row("sweep {study_late_toml} --out {dir}/s6 --dry-run", ("study.metrics_start", "before"))
row("tune {tune_fast_toml} --out {dir}/t8", ("tune_fast.toml", "training.speeds", "implausible"))
row("tune {tune_seed_toml} --out {dir}/t9", ("tune_seed.toml", "run.seed"))
row("tune {tune_speed_text_toml} --out {dir}/t10", ("tune_speed_text.toml", "training.speeds", "m/s"))
row("tune {tune_speed_neg_toml} --out {dir}/t11", ("tune_speed_neg.toml", "training.speeds", "positive"))
row("tune {tune_bump_text_toml} --out {dir}/t12", ("tune_bump_text.toml", "test.bump", "true or false"))
row("tune {tune_dt_big_toml} --out {dir}/t13", ("tune_dt_big.toml", "run.dt", "run.control_dt"))
row("tune {tune_dup_objective_toml} --out {dir}/t18", ("`objectives`", "'body_acc' twice"))   # was tuned as one
row("tune {tune_passive_toml} --out {dir}/t19", ("'passive' has no parameter 'sky_damping'", "(none)"))  # a TypeError's text
row("tune {tune_training_list_toml} --out {dir}/t14", ("tune_training_list.toml", "`training`", "table"))
row("compare {rig_csv} --lag-ms 1e9,1e9", ("--lag-ms", "implausible"))
row(["bound", "--gap-controllers", ""], ("--gap-controllers", "names no controller"))
row("freq --n-frequencies 100000000", ("plant steps", "--max-steps"), limit=2.0)
row("freq --delay-ms 1e9", ("--delay-ms", "implausible"))
row(["freq", "--controller", ""], ("--controller", "names no controller"))
row("freq --n-frequencies 2 --window 0.2 --settle 0.1", ("comfort band", "--n-frequencies", "--window"))
row("freq --n-frequencies 1", ("--n-frequencies", ">= 2"))
row("freq --bound-window 4", ("`--bound-window`", "--bound-frequencies"))    # was silently ignored
row("freq --bound-settle 1", ("`--bound-settle`", "--bound-frequencies"))
row("sweep-report {sweep_list}", ("manifest.json", "JSON list"))
row("export --controller-file {ctrl_delay_text_toml} --out {dir}/e5", ("controller file", "delay_ms", "string"))
row("export --controller-file {ctrl_delay_huge_toml} --out {dir}/e6", ("controller file", "delay_ms", "implausible"))
row("sweep-report {sweep_latin1}", ("manifest.json", "UTF-8"))

# 9. The observer's sample time and road-model speed: refused by name from the one table
#    (the observer's Riccati equation had failed, naming no option).
for cmd in ("runtime replay {sensors_csv} --controller skyhook", "export --controller skyhook --out {dir}/e7"):
    for st, word in (("1e-9", "limit 0.0001 s"), ("10", "limit 0.25 s"), ("1e300", "implausible")):
        row(f"{cmd} --sample-time {st}", ("--sample-time", word, "seconds"))
    for sp in ("1e-300", "1e-4"):
        row(f"{cmd} --speed {sp}", ("--speed", "implausible", "limit 0.001 m/s"))
row("simulate --sensing estimated --road iso-B --speed 1e-300", ("--speed", "limit 0.001 m/s"))
row("simulate --sensing estimated --control-dt 5 --t-end 10", ("--control-dt", "limit 0.25 s"))
row("simulate --sensing estimated --vehicle {vehicle_ok_toml} --control-dt 5 --t-end 10", ("--control-dt", "0.25 s"))

# A predictive law's horizon in controller samples: named by the options that set it.
for cmd, dt in (("simulate --t-end 0.05 --dt 1e-4", "--control-dt"),
                ("simulate --t-end 0.05 --dt 1e-4 --vehicle {vehicle_ok_toml}", "--control-dt"),
                ("export --layout replace --out {dir}/e8", "--sample-time")):
    row(f"{cmd} --controller pred_lqr --delay-ms 1000 {dt} 1e-4", ("--delay-ms", dt, "10000 controller samples",
                                                                   "at most 120"))
row("simulate --t-end 0.05 --controller mpc --param horizon=0.5", ("`horizon`", "--control-dt", "shorter horizon"))

# The LMI's gain bound and the rightmost root's delay: a traceback (OverflowError, TypeError)
# or a wrong root before.
row("design --gamma 1e300", ("--gamma", "beyond 100000", "give no `--gamma`"))
row("design --gamma 1e6", ("--gamma", "LMI solver fails"))
row("margin --A [[-1]] --Ad [[0]] --tau 1e300", ("--tau", "beyond 1e+06 s", "seconds"))
row("margin --A [[-1]] --Ad [[0.5]] --tau -1", ("--tau", "non-negative"))
# An empty CSV matrix (numpy's warning line before the error) and a matrix too large for the
# exact margin (a MemoryError traceback at 300 states, hours of work at 60).
row("margin --A {matrix_empty_csv} --Ad [[0]] --no-lmi", ("`--A`", "matrix_empty.csv", "no numbers"))
row("margin --A {matrix_big_json} --Ad {matrix_big_json} --no-lmi", ("`--A`", "31 states", "more than 30"))

# The library's own checks name the options that set their parameters (they named `dt`,
# `control_dt`, `t_end`, `substep`, `max_iter`, `workers`, `window`, `preview_points`, `frequencies`).
row("simulate --t-end 0.05 --dt 1e300", ("`--dt`", "too coarse"))
row("simulate --t-end 0.05 --control-dt 1e-300", ("`--control-dt`", "whole multiple of `--dt`"))
row("simulate --vehicle {vehicle_ok_toml} --t-end 0.05 --control-dt 1e-300", ("`--control-dt`", "`--dt`"))
row("bound --t-end 0.05 --dt 1e300", ("`--control-dt`", "`--dt`"))
row("bound --t-end 0.05 --control-dt 1e300", ("`--t-end`", "controller samples"))
row("bound --t-end 0.05 --substep 1e300", ("`--substep`", "`--control-dt`"))
row("bound --max-iter 0", ("`--max-iter`", "positive integer"))
row("bound --workers 0", ("`--workers`", "positive integer"))
row("bound --t-end 1e-300", ("`--t-end`", "longer than the delay"))
row("freq --f-min 1e300", ("`--f-min`", "below `--f-max`"))
row("freq --f-min 1 --f-max 2 --control-dt 1e300", ("`--f-max`", "--control-dt", "quarter of the controller rate"))
row("freq --n-frequencies 2 --f-min 1 --f-max 2 --window 1e-300", ("`--window`", "resolves"))
row("freq --dt 1e300", ("`--dt`", "too coarse"))
row("export --controller skyhook --out {dir}/e9 --preview-points -1", ("`--preview-points`", "0..2001"))
row("tune {tune_ok_toml} --out {dir}/t15 --t-end 1e-300", ("`--t-end`", "run.control_dt"))
row("tune {tune_t_end_tiny_toml} --out {dir}/t16", ("tune_t_end_tiny.toml", "`run.t_end`", "controller sample"))

row("runtime replay {sensors_csv} --controller skyhook --road-class Z", ("`--road-class`", "A, B"))
row("export --controller skyhook --out {dir}/e10 --road-class Z", ("`--road-class`", "A, B"))
# Refused before the long computation, not after it (a bound solved at 1e300 Hz; steps untimed).
row("freq --bound-frequencies 1e300 --n-frequencies 2 --f-min 1 --f-max 2", ("--bound-frequencies", "250 Hz"))
row("damper response {steps_csv} --settle-window 1e300,1e301", ("--settle-window", "beyond the record", "steps.csv"))
row("damper response {steps_csv} --pre-window 1e-300", ("--pre-window", "fewer than 5 samples", "0.005 s"))

# Study files: a control step beyond t_end (an engine overflow in the workers), the engine's
# names for the study's keys, and an actuator delay in ms whose fix said "give seconds".
row("sweep {study_cdt_toml} --out {dir}/s7", ("`study.control_dt`", "`study.t_end`", "control_dt_ms"))
row("sweep {study_dt2_toml} --out {dir}/s8 --dry-run", ("`study.control_dt`", "whole multiple of `study.dt`"))
row("sweep {study_delay_huge_toml} --out {dir}/s9 --dry-run", ("`actuator.delay_ms` = 1000000000.0", "limit 1 s"))

# Seeds: the road generator is 64-bit (seed 2**64 gave seed 0's road, recorded as 2**64).
row("simulate --seed 18446744073709551616", ("`--seed`", "2**64", "seed 0's road"))
row("simulate --seeds 0,18446744073709551616", ("`--seeds`", "2**64"))
row("bound --seed 18446744073709551616", ("`--seed`", "2**64"))
row("simulate --controller mpc --param horizon=1e300", ("`horizon`", "1e+303 controller samples"))

row("sweep {dir} --out {dir}/s10", ("study file", "is a directory"))
row("tune {dir} --out {dir}/t17", ("tune file", "is a directory"))

# A t_end off the plant's step grid was rounded to the nearest step while the output kept it.
for cmd in ("simulate", "simulate --vehicle {vehicle_ok_toml}", "bound", "tune {tune_ok_toml} --out {dir}/t20"):
    row(f"{cmd} --t-end 0.50005", ("`--t-end` (0.50005 s) must be a whole number of steps", "give 0.5 or 0.5001"))

# A stops file's key or value errors named neither the option nor the file.
row("simulate --stops {stops_typo_toml}", ("`--stops`", "stops_typo.toml", "'stiffnes_N_m'"))
row("simulate --stops {stops_neg_toml}", ("`--stops`", "stops_neg.toml", "`free_travel_compression` must be positive"))

# A controller file's `layout` / `delay_ms` (what export builds the law for) ran ignored in the
# simulator, unchecked ("replce" too), against the options that set them there.
row("simulate --controller-file {ctrl_replace_toml}", ("ctrl_replace.toml", "`layout` = 'replace'", "--layout replace"))
row("simulate --controller-file {ctrl_replace_toml} --layout replace --delay-ms 0,28",
    ("ctrl_replace.toml", "`delay_ms` = 28", "`--delay-ms` is 0,28", "give --delay-ms 28"))
row("simulate --vehicle {vehicle_ok_toml} --controller-file {ctrl_replace_toml}", ("`layout` = 'replace'", "--layout"))
row("simulate --controller-file {ctrl_layout_typo_toml}", ("ctrl_layout_typo.toml", "`layout` must be 'parallel' or 'replace'"))
row("runtime replay {sensors_csv} --controller-file {ctrl_layout_typo_toml}", ("ctrl_layout_typo.toml", "`layout`"))

# A negative number in exponent form after an option reached argparse's generic "expected one
# argument" (argparse took -1e-3 for an option); it reaches the option's own check now.
row("simulate --t-end -1e-3", ("`--t-end` must be positive", "got -0.001"))
row("runtime replay {sensors_csv} --controller skyhook --sample-time -1E-3", ("sample", "-0.001"))

# 10. Unknown options and subcommands are one line too.
row("simulate --no-such-option", ("unrecognized arguments",))
row("nosuch", ("invalid choice",))
row("simulate --engine fortran", ("--engine", "invalid choice"))


@pytest.mark.parametrize("argv, rc, words, limit", ROWS,
                         ids=[" ".join(r[0])[:80] for r in ROWS])
def test_bad_input_is_refused_by_name(argv, rc, words, limit, files, warm, capsys):
    argv = [a.format(**files) for a in argv]
    t0 = time.perf_counter()
    try:
        got = main(argv)
    except SystemExit as exc:
        got = exc.code
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert got == rc, err
    last = err.strip().splitlines()[-1] if err.strip() else ""
    assert "Traceback" not in err
    for w in words:
        assert w.format(**files) in last, f"{w!r} not in {last!r}"
    assert elapsed < limit, f"took {elapsed:.1f} s"


def test_the_table_is_large():
    assert len(ROWS) >= 150


def test_a_refusal_leaves_no_empty_output_folder(files, warm, capsys):
    from pathlib import Path
    out = Path(files["dir"]) / "fresh" / "sub"
    assert main(["simulate", "--t-end", "0", "--out", str(out)]) == 2
    assert not out.exists() and not out.parent.exists()


def test_tune_refuses_without_creating_its_database(files, warm, capsys):
    from pathlib import Path
    out = Path(files["dir"]) / "tune_refused"
    assert main(["tune", files["tune_t_end0_toml"], "--out", str(out)]) == 2
    assert main(["tune", files["tune_ok_toml"], "--out", str(out), "--t-end", "1e-300"]) == 2
    assert not (out / "tune.db").exists()


def test_unreachable_scheduler_is_refused_within_seconds(files, warm, capsys, monkeypatch):
    pytest.importorskip("distributed")
    from pathlib import Path

    from mrsuspension.sweep import runner
    # The connect timeout is runner.CONNECT_TIMEOUT_S = 5 s; here 1 s (the same code path,
    # a shorter wait). The bound is a hang guard, not a timing: before the timeout existed
    # the refusal took 33.5 s; 15 s leaves room for a loaded machine's start-up.
    monkeypatch.setattr(runner._connect, "__defaults__", (1.0,))
    out = Path(files["dir"]) / "tune_sched"
    t0 = time.perf_counter()
    assert main(["tune", files["tune_ok_toml"], "--out", str(out), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert time.perf_counter() - t0 < 15.0
    assert "--scheduler" in capsys.readouterr().err
    assert not (out / "tune.db").exists()


def test_diverged_vehicle_run_has_null_metrics(files, warm, tmp_path, capsys):
    """A vehicle whose wheel mode is far beyond the RK4 step (0.01 kg on a 1e9 N/m tyre:
    omega dt = 32) diverges; its body and corner metrics are null, with no comfort class."""
    import json
    text = _vehicle().replace("unsprung_mass_kg = 40.0", "unsprung_mass_kg = 0.01").replace(
        "tire_N_m = 200000.0", "tire_N_m = 1e9")
    path = tmp_path / "wild.toml"
    path.write_text(text)
    rc = main(["simulate", "--vehicle", str(path), "--engine", "numpy", "--t-end", "0.01", "--json"])
    doc = json.loads(capsys.readouterr().out)
    row = doc["scenarios"][0]
    assert rc == 1 and row["metrics"]["status"] == "diverged"
    assert all(v is None for k, v in row["metrics"].items() if k not in ("status", "diverged_at_s"))
    assert all(v is None for c in row["corners"].values() for k, v in c.items()
               if k not in ("static_tire_load_N",))


def test_wide_tau_max_keeps_the_margin_a_narrow_one_finds(warm):
    """The LMI critical delay with --tau-max 10 s equals the one of the default 0.2 s scan
    within the bisection tolerance (the wide scan used to find nothing)."""
    from mrsuspension.design.lmi import critical_delay
    narrow = critical_delay(tau_max=0.2, tol=1e-4)
    wide = critical_delay(tau_max=10.0, tol=1e-4)
    assert narrow.status == wide.status == "ok"
    assert abs(wide.delay_ms - narrow.delay_ms) <= 2 * 0.1      # 2 x tol, in ms


def test_one_seed_vocabulary(warm, capsys):
    """`--seed N` is the one seed N (as in `bound --seed N`); `--seeds N` is N seeds 0..N-1
    and `--seeds a,b` a list. The JSON records the seeds used; stderr prints them."""
    import json
    base = ["simulate", "--road", "iso-B", "--t-end", "0.05", "--engine", "numpy", "--json"]

    def run(*extra):
        assert main(base + list(extra)) == 0
        out = capsys.readouterr()
        return json.loads(out.out), out.err

    one, err = run("--seed", "7")
    assert one["seeds"] == [7] and "road seed 7 (1 seed(s))" in err
    listed, _ = run("--seeds", "7,")
    count, err = run("--seeds", "3")
    assert count["seeds"] == [0, 1, 2] and "road seeds 0..2 (3 seed(s))" in err
    rms = lambda doc: [s["metrics"]["body_acc_rms_m_s2"] for s in doc["scenarios"]]
    assert rms(one) == rms(listed) and rms(one)[0] not in rms(count)


def test_a_crawling_vehicle_road_is_refused_by_its_speed(warm):
    """The rear wheels' delay L/v in road samples must be an integer: a speed of 1e-300 m/s
    (L/v = 2.7e300 s) is refused by name, not an OverflowError; since 2026-12-18 the road
    and VehicleRoad refuse it where it is given (below 1 mm/s, the plausibility floor)."""
    from mrsuspension.errors import ParameterError
    from mrsuspension.roads import make_road
    from mrsuspension.vehicle import VehicleRoad
    with pytest.raises(ParameterError, match="`speed` = 1e-300 m/s is implausible"):
        make_road("bump", speed=1e-300, seed=0)
    with pytest.raises(ParameterError, match="`speed` = 1e-300 m/s is implausible"):
        VehicleRoad(make_road("bump", seed=0), speed=1e-300)
    road = VehicleRoad(make_road("bump", speed=1e-3, seed=0))     # the slowest plausible car
    assert road.wheelbase_delay_samples(2.7, 5e-5) == (54_000_000, 2700.0)
    assert road.wheelbase_delay_samples(0.0, 5e-5) == (0, 0.0)


def test_the_observer_designs_over_the_plausible_box(warm):
    """Every ISO class at the plausible extremes of sample time and road-model speed has a
    stabilising observer (scipy's balanced DARE solver failed on ISO H at 62 m/s, 1 kHz),
    and the library names its own parameters beyond them."""
    from mrsuspension.errors import ParameterError
    from mrsuspension.params import Vehicle
    from mrsuspension.sensing import KalmanObserver, SensorSet
    from mrsuspension.sensing.kalman import design_observer
    for cls, speed, T in (("H", 62.149053844008385, 1e-3), ("H", 10.908603310321734, 1.8e-3),
                          ("G", 1e-3, 1e-4), ("A", 400 / 3.6, 0.25), ("H", 1e-3, 0.25)):
        d = design_observer(Vehicle(), SensorSet(sample_time=T), KalmanObserver(road_class=cls, speed=speed))
        assert d.spectral_radius < 1.0 and d.dare_residual < 1e-3
    with pytest.raises(ParameterError, match="`speed` = 1e-300 m/s is implausible"):
        KalmanObserver(speed=1e-300)
    with pytest.raises(ParameterError, match="`sample_time` = 10 s is implausible"):
        design_observer(Vehicle(), SensorSet(sample_time=10.0))


@pytest.mark.slow    # a whole sweep: its workers compile or load the kernel (35 s in a clean CI run)
def test_a_null_sensitivity_says_why(files, warm, tmp_path, capsys):
    """An axis with no effect (the actuator's delay under the passive controller) has a null
    S and Spearman and a note saying why, in the JSON and in report.md; not an error."""
    import json
    pytest.importorskip("pyarrow")
    assert main(["sweep", files["study_ok_toml"], "--out", str(tmp_path / "s"), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["sweep-report", str(tmp_path / "s"), "--no-plots"]) == 0
    (r,) = json.loads(capsys.readouterr().out)["ranking"]
    assert r["S"] is None and r["spearman"] is None and "the same in every" in r["note"]
    assert "actuator.delay_ms: the metric is the same" in (tmp_path / "s" / "report" / "report.md").read_text()
    assert main(["sweep-report", str(tmp_path / "s"), "--no-plots", "--metric", "nosuch"]) == 2
    assert "`--metric` 'nosuch' is not in this sweep" in capsys.readouterr().err


def test_rightmost_roots_of_an_all_real_spectrum(warm):
    """A collocation whose eigenvalues are all real (numpy returns them as a real array) is
    refined by Newton in complex numbers (it raised TypeError)."""
    from mrsuspension.design.spectral import rightmost_roots
    r = rightmost_roots(np.array([[-1.0]]), [(np.array([[0.0]]), 1e300)])
    assert np.iscomplexobj(r.roots)


def test_a_preview_sensor_refuses_a_number_written_as_text(warm):
    from mrsuspension.errors import ParameterError
    from mrsuspension.preview_sensor import PreviewSensor
    with pytest.raises(ParameterError, match="lookahead_s"):
        PreviewSensor(lookahead_s="0.25")


def test_margin_warns_that_the_lmi_bounds_of_a_large_system_take_minutes(warm, monkeypatch):
    import mrsuspension.design.criteria as criteria
    from mrsuspension.cli import margin
    monkeypatch.setattr(margin, "LMI_QUICK_ORDER", 0)       # a 1-state system stands in for a large one
    monkeypatch.setattr(criteria, "max_certified_delay",
                        lambda *a, **k: type("R", (), {"delay": 1.0, "status": "ok"})())
    with pytest.warns(UserWarning, match="--no-lmi skips them"):
        margin.margin_report(np.array([[0.0]]), np.array([[-1.0]]))


def test_replay_refuses_to_write_over_its_input(files, warm, tmp_path, capsys):
    src = tmp_path / "sensors.csv"
    src.write_text(Path(files["sensors_csv"]).read_text())
    before = src.read_bytes()
    rc = main(["runtime", "replay", str(src), "--controller", "skyhook", "--backend", "python",
               "--out", str(tmp_path / "." / "sensors.csv")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "`--out`" in err and "is the input file" in err
    assert src.read_bytes() == before          # it was replaced by the current commands


@pytest.mark.parametrize("argv, option", [
    ("export --controller skyhook --out {dir}/e12 --preview-points 5", "--preview-points"),
    ("simulate --controller skyhook --t-end 0.01 --engine numpy --preview-sensor {examples}/preview_250ms.toml",
     "--preview-sensor"),
    ("simulate --vehicle {examples}/vehicle_full.toml --controller skyhook --t-end 0.01 --engine numpy --preview",
     "--preview"),
])
def test_a_preview_no_law_reads_is_named_in_one_warning(argv, option, files, warm, tmp_path, capsys):
    rc = main([a.format(**{**files, "dir": str(tmp_path)}) for a in argv.split()])
    err = capsys.readouterr().err
    assert rc == 0, err
    warned = [ln for ln in err.splitlines() if "warning:" in ln]
    assert len(warned) == 1 and f"`{option}` is ignored" in warned[0] and "skyhook reads no preview" in warned[0]


def test_a_preview_a_law_reads_is_not_warned_about(files, warm, tmp_path, capsys):
    rc = main(["export", "--controller", "pred_lqr", "--delay-ms", "28", "--layout", "replace",
               "--out", str(tmp_path / "e"), "--preview-points", "5"])
    assert rc == 0
    assert "warning" not in capsys.readouterr().err


def test_replay_of_faulty_cells_prints_no_numpy_warning(warm, tmp_path, capsys):
    """inf/-inf cells are faults the runtime drops and counts; the Python backend printed
    'invalid value encountered in scalar subtract' for them."""
    src = tmp_path / "faulty.csv"
    src.write_text("time,body_acc,wheel_acc,deflection\n"
                   + "".join(f"{k * 1e-3:.3f},inf,-inf,1e308\n" for k in range(20)))
    rc = main(["runtime", "replay", str(src), "--controller", "pred_lqr", "--delay-ms", "28", "--layout", "replace",
               "--backend", "python"])
    err = capsys.readouterr().err
    assert rc == 0 and "warning" not in err, err


def test_replay_reads_the_controller_files_delay_and_layout(files, warm, tmp_path, capsys):
    """export took delay_ms / layout from a controller file; runtime replay ignored them and
    replayed the law at 0 ms in the parallel layout."""
    import json
    cf = tmp_path / "pred.toml"
    cf.write_text('controller = "pred_lqr"\ndelay_ms = 28.0\nlayout = "replace"\n')
    rc = main(["runtime", "replay", files["sensors_csv"], "--controller-file", str(cf), "--backend", "python", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0 and doc["delay_s"] == pytest.approx(0.028) and doc["layout"] == "replace"


def test_a_long_run_on_the_numpy_engine_is_announced_in_one_warning():
    """``--engine numpy`` steps about 2e3 plant time steps per second whatever the batch
    (measured: 1e4 steps of 1-50 skyhook scenarios in 5-6 s through the CLI), so a 20 s
    record (2e5 steps) takes minutes: the check before the run says so, and points to the
    compiled engine; a short record, or the default engine, gets no warning."""
    import warnings
    from mrsuspension.cli import build_parser
    from mrsuspension.cli._args import precheck_simulate, warn_numpy_engine
    parser = build_parser()
    with pytest.warns(UserWarning, match=r"--engine numpy .* take 2 min or more .*; the compiled engine"):
        precheck_simulate(parser.parse_args(["simulate", "--engine", "numpy", "--t-end", "20"]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        precheck_simulate(parser.parse_args(["simulate", "--engine", "numpy", "--t-end", "3"]))
        precheck_simulate(parser.parse_args(["simulate", "--t-end", "20"]))
        warn_numpy_engine(1.2e5)                 # one minute: no warning yet


def test_seeds_on_a_deterministic_road_are_announced_as_identical_runs():
    """The bump (Eq. 21) and the flat road do not depend on the seed: several seeds on them
    run identical scenarios unless sensors or a preview sensor draw noise from the seed."""
    import warnings
    from mrsuspension.cli import build_parser
    from mrsuspension.cli._args import precheck_simulate
    parser = build_parser()
    with pytest.warns(UserWarning, match="--road bump is the same for every seed: the 3 seeds"):
        precheck_simulate(parser.parse_args(["simulate", "--seeds", "3"]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        precheck_simulate(parser.parse_args(["simulate", "--seeds", "3", "--road", "iso-C"]))
        precheck_simulate(parser.parse_args(["simulate", "--seed", "4"]))
        precheck_simulate(parser.parse_args(["simulate", "--seeds", "3", "--sensing", "estimated",
                                             "--speed", "20"]))


def test_series_beyond_the_machines_memory_are_refused_before_the_run(monkeypatch):
    """``record=True`` on a batch whose time series would not fit (here: a machine of 64 KiB)
    is one ParameterError naming ``record`` and the fix, raised before anything runs, on
    the quarter car and the vehicles; ``record=False`` (metrics only) runs."""
    from mrsuspension.engine import driver
    from mrsuspension.errors import ParameterError
    from mrsuspension.simulate import Scenario, simulate
    from mrsuspension.vehicle import VehicleModel, VehicleScenario, run_vehicles

    monkeypatch.setattr(driver, "physical_memory", lambda: float(2 ** 16))
    t0 = time.perf_counter()
    # 0.05 s at 0.1 ms: 501 samples x 14 arrays x 8 bytes = 56 kB > half of 64 KiB
    with pytest.raises(ParameterError, match=r"`record=True` would keep .* GiB .*pass record=False"):
        simulate([Scenario()], t_end=0.05, engine="numpy")
    with pytest.raises(ParameterError, match=r"`record=True` would keep"):
        run_vehicles([VehicleScenario(vehicle=VehicleModel.quarter())], t_end=0.05, engine="numpy")
    assert time.perf_counter() - t0 < 2.0      # refused before the run
    assert simulate([Scenario()], t_end=0.01, engine="numpy").success       # 101 samples: 11 kB fit
    assert simulate([Scenario()], t_end=0.05, engine="numpy", record=False).success


def test_wheelbase_preview_on_a_quarter_car_is_refused_by_name():
    """``VehicleScenario(preview=True)`` on a quarter car has no rear wheel to give a window:
    refused by name (it ran without any window before), pointing to the preview sensor."""
    from mrsuspension.errors import ParameterError
    from mrsuspension.vehicle import VehicleModel, VehicleScenario

    with pytest.raises(ParameterError, match=r"`preview` \(wheelbase preview\) needs a half or full car.*preview_sensor"):
        VehicleScenario(vehicle=VehicleModel.quarter(), preview=True)


@pytest.mark.parametrize("name", ["passive_damping", "ideal_actuator", "preview"])
def test_vehicle_scenario_flags_are_booleans(name):
    """A flag given as text was read by its truth value (``ideal_actuator="no"`` ran the
    ideal actuator); it is refused by name."""
    from mrsuspension.errors import ParameterError
    from mrsuspension.vehicle import VehicleModel, VehicleScenario
    with pytest.raises(ParameterError, match=rf"`{name}` must be True or False \(got 'no'\)"):
        VehicleScenario(vehicle=VehicleModel.quarter(), **{name: "no"})


class _Stop(Exception):
    pass


@pytest.mark.parametrize("keys, named", [
    ('delay_ms = 28\nlayout = "replace"\n', "`delay_ms` = 28 and `layout` = 'replace' are not used"),
    ('layout = "replace"\n', "`layout` = 'replace' is not used"),
])
def test_reproduce_warns_in_one_line_that_a_controller_files_delay_and_layout_are_not_used(
        keys, named, warm, tmp_path, capsys, monkeypatch):
    """reproduce runs every controller at the report's own delays and layouts: a controller
    file's delay_ms and layout (export's) cannot apply there, so one warning line says so
    (its [params] are used) before any step runs (the step store is where it stops here)."""
    import mrsuspension.experiments.resume as resume

    def stop(*a, **k):
        raise _Stop
    monkeypatch.setattr(resume, "StepStore", stop)
    f = tmp_path / "c.toml"
    f.write_text(f'controller = "skyhook"\n{keys}[params]\nsky_damping = 3000.0\n')
    with pytest.raises(_Stop):
        main(["reproduce", "--quick", "--out", str(tmp_path / "r"), "--controller-file", str(f)])
    warned = [ln for ln in capsys.readouterr().err.splitlines() if "warning:" in ln]
    assert len(warned) == 1 and named in warned[0] and "only its [params] are" in warned[0], warned
    f.write_text('controller = "skyhook"\n[params]\nsky_damping = 3000.0\n')
    with pytest.raises(_Stop):
        main(["reproduce", "--quick", "--out", str(tmp_path / "r2"), "--controller-file", str(f)])
    assert "warning" not in capsys.readouterr().err
