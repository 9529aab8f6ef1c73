"""Figures of the reproduction (matplotlib, Agg): equivalents of the paper's
Figs. 6-16 and 23/25 that a simulation can produce."""
from __future__ import annotations

from .._files import save_figure_atomic as _save_figure_atomic

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["time_series", "curves", "loglog_spectra", "damper_step_response", "damper_characteristics"]

LABELS = {"passive": "passive", "dd_smc": "Controller I", "smc": "Controller II", "smith": "Smith",
          "skyhook": "skyhook", "skyhook_onoff": "on-off skyhook", "groundhook": "groundhook",
          "hybrid": "hybrid", "add": "ADD", "clipped_lqr": "clipped LQR"}


def save_figure(fig, path, dpi: int = 110) -> Path:
    """Lay out ``fig``, write it to ``path`` (its folder created) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    _save_figure_atomic(fig, path, dpi=dpi)
    plt.close(fig)
    return path


def time_series(path: Path, time, series: dict, key: str, ylabel: str, title: str, *,
                scale: float = 1.0, t_max: float | None = None) -> Path:
    """One signal of several controllers against time."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    mask = slice(None) if t_max is None else time <= t_max
    for name, s in series.items():
        ax.plot(time[mask], scale * s[key][mask], lw=0.9, label=LABELS.get(name, name))
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def curves(path: Path, x, ys: dict, xlabel: str, ylabel: str, title: str, *, paper: dict | None = None,
           xscale: float = 1.0, yscale: float = 1.0) -> Path:
    """Curves over a swept parameter, with the paper's points as markers."""
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    x = np.asarray(x) * xscale
    for name, y in ys.items():
        line, = ax.plot(x, np.asarray(y, dtype=float) * yscale, "-o", ms=3, label=f"{LABELS.get(name, name)} (ours)")
        if paper and name in paper:
            ax.plot(np.asarray(paper[name][0]) * xscale, np.asarray(paper[name][1]) * yscale, "x--",
                    color=line.get_color(), alpha=0.7, label=f"{LABELS.get(name, name)} (paper)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def loglog_spectra(path: Path, spectra: dict, fkey: str, key: str, ylabel: str, title: str, *,
                   fmax: float = 30.0, logy: bool = True) -> Path:
    """Spectra of several controllers (PSD or |H|) against frequency."""
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for name, s in spectra.items():
        f = s[fkey]
        m = (f > 0) & (f <= fmax)
        ax.plot(f[m], s[key][m], lw=0.9, label=LABELS.get(name, name))
    ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def damper_step_response(path: Path, data) -> Path:
    """Counterpart of the damper step test (Section IV): force against time around each
    current step, the 95 % time measured from the model marked beside Tables 1-2's."""
    steps = data.steps
    fig, axes = plt.subplots(2, max(1, len(steps) // 2), figsize=(10, 5), squeeze=False)
    for k, s in enumerate(steps):
        ax = axes[0 if s["direction"] == "rise" else 1, min(k // 2, axes.shape[1] - 1)]
        t0 = s["edge_time_s"]
        m = (data.time >= t0 - 0.03) & (data.time <= t0 + 0.08)
        ax.plot(1e3 * (data.time[m] - t0), data.force[m], lw=1.0, color="k")
        for t95, style, label in ((s["model_t95_s"], "-", "model t95"), (s["paper_t95_s"], "--", "Table t95")):
            if t95 is not None:
                ax.axvline(1e3 * t95, ls=style, color="C3" if style == "-" else "C0", lw=0.9,
                           label=f"{label} {1e3 * t95:.1f} ms")
        ax.set_title(f"{s['from_current_A']:g} → {s['to_current_A']:g} A", fontsize=9)
        ax.set_xlabel("time from the command edge [ms]", fontsize=8)
        ax.set_ylabel("damping force [N]", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    fig.suptitle("Damper response to current steps (model with Tables 1–2's 95 % times)", fontsize=10)
    return save_figure(fig, path)


def damper_characteristics(path: Path, data) -> Path:
    """Counterpart of the force characteristics: Eq. 1-2 with Table 3's parameters,
    force against velocity and against displacement at each current."""
    fig, (av, ax) = plt.subplots(1, 2, figsize=(10, 4))
    for c, loop in data.loops.items():
        av.plot(loop["velocity"], loop["force"], lw=1.0, label=f"{c:g} A")
        ax.plot(1e3 * loop["displacement"], loop["force"], lw=1.0, label=f"{c:g} A")
    av.set_xlabel("velocity [m/s]")
    ax.set_xlabel("displacement [mm]")
    for a in (av, ax):
        a.set_ylabel("damping force [N]")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle("Sigmoid model (Eq. 1–2, Table 3): 25 mm, 1 Hz sine", fontsize=10)
    return save_figure(fig, path)
