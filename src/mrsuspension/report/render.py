"""Write a :class:`~mrsuspension.experiments.reproduce.Reproduction` to disk:
``results.json``, ``tables/*.csv``, ``figures/*.png`` and ``report.md``."""
from __future__ import annotations

from .._files import write_text as _write_text

import json
import math
from pathlib import Path

import numpy as np

from .._jsonutil import dumps as dump_json
from ..experiments.paper_values import PAPER
from ..experiments.setup import PAPER_CONTROLLERS
from ..params import SigmoidDamper, Vehicle
from . import figures
from .figures import LABELS
from .tables import Table, ratio

__all__ = ["write_report", "table_distance", "quoted_numbers", "readings_text", "saturation_text"]

_QUANT = (("body_acc", "sprung mass acceleration", "m/s²", 1.0),
          ("deflection", "suspension deflection", "cm", 100.0),
          ("tire_deflection", "tyre deflection", "cm", 100.0))
#: SI unit suffix of each quantity's keys in results.json.
_SI = {"body_acc": "m_s2", "deflection": "m", "tire_deflection": "m"}


def _peak(q: str) -> str:
    return f"{q}_peak_{_SI[q]}"


def _pct(a, b):
    if a is None or b is None or b == 0:
        return None
    return 100.0 * (a - b) / b


def table_distance(metrics: dict, keys=("body_acc_peak_m_s2", "deflection_peak_m", "tire_deflection_peak_m")) -> float:
    """Mean |ln(ours/paper)| over Table 4's peaks of the four paper controllers."""
    logs = []
    for c in PAPER_CONTROLLERS:
        for k in keys:
            o, p = metrics[c][k], PAPER["bump"][c][k]
            if o and p:
                logs.append(abs(math.log(o / p)))
    return float(np.mean(logs))


def _bump_table(rep) -> Table:
    t = Table("table4_bump", "Table 4 — bump (Eq. 21, 40 km/h, 28 ms delay): paper | ours | ours/paper",
              ["quantity", "controller", "peak paper", "peak ours", "ratio", "adj. time paper [s]",
               "adj. time ours [s]", "ratio"])
    m = rep.bump.metrics
    for q, label, unit, scale in _QUANT:
        for c in PAPER_CONTROLLERS:
            pp, po = PAPER["bump"][c][_peak(q)], m[c][_peak(q)]
            sp, so = PAPER["bump"][c][f"{q}_settling_time_s"], m[c][f"{q}_settling_time_s"]
            t.add(f"{label} [{unit}]", LABELS[c], pp * scale, po * scale, ratio(po, pp), sp, so, ratio(so, sp))
    t.note = ("Adjustment time: time after the bump starts from which the response stays within ±5 % of its "
              "own peak (metrics.settling); '–' = not settled within the record.")
    return t


def _relative_table(rep) -> Table:
    t = Table("table4_relative", "Peak change against passive on the bump [%]",
              ["quantity", "controller", "paper text", "paper Table 4", "ours"])
    m = rep.bump.metrics
    for q, label, _, _ in _QUANT:
        for c in ("dd_smc", "smc", "smith"):
            txt = PAPER["bump_peak_change_text_fraction"].get(c, {}).get(q)
            tab = _pct(PAPER["bump"][c][_peak(q)], PAPER["bump"]["passive"][_peak(q)])
            ours = _pct(m[c][_peak(q)], m["passive"][_peak(q)])
            t.add(label, LABELS[c], None if txt is None else 100 * txt, tab, ours)
    t.note = ("The paper's text quotes −23.76 %, −35.34 %, −51.37 % for Controller I, but its own Table 4 "
              "implies −50.7 %, −24.9 %, −51.4 %; only the tyre figure agrees. Controller II's quoted "
              "+43.35 %, +28.22 %, +2.75 % do match Table 4.")
    return t


def _variants_table(rep) -> Table:
    t = Table("readings_bump", "Readings of docs/errata.md §2 on the bump: distance to Table 4 and Controller I's peak changes",
              ["delay acts on", "MR damper", "mean |ln(ours/paper)| of 12 peaks", "passive a_b peak [m/s²]",
               "CI a_b change [%]", "CI deflection change [%]", "CI tyre change [%]"])
    for (r, l), d in rep.bump_variants.items():
        m = d.metrics
        r = "current, ideal force actuator (no damper limits)" if r == "ideal" else r
        t.add(r, "beside c_s" if l == "parallel" else "replaces c_s", table_distance(m),
              m["passive"]["body_acc_peak_m_s2"],
              *(_pct(m["dd_smc"][_peak(q)], m["passive"][_peak(q)]) for q, *_ in _QUANT))
    return t


def _sweep_tables(rep) -> list[Table]:
    out = []
    for c, tab in (("dd_smc", "table5"), ("smc", "table6"), ("smith", "table7")):
        t = Table(f"{tab}_{c}", f"{tab.title().replace('Table', 'Table ')} — RMS against delay, {LABELS[c]} "
                  f"(random road, design delay = plant delay)",
                  ["delay [ms]", "a_b paper", "a_b ours", "ratio", "defl. paper [cm]", "defl. ours [cm]",
                   "ratio", "tyre paper [cm]", "tyre ours [cm]", "ratio", "status"])
        v = rep.sweep.values[c]
        pdl = PAPER["delay_sweep"]["delays_s"]
        for i, d in enumerate(rep.sweep.delays):
            j = int(np.argmin(np.abs(np.asarray(pdl) - d)))
            P = PAPER["delay_sweep"][c]
            row = [1000 * d]
            for key, scale in (("body_acc_rms_m_s2", 1), ("deflection_rms_m", 100), ("tire_deflection_rms_m", 100)):
                row += [P[key][j] * scale, v[key][i] * scale, ratio(v[key][i], P[key][j])]
            t.add(*row, v["status"][i])
        out.append(t)
    return out


def _random_table(rep) -> Table:
    t = Table("tables8_10_random", "Tables 8–10 (simulation column) — random road at 28 ms: paper | ours | ratio",
              ["controller", "a_b RMS paper [m/s²]", "ours", "ratio", "defl. RMS paper [cm]", "ours", "ratio",
               "tyre load RMS paper [kN]", "ours", "ratio"])
    for c in ("dd_smc", "smc", "smith"):
        P, m = PAPER["random"][c], rep.random.metrics[c]
        t.add(LABELS[c], P["body_acc_rms_m_s2"], m["body_acc_rms_m_s2"], ratio(m["body_acc_rms_m_s2"], P["body_acc_rms_m_s2"]),
              100 * P["deflection_rms_m"], 100 * m["deflection_rms_m"], ratio(m["deflection_rms_m"], P["deflection_rms_m"]),
              P["tire_load_rms_N"] / 1000, m["tire_load_rms_N"] / 1000, ratio(m["tire_load_rms_N"], P["tire_load_rms_N"]))
    return t


def _peak_table(rep) -> Table:
    t = Table("fig12_first_peak", "Fig. 12 — first-order peak of |a_b/z_r| against passive at 28 ms",
              ["controller", "peak gain ours [1/s²]", "at [Hz]", "change ours [%]", "change paper [%]"])
    m = rep.random.metrics
    for c in PAPER_CONTROLLERS:
        p = PAPER["first_peak_change_fraction"].get(c)
        t.add(LABELS[c], m[c]["first_peak_gain_per_s2"], m[c]["first_peak_frequency_hz"],
              _pct(m[c]["first_peak_gain_per_s2"], m["passive"]["first_peak_gain_per_s2"]), None if p is None else 100 * p)
    return t


def _roads_table(rep) -> Table:
    t = Table("random_road_models", "Eq. 22 as printed against the ISO-scaled road (28 ms): which matches the paper's magnitudes",
              ["controller", "a_b RMS paper", "ISO-scaled", "Eq. 22", "defl. RMS paper [cm]", "ISO-scaled", "Eq. 22"])
    for c in ("dd_smc", "smc", "smith"):
        P = PAPER["random"][c]
        t.add(LABELS[c], P["body_acc_rms_m_s2"], rep.random.metrics[c]["body_acc_rms_m_s2"],
              rep.random_eq22.metrics[c]["body_acc_rms_m_s2"], 100 * P["deflection_rms_m"],
              100 * rep.random.metrics[c]["deflection_rms_m"], 100 * rep.random_eq22.metrics[c]["deflection_rms_m"])
    return t


def _baselines_replace_table(rep) -> Table:
    t = Table("baselines_mr_replacing_cs",
              "Every controller at 28 ms on the random road with the MR damper replacing c_s",
              ["controller", "a_b RMS [m/s²]", "Wk-weighted a_w [m/s²]", "defl. RMS [cm]", "tyre load RMS [N]",
               "a_b RMS vs passive [%]"])
    m = rep.random_replace.metrics
    for c in rep.random_replace.controllers:
        t.add(LABELS.get(c, c), m[c]["body_acc_rms_m_s2"], m[c]["body_acc_weighted_rms_m_s2"], 100 * m[c]["deflection_rms_m"],
              m[c]["tire_load_rms_N"], _pct(m[c]["body_acc_rms_m_s2"], m["passive"]["body_acc_rms_m_s2"]))
    return t


def _baselines_table(rep) -> Table:
    t = Table("baselines", "Every controller at 28 ms: bump peaks and random-road RMS, ISO 2631-1 comfort",
              ["controller", "bump a_b peak [m/s²]", "bump defl. peak [cm]", "bump tyre peak [cm]",
               "random a_b RMS [m/s²]", "Wk-weighted a_w [m/s²]", "comfort (ISO 2631-1 Annex C)",
               "defl. RMS [cm]", "tyre load RMS [N]"])
    for c in rep.bump.controllers:
        b, r = rep.bump.metrics[c], rep.random.metrics[c]
        t.add(LABELS.get(c, c), b["body_acc_peak_m_s2"], 100 * b["deflection_peak_m"], 100 * b["tire_deflection_peak_m"],
              r["body_acc_rms_m_s2"], r["body_acc_weighted_rms_m_s2"], r["comfort_class"], 100 * r["deflection_rms_m"],
              r["tire_load_rms_N"])
    return t


def _critical_table(rep) -> Table | None:
    crit = rep.critical
    if not crit:
        return None
    rows = crit.get("rows") if isinstance(crit, dict) else crit
    t = Table("critical_delay", "Critical delay: paper LMI, repaired LMIs, exact margins, simulated degradation",
              ["quantity", "method", "ours [ms]", "paper [ms]", "status", "note"])
    if isinstance(rows, list):
        for r in rows:
            v = r.get("ours_ms")
            if r.get("delay_independent"):
                v = "∞ (delay-independent)"
            elif r.get("status") == "whole_scan" and v is not None:
                v = f"≥ {v:.4g} (scan end)"
            t.add(r.get("quantity"), r.get("method"), v, r.get("paper_ms"), r.get("status"), r.get("note", ""))
    from ..experiments.delay_sweep import degradation_delay
    for sweep, how in ((rep.sweep, "MR damper"), (rep.sweep_ideal, "ideal force actuator")):
        for c in ("dd_smc", "smc", "smith"):
            d = degradation_delay(sweep, c)
            t.add(f"simulated degradation, {LABELS[c]}, {how}",
                  "first swept delay with a_b RMS > 1.5 × its 0 ms value",
                  None if d is None else 1000 * d, 32.4 if c == "dd_smc" else None,
                  "none" if d is None else "ok", "none within the swept delays" if d is None else "")
    return t


def _damper_tables(rep) -> list[Table]:
    dm = rep.damper_model
    if dm is None:
        return []
    t = Table("tables1_2_response", "Tables 1–2 — 95 % response time: paper | timed from the model",
              ["coil current [A]", "paper t95 [ms]", "model t95 [ms]", "ratio", "status"])
    for s in dm.steps:
        p, o = s["paper_t95_s"], s["model_t95_s"]
        t.add(f"{s['from_current_A']:g} to {s['to_current_A']:g}", None if p is None else 1e3 * p,
              None if o is None else 1e3 * o, ratio(o, p), s["status"])
    t.note = ("The model is Eq. 1–2 driven by an asymmetric first-order lag with T = t95 / ln 20 per step; "
              "the record is timed by the same code as a rig record (`damper response`).")
    f = Table("table3_sigmoid_forces", "Sigmoid model (Eq. 2, Table 3) at each current",
              ["current [A]", "F0 [N]", "C0 [N·s/m]", "peak force, 25 mm 1 Hz sine [N]"])
    for r in dm.forces:
        f.add(r["current_A"], r["F0_N"], r["C0_Ns_per_m"], r["peak_force_N"])
    return [t, f]


def _at_limits(rep, controller: str) -> float:
    """Fraction of the bump run with the applied current at 0 A or at I_max."""
    current = rep.bump.series[controller]["current_applied"]
    i_max = rep.setup.damper.max_current
    return float(np.mean((current <= 1e-9) | (current >= i_max - 1e-9)))


def _loop_margins_text(rep) -> str:
    """The exact margins of the controllers' loops, from the critical-delay data."""
    rows = (rep.critical or {}).get("rows", []) if isinstance(rep.critical, dict) else []
    parts = []
    for r in rows:
        q = r.get("quantity", "")
        if q.startswith("exact margin of the loop") and "rightmost" not in r.get("method", ""):
            name = q.split(":", 1)[-1].strip()
            value = ("delay-independent" if r.get("delay_independent") else
                     "–" if r.get("ours_ms") is None else f"{r['ours_ms']:.1f} ms")
            parts.append(f"{name}: {value}")
    return "; ".join(parts) if parts else "not computed"


def quoted_numbers(setup) -> dict:
    """Every physics number the report's prose quotes, computed from ``setup``'s
    vehicle and damper (Eq. 1-4, Eq. 11, Eq. 21), never typed in.

    Keys: ``HB`` (H·B with the corrected B and the paper's H), ``HE_N_per_m``
    (H·E), ``feedforward_N_per_m`` ((H·B)⁻¹·H·E, the Eq. 11 road feed-forward),
    ``bump_height_m`` and ``feedforward_on_bump_N`` (on the Eq. 21 bump),
    ``max_damper_force_N`` (Eq. 1-2 at I_max and 1 m/s, as the simulator
    applies it), ``F0_at_0A_N`` and ``C0_at_0A_Ns_per_m`` (Eq. 2 at 0 A),
    ``f0_N``, ``road_term`` (the Eq. 12 road term (I − B(H·B)⁻¹H)·E, 4 values)
    and ``road_term_body_m_s2_per_m`` (its body-acceleration entry).
    """
    from ..control.smc import PAPER_H
    from ..damper import sigmoid_force
    from ..model import state_space
    from ..roads import Bump

    ss = state_space(setup.vehicle)
    H = np.asarray(PAPER_H, dtype=float)[None, :]
    hb = (H @ ss.B).item()
    he = (H @ ss.E).item()
    ff = he / hb
    term = ((np.eye(4) - ss.B @ H / hb) @ ss.E).ravel()
    d = setup.damper
    height = Bump().height
    return {"HB": hb, "HE_N_per_m": he, "feedforward_N_per_m": ff, "bump_height_m": height,
            "feedforward_on_bump_N": ff * height,
            "max_damper_force_N": float(sigmoid_force(d.max_current, 0.0, 1.0, d.plant_array())),
            "max_current_A": d.max_current, "F0_at_0A_N": d.c1, "C0_at_0A_Ns_per_m": d.c2,
            "f0_N": d.f0, "road_term": term.tolist(), "road_term_body_m_s2_per_m": float(term[2])}


def _kn(value: float) -> str:
    return f"{abs(value) / 1000:.3g} kN"


def saturation_text(setup) -> str:
    """The saturation sentence of the bump finding, with ``setup``'s numbers."""
    q = quoted_numbers(setup)
    return ("Eq. 11's feed-forward (H·B)⁻¹·H·E·z_r asks for about "
            f"{_kn(q['feedforward_N_per_m'])} per metre of road (H·B = {q['HB']:.6g}, "
            f"H·E = {q['HE_N_per_m']:.6g} N/m), about {_kn(q['feedforward_on_bump_N'])} on the "
            f"{100 * q['bump_height_m']:g} cm bump, while the damper gives at most about "
            f"{_kn(q['max_damper_force_N'])} at {q['max_current_A']:g} A and 1 m/s (docs/errata.md §4).")


def readings_text(setup) -> str:
    """The 'Readings used' list, from ``setup``."""
    from ..experiments.random_road import PAPER_G0, PAPER_SPEED

    q = quoted_numbers(setup)
    d = setup.damper
    road = (f"ISO-scaled filtered white noise, G_q(n0) = {PAPER_G0:g} m³ (class B), v = {PAPER_SPEED:g} m/s"
            if setup.random_road == "iso" else "Eq. 22 as printed")
    offset = ("absorbed in the static equilibrium as a preload, so a car at rest stays at rest"
              if d.offset == "preload" else "acting as Eq. 1 prints it")
    return (f"- Corrected B = [0, 0, −1/m_b, −(1/m_b + 1/m_t)] and D = −1/m_b (docs/errata.md §1); with it "
            f"H·B = {q['HB']:.6g} for this vehicle (m_b = {setup.vehicle.sprung_mass:g} kg, "
            f"m_t = {setup.vehicle.unsprung_mass:g} kg).\n"
            f"- Table 3's 'F0 = 6.99' is read as the offset force f0 (here f0 = {d.f0:g} N), {offset}; "
            "F0 and C0 follow Eq. 2 (docs/errata.md §2).\n"
            f"- The delay acts on the **{setup.reading}** (main reading); the MR damper is "
            f"**{'beside c_s, as Eq. 3 writes it' if setup.layout == 'parallel' else 'in place of c_s'}**. "
            "All four combinations, and an ideal force actuator, are run on the bump (table below).\n"
            "- Controller I, II and Smith share the base law of Eq. 5–11 with the paper's H, K, α, β, μ; "
            "the design delay equals the plant delay (28 ms on the bump and random road).\n"
            f"- Random road: **{road}** for the comparison tables; Eq. 22 as printed is run as well "
            "(it has 1/n0² = 100× the PSD, docs/errata.md §6).\n"
            "- Adjustment time: from the bump's start until the response stays within ±5 % of its peak.\n")


def _sliding_mode_road_term(setup) -> str:
    """Eq. 12 drops a road term; compute it from Eq. 4 and Eq. 11 for ``setup``'s vehicle."""
    q = quoted_numbers(setup)
    term = q["road_term"]
    v = setup.vehicle
    return ("**Eq. 12 omits a road term.** Substituting Eq. 11 into Eq. 4 gives "
            "dX = A X + B K X(t−τ) + B(H·B)⁻¹H·E (z_r(t) − z_r(t−τ)) + (I − B(H·B)⁻¹H) E z_r(t) − B(H·B)⁻¹(α sat + β s)(t−τ); "
            "the road term "
            f"is [{', '.join(f'{x:.4g}' for x in term)}]·z_r with the paper's H — a body acceleration of "
            f"k_t/(m_b + m_t) = {v.tire_stiffness / (v.sprung_mass + v.unsprung_mass):.1f} m/s² per metre of "
            f"road, about {q['bump_height_m'] * q['road_term_body_m_s2_per_m']:.0f} m/s² on the "
            f"{100 * q['bump_height_m']:g} cm bump. The equivalent control puts the whole car on the tyre "
            "spring; Eq. 12 as printed keeps only a delayed difference, E (z_r(t) − z_r(t−τ)).\n")


def _figures(rep, fig: Path) -> list[Path]:
    b, tv, r = rep.bump, rep.time_varying, rep.random
    paper4 = {c: b.series[c] for c in PAPER_CONTROLLERS}
    out = [
        figures.time_series(fig / "fig06_bump_body_acc.png", b.time, paper4, "body_acceleration",
                            "sprung mass acceleration [m/s²]", "Fig. 6 — bump, 28 ms"),
        figures.time_series(fig / "fig07_bump_deflection.png", b.time, paper4, "suspension_deflection",
                            "suspension deflection [cm]", "Fig. 7 — bump, 28 ms", scale=100),
        figures.time_series(fig / "fig08_bump_tire.png", b.time, paper4, "tire_deflection",
                            "tyre deflection [cm]", "Fig. 8 — bump, 28 ms", scale=100),
        figures.time_series(fig / "fig10_time_varying_body_acc.png", tv.time,
                            {c: tv.series[c] for c in tv.controllers}, "body_acceleration",
                            "sprung mass acceleration [m/s²]", "Fig. 10 — bump, random delay ≤ 30 ms"),
        figures.time_series(fig / "fig11_random_body_acc.png", r.time, {c: r.series[c] for c in PAPER_CONTROLLERS},
                            "body_acceleration", "sprung mass acceleration [m/s²]",
                            "Fig. 11 — random road, 28 ms", t_max=5.0),
        figures.loglog_spectra(fig / "fig12_transfer_body_acc.png", {c: r.spectra[c] for c in PAPER_CONTROLLERS},
                               "f", "transfer", "|a_b / z_r| [1/s²]", "Fig. 12 — amplitude-frequency (H1)"),
        figures.time_series(fig / "fig13_random_deflection.png", r.time, {c: r.series[c] for c in PAPER_CONTROLLERS},
                            "suspension_deflection", "suspension deflection [cm]",
                            "Fig. 13 — random road, 28 ms", scale=100, t_max=5.0),
        figures.loglog_spectra(fig / "fig23_psd_body_acc.png", {c: r.spectra[c] for c in PAPER_CONTROLLERS},
                               "f_psd", "psd_body_acc", "PSD of a_b [(m/s²)²/Hz]", "Fig. 23 (simulated) — PSD of body acceleration"),
        figures.loglog_spectra(fig / "fig25_psd_tire_load.png", {c: r.spectra[c] for c in PAPER_CONTROLLERS},
                               "f_psd", "psd_tire_load", "PSD of tyre load [N²/Hz]", "Fig. 25 (simulated) — PSD of tyre dynamic load"),
        figures.time_series(fig / "baselines_bump_body_acc.png", b.time, b.series, "body_acceleration",
                            "sprung mass acceleration [m/s²]", "Every controller on the bump, 28 ms"),
    ]
    prof = tv.delay_profile
    tt = np.arange(prof.size) * rep.setup.control_dt
    if rep.damper_model is not None:
        out.append(figures.damper_step_response(fig / "fig04_damper_step_response.png", rep.damper_model))
        out.append(figures.damper_characteristics(fig / "fig05_damper_force_velocity_displacement.png",
                                                  rep.damper_model))
    out.append(figures.curves(fig / "fig09_delay_profile.png", tt, {"delay": prof}, "time [s]", "delay [ms]",
                              "Fig. 9 — random time-varying delay", yscale=1000))
    pd_ = PAPER["delay_sweep"]
    for q, label, unit, scale, num in (("body_acc_rms_m_s2", "sprung mass acceleration RMS", "m/s²", 1, 14),
                                        ("deflection_rms_m", "suspension deflection RMS", "cm", 100, 15),
                                        ("tire_deflection_rms_m", "tyre deflection RMS", "cm", 100, 16)):
        ys = {c: rep.sweep.values[c][q] for c in rep.sweep.values}
        paper = {c: (pd_["delays_s"], pd_[c][q]) for c in ys}
        stem = q.rsplit("_rms_", 1)[0] + "_rms"   # figure names without the unit suffix
        out.append(figures.curves(fig / f"fig{num}_{stem}_vs_delay.png", rep.sweep.delays, ys, "delay [ms]",
                                  f"{label} [{unit}]", f"Fig. {num} — RMS against delay", paper=paper,
                                  xscale=1000, yscale=scale))
    ys = {c: rep.sweep_ideal.values[c]["body_acc_rms_m_s2"] for c in rep.sweep_ideal.values}
    out.append(figures.curves(fig / "fig14b_body_acc_rms_vs_delay_ideal_actuator.png", rep.sweep_ideal.delays, ys,
                              "delay [ms]", "sprung mass acceleration RMS [m/s²]",
                              "RMS against delay with an ideal force actuator", paper={
                                  c: (pd_["delays_s"], pd_[c]["body_acc_rms_m_s2"]) for c in ys}, xscale=1000))
    return out


def write_report(rep, out: Path) -> dict:
    """Write every artefact of ``rep`` under ``out``; returns paths by kind."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = rep.results_json()
    _write_text((out / "results.json"), dump_json(doc, indent=1))
    tables = [_bump_table(rep), _relative_table(rep), _variants_table(rep), *_sweep_tables(rep),
              _random_table(rep), _peak_table(rep), _roads_table(rep), _baselines_table(rep),
              _baselines_replace_table(rep)]
    crit = _critical_table(rep)
    if crit is not None:
        tables.append(crit)
    tables += _damper_tables(rep)
    csvs = [t.write_csv(out / "tables") for t in tables]
    figs = _figures(rep, out / "figures")
    text = _markdown(rep, {t.name: t for t in tables}, figs, out)
    if getattr(rep, "control_benchmark", None) is not None:
        from .control_benchmark import render_control_benchmark
        section, cb_figs, cb_csvs = render_control_benchmark(rep.control_benchmark, out)
        text, figs, csvs = text + "\n" + section, figs + cb_figs, csvs + cb_csvs
    _write_text((out / "report.md"), text)
    return {"results": out / "results.json", "tables": csvs, "figures": figs, "report": out / "report.md"}


def _markdown(rep, T: dict, figs: list[Path], out: Path) -> str:
    m = rep.bump.metrics
    var = {k: table_distance(d.metrics) for k, d in rep.bump_variants.items() if k[0] != "ideal"}
    ideal = rep.bump_variants.get(("ideal", "parallel"))
    best = min(var, key=var.get)
    fig = lambda name: f"![{name}](figures/{name})\n"  # noqa: E731
    s = []
    s.append("# mrsuspension — reproduction of Zhu et al. (2022), Section V\n")
    s.append(f"Generated by `mrsuspension reproduce{' --quick' if rep.quick else ''}` "
             f"(engine: {rep.setup.engine}, plant step {rep.setup.dt * 1e3:g} ms, controller sample "
             f"{rep.setup.control_dt * 1e3:g} ms). Every number below is simulated from the paper's setup as "
             "printed (Table 3, Eq. 1–11, 21, 22) with the errata of docs/errata.md applied; nothing is tuned to the "
             "paper's results. Each table shows the paper's value, ours, and ours/paper.\n")
    if rep.setup.damper != SigmoidDamper() or rep.setup.vehicle != Vehicle():
        s.append(f"> **Non-default setup**: damper {rep.setup.damper.to_dict()}, vehicle "
                 f"{rep.setup.vehicle.to_dict()}; every physics number below is computed for it. The "
                 "critical-delay table uses the paper's Table 3 car.\n")
    if rep.quick:
        s.append("> **Quick mode**: shorter records and a thinner delay grid than the full run; numbers are "
                 "indicative only.\n")
    s.append("## Readings used\n")
    s.append(readings_text(rep.setup))
    if "tables1_2_response" in T:
        s.append("## The damper alone (Section IV, Tables 1–3)\n")
        s.append(T["tables1_2_response"].markdown())
        s.append(T["table3_sigmoid_forces"].markdown())
        s.append(fig("fig04_damper_step_response.png") + fig("fig05_damper_force_velocity_displacement.png"))
    s.append("## Bump road (Table 4, Figs. 6–8)\n")
    s.append(T["table4_bump"].markdown())
    s.append(T["table4_relative"].markdown())
    s.append(T["readings_bump"].markdown())
    s.append(
        f"**Finding.** The reading closest to Table 4 is delay on the *{best[0]}* with the MR damper "
        f"*{'beside' if best[1] == 'parallel' else 'replacing'}* c_s (mean |ln ratio| {var[best]:.3f}). "
        f"Our passive car has a body-acceleration peak of {m['passive']['body_acc_peak_m_s2']:.2f} m/s² against the "
        f"paper's {PAPER['bump']['passive']['body_acc_peak_m_s2']:g} m/s²: the passive car on Eq. 21 is a linear system whose response is exact "
        "(tests/test_simulate.py checks it against scipy.signal.lsim), so Table 4's passive row cannot come "
        "from Table 3 and Eq. 21 as printed. Controller I's peak change against passive is "
        f"{_pct(m['dd_smc']['body_acc_peak_m_s2'], m['passive']['body_acc_peak_m_s2']):+.1f} % (paper text "
        f"{100 * PAPER['bump_peak_change_text_fraction']['dd_smc']['body_acc']:+.2f} %). "
        "The reason is saturation: " + saturation_text(rep.setup) + " The applied current sits at 0 A or at I_max for "
        f"{100 * _at_limits(rep, 'dd_smc'):.1f} % of the run (Controller I; Controller II "
        f"{100 * _at_limits(rep, 'smc'):.1f} %, Smith {100 * _at_limits(rep, 'smith'):.1f} %), so the three "
        "differ far less than the paper shows. We report this as found and do not rescale gains.\n")
    if ideal is not None:
        im = ideal.metrics
        s.append(
            "**The law itself.** With an ideal force actuator (no damper limits, same 28 ms delay) Controller I's "
            f"body-acceleration peak is {im['dd_smc']['body_acc_peak_m_s2']:.1f} m/s² against passive "
            f"{im['passive']['body_acc_peak_m_s2']:.2f} m/s²: with the printed H, K, α, β and μ the sliding-mode law "
            "(Eq. 11) does not isolate the body even without saturation, because its road feed-forward "
            "(H·B)⁻¹·H·E·z_r pushes the body along with the road. The saturated damper is what keeps the "
            "semi-active Controller I close to passive.\n")
        s.append(_sliding_mode_road_term(rep.setup))
    s.append(fig("fig06_bump_body_acc.png") + fig("fig07_bump_deflection.png") + fig("fig08_bump_tire.png"))
    s.append("## Time-varying delay (Figs. 9–10)\n")
    tvm = rep.time_varying.metrics
    s.append("Random delay, uniform on [0, 30 ms] and redrawn every 10 ms; controllers designed for 28 ms. "
             "Body-acceleration peaks: " + ", ".join(f"{LABELS[c]} {tvm[c]['body_acc_peak_m_s2']:.2f} m/s²"
                                                     for c in rep.time_varying.controllers) + ".\n")
    s.append(fig("fig09_delay_profile.png") + fig("fig10_time_varying_body_acc.png"))
    s.append("## Random road (Figs. 11–13, Tables 8–10)\n")
    s.append(T["tables8_10_random"].markdown())
    s.append(T["fig12_first_peak"].markdown())
    s.append(T["random_road_models"].markdown())
    s.append("Eq. 22 as printed lacks the factor n0 = 0.1 m⁻¹ of the standard model, so its amplitudes are 10× "
             "the ISO-scaled road's; the ISO-scaled road gives the paper's magnitudes (a_b RMS of order 0.5 m/s², "
             "deflection RMS below 1 cm), Eq. 22 as printed does not.\n")
    s.append(fig("fig11_random_body_acc.png") + fig("fig12_transfer_body_acc.png") + fig("fig13_random_deflection.png"))
    s.append("## RMS against delay (Tables 5–7, Figs. 14–16)\n")
    for name in ("table5_dd_smc", "table6_smc", "table7_smith"):
        s.append(T[name].markdown())
    s.append("At 0 ms the three controllers coincide exactly (same base law, empty compensator window, "
             "zero prediction horizon), as Tables 5–7 do. The paper's sharp rise beyond 30 ms is not reproduced "
             "where the current is saturated: the damper's semi-active limits bound the force whatever the "
             "law asks for, so a delayed command mostly changes *when* the damper switches.\n")
    ideal = rep.sweep_ideal.values
    s.append("**Why the semi-active loop cannot blow up, and where the paper's pattern does appear.** The MR "
             "damper only dissipates (F·Δv ≥ 0 at every step, tested), so with the passive car it can never "
             "make the loop unstable, whatever the delay: the sharp rise of Tables 5–7 beyond 30 ms cannot "
             "come from the semi-active system as modelled. With an ideal force actuator (same law, same "
             "delay, no damper limits) the pattern appears: Controller II's a_b RMS grows from "
             f"{ideal['smc']['body_acc_rms_m_s2'][0]:.2f} at 0 ms to {ideal['smc']['body_acc_rms_m_s2'][-1]:.2f} m/s² at "
             f"{1000 * rep.sweep_ideal.delays[-1]:.0f} ms, while Controller I stays within "
             f"{np.nanmin(ideal['dd_smc']['body_acc_rms_m_s2']):.2f}–{np.nanmax(ideal['dd_smc']['body_acc_rms_m_s2']):.2f} m/s² and Smith within "
             f"{np.nanmin(ideal['smith']['body_acc_rms_m_s2']):.2f}–{np.nanmax(ideal['smith']['body_acc_rms_m_s2']):.2f} m/s². This agrees with the exact "
             f"delay margins of the linearised loops in the critical-delay table ({_loop_margins_text(rep)}). "
             "The absolute levels are several times passive, as the bump section explains.\n")
    s.append(fig("fig14b_body_acc_rms_vs_delay_ideal_actuator.png"))
    s.append(fig("fig14_body_acc_rms_vs_delay.png") + fig("fig15_deflection_rms_vs_delay.png")
             + fig("fig16_tire_deflection_rms_vs_delay.png"))
    s.append("## Power spectral densities (simulated counterparts of Figs. 23 and 25)\n")
    s.append(fig("fig23_psd_body_acc.png") + fig("fig25_psd_tire_load.png"))
    s.append("## Where the paper's controller stands among the usual semi-active laws\n")
    s.append(T["baselines"].markdown())
    pr = rep.random.metrics
    better = [LABELS.get(c, c) for c in rep.random.controllers
              if c != "passive" and pr[c]["body_acc_rms_m_s2"] < pr["passive"]["body_acc_rms_m_s2"]]
    s.append("With c_s kept beside the MR damper (Eq. 3), every semi-active law *adds* damping to the passive "
             f"car — at 0 A the damper still gives C0(0) = c2 = {rep.setup.damper.c2:g} N·s/m and a pre-yield force "
             f"F0(0) = c1 = {rep.setup.damper.c1:g} N. On this road "
             + ("every law lowers suspension deflection and tyre load against passive, but " if all(
                 pr[c]["deflection_rms_m"] < pr["passive"]["deflection_rms_m"] and
                 pr[c]["tire_load_rms_N"] < pr["passive"]["tire_load_rms_N"]
                 for c in rep.random.controllers if c != "passive") else "")
             + ("no law beats passive on body acceleration. " if not better else
                f"only {', '.join(better)} beat(s) passive on body acceleration. ")
             + "With the MR damper replacing c_s the usual trade-off appears:\n")
    s.append(T["baselines_mr_replacing_cs"].markdown())
    s.append(fig("baselines_bump_body_acc.png"))
    if "critical_delay" in T:
        s.append("## Critical delay\n")
        s.append(T["critical_delay"].markdown())
        s.append("The passive quarter car is stable on its own, so the LMI 'critical delay' of Eq. 12 measures "
                 "the criterion's conservatism; the exact margins come from the characteristic equation "
                 "(docs/errata.md §5).\n")
    s.append("## Files\n")
    s.append("- `results.json` — machine-readable results (SI units), the paper's numbers under `paper`, "
             "readings under `readings`.\n- `tables/*.csv` — every table above.\n- `figures/*.png`.\n")
    s.append(f"\nRun times [s]: {json.dumps(rep.timings)}\n")
    return "\n".join(s)
