"""``mrsuspension design``: LMI gain, critical delay and exact margins (Section III).

``mrsuspension design --json [--criterion paper|paper_eq18|jensen|wirtinger] [--gamma G]``
prints the gain K and the critical delay from the LMI (each with its solver
status), the exact margin of the resulting Eq. 12 loop, the exact margins of
the linearised Controller I, Controller II and Smith loops with the paper's
parameters, and the paper's numbers beside ours. ``--table`` prints the
whole critical-delay table of the report instead.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ._args import dump_json

__all__ = ["register", "design_report"]


def _ms(x):
    return None if x is None or not math.isfinite(x) else 1e3 * float(x)


def _exact(r) -> dict:
    return {"margin_ms": _ms(r.margin), "delay_independent": bool(r.delay_independent),
            "status": r.status,
            "omega_rad_s": r.margin_frequency}


def design_report(*, criterion: str = "paper", gamma: float | None = None,
                  delay: float = 0.028, tau_max: float = 0.2, tol: float = 1e-4) -> dict:
    """The JSON document of ``mrsuspension design``."""
    # imported here: cvxpy is slow to import and every other subcommand would pay for it
    from ..control.smc import PAPER_K
    from ..design.criteria import max_certified_delay
    from ..design.exact import delay_margin
    from ..design.lmi import PAPER_CRITICAL_DELAY, critical_delay, design_gain
    from ..design.loops import eq12_loop
    from ..design.summary import controller_margins
    from ..errors import InfeasibleDesignError

    crit = critical_delay(criterion=criterion, gamma=gamma, tau_max=tau_max, tol=tol)
    design: dict = {"delay_ms": delay * 1e3}
    K_used = None
    try:
        d = design_gain(delay, criterion=criterion, gamma=gamma)
        design.update({"K": [float(k) for k in d.K], "status": d.status,
                       "solver_status": d.solver_status, "lmi_margin_normalised": d.margin,
                       "max_eig_lmi": d.max_eig_lmi, "min_eig_lyapunov": d.min_eig_lyapunov,
                       "message": d.message, "sdp_solves": d.stats.count})
        K_used, K_from = d.K, "design delay"
    except InfeasibleDesignError as exc:
        design.update({"K": None, "status": "infeasible", "solver_status": None,
                       "lmi_margin_normalised": exc.margin, "message": str(exc)})
        if crit.K is not None:
            K_used, K_from = np.asarray(crit.K), "critical delay"
    critical = {"delay_ms": crit.delay_ms, "status": crit.status, "message": crit.message,
                "K": None if crit.K is None else [float(k) for k in crit.K],
                "tau_max_ms": tau_max * 1e3, "tol_ms": tol * 1e3,
                "sdp_solves": crit.stats.count,
                "mean_solve_ms": 1e3 * crit.stats.mean_time}
    closed = None
    if K_used is not None:
        closed = _exact(delay_margin(*eq12_loop(K_used)))
        closed["K_from"] = K_from
    A, A1 = eq12_loop(PAPER_K)
    if criterion in ("paper", "paper_eq18"):
        pk = critical_delay(criterion=criterion, gamma=gamma, K=PAPER_K, tau_max=tau_max, tol=tol)
        paper_lmi = {"delay_ms": pk.delay_ms, "status": pk.status}
    else:
        pk = max_certified_delay(A, A1, criterion=criterion, h_max=tau_max, tol=tol, n_scan=4)
        paper_lmi = {"delay_ms": _ms(pk.delay), "status": pk.status}
    ctrl = {k: _exact(v) for k, v in controller_margins().items()}
    return {
        "criterion": criterion, "gamma": gamma,
        "design": design,
        "critical_delay": critical,
        "closed_loop_exact": closed,
        "paper": {"K": list(PAPER_K), "critical_delay_ms": PAPER_CRITICAL_DELAY * 1e3,
                  "K_certified_by_this_lmi": paper_lmi,
                  "eq12_exact": _exact(delay_margin(A, A1))},
        "controllers": ctrl,
        "notes": "K = 0 keeps Eq. 12 stable for every delay (the passive car is stable): the "
                 "LMI critical delay measures the criterion's conservatism; read it beside "
                 "the exact margins. Controller loops: linearised inside the boundary layer, "
                 "ideal actuator, paper parameters; *_fixed use tau_d = 28 ms.",
    }


def _print_text(doc: dict) -> None:
    d, c = doc["design"], doc["critical_delay"]
    print(f"criterion: {doc['criterion']}" + (f", gamma = {doc['gamma']:g}" if doc["gamma"] else ""))
    if d["K"] is not None:
        print(f"K at {d['delay_ms']:g} ms: {np.array2string(np.array(d['K']), precision=5)} "
              f"({d['solver_status']})")
    else:
        print(f"design at {d['delay_ms']:g} ms: {d['message']}")
    print(f"LMI critical delay: {c['delay_ms'] if c['delay_ms'] is None else format(c['delay_ms'], '.4g')} ms "
          f"({c['status']}; {c['sdp_solves']} SDP solves)   paper: "
          f"{doc['paper']['critical_delay_ms']:g} ms")
    cl = doc["closed_loop_exact"]
    if cl is not None:
        m = "delay-independent" if cl["delay_independent"] else f"{cl['margin_ms']:.4g} ms"
        print(f"exact margin of Eq. 12 with the K at the {cl['K_from']}: {m}")
    pe = doc["paper"]["eq12_exact"]
    print("exact margin of Eq. 12 with the paper's K: " +
          ("delay-independent" if pe["delay_independent"] else f"{pe['margin_ms']:.4g} ms"))
    for k, v in doc["controllers"].items():
        m = "delay-independent" if v["delay_independent"] else (
            "none" if v["margin_ms"] is None else f"{v['margin_ms']:.4g} ms")
        print(f"  {k:16s} exact margin: {m}")


def _table_text(t: dict) -> None:
    for r in t["rows"]:
        if r.get("delay_independent"):
            v = "unbounded (delay-independent)"
        elif r["ours_ms"] is None:
            v = "-"
        elif r["status"] == "whole_scan":
            v = f">= {r['ours_ms']:.4g} ms (scan end)"
        else:
            v = f"{r['ours_ms']:.4g} ms"
        p = "" if r["paper_ms"] is None else f"   (paper {r['paper_ms']:g} ms)"
        print(f"{r['quantity']} | {r['method']}: {v} [{r['status']}]{p}")


def _run(args) -> int:
    if args.delay <= 0 or args.delay > 1.0:
        raise ParameterError(f"`--delay` must be in (0, 1] s (got {args.delay:g}); e.g. 0.028")
    if not 0 < args.tau_max <= 10.0:
        raise ParameterError(f"`--tau-max` must be in (0, 10] s (got {args.tau_max:g}); e.g. 0.2")
    if not 0 < args.tol < args.tau_max:
        raise ParameterError(f"`--tol` must be positive and below --tau-max (got {args.tol:g})")
    from ..design._common import bisection_tol
    bisection_tol("--tol", args.tol, args.tau_max)
    if args.gamma is not None:
        from ..design.lmi import check_gamma
        check_gamma("--gamma", args.gamma)
    if args.gamma is not None and args.criterion not in ("paper", "paper_eq18"):
        raise ParameterError("`--gamma` needs `--criterion paper` or `paper_eq18`")
    if args.table:
        from ..design.summary import critical_delay_table
        t = critical_delay_table(tau_max=args.tau_max, tol=args.tol)
        print(dump_json(t)) if args.json else _table_text(t)
        return 0
    doc = design_report(criterion=args.criterion, gamma=args.gamma, delay=args.delay,
                        tau_max=args.tau_max, tol=args.tol)
    print(dump_json(doc)) if args.json else _print_text(doc)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "design", help="LMI gain K, critical delay (Eq. 18-20 repaired) and exact margins",
        description="Design K of Eq. 11 with the repaired LMI of Eq. 18-19 (or Jensen / "
                    "Wirtinger synthesis), find the LMI critical delay by scan + bisection "
                    "(Eq. 20 without gevp), and compare with exact delay margins of Eq. 12 and "
                    "of the linearised Controller I, Controller II and Smith loops.")
    p.add_argument("--criterion", choices=("paper", "paper_eq18", "jensen", "wirtinger"),
                   default="paper",
                   help="paper: Eq. 19 with T = L (default); paper_eq18: T free; jensen / "
                        "wirtinger: descriptor synthesis with those functionals")
    p.add_argument("--gamma", type=float, default=None,
                   help="L2-gain repair of the delta block with this gamma (paper forms); "
                        "default: the nominal repair (delta = 0)")
    p.add_argument("--delay", type=float, default=0.028, help="design delay [s] (0.028)")
    p.add_argument("--tau-max", type=float, default=0.2, help="end of the delay scan [s] (0.2)")
    p.add_argument("--tol", type=float, default=1e-4, help="bisection tolerance [s] (1e-4)")
    p.add_argument("--table", action="store_true",
                   help="print the report's whole critical-delay table instead")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_run)
