"""`mrsuspension reproduce --quick`: the report, figures and JSON exist and agree.

Reference values here are the paper's own tables (experiments.paper_values),
checked for transcription against the printed Tables 4-7; the structural
identity at 0 ms is docs/errata.md §4.
"""
from __future__ import annotations

import csv
import json
import shutil

import pytest

from mrsuspension.cli import main
from mrsuspension.experiments.paper_values import PAPER

CONTROLLERS = ("passive", "dd_smc", "smc", "smith", "skyhook", "groundhook", "hybrid", "add",
               "clipped_lqr")

# One `reproduce --quick` (about 90 s) serves the module: run with `-m slow` or `-m ""`.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    return out


def test_results_json_schema(report_dir):
    doc = json.loads((report_dir / "results.json").read_text())
    for key in ("bump", "delay_sweep", "random", "paper", "readings"):
        assert key in doc
    for c in CONTROLLERS:
        assert set(doc["bump"][c]) >= {"body_acc_peak_m_s2", "body_acc_settling_time_s", "deflection_peak_m",
                                       "deflection_settling_time_s", "tire_deflection_peak_m",
                                       "tire_deflection_settling_time_s"}
        assert set(doc["random"][c]) >= {"body_acc_rms_m_s2", "deflection_rms_m", "tire_load_rms_N",
                                         "body_acc_weighted_rms_m_s2", "first_peak_gain_per_s2"}
        assert doc["bump"][c]["body_acc_peak_m_s2"] > 0
    delays = doc["delay_sweep"]["delays_s"]
    for c in ("dd_smc", "smc", "smith"):
        v = doc["delay_sweep"][c]
        assert len(v["body_acc_rms_m_s2"]) == len(delays) == len(v["status"])
        assert set(v["status"]) <= {"ok", "diverged"}
    assert doc["readings"]["damper_delay"] in ("current", "force")
    assert doc["readings"]["random_road"] in ("eq22", "iso")
    # Table 4, passive row, and Table 5 at 0 ms, as printed in the paper.
    assert doc["paper"]["bump"]["passive"]["body_acc_peak_m_s2"] == 9.85
    assert doc["paper"]["delay_sweep"]["dd_smc"]["body_acc_rms_m_s2"][0] == 0.37


def test_zero_delay_identity_in_sweep(report_dir):
    """docs/errata.md §4: at 0 ms Controller I, II and Smith are one law (Tables 5-7 agree)."""
    doc = json.loads((report_dir / "results.json").read_text())
    sw = doc["delay_sweep"]
    assert sw["delays_s"][0] == 0.0
    for key in ("body_acc_rms_m_s2", "deflection_rms_m", "tire_deflection_rms_m"):
        a = sw["dd_smc"][key][0]
        assert sw["smc"][key][0] == pytest.approx(a, rel=1e-12)
        assert sw["smith"][key][0] == pytest.approx(a, rel=1e-9)


def test_tables_show_paper_ours_ratio(report_dir):
    doc = json.loads((report_dir / "results.json").read_text())
    with open(report_dir / "tables" / "table4_bump.csv") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    assert header[2:5] == ["peak paper", "peak ours", "ratio"]
    first = body[0]   # sprung mass acceleration, passive
    assert float(first[2]) == PAPER["bump"]["passive"]["body_acc_peak_m_s2"]
    assert float(first[3]) == pytest.approx(doc["bump"]["passive"]["body_acc_peak_m_s2"])
    assert float(first[4]) == pytest.approx(float(first[3]) / float(first[2]))
    for name in ("table5_dd_smc", "table6_smc", "table7_smith", "tables8_10_random", "baselines",
                 "readings_bump", "fig12_first_peak"):
        assert (report_dir / "tables" / f"{name}.csv").stat().st_size > 100


def test_report_and_figures(report_dir):
    text = (report_dir / "report.md").read_text()
    doc = json.loads((report_dir / "results.json").read_text())
    assert "Quick mode" in text
    assert f"{doc['bump']['passive']['body_acc_peak_m_s2']:.4g}" in text
    for fig in ("fig06_bump_body_acc", "fig07_bump_deflection", "fig08_bump_tire", "fig09_delay_profile",
                "fig10_time_varying_body_acc", "fig11_random_body_acc", "fig12_transfer_body_acc",
                "fig13_random_deflection", "fig14_body_acc_rms_vs_delay", "fig15_deflection_rms_vs_delay",
                "fig16_tire_deflection_rms_vs_delay", "fig23_psd_body_acc", "fig25_psd_tire_load"):
        path = report_dir / "figures" / f"{fig}.png"
        assert path.stat().st_size > 5000, fig
        assert f"figures/{fig}.png" in text


def test_report_ends_with_the_time_of_every_section(report_dir):
    text = (report_dir / "report.md").read_text()
    doc = json.loads((report_dir / "results.json").read_text())
    table = text[text.index("## Run times"):]
    times = doc["extra"]["timings_s"]
    rows = {cells[0]: cells[1] for cells in (
        [c.strip() for c in line.strip("|").split("|")] for line in table.splitlines() if line.startswith("| "))}
    for label in ("clairvoyant optimal bound", "frequency-domain benchmark",
                  "estimated against true states; pred_lqr with sensor faults",
                  "delay sweep (Tables 5-7, Figs. 14-16)"):
        # the table prints 0.1 s, results.json keeps 1 ms: the two agree to the table's rounding
        assert abs(float(rows[label]) - times[label]) <= 0.05 + 1e-3, label
    assert "| whole command, start-up and report writing included |" in table


def test_critical_delay_table(report_dir):
    """The report has a critical-delay table beside the paper's 32.4 ms (Section III-C)."""
    with open(report_dir / "tables" / "critical_delay.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["quantity", "method", "ours [ms]", "paper [ms]"]
    assert any(r[3] == "32.4" for r in rows[1:])
    assert any(r[0].startswith("simulated degradation") for r in rows[1:])
    assert "## Critical delay" in (report_dir / "report.md").read_text()


def test_ideal_actuator_sweep_matches_exact_margins(report_dir):
    """With an ideal force actuator the simulated sweep degrades where the exact margins say:
    Controller II's linearised loop loses stability at 31.9 ms (design.loops, Chen-Gu-Nett,
    cross-checked with python-control in tests/test_design_loops.py), Controller I with
    tau_d = tau is delay-independent. So between 0 and 45 ms Controller II's RMS must grow
    well past its 0 ms value and Controller I's must not."""
    doc = json.loads((report_dir / "results.json").read_text())
    sw = doc["extra"]["delay_sweep_ideal_actuator"]
    assert sw["delays_s"][0] == 0.0 and sw["delays_s"][-1] == pytest.approx(0.045)
    smc, ddsmc = sw["smc"]["body_acc_rms_m_s2"], sw["dd_smc"]["body_acc_rms_m_s2"]
    assert smc[-1] > 1.5 * smc[0]
    assert max(ddsmc) < 1.2 * ddsmc[0]
    # The semi-active damper is dissipative: no sweep point degrades with it.
    assert all(s == "ok" for c in ("dd_smc", "smc", "smith") for s in doc["delay_sweep"][c]["status"])


def test_control_benchmark_section(report_dir):
    """The benchmark reports on held-out seeds only, every controller at 0/28/45 ms in both
    layouts on both roads, with a targets table whose ratios follow from its own rows."""
    doc = json.loads((report_dir / "results.json").read_text())
    cb = doc["control_benchmark"]
    assert not set(cb["seeds"]) & set(cb["training_seeds"])
    assert min(cb["seeds"]) >= 100
    keys = {(r["controller"], r["layout"], r["road"], r["delay_s"]) for r in cb["rows"]}
    for c in ("passive", "skyhook", "pred_lqr", "pred_skyhook", "sh_add", "pred_sh_add", "dd_smc_comfort"):
        for lay in ("replace", "parallel"):
            for road in ("iso-B@20", "iso-C@15"):
                for d in (0.0, 0.028, 0.045):
                    assert (c, lay, road, d) in keys
    row = {(r["controller"], r["layout"], r["road"], r["delay_s"]): r for r in cb["rows"]}
    t = cb["targets"]
    best = t["best_delay_aware_law"]
    ratio = (row[(best, "replace", "iso-B@20", 0.028)]["body_acc_rms_m_s2"]["mean"]
             / row[("passive", "replace", "iso-B@20", 0.028)]["body_acc_rms_m_s2"]["mean"])
    assert t["body_acc_rms_over_passive"] == pytest.approx(ratio, rel=1e-12)
    # passive has no controllable damper: the delay cannot change it
    assert cb["delay_cost_28ms"]["replace/iso-B@20"]["passive"] == pytest.approx(0.0, abs=1e-12)
    text = (report_dir / "report.md").read_text()
    assert "## Control benchmark" in text and (report_dir / "figures" / "control_tradeoff.png").is_file()
    # The tyre-load cost is stated against passive too, not only against skyhook (no goal there).
    tl = row[(best, "replace", "iso-B@20", 0.028)]["tire_load_rms_N"]["mean"] / \
        row[("passive", "replace", "iso-B@20", 0.028)]["tire_load_rms_N"]["mean"]
    assert t["tire_load_rms_over_passive"] == pytest.approx(tl, rel=1e-12)
    assert f"| tyre-load RMS / passive (no goal) | – | {tl:.3f} | – |" in text
    # ... and the travel (deflection RMS) against passive, law by law.
    tr = row[(best, "replace", "iso-B@20", 0.028)]["deflection_rms_m"]["mean"] / \
        row[("passive", "replace", "iso-B@20", 0.028)]["deflection_rms_m"]["mean"]
    got = cb["deflection_rms_over_passive_and_skyhook"]["iso-B@20"][best]["over_passive"]
    assert got == pytest.approx(tr, rel=1e-12)
    assert "travel / passive" in text and f" | {tr:.2f} |" in text
    # A null degradation delay is explained in results.json itself.
    assert "null" in doc["extra"]["degradation_delay_note"]


def test_control_benchmark_has_the_faulted_row(report_dir):
    """pred_lqr with one 10-sample NaN burst per second on the body accelerometer, beside
    the estimated-state run of the sensing section (its reference, same a_b RMS)."""
    doc = json.loads((report_dir / "results.json").read_text())
    row = doc["control_benchmark"]["pred_lqr_with_faults"]
    r = row["controllers"][0]
    assert r["controller"] == "pred_lqr" and min(row["settings"]["seeds"]) >= 100
    assert r["unfaulted"]["body_acc_rms_m_s2"] == doc["sensing"]["controllers"][0]["estimated"]["body_acc_rms_m_s2"]
    # --quick: one seed, 1 s, bursts from 0.5 s every 1 s
    assert r["counters_summed_over_seeds"]["body_acc_nonfinite"] == 10
    assert r["faulted_over_unfaulted"]["body_acc_rms"] == pytest.approx(
        r["faulted"]["body_acc_rms_m_s2"] / r["unfaulted"]["body_acc_rms_m_s2"], rel=1e-12)
    assert "## Control benchmark: predicted LQR with sensor faults" in (report_dir / "report.md").read_text()


def test_results_json_names_every_unit(report_dir):
    """Every number of results.json sits under a unit-named key (SI: _s, _m, _m_s2, _N, ...)."""
    from mrsuspension._jsonutil import bare_numeric_keys

    doc = json.loads((report_dir / "results.json").read_text())
    assert bare_numeric_keys(doc) == []


def test_damper_figures_and_tables_from_the_model(report_dir):
    """Counterparts of the damper step test and the force characteristics (Section IV,
    Eq. 1-2): the model's 95 % times, timed by the lab code, are Tables 1-2's (the lag is
    built from them, T = t95 / ln 20, so they agree to the 1 kHz sampling)."""
    for name in ("fig04_damper_step_response", "fig05_damper_force_velocity_displacement"):
        assert (report_dir / "figures" / f"{name}.png").stat().st_size > 5000
    doc = json.loads((report_dir / "results.json").read_text())
    steps = doc["extra"]["damper_model"]["steps"]
    assert len(steps) == 8
    for s in steps:
        assert abs(s["model_t95_s"] - s["paper_t95_s"]) < 1e-3, s
    rows = list(csv.reader((report_dir / "tables" / "tables1_2_response.csv").open()))
    assert rows[0][:3] == ["coil current [A]", "paper t95 [ms]", "model t95 [ms]"] and len(rows) == 9
    forces = doc["extra"]["damper_model"]["forces"]
    assert [f["current_A"] for f in forces] == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert forces[-1]["F0_N"] == pytest.approx(119.01 * 2 + 40.78)          # Eq. 2, Table 3
    assert forces[-1]["C0_Ns_per_m"] == pytest.approx(451.67 * 2 + 161.85)
    assert all(a["peak_force_N"] < b["peak_force_N"] for a, b in zip(forces, forces[1:]))
    assert "## The damper alone" in (report_dir / "report.md").read_text()


def test_rerun_loads_every_kept_step_and_writes_the_same_results(report_dir, tmp_path, capsys):
    """A rerun on the steps an identical run kept (OUT/.resume) computes nothing and
    writes the same results.json."""
    again = tmp_path / "again"
    shutil.copytree(report_dir / ".resume", again / ".resume")
    capsys.readouterr()
    assert main(["reproduce", "--quick", "--out", str(again)]) == 0
    err = capsys.readouterr().err
    kept = len(list((report_dir / ".resume").glob("*.npz")))
    assert kept >= 15 and err.count("finished earlier") == kept
    assert " done in " not in err
    assert json.loads((again / "results.json").read_text()) == json.loads((report_dir / "results.json").read_text())
