"""Report pieces of the optimal-control benchmark: the bound's gap table and the
frequency-domain figure, as plain data (:func:`bound_section`,
:func:`frequency_section`) and their rendering (:func:`gap_markdown`,
:func:`frequency_figure`, :func:`bound_figure`, :func:`write_optimal_section`)."""
from __future__ import annotations

from .._files import write_text as _write_text

from pathlib import Path

import numpy as np

__all__ = ["bound_section", "frequency_section", "gap_markdown", "frequency_figure", "bound_figure",
           "reproduce_optimal",
           "write_optimal_section"]


def _bound_scenario(road: str, speed: float, seed: int, delay: float, layout: str):
    from ..params import Actuator
    from ..roads import make_road
    from ..simulate import Scenario
    return Scenario(road=make_road(road, speed=speed, seed=seed), passive_damping=layout == "parallel",
                    actuator=Actuator(delay=delay, max_delay=max(0.1, delay + 0.01)))


def prepare_bound_section(*, road: str = "iso-B", speed: float = 20.0, seed: int = 100, t_end: float = 2.0,
                          delay: float = 0.028, layout: str = "replace", weights: str = "body_acc=1",
                          starts=None, engine: str | None = None) -> float:
    """Compile :func:`bound_section`'s NLP into the disk cache without simulating
    (:func:`mrsuspension.optimal.bound.prepare_bound`): ``reproduce`` runs it while the
    simulator's kernel compiles. Returns its wall time [s]. ``starts`` and ``engine``
    are accepted (the arguments are :func:`bound_kwargs`') and not used: the NLP does not
    depend on them."""
    from ..optimal.bound import prepare_bound
    return prepare_bound(_bound_scenario(road, speed, seed, delay, layout), t_end=t_end, weights=weights)


def bound_section(*, road: str = "iso-B", speed: float = 20.0, seed: int = 100, t_end: float = 2.0,
                  delay: float = 0.028, layout: str = "replace", weights: str = "body_acc=1",
                  controllers=None, starts=None, engine: str | None = None, progress=None) -> dict:
    """The bound and the gap table on one record (layout replace, 28 ms by default), as plain data.

    ``starts``: the bound's starts (:func:`mrsuspension.optimal.bound.optimal_bound`; its
    default starts when None); ``controllers``: the gap table's.

    Returns
    -------
    dict
        ``bound`` (:meth:`BoundResult.to_dict`), ``replay`` (:meth:`ReplayCheck.to_dict`),
        ``gap`` (rows of :func:`mrsuspension.optimal.bound.gap_table`, the bound's
        RMS taken from the replay), ``time``/``current`` (the commanded history),
        ``record`` (road, speed, seed, t_end_s, delay_s, layout).
    """
    from ..optimal.bound import gap_table, optimal_bound, replay
    sc = _bound_scenario(road, speed, seed, delay, layout)
    res = optimal_bound(sc, t_end=t_end, weights=weights, starts=starts, engine=engine, progress=progress)
    check = replay(res, engine=engine)
    rows = gap_table(res, controllers, reference=check.metrics, engine=engine)
    return {"bound": res.to_dict(), "replay": check.to_dict(), "gap": rows,
            "time": res.time.tolist(), "current": res.current.tolist(),
            "record": {"road": road, "speed_m_s": speed, "seed": seed, "t_end_s": t_end,
                       "delay_s": delay, "layout": layout}}


def frequency_section(controllers=("passive", "skyhook", "clipped_lqr", "pred_lqr"),
                      delays=(0.0, 0.028), *, engine: str | None = None, **kw) -> dict:
    """The frequency benchmark as plain data (:meth:`FrequencyBenchmark.to_dict`)."""
    from ..control import controller_names
    from ..optimal.freq import frequency_benchmark
    names = [c for c in controllers if c in controller_names()]
    return frequency_benchmark(names, delays, engine=engine, **kw).to_dict()


def gap_markdown(section: dict) -> str:
    """The gap table of :func:`bound_section` as a Markdown table (numbers from the data)."""
    b, rec, rep = section["bound"], section["record"], section["replay"]
    names = [s["name"] for s in b["starts"]]
    from ..optimal.bound import DEFAULT_STARTS
    more = [n for n in DEFAULT_STARTS if n not in names]
    starts = (f"from the {names[0]} start" if len(names) == 1
              else f"best of {len(names)} starts ({', '.join(names)})")
    if more:
        starts += f"; `mrsuspension bound` also solves from {', '.join(more)} by default"
    lines = [f"Bound ({b['label']}, {b.get('solver', 'ipopt').upper()} {b['status']}, {starts}, "
             f"{b['iterations']} iterations) on {rec['road']} at {rec['speed_m_s']:g} m/s, seed "
             f"{rec['seed']}, {rec['t_end_s']:g} s, layout {rec['layout']}, delay "
             f"{1000 * rec['delay_s']:g} ms: a_b RMS {b['body_acc_rms_m_s2']:.4f} m/s^2 in the "
             f"transcription, {rep['metrics']['body_acc_rms_m_s2']:.4f} m/s^2 replayed "
             f"({rep['message']}).", "",
             "| controller | car | a_b RMS [m/s^2] | gap a_b | tyre load RMS [N] | deflection RMS [mm] | status |",
             "|---|---|---|---|---|---|---|"]
    for r in section["gap"]:
        g = r.get("gap_body_acc_rms_m_s2")
        lines.append(f"| {r['controller']} | {r['car']} | {r['body_acc_rms_m_s2']:.4f} | "
                     f"{'n/a' if g is None else f'{g:+.3f}'} | {r['tire_load_rms_N']:.1f} | "
                     f"{1000 * r['deflection_rms_m']:.2f} | {r['status']} |")
    return "\n".join(lines) + "\n"


def frequency_figure(bench, path) -> Path:
    """Gains of every controller per delay (two rows: a_b and F_t), log-log.

    ``bench`` is a :class:`~mrsuspension.optimal.freq.FrequencyBenchmark` or its ``to_dict()``.
    """
    from .figures import plt, save_figure  # matplotlib (Agg) on first use
    doc = bench if isinstance(bench, dict) else bench.to_dict()
    f = np.asarray(doc["frequencies_hz"])
    ctrls = doc["controllers"]
    delays = list(next(iter(ctrls.values())).keys())
    fig, axes = plt.subplots(2, len(delays), figsize=(5.5 * len(delays), 7), squeeze=False, sharex=True)
    for j, dk in enumerate(delays):
        for c, per in ctrls.items():
            d = per[dk]
            axes[0, j].loglog(f, d["body_acc_gain_1_s2"], lw=1.2, label=c)
            axes[1, j].loglog(f, d["tire_load_gain_N_m"], lw=1.2, label=c)
        b = (doc.get("bound") or {}).get(dk)
        if b:
            # Only the frequencies whose replay matched the transcription within 1 %.
            ok = np.asarray(b["replay_ok"], dtype=bool)
            fb = np.asarray(b["frequencies_hz"])[ok]
            axes[0, j].loglog(fb, np.asarray(b["bound_body_acc_gain_1_s2"])[ok], "ko--", lw=1.2,
                              label="optimal bound (a_b weight)")
            axes[1, j].loglog(fb, np.asarray(b["bound_tire_load_gain_N_m"])[ok], "ko--", lw=1.2,
                              label="optimal bound (a_b weight)")
        axes[0, j].set_title(f"delay {dk}")
        axes[0, j].set_ylabel("|a_b| / |z_r| [1/s²]")
        axes[1, j].set_ylabel("|F_t| / |z_r| [N/m]")
        axes[1, j].set_xlabel("frequency [Hz]")
        for ax in axes[:, j]:
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    return save_figure(fig, path)


def bound_figure(section: dict, path) -> Path:
    """The bound's commanded current against time."""
    from .figures import plt, save_figure  # matplotlib (Agg) on first use
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.plot(section["time"], section["current"], lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("commanded current [A]")
    ax.set_title("clairvoyant optimal current (best found)")
    return save_figure(fig, path)


def write_optimal_section(out, *, bound: dict | None = None, frequency: dict | None = None) -> dict:
    """Write ``optimal.md``, ``optimal.json`` and the figures into ``out``; returns the paths.

    ``bound`` from :func:`bound_section`, ``frequency`` from :func:`frequency_section`
    (either may be None). This is the one call ``reproduce`` makes.
    """
    from .._jsonutil import dumps as dump_json
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict = {}
    md = ["## The clairvoyant optimal bound and the frequency-domain benchmark", ""]
    if bound is not None:
        paths["bound_figure"] = str(bound_figure(bound, out / "figures" / "optimal_current.png"))
        md += [gap_markdown(bound), "", "gap = controller a_b RMS / bound a_b RMS - 1 (both from the "
               "simulator; the passive car has c_s alone and no MR damper). The bound is a local "
               "optimum of a non-convex NLP (best found over the starts listed in optimal.json).", ""]
    if frequency is not None:
        paths["frequency_figure"] = str(frequency_figure(frequency, out / "figures" / "frequency_gains.png"))
        md += ["| controller | delay | comfort index | road-holding index |", "|---|---|---|---|"]
        for c, per in frequency["controllers"].items():
            for dk, d in per.items():
                md.append(f"| {c} | {dk} | {d['comfort_index']:+.3f} | {d['road_holding_index']:+.3f} |")
        s = frequency["settings"]
        md += ["", f"Indices: band integrals of the squared gains over {s['comfort_band_hz']} Hz "
               f"(comfort) and {s['road_holding_band_hz']} Hz (road holding); {s['normalisation']}.", ""]
        if s.get("method"):
            ref = (f", the soft / hard references after {s['reference_settle_s']:g} s"
                   if s.get("reference_settle_s") not in (None, s["settle_s"]) else "")
            md += [f"Gains from the RMS over {s['method']} after a settle of {s['settle_s']:g} s{ref}, "
                   f"started from {'the linear periodic state' if s.get('start') == 'periodic' else 'rest'}.", ""]
    _write_text((out / "optimal.md"), "\n".join(md))
    _write_text((out / "optimal.json"), dump_json({"bound": bound, "frequency": frequency}, indent=1))
    paths["markdown"] = str(out / "optimal.md")
    paths["json"] = str(out / "optimal.json")
    return paths


#: The step labels of the bound and the frequency benchmark in ``reproduce``'s resume store.
BOUND_STEP = "clairvoyant optimal bound"
FREQUENCY_STEP = "frequency-domain benchmark"
#: The bound's starts in ``reproduce``: skyhook's history alone. On the training records
#: (ISO B, 20 m/s, 28 ms, replace, 5 s, seeds 0-9; ``python benchmarks/bench_optimal.py
#: starts 5 alone``, 2026-12-18) it ended between 0.19 % below and 0.26 % above the best of
#: the default two starts (:data:`mrsuspension.optimal.bound.DEFAULT_STARTS`; alone it sets
#: the cost's scale j_ref itself, so IPOPT takes another path), in about half their CPU
#: time. ``mrsuspension bound`` keeps both: there they run side by side on two cores, so the
#: second costs no wall time, but in ``reproduce`` every core is busy and it would cost its
#: whole solve.
REPRODUCE_STARTS = ("skyhook",)


def bound_kwargs(quick: bool, engine: str | None) -> dict:
    """The arguments of :func:`bound_section` in ``reproduce``."""
    return dict(t_end=0.5 if quick else 5.0, starts=REPRODUCE_STARTS, engine=engine)


def frequency_kwargs(quick: bool, engine: str | None) -> dict:
    """The arguments of :func:`frequency_section` in ``reproduce`` (``quick``: 8
    frequencies, 1 s settles)."""
    kw = dict(settle=1.0, reference_settle=1.0, frequencies=np.array([0.5, 1.0, 1.5, 2.5, 4.0, 7.0, 12.0, 20.0])) \
        if quick else {}
    return dict(engine=engine, **kw)


def reproduce_optimal(out, *, quick: bool = False, engine: str | None = None, progress=None,
                      store=None, bound_step=None, frequency_step=None) -> dict:
    """The one call ``reproduce`` makes: the bound and gap table on ISO-B (seed 100, 20 m/s,
    layout replace, 28 ms) and the frequency benchmark at 0 and 28 ms, written by
    :func:`write_optimal_section` into ``out``. ``quick``: a 0.5 s record and 8 frequencies
    (1 s settles).
    ``store`` (:class:`mrsuspension.experiments.resume.StepStore`) keeps and reloads both steps;
    ``bound_step`` and ``frequency_step`` (optional) return (bound, seconds) and
    (frequency benchmark, seconds) instead of computing them here (the results of a
    background process)."""
    from ..experiments.resume import StepStore
    store = store or StepStore(None, {})
    # The frequency benchmark first: with the bound in a background process it runs
    # while the bound finishes, instead of after waiting for it.
    if frequency_step is not None:
        frequency = store.run(FREQUENCY_STEP, frequency_step, timed=True)
    else:
        frequency = store.run(FREQUENCY_STEP, lambda: frequency_section(**frequency_kwargs(quick, engine)))
    if bound_step is not None:
        bound = store.run(BOUND_STEP, bound_step, timed=True)
    else:
        bound = store.run(BOUND_STEP, lambda: bound_section(**bound_kwargs(quick, engine), progress=progress))
    return write_optimal_section(out, bound=bound, frequency=frequency)
