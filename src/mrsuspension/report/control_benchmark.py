"""Render the control benchmark (:mod:`mrsuspension.experiments.control_benchmark`):
a markdown section, a CSV table and the comfort / road-holding figure."""
from __future__ import annotations

import csv
from pathlib import Path

__all__ = ["render_control_benchmark", "fault_row", "fault_row_markdown"]

_LABEL = {"passive": "passive (c_s)", "passive_mr": "MR damper, best fixed current",
          "skyhook": "skyhook", "clipped_lqr": "clipped LQR", "sh_add": "mixed skyhook-ADD",
          "dd_smc": "Controller I (paper)", "dd_smc_comfort": "Controller I, comfort redesign",
          "pred_skyhook": "predicted skyhook", "pred_sh_add": "predicted skyhook-ADD",
          "pred_lqr": "predicted LQR", "pred_lqr_rh": "predicted LQR, road-holding weights"}


def _fmt(stat: dict, scale: float = 1.0, digits: int = 3) -> str:
    if stat["mean"] is None:
        return "diverged"
    return f"{scale * stat['mean']:.{digits}f} ± {scale * stat['std']:.{digits}f}"


def render_control_benchmark(data, out: Path) -> tuple[str, list[Path], list[Path]]:
    """Write ``tables/control_benchmark.csv`` and ``figures/control_tradeoff.png``
    under ``out``; return (markdown, figures, tables)."""
    tables_dir, fig_dir = out / "tables", out / "figures"
    tables_dir.mkdir(parents=True, exist_ok=True)
    fig_dir.mkdir(parents=True, exist_ok=True)
    csv_path = tables_dir / "control_benchmark.csv"
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["controller", "layout", "road", "delay_s", "n_ok", "n_seeds",
                    "body_acc_rms_m_s2_mean", "body_acc_rms_m_s2_std", "body_acc_weighted_rms_m_s2_mean",
                    "deflection_rms_m_mean", "tire_load_rms_N_mean", "tire_load_rms_N_std"])
        for r in data.rows:
            w.writerow([r["controller"], r["layout"], r["road"], r["delay_s"], r["n_ok"], r["n_seeds"],
                        r["body_acc_rms_m_s2"]["mean"], r["body_acc_rms_m_s2"]["std"],
                        r["body_acc_weighted_rms_m_s2"]["mean"], r["deflection_rms_m"]["mean"],
                        r["tire_load_rms_N"]["mean"], r["tire_load_rms_N"]["std"]])
    fig = _figure(data, fig_dir / "control_tradeoff.png")
    return _markdown(data), [fig], [csv_path]


def _figure(data, path: Path) -> Path:
    from .figures import plt, save_figure  # matplotlib (Agg) on first use

    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True)
    sweep = data.passive_sweep
    for ax, lay in zip(axes, ("replace", "parallel")):
        ax.plot([p["tire_load_rms_N"] for p in sweep], [p["body_acc_rms_m_s2"] for p in sweep], "k.-",
                label="passive, c_s swept")
        for p in sweep:
            ax.annotate(f"{p['damping_N_s_m']:.0f}", (p["tire_load_rms_N"], p["body_acc_rms_m_s2"]),
                        fontsize=6, xytext=(3, 3), textcoords="offset points")
        for k, c in enumerate(data.controllers):
            for delay, marker in ((0.0, "o"), (0.028, "s"), (0.045, "^")):
                r = data.row(c, lay, "iso-B@20", delay)
                if r["body_acc_rms_m_s2"]["mean"] is None:
                    continue
                ax.plot(r["tire_load_rms_N"]["mean"], r["body_acc_rms_m_s2"]["mean"], marker,
                        color=f"C{k % 10}", label=_LABEL.get(c, c) if delay == 0.028 else None,
                        alpha=1.0 if delay == 0.028 else 0.45)
        if "passive" in data.controllers:  # the reference every law is compared with
            r = data.row("passive", lay, "iso-B@20", 0.0)
            if r["body_acc_rms_m_s2"]["mean"] is not None:
                xy = (r["tire_load_rms_N"]["mean"], r["body_acc_rms_m_s2"]["mean"])
                ax.plot(*xy, "*", ms=16, mfc="none", mec="k", mew=1.5, zorder=5)
                ax.annotate("passive (Table 3 c_s)", xy, fontsize=8, fontweight="bold", xytext=(8, -12),
                            textcoords="offset points")
        ax.set_title(f"MR damper {'replacing' if lay == 'replace' else 'beside'} c_s — ISO B, 20 m/s "
                     "(o 0 ms, ■ 28 ms, ▲ 45 ms)", fontsize=9)
        ax.set_xlabel("tyre dynamic load RMS [N]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("body acceleration RMS [m/s²]")
    axes[1].legend(fontsize=7, loc="upper right")
    return save_figure(fig, path, dpi=120)


def _markdown(data) -> str:
    t = data.targets()
    best = t["best_delay_aware_law"]
    s = ["## Control benchmark: delay-aware semi-active laws", ""]
    s.append(f"Every controller on held-out road seeds {data.seeds[0]}–{data.seeds[-1]} "
             f"({len(data.seeds)} seeds, {data.t_end:g} s, metrics from {data.metrics_start:g} s), "
             "at 0, 28 and 45 ms of delay on the coil current, in both layouts, on ISO 8608 class B "
             "at 20 m/s and class C at 15 m/s (ISO-scaled filtered white noise). The tuned laws' "
             f"gains were set on seeds {data.training_seeds[0]}–{data.training_seeds[-1]} (ISO B, 20 m/s, "
             "28 ms, MR damper replacing c_s) and the best fixed current on the same training seeds "
             f"({data.fixed_current_A['replace']:g} A replacing c_s, {data.fixed_current_A['parallel']:g} A "
             "beside it). Values are mean ± standard deviation over the seeds. Every law reads the "
             "simulator's true state and road height (a simulation idealisation); the predictor laws use "
             "the road only through a filtered road-velocity estimate.")
    s.append("")
    s.append("**Physics first.** With the MR damper *beside* c_s (Eq. 3 as printed) its 0 A force "
             "(C0(0), F0(0) of Eq. 2) adds to c_s, so every semi-active law only adds damping to the "
             "passive car and none can beat passive on body acceleration: that layout is a floor, not "
             "a target. The comparison that means something is with the MR damper *replacing* c_s.")
    s.append("")
    for lay in ("replace", "parallel"):
        for road in ("iso-B@20", "iso-C@15"):
            s.append(f"### Layout {lay}, {road.replace('@', ' at ')} m/s")
            s.append("")
            s.append("| controller | delay [ms] | a_b RMS [m/s²] | Wk a_w [m/s²] | deflection RMS [cm] "
                     "| tyre load RMS [N] | delay cost at 28 ms |")
            s.append("|---|---:|---:|---:|---:|---:|---:|")
            for c in data.controllers:
                for d in (0.0, 0.028, 0.045):
                    r = data.row(c, lay, road, d)
                    cost = f"{100 * data.delay_cost(c, lay, road):+.1f} %" if d == 0.028 else ""
                    s.append(f"| {_LABEL.get(c, c)} | {1000 * d:.0f} | {_fmt(r['body_acc_rms_m_s2'])} | "
                             f"{_fmt(r['body_acc_weighted_rms_m_s2'])} | {_fmt(r['deflection_rms_m'], 100)} | "
                             f"{_fmt(r['tire_load_rms_N'], 1, 0)} | {cost} |")
            s.append("")
    s.append("### Bump (Eq. 21): body acceleration peak [m/s²]")
    s.append("")
    s.append("| controller | replace 0 ms | replace 28 ms | replace 45 ms | parallel 0 ms | parallel 28 ms "
             "| parallel 45 ms |")
    s.append("|---|---:|---:|---:|---:|---:|---:|")
    for c in data.controllers:
        cells = [f"{data.bump_peak(c, lay, d):.2f}" for lay in ("replace", "parallel") for d in (0.0, 0.028, 0.045)]
        s.append(f"| {_LABEL.get(c, c)} | " + " | ".join(cells) + " |")
    s.append("")
    s.append("With the MR damper replacing c_s, the bump's first peak of every soft law is set by the "
             "damper's 0 A force (the current is low while the body rises), so it measures the soft "
             "floor as much as the law.")
    s.append("")
    s.append("### Targets (layout replace, 28 ms, ISO B at 20 m/s, held-out seeds)")
    s.append("")
    s.append(f"Best delay-aware law by a_b RMS: **{_LABEL.get(best, best)}** (`{best}`).")
    s.append("")
    s.append("| target | goal | measured | met |")
    s.append("|---|---:|---:|:---:|")
    names = {"body_acc_rms_over_passive": "a_b RMS / passive",
             "body_acc_rms_over_skyhook": "a_b RMS / skyhook",
             "tire_load_rms_over_skyhook": "tyre-load RMS / skyhook",
             "bump_peak_over_passive": "bump a_b peak / passive",
             "delay_cost_28ms": "delay cost (28 ms vs 0 ms, a_b RMS)",
             "roadholding_tire_load_rms_over_passive": "road-holding variant: tyre-load RMS / passive",
             "roadholding_deflection_rms_over_passive": "road-holding variant: deflection RMS / passive",
             "roadholding_body_acc_rms_over_passive": "road-holding variant: a_b RMS / passive"}
    for k, label in names.items():
        s.append(f"| {label} | ≤ {t['goals'][k]:g} | {t[k]:.3f} | {'yes' if t['met'][k] else '**no**'} |")
        if k == "tire_load_rms_over_skyhook" and t.get("tire_load_rms_over_passive") is not None:
            # no goal against passive, but the tyre-load cost against passive is stated, not only against skyhook
            s.append(f"| tyre-load RMS / passive (no goal) | – | {t['tire_load_rms_over_passive']:.3f} | – |")
    s.append(f"| best law never worse than skyhook on a_b RMS, 0–45 ms | – | "
             f"{'holds' if t['best_never_worse_than_skyhook_0_45ms'] else 'fails'} | "
             f"{'yes' if t['best_never_worse_than_skyhook_0_45ms'] else '**no**'} |")
    s.append("")
    mg = data.comfort_smc_margins
    if mg:
        s.append(f"Controller I redesigned for comfort (`dd_smc_comfort`), linearised inside the boundary "
                 f"layer with an ideal force actuator: exact delay margin {1000 * mg['exact_margin_matched_s']:.1f} ms "
                 f"with the design delay following the plant delay, {1000 * mg['exact_margin_fixed_design_s']:.1f} ms "
                 f"with it fixed at {1000 * mg['design_delay_s']:.0f} ms; the Wirtinger LMI certifies "
                 + (f"{1000 * mg['wirtinger_certified_delay_s']:.1f} ms." if mg["wirtinger_certified_delay_s"]
                    else "no delay.")
                 + " With the semi-active damper the loop cannot go unstable (it only dissipates).")
        s.append("")
    s.append("![comfort vs road holding](figures/control_tradeoff.png)")
    s.append("")
    s.append("The star marks passive (c_s of Table 3), the reference of every ratio.")
    s.append("")
    s.extend(_tire_load_costs(data))
    s.extend(_robustness(data))
    s.extend(_fidelity(data))
    s.append("Why the delay still costs: the predictor integrates the nonlinear car and damper over the "
             "delay with the currents in flight and the lag (exact to rounding when the road's velocity "
             "is known, see tests/test_predict.py), but the road over the next 28 ms is not known: on an "
             "ISO road the height's velocity is nearly white, so the predicted stroke rate, on which the "
             "damper force and the semi-active clip depend, carries an error that no causal law removes. "
             "The paper's Controller I cannot recover the delay either: its compensator (Eq. 5-6) makes "
             "the sliding variable's dynamics free of the delay, not the car's; redesigned for comfort "
             "(H, K from the comfort LQR, road feed-forward off) it becomes the comfort LQR with the "
             "delay, and every reaching-law gain tried made it worse.")
    s.append("")
    return "\n".join(s)


def _ratio(v) -> str:
    return "–" if v is None else f"{v:.2f}"


def _tire_load_costs(data) -> list:
    load, travel = data.tire_load_costs(), data.travel_costs()
    roads = [road for road in load if road.startswith("iso")]
    s = ["### Tyre-load and travel cost of each law (layout replace, 28 ms)", "",
         "Tyre dynamic load RMS over passive's and over skyhook's (above 1: the law loads the tyre more, "
         "road holding is worse), and suspension deflection (travel) RMS over passive's (above 1: the law "
         "uses more of the travel, nearer the stops).", "",
         "| controller | " + " | ".join(f"{road}: load / passive | {road}: load / skyhook | {road}: travel / passive"
                                        for road in roads) + " |",
         "|---|" + "---:|---:|---:|" * len(roads)]
    for c in data.controllers:
        cells = []
        for road in roads:
            cells += [_ratio(load[road][c].get("over_passive")), _ratio(load[road][c].get("over_skyhook")),
                      _ratio(travel[road][c].get("over_passive"))]
        s.append(f"| {_LABEL.get(c, c)} | " + " | ".join(cells) + " |")
    s.append("")
    return s


def _robustness(data) -> list:
    rows = data.robustness
    if not rows:
        return []
    laws = list(dict.fromkeys(r["controller"] for r in rows))
    cases = list(dict.fromkeys(r["case"] for r in rows))
    get = {(r["case"], r["controller"]): r for r in rows}
    r0 = rows[0]
    s = [f"### Robustness to model mismatch ({r0['road'].replace('@', ' at ')} m/s, layout replace, "
         "held-out seeds)", "",
         "The plant departs from the model the laws are designed and predict with (Table 3 car, the "
         f"nominal damper, a {1000 * r0['design_delay_s']:.0f} ms design delay): a_b RMS [m/s²], "
         "in brackets over the same law on the nominal plant; tyre-load RMS [N].", "",
         "| plant | " + " | ".join(f"{_LABEL.get(c, c)} a_b | tyre load" for c in laws) + " |",
         "|---|" + "---:|---:|" * len(laws)]
    for case in cases:
        cells = []
        for c in laws:
            r = get[(case, c)]
            a = r["body_acc_rms_m_s2"]["mean"]
            cells.append("diverged" if a is None else f"{a:.3f} ({_ratio(r['body_acc_rms_over_nominal'])})")
            t = r["tire_load_rms_N"]["mean"]
            cells.append("–" if t is None else f"{t:.0f}")
        s.append(f"| {case} | " + " | ".join(cells) + " |")
    s.append("")
    return s


def _fidelity(data) -> list:
    rows = data.plant_fidelity
    if not rows:
        return []
    r0 = rows[0]
    st = r0["stops"]
    s = [f"### Plant fidelity: tyre contact and travel stops ({r0['road'].replace('@', ' at ')} m/s, "
         f"{1000 * r0['delay_s']:.0f} ms, layout replace, held-out seeds)", "",
         "The same laws with travel stops"
         + (f" (free travel {1000 * st['free_travel_compression_m']:.1f} mm in compression, "
            f"{1000 * st['free_travel_rebound_m']:.0f} mm in rebound, examples/stops.toml)" if st else "")
         + " under the linear tyre of Eq. 3 (it also pulls the wheel down) and the unilateral tyre "
           "(the wheel lifts off). Lift-off and stop contact are fractions of the measured time; "
           "the smallest total tyre force is over the seeds (negative: the linear tyre pulled).", "",
         "| controller | tyre | a_b RMS [m/s²] | tyre load RMS [N] | lift-off [%] | longest flight [ms] "
         "| min tyre force [N] | stop contact [%] | stop force peak [N] |",
         "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        if r["body_acc_rms_m_s2"]["mean"] is None:
            s.append(f"| {_LABEL.get(r['controller'], r['controller'])} | {r['tyre']} | diverged |||||||")
            continue
        s.append(f"| {_LABEL.get(r['controller'], r['controller'])} | {r['tyre']} | "
                 f"{_fmt(r['body_acc_rms_m_s2'])} | {_fmt(r['tire_load_rms_N'], 1, 0)} | "
                 f"{100 * r['lift_off_time_fraction']['mean']:.2f} | {1000 * r['longest_flight_s']['max']:.1f} | "
                 f"{r['tire_force_min_N']['min']:.0f} | {100 * r['stop_contact_time_fraction']['mean']:.2f} | "
                 f"{r['stop_force_peak_N']['max']:.0f} |")
    s.append("")
    uni = {r["controller"]: r["body_acc_rms_m_s2"]["mean"] for r in rows
           if r["tyre"] == "unilateral" and r["body_acc_rms_m_s2"]["mean"] is not None}
    if uni:
        order = sorted(uni, key=uni.get)
        s.append("Ranking on a_b RMS with the unilateral tyre and stops, as measured: "
                 + ", ".join(f"`{c}` {uni[c]:.3f}" for c in order) + " m/s².")
        s.append("")
    return s


def fault_row(sensing: dict, target: float) -> dict:
    """The benchmark's faulted row (``results.json``) from a
    :func:`mrsuspension.sensing.report.sensing_comparison` result run with
    ``faults``: its settings (the unfaulted reference is that result's
    estimated-state run), the fault schedule, the rows and the a_b target
    (faulted a_b RMS within ``target`` of the unfaulted, as a fraction)."""
    f = sensing["faults"]
    st = sensing["settings"]
    settings = {k: st[k] for k in ("road", "speed_m_s", "delay_s", "layout", "seeds", "t_end_s",
                                   "metrics_start_s", "dt_s", "control_dt_s", "observer", "engine_estimated")}
    settings["unfaulted_reference"] = "the estimated-state run of the sensing section (results.json: sensing)"
    ratios = [r["faulted_over_unfaulted"]["body_acc_rms"] for r in f["controllers"]]
    return {"settings": settings, "schedule": f["schedule"], "controllers": f["controllers"], "note": f["note"],
            "target": {"body_acc_rms_faulted_over_unfaulted_within_fraction": target,
                       "met": bool(all(abs(x - 1.0) <= target for x in ratios))}}


def fault_row_markdown(row: dict) -> str:
    """The report section of :func:`fault_row`."""
    st = row["settings"]
    ev = row["schedule"]["events"]
    n = lambda e: round(e["duration_s"] / st["control_dt_s"])  # noqa: E731 - samples of a fault
    what = "; ".join(f"{e['kind']} on {e['channel']} for {1000 * e['duration_s']:g} ms ({n(e)} samples) "
                     f"from {e['start_s']:g} s"
                     + (f", every {e['period_s']:g} s" if e["period_s"] else "")
                     + (f" (each delayed up to {e['jitter_s']:g} s)" if e["jitter_s"] else "") for e in ev)
    s = ["## Control benchmark: predicted LQR with sensor faults", ""]
    s.append(f"The law with estimated states (production sensor set; observer: {st['observer']}) and "
             f"sensor faults ({what}; at the {1000 * st['control_dt_s']:g} ms controller sample), beside the "
             "same law with estimated states and no faults. The unfaulted reference is the estimated-state run "
             "of the section above; the faulted runs share its batch, its roads and, per seed, its sensor "
             f"noise: {st['road']} at {st['speed_m_s']:g} m/s, {1000 * st['delay_s']:.0f} ms, layout "
             f"{st['layout']}, held-out seeds {st['seeds'][0]}–{st['seeds'][-1]}, {st['t_end_s']:g} s records "
             f"at a {1e3 * st['dt_s']:g} ms plant step, RMS from {st['metrics_start_s']:g} s (numpy engine). "
             "A dropped reading is not replaced: the observer predicts without its correction.")
    s.append("")
    s.append("| controller | run | a_b RMS [m/s²] | tyre-load RMS [N] | deflection RMS [mm] | "
             "body-acc. readings dropped | observer resets | fallback entries | time in fallback |")
    s.append("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in row["controllers"]:
        u, f, q, c = r["unfaulted"], r["faulted"], r["faulted_over_unfaulted"], r["counters_summed_over_seeds"]
        name = _LABEL.get(r["controller"], r["controller"])
        s.append(f"| {name} | no faults | {u['body_acc_rms_m_s2']:.4f} | {u['tire_load_rms_N']:.1f} | "
                 f"{1000 * u['deflection_rms_m']:.3f} | | | | |")
        dropped = sum(c[f"body_acc_{k}"] for k in ("nonfinite", "out_of_range", "rate", "stuck"))
        s.append(f"| {name} | faults | {f['body_acc_rms_m_s2']:.4f} | {f['tire_load_rms_N']:.1f} | "
                 f"{1000 * f['deflection_rms_m']:.3f} | {dropped} | {c['observer_resets']} | "
                 f"{c['fallback_entries']} | {100 * r['fallback_time_fraction']:.2f} % |")
        s.append(f"| {name} | faulted / unfaulted | {q['body_acc_rms']:.4f} | {q['tire_load_rms']:.4f} | "
                 f"{q['deflection_rms']:.4f} | | | | |")
    s.append("")
    t = row["target"]
    for r in row["controllers"]:
        q = r["faulted_over_unfaulted"]
        s.append(f"Target: a_b RMS with the faults within {100 * t['body_acc_rms_faulted_over_unfaulted_within_fraction']:g} % "
                 f"of the unfaulted run: {'met' if t['met'] else 'missed'} ({_LABEL.get(r['controller'], r['controller'])}: "
                 f"{100 * (q['body_acc_rms'] - 1):+.3f} % on the mean; per seed "
                 f"{100 * (q['body_acc_rms_per_seed_min'] - 1):+.3f} % to {100 * (q['body_acc_rms_per_seed_max'] - 1):+.3f} %). "
                 "Readings dropped, resets and fallback entries are summed over the seeds, over the whole record.")
    s.append("")
    return "\n".join(s)
