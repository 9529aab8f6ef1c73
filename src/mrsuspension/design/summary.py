"""The "critical delay" table of the report: plain data, no plotting.

:func:`critical_delay_table` puts the paper's LMI critical delay (32.4 ms)
beside the repaired LMIs of every criterion, the exact margin of Eq. 12 with
the paper's K and with our designed K, and the exact margins of the
linearised Controller I, Controller II and Smith loops
(:mod:`.loops`). The simulated degradation delay belongs to the sweep and is
added by the report.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..control.smc import PAPER_ALPHA, PAPER_BETA, PAPER_H, PAPER_K, PAPER_MU
from ..errors import InfeasibleDesignError
from ..model import StateSpace, state_space
from ._common import json_float
from .criteria import max_certified_delay
from .exact import DelayMarginResult, delay_margin
from .lmi import PAPER_CRITICAL_DELAY, critical_delay, design_gain
from .loops import controller_loop, controller_margin, eq12_loop
from .spectral import spectral_delay_margin

__all__ = ["critical_delay_table", "controller_margins", "PAPER_PARAMETERS"]

#: Section V: H, K, alpha, beta, mu of the paper.
PAPER_PARAMETERS = {"H": PAPER_H, "K": PAPER_K, "alpha": PAPER_ALPHA, "beta": PAPER_BETA,
                    "mu": PAPER_MU}


def _ms(x) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x) * 1e3


def _exact_row(name: str, method: str, r: DelayMarginResult, note: str = "") -> dict:
    return {"quantity": name, "method": method, "ours_ms": _ms(r.margin),
            "delay_independent": bool(r.delay_independent), "status": r.status,
            "omega_rad_s": json_float(r.margin_frequency),
            "paper_ms": None, "note": note}


def controller_margins(*, design_delay: float = 0.028, plant: StateSpace | None = None,
                       params: dict | None = None) -> dict:
    """Exact plant-delay margins of the three controllers' linearised loops.

    Returns a dict name -> :class:`.exact.DelayMarginResult`:
    ``dd_smc_matched`` (tau_d = tau), ``dd_smc_fixed`` (tau_d = ``design_delay``),
    ``smc``, ``smith_matched``, ``smith_fixed``.
    """
    p = dict(PAPER_PARAMETERS if params is None else params)
    out = {}
    out["dd_smc_matched"] = controller_margin("dd_smc", design_delay=None, plant=plant, **p)
    out["dd_smc_fixed"] = controller_margin("dd_smc", design_delay=design_delay, plant=plant, **p)
    out["smc"] = controller_margin("smc", plant=plant, **p)
    out["smith_matched"] = controller_margin("smith", design_delay=None, plant=plant, **p)
    out["smith_fixed"] = controller_margin("smith", design_delay=design_delay, plant=plant, **p)
    return out


def critical_delay_table(*, plant: StateSpace | None = None, design_delay: float = 0.028,
                         tau_max: float = 0.2, tol: float = 1e-4) -> dict:
    """Every critical delay and exact margin of the design module, as plain data.

    Parameters
    ----------
    plant : model.StateSpace, optional
        Eq. 4 (corrected B); Table 3 when omitted.
    design_delay : float
        tau_d [s] of the fixed-design-delay loops and of the Wirtinger design.
    tau_max : float
        Scan end of the LMI searches [s]; "whole_scan" rows are feasible up to it.
    tol : float
        Bisection tolerance [s] (0.1 ms).

    Returns
    -------
    dict
        ``rows``: list of dicts with ``quantity``, ``method``, ``ours_ms``
        (None = unbounded or not found, see ``status``), ``paper_ms``,
        ``status``, ``note``; ``gains``: the K vectors used; ``seconds``:
        wall time; ``sdp_solves``: total SDP solves.
    """
    t_start = time.perf_counter()
    plant = plant if plant is not None else state_space()
    rows = []
    solves = 0
    paper_ms = PAPER_CRITICAL_DELAY * 1e3
    rows.append({"quantity": "LMI critical delay (Eq. 20, gevp)", "method": "paper",
                 "ours_ms": None, "paper_ms": paper_ms, "status": "printed",
                 "delay_independent": False, "note": "Section V"})
    gains = {"paper": list(PAPER_K)}
    # synthesis: K free (Eq. 19-20 repaired; stronger criteria)
    for crit, label in (("paper", "repaired Eq. 19 (T = L), nominal"),
                        ("paper_eq18", "repaired Eq. 18 (T free, LT^-1L >= 2L - T), nominal"),
                        ("jensen", "Jensen (N = 0) synthesis, descriptor"),
                        ("wirtinger", "Wirtinger (N = 1) synthesis, descriptor")):
        r = critical_delay(criterion=crit, plant=plant, tau_max=tau_max, tol=tol)
        solves += r.stats.count
        note = "K free; " + ("feasible on the whole scan: K = 0 keeps Eq. 12 stable"
                             if r.status == "whole_scan" else "first boundary of the scan")
        rows.append({"quantity": "LMI critical delay, K designed", "method": label,
                     "ours_ms": r.delay_ms, "paper_ms": paper_ms, "status": r.status,
                     "delay_independent": False, "note": note,
                     "sdp_solves": r.stats.count})
        if crit == "paper" and r.K is not None:
            gains["eq19_at_critical"] = [float(k) for k in r.K]
    # analysis of the paper's K
    for crit, label in (("paper", "repaired Eq. 19, paper K"),
                        ("paper_eq18", "repaired Eq. 18, paper K")):
        r = critical_delay(criterion=crit, K=PAPER_K, plant=plant, tau_max=tau_max, tol=tol)
        solves += r.stats.count
        rows.append({"quantity": "LMI certified delay, paper K", "method": label,
                     "ours_ms": r.delay_ms, "paper_ms": paper_ms, "status": r.status,
                     "delay_independent": False, "note": "", "sdp_solves": r.stats.count})
    A, A1 = eq12_loop(PAPER_K, plant)
    for crit in ("jensen", "wirtinger", "bessel_legendre_2", "bessel_legendre_3"):
        r = max_certified_delay(A, A1, criterion=crit, h_max=tau_max, tol=tol, n_scan=4)
        solves += r.stats.count
        rows.append({"quantity": "LMI certified delay, paper K", "method": crit,
                     "ours_ms": _ms(r.delay), "paper_ms": paper_ms, "status": r.status,
                     "delay_independent": False,
                     "note": "certified up to the scan end" if r.status == "whole_scan" else "",
                     "sdp_solves": r.stats.count})
    # exact margins of Eq. 12
    rows.append(_exact_row("exact margin of Eq. 12", "Chen-Gu-Nett, paper K", delay_margin(A, A1)))
    if "eq19_at_critical" in gains:
        Kd = np.array(gains["eq19_at_critical"])
        rows.append(_exact_row("exact margin of Eq. 12", "Chen-Gu-Nett, K from Eq. 19 at its "
                               "critical delay", delay_margin(*eq12_loop(Kd, plant))))
    try:
        d = design_gain(design_delay, criterion="wirtinger", plant=plant)
        solves += d.stats.count
        gains["wirtinger_at_design_delay"] = [float(k) for k in d.K]
        rows.append(_exact_row("exact margin of Eq. 12",
                               f"Chen-Gu-Nett, K from Wirtinger at {design_delay * 1e3:g} ms",
                               d.exact))
    except InfeasibleDesignError as exc:
        rows.append({"quantity": "exact margin of Eq. 12", "method": "Wirtinger design",
                     "ours_ms": None, "paper_ms": None, "status": "infeasible",
                     "delay_independent": False, "note": str(exc)})
    # the controllers' linearised loops (paper parameters)
    cm = controller_margins(design_delay=design_delay, plant=plant)
    labels = {"dd_smc_matched": ("Controller I, tau_d = tau", "Chen-Gu-Nett"),
              "dd_smc_fixed": (f"Controller I, tau_d = {design_delay * 1e3:g} ms",
                               "exact channel margin"),
              "smc": ("Controller II", "Chen-Gu-Nett"),
              "smith_matched": ("Smith, tau_d = tau", "Chen-Gu-Nett (continuous predictor)"),
              "smith_fixed": (f"Smith, tau_d = {design_delay * 1e3:g} ms",
                              "exact channel margin (continuous predictor)")}
    for key, r in cm.items():
        q, m = labels[key]
        rows.append(_exact_row(f"exact margin of the loop: {q}", m, r,
                               "linearised inside the boundary layer, ideal actuator"))
    # independent cross-check of the fixed-tau_d Controller I margin by collocation
    p = PAPER_PARAMETERS

    def loop_at(tau):
        return controller_loop("dd_smc", design_delay=design_delay, plant_delay=tau,
                               plant=plant, **p).terms()

    sp = spectral_delay_margin(loop_at, tau_max, n_grid=11, tol=1e-6)
    rows.append({"quantity": f"exact margin of the loop: Controller I, tau_d = "
                             f"{design_delay * 1e3:g} ms", "method": "rightmost roots "
                 "(Breda-Maset-Vermiglio), cross-check", "ours_ms": _ms(sp.margin),
                 "paper_ms": None, "status": sp.status, "delay_independent": False,
                 "omega_rad_s": json_float(sp.omega), "note": "bisection to 1e-6 s"})
    return {"rows": rows, "gains": gains, "sdp_solves": solves,
            "elapsed_s": time.perf_counter() - t_start, "tau_max_ms": tau_max * 1e3,
            "tol_ms": tol * 1e3, "design_delay_ms": design_delay * 1e3}
