"""`--law-module`: a user's file of laws and controllers, registered from the command line.

Reference: the built-in skyhook (``control.semiactive.Skyhook``, the law
u = c_sky dz_b with c_sky = 2500 N s/m by default). The module's law is the
same arithmetic written by a user (p[0] * x[2]), so every metric must be
equal bit for bit, as for the same law registered through the API
(``tests/test_registry.py``).
"""
from __future__ import annotations

import json

import pytest

from mrsuspension.cli import main
from mrsuspension.control.registry import load_law_module
from mrsuspension.errors import ParameterError

LAWS = '''
from dataclasses import dataclass
import numpy as np
from mrsuspension.control import Controller, PackedLaw, register_controller, register_law


def file_skyhook_law(p, cs, x, zr, u_old):
    """A user's skyhook: desired force c_sky dz_b [N]."""
    return p[0] * x[2]


KIND = register_law("file_skyhook", file_skyhook_law)


@register_controller("file_skyhook")
@dataclass(frozen=True)
class FileSkyhook(Controller):
    sky_damping: float = 2500.0
    name = "file_skyhook"

    def pack(self, plant, damper, control_dt, actuator=None):
        return PackedLaw(KIND, np.array([self.sky_damping]))
'''


@pytest.fixture
def law_file(tmp_path):
    f = tmp_path / "user_laws.py"
    f.write_text(LAWS)
    return f


def _run(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)["scenarios"]


def test_quarter_car_runs_the_modules_law_as_the_builtin_skyhook(law_file, capsys):
    rows = _run(capsys, ["simulate", "--law-module", str(law_file), "--controller", "skyhook,file_skyhook",
                         "--road", "iso-C", "--t-end", "0.1", "--engine", "numpy", "--json"])
    assert [r["controller"] for r in rows] == ["skyhook", "file_skyhook"]
    assert rows[0]["metrics"] == rows[1]["metrics"]
    assert rows[1]["metrics"]["body_acc_rms_m_s2"] > 0.01      # the road has moved the car


def test_param_reaches_the_modules_controller(law_file, capsys):
    rows = _run(capsys, ["simulate", "--law-module", str(law_file), "--controller", "skyhook,file_skyhook",
                         "--param", "sky_damping=4000", "--road", "iso-C", "--t-end", "0.1", "--engine", "numpy",
                         "--json"])
    base = _run(capsys, ["simulate", "--controller", "skyhook", "--road", "iso-C", "--t-end", "0.1",
                         "--engine", "numpy", "--json"])
    assert rows[0]["metrics"] == rows[1]["metrics"]
    assert rows[1]["metrics"] != base[0]["metrics"]     # 4000 N s/m, not the default 2500


def test_full_car_runs_the_modules_law_on_every_corner(law_file, capsys):
    rows = _run(capsys, ["simulate", "--law-module", str(law_file), "--vehicle", "examples/vehicle_full.toml",
                         "--controller", "skyhook,file_skyhook", "--road", "iso-C", "--speed", "20",
                         "--t-end", "0.05", "--engine", "numpy", "--json"])
    assert [r["controller"] for r in rows] == ["skyhook", "file_skyhook"]
    assert rows[0]["metrics"] == rows[1]["metrics"]


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", [None, "examples/vehicle_full.toml"])
def test_modules_law_on_the_compiled_kernel(law_file, capsys, vehicle):
    """On the kernel (a variant compiled with the user's law) as on numpy."""
    where = ["--vehicle", vehicle, "--road", "iso-C", "--speed", "20"] if vehicle else ["--road", "iso-C"]
    common = ["simulate", "--law-module", str(law_file), "--controller", "skyhook,file_skyhook", *where,
              "--t-end", "0.3", "--json"]
    kern = _run(capsys, common + ["--engine", "numba"])
    ref = _run(capsys, common + ["--engine", "numpy"])
    assert kern[0]["metrics"] == kern[1]["metrics"]
    for k, v in ref[1]["metrics"].items():
        if isinstance(v, float):
            assert kern[1]["metrics"][k] == pytest.approx(v, rel=1e-9, abs=1e-12), k


@pytest.mark.parametrize("spec, says", [
    ("{tmp}/missing.py", "is not an existing .py file"),
    ("{tmp}/notes.txt", "is not an existing .py file"),
    ("no_such_package_xyz.laws", "failed to import: ModuleNotFoundError"),
    ("{tmp}/broken.py", "failed to import: ZeroDivisionError"),
])
def test_bad_law_module_is_one_line_and_exit_2(tmp_path, capsys, spec, says):
    (tmp_path / "broken.py").write_text("x = 1 / 0\n")
    (tmp_path / "notes.txt").write_text("not python\n")
    spec = spec.format(tmp=tmp_path)
    rc = main(["simulate", "--law-module", spec, "--controller", "skyhook", "--road", "bump", "--json"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "--law-module" in err[0] and says in err[0]


def test_a_file_is_loaded_once_per_process(law_file):
    assert load_law_module(str(law_file)) is load_law_module(str(law_file))
    with pytest.raises(ParameterError, match="--law-module"):
        load_law_module("  ")
