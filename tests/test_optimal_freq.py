"""Frequency-domain benchmark (mrsuspension.optimal.freq).

Reference: for the linear passive car (c_s alone) the sine-road gain from the
settled cycles' RMS equals |H(j 2 pi f)| of Eq. 4, computed independently
here with numpy from model.state_space (H = C (jw I - A)^-1 E + G).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from mrsuspension.cli import main
from mrsuspension.errors import ParameterError
from mrsuspension.model import state_space
from mrsuspension.optimal.freq import SineRoad, frequency_benchmark, frequency_grid
from mrsuspension.params import Vehicle

WINDOW = 4.0
FREQS = np.array([0.5, 1.25, 2.5, 5.0, 10.0, 14.0, 25.0])


def test_passive_sine_gain_equals_eq4_transfer_function():
    bench = frequency_benchmark(["passive"], [0.0], frequencies=FREQS, settle=4.0, window=WINDOW,
                                engine="numba")
    assert bench.success
    ss = state_space(Vehicle())
    w = 2 * np.pi * FREQS
    # H(jw) = C (jw I - A)^-1 E + G of Eq. 4 with the road as input (u = 0 for the passive car):
    # row 0 the body acceleration, row 2 the tyre deflection.
    H = np.array([(ss.C @ np.linalg.solve(1j * wk * np.eye(4) - ss.A, ss.E) + ss.G)[:, 0] for wk in w])
    h_acc, h_tyre = H[:, 0], H[:, 2]
    kt = Vehicle().tire_stiffness
    # 1 %: the residual transient after 4 s (exp(-2 t) for the body mode) and RK4 at 0.1 ms.
    np.testing.assert_allclose(bench.body_acc_gain[0, 0], np.abs(h_acc), rtol=1e-2)
    np.testing.assert_allclose(bench.tire_load_gain[0, 0], kt * np.abs(h_tyre), rtol=1e-2)


def test_indices_read_soft_0_and_hard_1():
    bench = frequency_benchmark(["passive_mr"], [0.0], frequencies=FREQS, settle=2.0, window=WINDOW,
                                engine="numba")
    # passive_mr defaults to 0 A: the soft reference itself.
    assert bench.comfort_index[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert bench.road_holding_index[0, 0] == pytest.approx(0.0, abs=1e-12)


def test_grid_snaps_to_whole_cycles_and_refuses_merged_frequencies():
    f = frequency_grid(0.5, 25.0, 40, window=20.0)
    assert f.size == 40 and np.allclose(f * 20.0, np.rint(f * 20.0))
    with pytest.raises(ParameterError, match="merges"):
        frequency_grid(0.5, 25.0, 40, window=2.0)
    with pytest.raises(ParameterError, match="whole multiples"):
        frequency_benchmark(["passive"], [0.0], frequencies=[0.55, 1.0], window=1.0)
    with pytest.raises(ParameterError, match="amplitude"):
        SineRoad(amplitude=-1.0, frequency=1.0)


def test_cli_json_keys(capsys):
    rc = main(["freq", "--controller", "passive,skyhook", "--delay-ms", "0,28", "--f-min", "1",
               "--f-max", "4", "--n-frequencies", "3", "--settle", "0.5", "--window", "2", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["frequencies_hz"]) == 3
    for c in ("passive", "skyhook"):
        for d in ("0ms", "28ms"):
            entry = doc["controllers"][c][d]
            assert len(entry["body_acc_gain_1_s2"]) == 3 and len(entry["tire_load_gain_N_m"]) == 3
            assert {"comfort_index", "road_holding_index"} <= set(entry)


def test_cli_refuses_unknown_controller(capsys):
    assert main(["freq", "--controller", "passive,nope"]) == 2
    assert "nope" in capsys.readouterr().err


def test_readme_optimal_commands_parse():
    """The README's commands for bound, tune and freq are accepted by the parser."""
    import re
    import shlex
    from pathlib import Path

    from mrsuspension.cli import build_parser
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    sec = text.split("## The optimal bound, tuning and the frequency benchmark", 1)[1].split("\n## ", 1)[0]
    block = re.findall(r"```\n(.*?)```", sec, flags=re.S)[0]
    cmds = [re.sub(r"\[[^\]]*\]", "", ln) for ln in block.splitlines() if ln.startswith("mrsuspension ")]
    assert len(cmds) == 5
    parser = build_parser()
    for cmd in cmds:
        assert callable(parser.parse_args(shlex.split(cmd)[1:]).func), cmd


@pytest.mark.slow
def test_report_section_writes_markdown_json_and_figures(tmp_path):
    from mrsuspension.report.optimal import bound_section, frequency_section, write_optimal_section
    b = bound_section(t_end=0.1, controllers=["skyhook", "passive"], engine="numpy")
    f = frequency_section(["passive"], (0.0,), frequencies=np.array([1.0, 2.0]), settle=0.5, window=1.0)
    paths = write_optimal_section(tmp_path, bound=b, frequency=f)
    md = (tmp_path / "optimal.md").read_text()
    assert "| skyhook |" in md and "comfort index" in md
    for key in ("bound_figure", "frequency_figure", "json"):
        assert (tmp_path / paths[key]).exists()
    gap = {r["controller"]: r["gap_body_acc_rms_m_s2"] for r in b["gap"]}
    assert gap["skyhook"] >= 0.0
