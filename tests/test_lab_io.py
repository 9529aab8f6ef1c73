"""Lab CSV reading and damper files: units, column maps, and clear errors on bad files."""
from __future__ import annotations

import json

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.errors import DataFileError
from mrsuspension.lab.io import load_damper, read_record, save_damper, write_record
from mrsuspension.params import SigmoidDamper

REQ = ("time", "force", "current")


def _write(tmp_path, text, name="rec.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_units_in_header_are_converted_to_si(tmp_path):
    p = _write(tmp_path, "# a comment line\ntime (ms),force [kN],current [mA]\n0,1.5,0\n10,1.6,500\n20,1.7,500\n")
    rec = read_record(p, required=REQ)
    np.testing.assert_allclose(rec["time"], [0.0, 0.01, 0.02])      # ms -> s
    np.testing.assert_allclose(rec["force"], [1500.0, 1600.0, 1700.0])  # kN -> N
    np.testing.assert_allclose(rec["current"], [0.0, 0.5, 0.5])      # mA -> A
    assert rec.units == {"time": "ms", "force": "kN", "current": "mA"}
    assert rec.comments == ("a comment line",)
    assert rec.line_of(0) == 3


def test_column_map_units_option_and_semicolons(tmp_path):
    p = _write(tmp_path, "Zeit;Kraft;Strom\n0;1;0\n0.5;2;1\n1;3;1\n")
    rec = read_record(p, required=REQ, column_map={"time": "Zeit", "force": "Kraft", "current": "Strom"},
                      units={"force": "kN"})
    np.testing.assert_allclose(rec["force"], [1e3, 2e3, 3e3])
    assert rec.headers == {"time": "Zeit", "force": "Kraft", "current": "Strom"}


def test_missing_column_is_named_with_the_header(tmp_path):
    p = _write(tmp_path, "time [s],force [N]\n0,1\n1,2\n2,3\n")
    with pytest.raises(DataFileError, match=r"missing column\(s\) \['current'\].*'time \[s\]', 'force \[N\]'"):
        read_record(p, required=REQ)


def test_mapped_column_not_in_header(tmp_path):
    p = _write(tmp_path, "t,F,I\n0,1,0\n1,2,0\n2,3,0\n")
    with pytest.raises(DataFileError, match=r"column 'Kraft' \(mapped to 'force'\) is not in the header"):
        read_record(p, required=REQ, column_map={"force": "Kraft"})


def test_non_monotonic_time_names_the_line(tmp_path):
    p = _write(tmp_path, "time [s],force [N],current [A]\n0,1,0\n0.1,2,0\n0.05,3,1\n0.3,3,1\n")
    with pytest.raises(DataFileError, match=r"line 4, column 'time \[s\]': time 0.05 s does not increase"):
        read_record(p, required=REQ)


def test_nan_cell_names_line_and_column(tmp_path):
    p = _write(tmp_path, "time [s],force [N],current [A]\n0,1,0\n0.1,NaN,0\n0.2,3,1\n")
    with pytest.raises(DataFileError, match=r"line 3, column 'force \[N\]': value is 'NaN'"):
        read_record(p, required=REQ)


def test_text_cell_names_line_and_column(tmp_path):
    p = _write(tmp_path, "time [s],force [N],current [A]\n0,1,0\n0.1,2,zero\n0.2,3,1\n")
    with pytest.raises(DataFileError, match=r"line 3, column 'current \[A\]': 'zero' is not a number"):
        read_record(p, required=REQ)


def test_short_row_names_the_missing_column(tmp_path):
    p = _write(tmp_path, "time [s],force [N],current [A]\n0,1,0\n0.1,2\n0.2,3,1\n")
    with pytest.raises(DataFileError, match=r"line 3 has 2 cell\(s\); column 'current \[A\]'"):
        read_record(p, required=REQ)


def test_a_capital_m_is_not_read_as_milli(tmp_path):
    """Units are matched without case, so "force [MN]" (mega: 1e6) was read as mN (1e-3),
    a factor of 1e9 off; "current [MA]" likewise. Refused by name; "mN" still reads as milli."""
    p = _write(tmp_path, "time [s],force [MN],current [A]\n0,1.5,0\n0.01,1.6,0.5\n")
    with pytest.raises(DataFileError, match=r"column 'force \[MN\]' has unit 'MN': a capital M is mega"):
        read_record(p, required=REQ)
    ok = _write(tmp_path, "time [s],force [mN],current [A]\n0,1.5,0\n0.01,1.6,0.5\n0.02,1.7,0.5\n", name="ok.csv")
    np.testing.assert_allclose(read_record(ok, required=REQ)["force"], [1.5e-3, 1.6e-3, 1.7e-3])


def test_unknown_unit_in_header(tmp_path):
    p = _write(tmp_path, "time [s],force [lbf],current [A]\n0,1,0\n0.1,2,0\n0.2,3,1\n")
    with pytest.raises(DataFileError, match=r"column 'force \[lbf\]' has unit 'lbf'.*accepted: .*kn"):
        read_record(p, required=REQ)


def test_duplicate_quantity_is_refused(tmp_path):
    p = _write(tmp_path, "time [s],force [N],F [N],current [A]\n0,1,1,0\n0.1,2,2,0\n0.2,3,3,1\n")
    with pytest.raises(DataFileError, match=r"columns 'force \[N\]' and 'F \[N\]' both look like 'force'"):
        read_record(p, required=REQ)


def test_header_only_and_missing_file(tmp_path):
    p = _write(tmp_path, "time [s],force [N],current [A]\n")
    with pytest.raises(DataFileError, match=r"only 0 data row"):
        read_record(p, required=REQ)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_record(tmp_path / "nope.csv", required=REQ)


def test_write_then_read_round_trip(tmp_path):
    t = np.linspace(0, 1, 11)
    p = write_record(tmp_path / "w.csv", {"time": t, "force": 3 * t, "current": 0 * t},
                     comments=["made by a test"])
    rec = read_record(p, required=REQ)
    np.testing.assert_allclose(rec["force"], 3 * t, rtol=1e-6)


@pytest.mark.parametrize("suffix", [".json", ".toml"])
def test_damper_file_round_trip(tmp_path, suffix):
    d = SigmoidDamper(a=900.5, k0=0.25, f0=-3.0, b1=120.0, b2=400.0, c1=41.0, c2=150.0)
    p = save_damper(d, tmp_path / f"d{suffix}")
    assert load_damper(p) == d
    if suffix == ".json":       # the file is exactly what SigmoidDamper.from_dict accepts
        assert SigmoidDamper.from_dict(json.loads(p.read_text())) == d


def test_damper_file_errors(tmp_path):
    p = _write(tmp_path, '{"a": 800, "F0": 7}', "bad.json")
    with pytest.raises(DataFileError, match=r"unknown damper parameter\(s\) \['F0'\]"):
        load_damper(p)
    p = _write(tmp_path, "{not json", "broken.json")
    with pytest.raises(DataFileError, match="not a valid JSON damper file"):
        load_damper(p)
    p = _write(tmp_path, '{"a": -1}', "neg.json")
    with pytest.raises(DataFileError, match=r"`a` must be positive"):
        load_damper(p)
    with pytest.raises(ValueError, match=r"`path` must end in .json or .toml"):
        save_damper(SigmoidDamper(), tmp_path / "d.yaml")


def test_cli_bad_file_is_one_line_exit_2(tmp_path, capsys):
    p = _write(tmp_path, "time [s],force [N],current [A]\n0,1,0\n0.1,inf,0\n0.2,3,1\n")
    assert main(["damper", "response", str(p)]) == 2
    err = capsys.readouterr().err
    assert "line 3, column 'force [N]'" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_cli_no_detectable_step_names_the_column(tmp_path, capsys):
    t = np.arange(0, 1, 1e-3)
    p = write_record(tmp_path / "flat.csv", {"time": t, "force": 100 + np.sin(t), "current": 1 + 0 * t})
    assert main(["damper", "response", str(p)]) == 2
    err = capsys.readouterr().err
    assert "current <- 'current [A]'" in err and "no command step larger than" in err


def test_unit_suffixes_in_the_packages_key_style_are_read(tmp_path):
    """Headers in the key style of the package's own outputs (``delay_ms``, ``body_acc_m_s2``:
    quantity, then unit, ``_`` for ``/``) read as the bracket form does; a suffix that is
    no unit of the quantity leaves the column unrecognised, as before."""
    p = _write(tmp_path, "time_s,delay_ms,body_acc_m_s2,displacement_mm\n0,5,1,2\n0.5,30,2,3\n1,10,3,4\n")
    rec = read_record(p, required=("time", "delay", "body_acceleration", "displacement"))
    np.testing.assert_allclose(rec["delay"], [0.005, 0.030, 0.010])     # ms -> s
    np.testing.assert_allclose(rec["displacement"], [0.002, 0.003, 0.004])
    assert rec.units == {"time": "s", "delay": "ms", "body_acceleration": "m/s2", "displacement": "mm"}
    assert rec.headers["delay"] == "delay_ms"
    bad = _write(tmp_path, "time_s,delay_kg\n0,1\n1,2\n", name="bad.csv")
    with pytest.raises(DataFileError, match=r"missing column\(s\) \['delay'\].*'time_s'"):
        read_record(bad, required=("time", "delay"))
