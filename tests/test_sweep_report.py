"""``sweep-report``: sensitivity index, worst cases, diverged runs and their reproduction files.

Reference sources:

* Main-effect index on a balanced 2 x 2 factorial with y = a x1 + b x2
  (x in {-1, 1}): the analysis of variance gives S1 = a^2 / (a^2 + b^2)
  exactly. For y = x on an even grid of [0, 1] cut into 10 equal-count bins,
  the within-bin variance is (1/10)^2 / 12 of each bin, i.e. 1/100 of the
  total 1/12, so S = 0.99 (up to the grid's discreteness, < 1e-4 here).
* Divergence: RK4 is unstable once |h lambda| exceeds about 2.8 on the
  imaginary axis. The wheel hop of Table 3's car with k_t = 30 MN/m has
  |lambda| ~ sqrt(k_t / m_t) = 866 rad/s, so h = 5 ms gives 4.3 (unstable),
  while k_t = 180-260 kN/m gives about 0.4 (stable). The diverged rows are
  therefore known before the run.
"""
from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from mrsuspension.sweep import load_study, read_results, run_sweep
from mrsuspension.sweep.report import main_effect, make_report

DIVERGING = """
[study]
name = "diverging"
t_end_s = 1.0
dt_ms = 5
control_dt_ms = 5
engine = "numpy"
chunk_size = 4

[base.controller]
name = "passive"
[base.road]
type = "bump"

[axes]
vehicle.tire_stiffness_kN_per_m = [180, 220, 260, 30000]
vehicle.sprung_mass_kg = [250, 320, 400]
"""


def test_main_effect_matches_anova_of_a_factorial():
    x1, x2 = np.meshgrid([-1.0, 1.0], [-1.0, 1.0], indexing="ij")
    x1, x2 = np.repeat(x1.ravel(), 3), np.repeat(x2.ravel(), 3)
    y = 3.0 * x1 + 1.0 * x2
    assert main_effect(x1, y) == pytest.approx(9 / 10, abs=1e-12)
    assert main_effect(x2, y) == pytest.approx(1 / 10, abs=1e-12)
    assert main_effect(x1, x2) == 0.0                    # balanced: no main effect
    assert np.isnan(main_effect(x1, np.ones_like(x1)))   # constant metric
    x = np.linspace(0.0, 1.0, 1000)
    assert main_effect(x, x) == pytest.approx(0.99, abs=1e-4)


@pytest.mark.slow
def test_report_lists_worst_cases_and_reproducible_diverged_runs(tmp_path):
    path = tmp_path / "diverging.toml"
    path.write_text(DIVERGING)
    study = load_study(path)
    run = run_sweep(study, tmp_path / "sweep", workers=1, progress=None)
    assert run.n_diverged == 3
    rep = make_report(tmp_path / "sweep", top=3)
    assert rep.status == "complete" and rep.n_diverged == 3
    table, _ = read_results(tmp_path / "sweep")
    kt = table.column("vehicle.tire_stiffness_kN_per_m").to_numpy()
    status = np.array(table.column("status").to_pylist())
    assert [r["scenario"] for r in rep.diverged] == np.flatnonzero(kt == 30000).tolist()
    assert set(status[kt == 30000]) == {"diverged"} and set(status[kt < 30000]) == {"ok"}
    # The diverged rows' metrics are null in the Parquet (as in JSON), the others' are not.
    col = table.column("body_acc_rms_m_s2").to_pylist()
    assert [v is None for v in col] == (status != "ok").tolist()

    # Worst cases: the largest values among the runs that did not diverge.
    y = table.column("body_acc_rms_m_s2").to_numpy()
    ok = status == "ok"
    expected = np.flatnonzero(ok)[np.argsort(-y[ok], kind="stable")[:3]]
    assert [r["scenario"] for r in rep.worst["body_acc_rms_m_s2"]] == expected.tolist()
    # The sprung mass drives the body response on the bump much more than the tyre does.
    assert rep.ranking[0]["axis"] == "vehicle.sprung_mass_kg"

    # A reproduction file runs that very scenario again, with the same numbers.
    d = rep.diverged[0]
    again = run_sweep(load_study(d["reproduce"]), tmp_path / "again", workers=1, progress=None)
    row = pq.read_table(again.results_path).to_pylist()[0]
    assert row["status"] == "diverged" and row["diverged_at_s"] == d["diverged_at_s"]
    assert row["body_acc_rms_m_s2"] is None
    w = rep.worst["body_acc_rms_m_s2"][0]
    again = run_sweep(load_study(w["reproduce"]), tmp_path / "again2", workers=1, progress=None)
    assert pq.read_table(again.results_path).column("body_acc_rms_m_s2")[0].as_py() == w["body_acc_rms_m_s2"]

    for f in rep.figures:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert {f.name for f in rep.figures} == {"axis-vehicle_tire_stiffness_kN_per_m.png",
                                             "axis-vehicle_sprung_mass_kg.png", "sensitivity.png"}
    md = rep.markdown.read_text()
    assert "## Diverged runs" in md and "reproduce/scenario-3.toml" in md
    data = json.loads(rep.json_path.read_text())
    assert data["state"] == "complete" and len(data["diverged"]) == 3


def test_report_of_a_partial_sweep_and_bad_arguments(tmp_path):
    path = tmp_path / "diverging.toml"
    path.write_text(DIVERGING)
    run_sweep(load_study(path), tmp_path / "sweep", workers=1, progress=None)
    (tmp_path / "sweep" / "results.parquet").unlink()
    (tmp_path / "sweep" / "chunks" / "chunk-000002.parquet").unlink()
    rep = make_report(tmp_path / "sweep", plots=False)
    assert rep.status == "partial" and rep.n_rows == 8 and rep.n_scenarios == 12
    assert "The sweep is not finished" in rep.markdown.read_text()
    with pytest.raises(ValueError, match="`metric` 'lift_off' is not in this sweep"):
        make_report(tmp_path / "sweep", metric="lift_off", plots=False)
    with pytest.raises(FileNotFoundError, match="holds no sweep"):
        make_report(tmp_path / "nothing")


def test_null_reason_names_why_a_sensitivity_is_undefined():
    """The reasons :func:`null_reason` gives (the slow sweep test in test_bad_input runs them
    end to end): too few runs, a one-valued axis, a constant metric (to round-off), a
    non-numeric axis; None where the main effect and the rank correlation are defined."""
    from mrsuspension.sweep.report import main_effect, null_reason
    x, y = np.array([0.0, 1.0, 2.0, 3.0]), np.array([1.0, 2.0, 2.5, 4.0])
    assert null_reason(x, y) is None and 0.0 < main_effect(x, y) <= 1.0
    assert "fewer than 2" in null_reason(x[:1], y[:1])
    assert "one value" in null_reason(np.zeros(4), y)
    assert "the same in every" in null_reason(x, np.full(4, 0.5) * (1.0 + 1e-15 * np.arange(4)))
    assert "not numeric" in null_reason(np.array(["a", "b", "a", "b"]), y)
