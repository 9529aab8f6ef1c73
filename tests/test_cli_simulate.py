"""`mrsuspension simulate`: batch arguments, JSON schema with unit-named keys, --out, bad input."""
from __future__ import annotations

import json

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.cli._args import dump_json, parse_values


def test_parse_values_lists_and_inclusive_ranges():
    assert parse_values("28", "--delay-ms") == [28.0]
    assert parse_values("0,5,28", "--delay-ms") == [0.0, 5.0, 28.0]
    assert parse_values("0:45:5", "--delay-ms") == [float(v) for v in range(0, 50, 5)]
    for bad in ("0:45", "5:0:1", "0:10:0", "abc", "", "nan"):
        with pytest.raises(ValueError, match="`--delay-ms`"):
            parse_values(bad, "--delay-ms")


def test_dump_json_has_no_nan():
    text = dump_json({"a": float("nan"), "b": np.float64(1.5), "c": np.arange(2)})
    assert json.loads(text) == {"a": None, "b": 1.5, "c": [0, 1]}


@pytest.mark.slow
def test_simulate_json_batch(capsys, tmp_path):
    code = main(["simulate", "--controller", "passive,dd_smc", "--road", "iso-C", "--delay-ms", "0,28",
                 "--seeds", "2", "--t-end", "0.5", "--engine", "numpy", "--json", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    rows = doc["scenarios"]
    assert len(rows) == 2 * 2 * 2          # controllers x delays x seeds, as one batch
    assert {(r["controller"], r["delay_s"], r["seed"]) for r in rows} == {
        (c, d, s) for c in ("passive", "dd_smc") for d in (0.0, 0.028) for s in (0, 1)}
    m = rows[0]["metrics"]
    for key in ("body_acc_rms_m_s2", "body_acc_peak_m_s2", "deflection_rms_m", "tire_deflection_rms_m",
                "tire_load_rms_N", "body_acc_weighted_rms_m_s2", "status"):
        assert key in m
    # The design delay follows the actuator delay unless given.
    assert [r["design_delay_s"] for r in rows if r["controller"] == "dd_smc"] == [0.0, 0.0, 0.028, 0.028]
    # Different seeds give different roads, same seed the same road.
    acc = {(r["controller"], r["delay_s"], r["seed"]): r["metrics"]["body_acc_rms_m_s2"] for r in rows}
    assert acc[("passive", 0.0, 0)] != acc[("passive", 0.0, 1)]
    assert acc[("passive", 0.0, 0)] == acc[("passive", 0.028, 0)]   # passive ignores the delay
    data = np.load(tmp_path / "timeseries.npz")
    assert data["body_acceleration"].shape == (8, 5001)
    assert (tmp_path / "simulate.png").stat().st_size > 5000


@pytest.mark.parametrize("argv, match", [
    (["--delay-ms", "-5"], "`--delay-ms` must be at least 0"),
    (["--road", "iso-Z"], "road"),
    (["--controller", "fuzzy"], "unknown `controller`"),
    (["--dt", "0"], "`--dt` must be positive"),
    (["--seeds", "0"], "`--seeds`"),
    (["--control-dt", "0.00015"], "whole multiple"),
])
def test_simulate_bad_input_is_one_line_and_exit_2(capsys, argv, match):
    code = main(["simulate", "--t-end", "0.1", "--engine", "numpy", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert match in err
    assert "Traceback" not in err


def test_record_plan_bounds_memory():
    """The CLI keeps at most RECORD_BUDGET samples, decimates no coarser than 1 kHz, else records none."""
    from mrsuspension.cli.simulate import RECORD_BUDGET, record_plan

    assert record_plan("auto", 1, 3.0, 1e-4) == (True, 1)              # 30 001 samples: all of them
    record, every = record_plan("auto", 200, 10.0, 1e-4)               # 2e7 steps: decimate
    assert record and 200 * 1e5 / every <= RECORD_BUDGET and every * 1e-4 <= 1e-3
    assert record_plan("auto", 600, 10.0, 1e-4) == (False, 1)          # would need < 1 kHz
    assert record_plan("7", 600, 10.0, 1e-4) == (True, 7)              # explicit choice wins
    with pytest.raises(ValueError, match="`--record-every`"):
        record_plan("0", 1, 1.0, 1e-4)


def test_a_warning_is_one_line_naming_the_command(capsys):
    """A warning of the package during a command (here the full car at 17 m/s, whose
    wheelbase delay 2.7 m / 17 m/s is not a whole number of road steps) reaches the
    user as one line naming the command, not as Python's source-line format."""
    from pathlib import Path
    car = Path(__file__).resolve().parents[1] / "examples" / "vehicle_full.toml"
    rc = main(["simulate", "--vehicle", str(car), "--controller", "passive", "--road", "iso-C", "--speed", "17",
               "--t-end", "0.01", "--engine", "numpy", "--json"])
    err = capsys.readouterr().err
    assert rc == 0
    lines = [ln for ln in err.splitlines() if "wheelbase delay" in ln]
    assert len(lines) == 1 and lines[0].startswith("mrsuspension simulate: warning: wheelbase delay L/v")
    assert "UserWarning" not in err and ".py:" not in err


def test_progress_line_says_why_a_compiled_run_shows_no_chunk(capsys):
    """The simulation commands' progress line: rewritten after each chunk, ended with the
    run; on the compiled engine, a run with no chunk done after the notice time gets one
    line saying its kernel variant is probably compiling (the first use on a machine),
    never on the numpy engine nor once a chunk is done."""
    import time

    from mrsuspension.cli._args import progress_line
    with progress_line("simulating 2 scenario(s)", "numba", notice_after_s=0.05) as progress:
        time.sleep(0.3)
        progress(0.5)
        progress(1.0)
    err = capsys.readouterr().err
    assert "no chunk done after 0.05 s: probably compiling the kernel variant" in err
    assert err.count("probably compiling") == 1 and err.endswith("simulating 2 scenario(s): 100.0 %\n")
    for engine, wait in (("numpy", 0.3), ("auto", 0.0)):
        with progress_line("simulating 1 scenario(s)", engine, notice_after_s=0.05) as progress:
            time.sleep(wait)
            progress(1.0)
        time.sleep(0.1)          # past the notice time: the cancelled timer stays silent
        assert "compiling" not in capsys.readouterr().err
