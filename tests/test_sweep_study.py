"""Study files of ``mrsuspension sweep``: parsing, units, plan, mapping onto the dataclasses, errors.

Reference sources: the expected SI values are the unit definitions themselves
(1 ms = 1e-3 s, 1 km/h = 1/3.6 m/s, 1 kN/m = 1e3 N/m); the expected draws are
numpy's own generator called independently with the documented seed rule
(``SeedSequence([seed, crc32(key)])``); the expected grid order is
``itertools.product``.
"""
from __future__ import annotations

from pathlib import Path

import itertools
import re
import zlib
from dataclasses import replace

import numpy as np
import pytest

from mrsuspension.control import make_controller
from mrsuspension.errors import StudyFileError
from mrsuspension.params import Actuator, Vehicle
from mrsuspension.roads import Bump, ISO8608Road
from mrsuspension.sweep import load_study, parse_study, study_to_toml

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

BASE = """
[study]
name = "unit"
t_end_s = 0.2
dt_ms = 0.5
engine = "numpy"
chunk_size = 5

[base.vehicle]
sprung_mass_kg = 320
tire_stiffness_kN_per_m = 220

[base.actuator]
delay_ms = 28

[base.controller]
name = "dd_smc"
design_delay_ms = 28

[base.road]
type = "iso8608"
road_class = "C"
method = "filtered"
speed_km_per_h = 72
seed = 3
"""


def study(extra: str = "", base: str = BASE):
    return parse_study(base + "\n" + extra)


def test_units_are_converted_to_si_and_reach_the_dataclasses():
    s = study()
    sc = s.build_scenario({"scenario": 0})
    assert sc.vehicle == Vehicle(sprung_mass=320.0, tire_stiffness=220e3)
    assert sc.actuator == Actuator(delay=0.028)              # 28 ms exactly, not 0.028000000000000004
    assert sc.controller == make_controller("dd_smc", design_delay=0.028)
    assert sc.road == ISO8608Road(road_class="C", method="filtered", speed=20.0, seed=3)
    assert s.t_end == 0.2 and s.dt == 5e-4 and s.control_dt == 1e-3


def test_grid_is_the_cartesian_product_in_declaration_order():
    s = study("""
[axes]
actuator.delay_ms = [0, 10, 20]
vehicle.sprung_mass_kg = { start = 280, stop = 400, num = 4 }
road.road_class = ["A", "C"]
""")
    plan = s.plan()
    expected = list(itertools.product([0.0, 10.0, 20.0], [280.0, 320.0, 360.0, 400.0], ["A", "C"]))
    got = list(zip(plan.columns["actuator.delay_ms"], plan.columns["vehicle.sprung_mass_kg"],
                   plan.columns["road.road_class"]))
    assert got == expected
    assert plan.n == s.n_scenarios == 24
    assert plan.chunks == ((0, 5), (5, 10), (10, 15), (15, 20), (20, 24))
    row = {k: v[23] for k, v in plan.columns.items()}
    sc = s.build_scenario(row)
    assert sc.actuator.delay == 0.02 and sc.vehicle.sprung_mass == 400.0 and sc.road.road_class == "C"


def test_distributions_are_seeded_per_axis():
    text = """
[axes]
actuator.delay_ms = [0, 20]
vehicle.sprung_mass_kg = { distribution = "uniform", low = 280, high = 400 }
road.seed = { distribution = "integers", low = 0, high = 1000 }
[sampling]
samples = 3
seed = 7
"""
    plan = study(text).plan()
    assert plan.n == 6
    assert plan.columns["sample"].tolist() == [0, 1, 2, 0, 1, 2]
    rng = np.random.default_rng(np.random.SeedSequence([7, zlib.crc32(b"vehicle.sprung_mass_kg")]))
    np.testing.assert_array_equal(plan.columns["vehicle.sprung_mass_kg"], rng.uniform(280, 400, 6))
    # Adding an axis does not change the draws of the others.
    more = study(text.replace("[sampling]", "controller.alpha = { distribution = \"normal\", mean = 0.15, "
                                            "std = 0.01 }\n[sampling]")).plan()
    np.testing.assert_array_equal(more.columns["road.seed"], plan.columns["road.seed"])
    # Same study, same plan.
    np.testing.assert_array_equal(study(text).plan().columns["road.seed"], plan.columns["road.seed"])


def test_link_copies_the_si_value_across_units():
    s = study("""
[axes]
actuator.delay_s = [0.0, 0.014]
controller.design_delay_ms = { same_as = "actuator.delay_s" }
""")
    plan = s.plan()
    assert plan.columns["controller.design_delay_ms"].tolist() == [0.0, 14.0]
    sc = s.build_scenario({k: v[1] for k, v in plan.columns.items()})
    assert sc.controller.design_delay == sc.actuator.delay == 0.014


def test_controller_axis_and_scenario_level_key():
    s = study("""
[base]
passive_damping = false
[axes]
controller.name = ["dd_smc", "smc", "smith"]
""", base=BASE.replace("[base.vehicle]", "[base.vehicle]", 1))
    plan = s.plan()
    names = [s.build_scenario({k: v[i] for k, v in plan.columns.items()}).controller.name
             for i in range(plan.n)]
    assert names == ["dd_smc", "smc", "smith"]
    assert s.build_scenario({k: v[0] for k, v in plan.columns.items()}).passive_damping is False


def test_scenario_config_reproduces_the_scenario():
    s = study("""
[base]
passive_damping = false
[axes]
actuator.delay_ms = [0, 12]
vehicle.sprung_mass_kg = { distribution = "normal", mean = 330, std = 20 }
[sampling]
samples = 2
seed = 1
""")
    plan = s.plan()
    for i in range(plan.n):
        row = {k: v[i] for k, v in plan.columns.items()}
        again = parse_study(study_to_toml(s.scenario_config(row)))
        assert again.n_scenarios == 1
        assert replace(again.build_scenario({"scenario": 0}), label="") == replace(s.build_scenario(row), label="")
        assert (again.t_end, again.dt, again.engine) == (s.t_end, s.dt, s.engine)


def test_example_study_loads(tmp_path):
    s = load_study(str(EXAMPLES / "study_robustness.toml"))
    assert s.n_scenarios >= 24
    assert {a.key for a in s.axes} >= {"actuator.delay_ms", "controller.design_delay_ms",
                                        "vehicle.sprung_mass_kg"}
    assert s.base["controller"]["name"] == "dd_smc"


def test_bump_road_and_actuator_lag():
    s = parse_study("""
[base.controller]
name = "skyhook"
sky_damping_Ns_per_m = 2000
[base.actuator]
rise_t95_ms = 21
fall_t95_ms = 27
[base.road]
type = "bump"
height_cm = 6
""")
    sc = s.build_scenario({"scenario": 0})
    assert sc.road == Bump(height=0.06)
    assert sc.actuator == Actuator.from_response_times(0.021, 0.027)
    assert sc.controller == make_controller("skyhook", sky_damping=2000.0)


BAD = [
    ("[axis]\nx = 1", "unknown table `axis`"),
    ("[base.damper]\nbb1_N_per_A = 300", "unknown key `base.damper.bb1_N_per_A`"),
    ("[axes]\nactuator.delay_kg = [1]", "`axes.actuator.delay_kg`: wrong unit `kg` -- delay is a time; "
                                        "write delay_s or delay_ms"),
    ("[base.damper]\nmax_current = 2", "`base.damper.max_current` needs a unit"),
    ("[axes]\ncontroller.alpha_s = [0.1]", "`axes.controller.alpha_s`: alpha takes no unit"),
    ("[axes]\nactuator.delay_ms = []", "axis `axes.actuator.delay_ms` is empty"),
    ("[axes]\nactuator.delay_ms = { start = 0, stop = 1, num = 0 }", "`axes.actuator.delay_ms.num` must be"),
    ("[axes]\nvehicle.sprung_mass_kg = { distribution = \"gauss\", mean = 1, std = 1 }\n"
     "[sampling]\nsamples = 2\nseed = 0", "`axes.vehicle.sprung_mass_kg.distribution` 'gauss' is unknown"),
    ("[axes]\nvehicle.sprung_mass_kg = { distribution = \"uniform\", low = 400, high = 300 }\n"
     "[sampling]\nsamples = 2\nseed = 0", "`axes.vehicle.sprung_mass_kg`: uniform needs low < high"),
    ("[axes]\nvehicle.sprung_mass_kg = { distribution = \"normal\", mean = 300 }\n[sampling]\nsamples = 2\n"
     "seed = 0", "distribution 'normal' needs mean, std (missing std)"),
    ("[axes]\nvehicle.sprung_mass_kg = { distribution = \"normal\", mean = 300, std = 5, sd = 1 }\n"
     "[sampling]\nsamples = 2\nseed = 0", "`axes.vehicle.sprung_mass_kg`: unknown key(s) ['sd']"),
    ("[axes]\nvehicle.sprung_mass_kg = { distribution = \"uniform\", low = 300, high = 400 }",
     "`sampling.samples` is required"),
    ("[axes]\nvehicle.sprung_mass_kg = { distribution = \"uniform\", low = 300, high = 400 }\n"
     "[sampling]\nsamples = 2", "`sampling.seed` is required"),
    ("[sampling]\nsamples = 3\nseed = 0", "`sampling.samples` needs at least one distribution axis"),
    ("[metrics]\nkeep = [\"body_rms\"]", "`metrics.keep`: unknown metric 'body_rms'"),
    ("[axes]\ncontroller.name = [\"dd-smc\"]", "`controller.name` 'dd-smc' is unknown"),
    ("[axes]\ncontroller.name = [\"dd_smc\", \"skyhook\"]", "unknown key `base.controller.design_delay_ms`"),
    ("[base.damper]\nf0_N = \"six\"", "`base.damper.f0_N` must be a number in N"),
    ("[axes]\nroad.seed = { distribution = \"uniform\", low = 0, high = 9 }\n[sampling]\nsamples = 2\n"
     "seed = 0", "`axes.road.seed`: seed is an integer"),
    ("[axes]\nroad.seed = [1.5]", "`axes.road.seed` must be an integer"),
    ("[axes]\nactuator.delay_ms = [10, 10]", "axis `axes.actuator.delay_ms` repeats a value"),
    ("[axes]\nactuator.delay_ms = { start = 10, stop = 10, num = 3 }", "repeats a value (start equals stop)"),
    ("[axes]\nactuator.delay_ms = [10]\nactuator.delay_s = [0.01]", "`axes.actuator.delay_s` varies delay again"),
    ("[axes]\ncontroller.design_delay_ms = { same_as = \"vehicle.sprung_mass_kg\" }",
     "`axes.controller.design_delay_ms.same_as`: vehicle.sprung_mass_kg is a mass"),
    ("[axes]\nvehicle.sprung_mass_kg = [-5]", "scenario 0 (vehicle.sprung_mass_kg = -5.0): `sprung_mass` must be positive"),
    ("[axes]\nactuator.delay_s = [28]", "`actuator.delay_s` = 28.0 (28 s) is implausible for a road vehicle (limit 1 s)"),
    ("[axes]\nactuator.delay_s = [0.5]", "`delay` = 0.5 s is beyond the buffer"),
    ("[axes]\nfoo.bar = [1]", "unknown axis `axes.foo.bar`"),
]


@pytest.mark.parametrize("extra, message", BAD, ids=[m[:40] for _, m in BAD])
def test_bad_study_files_name_the_key(extra, message):
    with pytest.raises(StudyFileError, match=re.escape(message)):
        study(extra)


BAD_BASE = [
    (BASE.replace("engine = \"numpy\"", "engine = \"gpu\""), "`study.engine` must be one of"),
    (BASE.replace("dt_ms = 0.5", "dt_ms = 0.3"), "[study]: `study.control_dt` (0.001 s) must be a whole multiple"),
    (BASE.replace("delay_ms = 28\n", "delay_ms = 28\ndelay_s = 0.028\n", 1),
     "`base.actuator.delay_s` sets delay again"),
    (BASE.replace("type = \"iso8608\"", ""), "`base.road.type` is required"),
    (BASE.replace("name = \"dd_smc\"", ""), "`base.controller.name` is required"),
    (BASE.replace("sprung_mass_kg = 320", "sprung_mass_kg = 320 320"), "is not valid TOML"),
    (BASE.replace("[base.road]", "[base.road]\nsped_m_per_s = 3"), "unknown key `base.road.sped_m_per_s`"),
    (BASE.replace("speed_km_per_h = 72", "speed_kmh = 72"), "`base.road.speed_kmh`: wrong unit `kmh`"),
]


@pytest.mark.parametrize("text, message", BAD_BASE, ids=[m[:40] for _, m in BAD_BASE])
def test_bad_settings_name_the_key(text, message):
    with pytest.raises(StudyFileError, match=re.escape(message)):
        parse_study(text)


def test_missing_file_and_cli_error_line(tmp_path, capsys):
    from mrsuspension.cli import main

    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_study(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text(BASE + "\n[axes]\nactuator.delay_kg = [1]\n")
    rc = main(["sweep", str(bad), "--out", str(tmp_path / "o")])
    assert rc == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "`axes.actuator.delay_kg`: wrong unit `kg`" in lines[0]
    assert not (tmp_path / "o").exists()


def test_study_to_toml_round_trips_through_tomllib():
    import tomllib

    d = {"study": {"name": "x", "t_end_s": 0.5}, "base": {"passive_damping": True,
         "vehicle": {"sprung_mass_kg": 320.0}, "road": {"type": "bump"}, "controller": {"name": "passive"}},
         "axes": {"actuator.delay_ms": [0, 1.5], "vehicle": {"sprung_mass_kg": {
             "distribution": "uniform", "low": 1.0, "high": 2.0}}},
         "sampling": {"samples": 2, "seed": 1}}
    assert tomllib.loads(study_to_toml(d)) == d
    assert parse_study(d).digest == parse_study(study_to_toml(d)).digest
