"""``sweep-report``: what a sweep found, and the parameters that reproduce it.

For a sweep directory this writes, under ``DIR/report`` by default:

* ``axis-<key>.png`` -- each kept metric against each axis: every finished
  scenario as a dot, the mean per level (or per quantile bin of a
  distribution axis) as a line, diverged runs as red crosses on the axis;
* ``sensitivity.png`` and a table -- the main-effect index of every axis for
  every metric (below), axes ranked by it;
* the worst-case scenarios of each metric (highest values; all metrics here
  are "lower is better") and every diverged run, each with a one-scenario
  study file ``reproduce/scenario-<i>.toml`` that ``mrsuspension sweep``
  runs to give that very row again;
* ``report.md`` (for people) and ``report.json`` (for programs).

Sensitivity
-----------
The main-effect index of axis X for metric Y is the share of the variance
of Y explained by X alone, ``S = Var(E[Y | X]) / Var(Y)``, estimated by
grouping the finished, non-diverged rows by the level of X (grid axes and any
axis with at most 12 distinct values) or by 10 equal-count quantile bins
(distribution axes). On a full grid it is the first-order variance share of
an analysis of variance (the first-order Sobol index of the grid's discrete
design); with bins it is biased up by about (bins - 1) / n from noise, which
the table states. Spearman's rank correlation gives the sign of the trend.
Links (``same_as``) follow their axis and are not ranked separately.
"""
from __future__ import annotations

from .._files import write_text as _write_text, save_figure_atomic as _save_figure_atomic

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import ParameterError
from .._jsonutil import clean, dumps
from .store import read_results
from .study import METRIC_UNITS, Study, load_study, study_to_toml

__all__ = ["make_report", "SweepReport", "main_effect", "null_reason", "MAX_LEVELS", "N_BINS"]

#: Axes with at most this many distinct values are grouped by value, others binned.
MAX_LEVELS = 12
#: Quantile bins of a continuous axis.
N_BINS = 10
#: At most this many reproduction files for diverged runs.
MAX_DIVERGED_FILES = 50


def _groups(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group labels (0..g-1) and a representative x per group."""
    uniq = np.unique(x)
    if uniq.size <= MAX_LEVELS or x.dtype.kind not in "fiu":
        labels = np.searchsorted(uniq, x)
        return labels, uniq
    edges = np.quantile(x.astype(float), np.linspace(0, 1, N_BINS + 1))
    labels = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, N_BINS - 1)
    centers = np.array([np.median(x[labels == g]) if np.any(labels == g) else np.nan
                        for g in range(N_BINS)])
    return labels, centers


def main_effect(x: np.ndarray, y: np.ndarray) -> float:
    """Main-effect index ``Var(E[y | x]) / Var(y)`` with the grouping of the module docstring.

    Returns NaN when ``y`` is constant (up to round-off) or fewer than two groups exist
    (:func:`null_reason` says which).
    """
    x = np.asarray(x)
    y = np.asarray(y, dtype=float)
    if y.size < 2:
        return math.nan
    total = float(np.sum((y - y.mean()) ** 2))
    labels, _ = _groups(x)
    if _constant(y) or np.unique(labels).size < 2:
        return math.nan
    between = 0.0
    for g in np.unique(labels):
        sel = labels == g
        between += sel.sum() * (y[sel].mean() - y.mean()) ** 2
    return float(between / total)


def _constant(y: np.ndarray) -> bool:
    """Whether ``y`` is one value up to round-off (a spread of 1e-12 of its size): its
    variance shares would be ratios of round-off."""
    y = np.asarray(y, dtype=float)
    return y.size < 2 or float(np.ptp(y)) <= 1e-12 * float(np.max(np.abs(y)))


def null_reason(x: np.ndarray, y: np.ndarray) -> str | None:
    """Why :func:`main_effect` (or the rank correlation) of axis values ``x`` for metric
    values ``y`` is undefined; None when both are defined."""
    x = np.asarray(x)
    if np.asarray(y).size < 2:
        return "fewer than 2 finished, non-diverged runs"
    if np.unique(x).size < 2:
        return "the axis takes one value in the finished, non-diverged runs"
    if _constant(y):
        return ("the metric is the same in every finished, non-diverged run: no axis changes it "
                "(e.g. an actuator axis under the passive controller)")
    if x.dtype.kind not in "fiub":
        return "the axis is not numeric: no rank correlation"
    return None


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    if x.dtype.kind not in "fiub" or np.unique(x).size < 2 or _constant(y):
        return math.nan
    from scipy.stats import spearmanr
    return float(spearmanr(x.astype(float), y).statistic)


@dataclass(frozen=True)
class SweepReport:
    """Paths and findings of a report (see the module docstring).

    Attributes
    ----------
    success : bool
    status : {"complete", "partial"}
        Whether every scenario of the study is in the table.
    message : str
    directory, out : Path
    markdown, json_path : Path
    figures : tuple of Path
    n_rows, n_scenarios, n_diverged : int
    metric : str
        The metric that ranks the headline worst cases.
    ranking : list of dict
        Axes ranked by main effect on ``metric``: key, S, spearman (and ``note``, why,
        when S or spearman is null: :func:`null_reason`).
    sensitivity : dict
        metric -> axis key -> {"S", "spearman"[, "note"]}.
    worst : dict
        metric -> list of rows (highest first).
    diverged : list of dict
        Every diverged row.
    """

    success: bool
    status: str
    message: str
    directory: Path
    out: Path
    markdown: Path
    json_path: Path
    figures: tuple
    n_rows: int
    n_scenarios: int
    n_diverged: int
    metric: str
    ranking: list
    sensitivity: dict
    worst: dict
    diverged: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"success": self.success, "status": self.status, "message": self.message,
                "directory": str(self.directory), "report": str(self.markdown),
                "json": str(self.json_path), "figures": [str(f) for f in self.figures],
                "n_rows": self.n_rows, "n_scenarios": self.n_scenarios,
                "n_diverged": self.n_diverged, "metric": self.metric, "ranking": self.ranking,
                "worst": self.worst.get(self.metric, []), "diverged": self.diverged}


_clean = clean


def _fmt(v: Any) -> str:
    if v is None:
        return "--"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def make_report(directory: str | Path, *, out: str | Path | None = None, metric: str | None = None,
                top: int = 5, plots: bool = True) -> SweepReport:
    """Write the report of a sweep directory (complete or not).

    Parameters
    ----------
    directory : path
        Written by :func:`mrsuspension.sweep.run_sweep`.
    out : path, optional
        Report directory; default ``directory / "report"``.
    metric : str, optional
        The headline metric; default ``body_acc_rms_m_s2`` when kept, else the
        first kept metric.
    top : int
        Worst cases listed per metric.
    plots : bool
        Write the figures (matplotlib).

    Raises
    ------
    ValueError
        For an unknown ``metric`` or a study file that no longer matches the
        manifest.
    FileNotFoundError
        When ``directory`` holds no sweep or no finished chunk.
    """
    directory = Path(directory)
    table, manifest = read_results(directory)
    study = load_study(directory / "study.toml")
    if study.digest != manifest["study_sha256"]:
        raise ParameterError(f"{directory / 'study.toml'} does not match the sweep's manifest")
    if isinstance(top, bool) or not isinstance(top, int) or top < 1:
        raise ParameterError(f"`top` must be a positive integer (got {top!r})")
    metrics = list(study.metrics)
    if metric is None:
        metric = "body_acc_rms_m_s2" if "body_acc_rms_m_s2" in metrics else metrics[0]
    if metric not in metrics:
        raise ParameterError(f"`metric` {metric!r} is not in this sweep; it kept {', '.join(metrics)}")
    out = Path(out) if out is not None else directory / "report"
    out.mkdir(parents=True, exist_ok=True)
    repro_dir = out / "reproduce"
    repro_dir.mkdir(exist_ok=True)

    cols = {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}
    n = table.num_rows
    status = np.asarray(cols["status"], dtype=object)
    ok = status == "ok"
    axis_keys = [a.key for a in study.axes]
    ranked_axes = [a for a in study.axes if a.mode != "link" and np.unique(cols[a.key]).size > 1]

    def row_dict(i: int) -> dict:
        d = {"scenario": int(cols["scenario"][i])}
        d.update({k: _clean(cols[k][i]) for k in axis_keys})
        d.update({m: _clean(cols[m][i]) for m in metrics})
        d["status"] = str(status[i])
        d["diverged_at_s"] = _clean(cols["diverged_at_s"][i])
        return d

    def reproduce(i: int) -> str:
        row = {k: cols[k][i] for k in ["scenario", *axis_keys]}
        conf = study.scenario_config(row)
        conf["study"]["engine"] = manifest["engine"]
        path = repro_dir / f"scenario-{int(cols['scenario'][i])}.toml"
        header = (f"# Reproduces scenario {int(cols['scenario'][i])} of sweep {study.name!r} "
                  f"({directory}):\n#   mrsuspension sweep {path.name} --out <dir>\n")
        _write_text(path, header + study_to_toml(conf), encoding="utf-8")
        return str(path)

    # sensitivity
    sensitivity: dict[str, dict] = {}
    for m in metrics:
        y = np.asarray(cols[m], dtype=float)[ok]
        sensitivity[m] = {}
        for a in ranked_axes:
            entry = {"S": _clean(main_effect(cols[a.key][ok], y)),
                     "spearman": _clean(_spearman(cols[a.key][ok], y))}
            if entry["S"] is None or entry["spearman"] is None:     # say why it is null
                entry["note"] = null_reason(cols[a.key][ok], y)
            sensitivity[m][a.key] = entry
    ranking = sorted(({"axis": k, **v} for k, v in sensitivity[metric].items()),
                     key=lambda r: -1.0 if r["S"] is None else -r["S"])

    # worst cases and diverged runs
    worst: dict[str, list] = {}
    idx_ok = np.flatnonzero(ok)
    for m in metrics:
        y = np.asarray(cols[m], dtype=float)[idx_ok]
        order = idx_ok[np.argsort(-y, kind="stable")[:top]]
        worst[m] = [row_dict(i) for i in order]
    for r in worst[metric]:
        r["reproduce"] = reproduce(int(np.flatnonzero(cols["scenario"] == r["scenario"])[0]))
    div_idx = np.flatnonzero(~ok)
    diverged = []
    for j, i in enumerate(div_idx):
        r = row_dict(i)
        if j < MAX_DIVERGED_FILES:
            r["reproduce"] = reproduce(i)
        diverged.append(r)

    figures: list[Path] = []
    if plots and n:
        figures = _plots(study, cols, ok, metrics, ranked_axes, sensitivity, metric, out)

    complete = n == manifest["n_scenarios"]
    state = "complete" if complete else "partial"
    summary = {m: {"min": _clean(np.min(cols[m][ok])) if ok.any() else None,
                   "median": _clean(np.median(cols[m][ok])) if ok.any() else None,
                   "max": _clean(np.max(cols[m][ok])) if ok.any() else None} for m in metrics}

    md = out / "report.md"
    _write_text(md, _markdown(study, manifest, directory, n, state, metric, metrics, summary, ranking,
                            sensitivity, ranked_axes, worst, diverged, figures, out, top),
                  encoding="utf-8")
    js = out / "report.json"
    _write_text(js, dumps({"study": study.name, "state": state, "n_rows": n,
                              "n_scenarios": manifest["n_scenarios"], "engine": manifest["engine"],
                              "metric": metric, "summary": summary, "ranking": ranking,
                              "sensitivity": sensitivity, "worst": worst, "diverged": diverged,
                              "figures": [str(f) for f in figures]}, indent=1),
                  encoding="utf-8")
    return SweepReport(
        success=True, status=state,
        message=f"{n} of {manifest['n_scenarios']} scenarios, {len(diverged)} diverged; report in {md}",
        directory=directory, out=out, markdown=md, json_path=js, figures=tuple(figures), n_rows=n,
        n_scenarios=manifest["n_scenarios"], n_diverged=len(diverged), metric=metric,
        ranking=ranking, sensitivity=sensitivity, worst=worst, diverged=diverged)


def _label(key: str, unit: str = "") -> str:
    return f"{key} [{unit}]" if unit else key


def _plots(study: Study, cols: dict, ok: np.ndarray, metrics: Sequence[str], axes, sensitivity,
           metric: str, out: Path) -> list[Path]:
    from matplotlib.figure import Figure

    paths = []
    for a in axes:
        x_all = cols[a.key]
        numeric = x_all.dtype.kind in "fiu"
        if numeric:
            x_plot = x_all.astype(float)
            ticks = None
        else:
            cats = list(dict.fromkeys(str(v) for v in x_all))
            x_plot = np.array([cats.index(str(v)) for v in x_all], dtype=float)
            ticks = cats
        fig = Figure(figsize=(6.4, 2.2 * len(metrics) + 0.6), layout="constrained")
        axs = fig.subplots(len(metrics), 1, sharex=True, squeeze=False)[:, 0]
        for ax, m in zip(axs, metrics):
            y = np.asarray(cols[m], dtype=float)
            ax.plot(x_plot[ok], y[ok], "o", ms=3, alpha=0.45, color="C0", label="scenario")
            if ok.sum() > 1:
                labels, _ = _groups(x_all[ok])
                g = np.unique(labels)
                xs = np.array([np.mean(x_plot[ok][labels == k]) for k in g])
                ys = np.array([np.mean(y[ok][labels == k]) for k in g])
                order = np.argsort(xs)
                ax.plot(xs[order], ys[order], "-", color="C1", lw=1.8, label="mean")
            if (~ok).any():
                ax.plot(x_plot[~ok], np.full((~ok).sum(), np.nanmin(y[ok]) if ok.any() else 0.0),
                        "x", color="red", ms=7, label="diverged")
            s = sensitivity[m][a.key]["S"]
            ax.set_ylabel(_label(m, METRIC_UNITS[m]), fontsize=8)
            ax.set_title(f"{m}: S = {s:.2f}" if s is not None else m, fontsize=8, loc="left")
            ax.grid(alpha=0.3)
        axs[0].legend(fontsize=7, loc="best")
        axs[-1].set_xlabel(_label(a.key, a.unit))
        if ticks is not None:
            axs[-1].set_xticks(range(len(ticks)), ticks)
        fig.suptitle(f"{study.name}: metrics against {a.key}", fontsize=10)
        p = out / f"axis-{a.key.replace('.', '_')}.png"
        _save_figure_atomic(fig, p, dpi=110)
        paths.append(p)
    if axes:
        fig = Figure(figsize=(6.4, 0.5 * len(axes) * len(metrics) ** 0.5 + 1.8), layout="constrained")
        ax = fig.subplots()
        keys = [a.key for a in axes]
        width = 0.8 / len(metrics)
        for j, m in enumerate(metrics):
            vals = [sensitivity[m][k]["S"] or 0.0 for k in keys]
            ax.barh(np.arange(len(keys)) + j * width, vals, height=width, label=m)
        ax.set_yticks(np.arange(len(keys)) + 0.4 - width / 2, keys)
        ax.set_xlabel("main-effect index S = Var(E[Y|X]) / Var(Y)")
        ax.set_xlim(0, 1)
        ax.legend(fontsize=7)
        ax.invert_yaxis()
        fig.suptitle(f"{study.name}: sensitivity", fontsize=10)
        p = out / "sensitivity.png"
        _save_figure_atomic(fig, p, dpi=110)
        paths.append(p)
    return paths


def _markdown(study, manifest, directory, n, state, metric, metrics, summary, ranking, sensitivity,
              axes, worst, diverged, figures, out, top) -> str:
    L = [f"# Sweep report: {study.name}", ""]
    if study.description:
        L += [study.description, ""]
    L += [f"- directory: `{directory}`",
          f"- rows: {n} of {manifest['n_scenarios']} scenarios ({state})",
          f"- engine: {manifest['engine']}; t_end = {study.t_end:g} s, dt = {study.dt:g} s, "
          f"control_dt = {study.control_dt:g} s",
          f"- diverged runs: {len(diverged)}", ""]
    if state != "complete":
        L += ["> The sweep is not finished: these are the chunks written so far. "
              "Resume it with `mrsuspension sweep STUDY --out DIR --resume`.", ""]
    L += ["## Metrics (non-diverged runs)", "", "| metric | unit | min | median | max |",
          "|---|---|---|---|---|"]
    for m in metrics:
        s = summary[m]
        L.append(f"| {m} | {METRIC_UNITS[m]} | {_fmt(s['min'])} | {_fmt(s['median'])} | {_fmt(s['max'])} |")
    L += ["", f"## Sensitivity ranking for {metric}", "",
          "Main-effect index S = Var(E[Y|X]) / Var(Y) (share of the variance explained by the axis "
          f"alone; axes with more than {MAX_LEVELS} distinct values are cut into {N_BINS} quantile "
          f"bins, which adds about {N_BINS - 1}/n of noise), and Spearman's rank correlation.", "",
          "| rank | axis | S | Spearman |", "|---|---|---|---|"]
    for i, r in enumerate(ranking, 1):
        L.append(f"| {i} | {r['axis']} | {_fmt(r['S'])} | {_fmt(r['spearman'])} |")
    notes = [f"- {r['axis']}: {r['note']}" for r in ranking if r.get("note")]
    if notes:
        L += ["", "-- (undefined):", "", *notes]
    if len(metrics) > 1 and axes:
        L += ["", "All metrics (S):", "", "| axis | " + " | ".join(metrics) + " |",
              "|---" * (len(metrics) + 1) + "|"]
        for a in axes:
            L.append(f"| {a.key} | " + " | ".join(_fmt(sensitivity[m][a.key]["S"]) for m in metrics) + " |")
    keys = [a.key for a in study.axes]
    L += ["", f"## Worst cases by {metric} (top {top})", "",
          "| scenario | " + " | ".join(keys) + f" | {metric} | reproduce |",
          "|---" * (len(keys) + 3) + "|"]
    for r in worst[metric]:
        rel = Path(r["reproduce"]).relative_to(out)
        L.append(f"| {r['scenario']} | " + " | ".join(_fmt(r[k]) for k in keys)
                 + f" | {_fmt(r[metric])} | [{rel}]({rel}) |")
    others = [m for m in metrics if m != metric]
    if others:
        L += ["", "Worst scenario of each other metric:", "",
              "| metric | scenario | " + " | ".join(keys) + " | value |", "|---" * (len(keys) + 3) + "|"]
        for m in others:
            if worst[m]:
                r = worst[m][0]
                L.append(f"| {m} | {r['scenario']} | " + " | ".join(_fmt(r[k]) for k in keys)
                         + f" | {_fmt(r[m])} |")
    L += ["", "## Diverged runs", ""]
    if not diverged:
        L.append("None: every scenario stayed finite and bounded.")
    else:
        L += ["| scenario | " + " | ".join(keys) + " | diverged at [s] | reproduce |",
              "|---" * (len(keys) + 3) + "|"]
        for r in diverged:
            rep = r.get("reproduce")
            link = f"[{Path(rep).relative_to(out)}]({Path(rep).relative_to(out)})" if rep else "--"
            L.append(f"| {r['scenario']} | " + " | ".join(_fmt(r[k]) for k in keys)
                     + f" | {_fmt(r['diverged_at_s'])} | {link} |")
    if figures:
        L += ["", "## Figures", ""]
        L += [f"![{f.stem}]({f.relative_to(out)})" for f in figures]
    L.append("")
    return "\n".join(L)
