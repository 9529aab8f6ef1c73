"""CLI: ``runtime replay``, ``export`` and ``simulate --sensing estimated``."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.runtime.replay import write_sensor_csv

ROOT = Path(__file__).resolve().parents[1]
SENSORS = str(ROOT / "examples" / "sensors.toml")


@pytest.fixture()
def run_csv(tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(60) * 1e-3
    m = np.column_stack([np.sin(9 * t), 3 * np.sin(70 * t), 0.01 * np.sin(9 * t)]) + rng.normal(0, 0.01, (60, 3))
    return write_sensor_csv(tmp_path / "run.csv", t, m)


def test_replay_writes_one_current_per_row_and_a_json_summary(run_csv, tmp_path, capsys):
    out = tmp_path / "currents.csv"
    rc = main(["runtime", "replay", str(run_csv), "--controller", "skyhook", "--param", "sky_damping=3000",
               "--observer", "kalman", "--sensors", SENSORS, "--out", str(out), "--json",
               "--backend", "python"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rows"] == 60 and summary["status"] == "ok"
    assert summary["controller"]["sky_damping"] == 3000.0 and summary["backend"] == "python"
    lines = out.read_text().splitlines()
    assert lines[0] == "time [s],current [A],mode" and len(lines) == 61


def test_export_writes_source_and_header(tmp_path, capsys):
    rc = main(["export", "--controller", "skyhook", "--observer", "kalman", "--out", str(tmp_path), "--json"])
    assert rc == 0
    info = json.loads(capsys.readouterr().out)
    assert set(info["libm_calls"]) <= {"tanh", "exp", "fabs"}
    assert "double mrs_step(mrs_state *s, const double meas[3]);" in (tmp_path / "mrs_controller.h").read_text()
    assert "void mrs_init(mrs_state *s)" in (tmp_path / "mrs_controller.c").read_text()


@pytest.mark.parametrize("argv, message", [
    (["runtime", "replay", "missing.csv", "--controller", "skyhook"], "does not exist"),
    (["export", "--controller", "skyhook", "--param", "sky_damping=-1", "--out", "x"], "`sky_damping`"),
    (["export", "--controller", "nope", "--out", "x"], "nope"),
    (["simulate", "--sensors", SENSORS], "`--sensors` needs `--sensing estimated`"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_simulate_with_estimated_states(capsys):
    rc = main(["simulate", "--controller", "skyhook", "--sensing", "estimated", "--sensors", SENSORS,
               "--layout", "replace", "--delay-ms", "28", "--road", "iso-B", "--t-end", "0.2", "--dt", "1e-3",
               "--engine", "numpy", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["engine"] == "numpy+sensing" and out["scenarios"][0]["metrics"]["status"] == "ok"
