"""``mrsuspension margin``: exact delay margin, LMI bounds and the rightmost root.

``mrsuspension margin --A '[[-2,0],[0,-0.9]]' --Ad '[[-1,0],[-1,-1]]' --json``

A matrix is a JSON array, or the path of a ``.json`` file holding one, or of
a ``.csv`` file (comma-separated rows, no header).
"""
from __future__ import annotations

import json
import math
import os
import warnings

import numpy as np

from .._validate import finite
from ..errors import ParameterError
from ._args import dump_json, options_named

__all__ = ["register", "read_matrix", "margin_report"]


def read_matrix(text: str, name: str) -> np.ndarray:
    """A matrix from a JSON string or a .json/.csv file; ValueError names ``name``."""
    text = str(text).strip()
    if os.path.isfile(text):
        try:
            if text.lower().endswith(".csv"):
                with warnings.catch_warnings():     # an empty file: refused below, in one line
                    warnings.simplefilter("ignore", UserWarning)
                    a = np.loadtxt(text, delimiter=",", ndmin=2)
                if a.size == 0:
                    raise ValueError("the file holds no numbers")
            else:
                from .._files import read_text
                a = _json_matrix(read_text(text, "matrix file"))
        except (ValueError, TypeError, OSError) as exc:
            raise ParameterError(f"`{name}`: cannot read a matrix from {text!r} ({exc})") from None
    else:
        if text.lower().endswith((".csv", ".json")):
            raise FileNotFoundError(f"`{name}`: no such file {text!r}")
        try:
            a = _json_matrix(text)
        except (ValueError, TypeError):
            raise ParameterError(f"`{name}` must be a JSON matrix of numbers such as '[[0, 1], [-1, 0]]' or a "
                                 f".json/.csv file (got {text!r})") from None
    if a.ndim == 0:
        a = a.reshape(1, 1)
    if a.ndim != 2:
        raise ParameterError(f"`{name}` must be a 2-D matrix (got {a.ndim} dimensions)")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"`{name}` must contain only finite numbers (found NaN or inf)")
    big = float(np.max(np.abs(a))) if a.size else 0.0
    if big > MAX_ENTRY:
        raise ParameterError(f"`{name}` has an entry of magnitude {big:.3g}, above {MAX_ENTRY:g}: implausible "
                             "for a system matrix (the characteristic roots overflow); check its units")
    return a


#: Largest ``--tau`` [s]: the Chebyshev collocation of the rightmost roots returned wrong roots
#: near 1e100 s (dx = -x + 0.5 x(t - tau)) and 1e300 s (Ad = 0); 1e6 s (11.6 days) is far beyond
#: any actuator or sensor delay and well inside its precision (right to 1e10 s there).
MAX_TAU = 1e6

#: Most states whose four LMI bounds take under a minute (6 states took 30 s, 12 over two minutes).
LMI_QUICK_ORDER = 6

#: Largest magnitude of a matrix entry (a suspension's A has entries of k/m, about 1e3-1e4 1/s^2).
MAX_ENTRY = 1e12


def _json_matrix(text: str) -> np.ndarray:
    """The float array of a JSON document of numbers in lists; TypeError for a bool, a
    string or anything else (numpy would read true as 1.0), ValueError for bad JSON."""
    doc = json.loads(text)
    if _has_non_number(doc):
        raise TypeError("an entry is not a number")
    return np.asarray(doc, dtype=float)


def _has_non_number(doc) -> bool:
    """True where a JSON document holds something other than numbers in lists (a bool, a string, ...)."""
    if isinstance(doc, list):
        return any(_has_non_number(v) for v in doc)
    return isinstance(doc, bool) or not isinstance(doc, (int, float))


def margin_report(A: np.ndarray, Ad: np.ndarray, *, tau: float | None = None,
                  lmi: bool = True, tol: float | None = None) -> dict:
    """The JSON document of ``mrsuspension margin`` (its schema).

    ``rightmost_root`` is taken at ``tau`` when given, else at the exact
    margin when it is finite, else at zero delay.
    """
    # imported here: cvxpy is slow to import and every other subcommand would pay for it
    from ..design.criteria import CRITERIA, max_certified_delay
    from ..design.exact import delay_margin
    from ..design.spectral import rightmost_roots

    if tau is not None:      # before the margin and the LMI scans
        finite("--tau", tau, "s")
        if tau < 0:
            raise ParameterError(f"`--tau` must be non-negative (got {tau:g})")
        if tau > MAX_TAU:
            raise ParameterError(f"`--tau` = {tau:g} s is beyond {MAX_TAU:g} s, where the rightmost-root "
                                 "collocation loses its precision (a unit slip?); give seconds, e.g. 0.028")
    ex = delay_margin(A, Ad)
    if lmi and np.shape(A)[0] > LMI_QUICK_ORDER and ex.margin is not None and ex.margin > 0.0:
        warnings.warn(f"the LMI bounds of a {np.shape(A)[0]}-state system take minutes (the Bessel-Legendre "
                      "N = 3 blocks are 5 n wide, solved at every step of a bisection); --no-lmi skips them")
    bounds, statuses = {}, {}
    for name in CRITERIA:
        if not lmi:
            bounds[name], statuses[name] = None, "skipped"
            continue
        if ex.margin is None or ex.margin == 0.0:
            bounds[name], statuses[name] = None, "infeasible"
            continue
        r = max_certified_delay(A, Ad, criterion=name, tol=tol)
        # "whole_scan": certified up to the scan end (the system is delay-independent)
        bounds[name], statuses[name] = r.delay, r.status
    if tau is None:
        tau = ex.margin if ex.margin is not None and math.isfinite(ex.margin) else 0.0
    rr = rightmost_roots(A, [(Ad, tau)])
    root = rr.rightmost
    return {"exact": ex.as_dict(), "lmi_margin_s": bounds, "lmi_status": statuses,
            "rightmost_root": {"tau_s": float(tau), "real_per_s": float(root.real),
                               "imag_rad_s": float(abs(root.imag))},
            "message": ex.message}


def _run(args) -> int:
    A = read_matrix(args.A, "--A")
    Ad = read_matrix(args.Ad, "--Ad")
    if A.shape[0] != A.shape[1]:
        raise ParameterError(f"`--A` must be square (got shape {A.shape})")
    if Ad.shape != A.shape:
        raise ParameterError(f"`--Ad` must have the shape of `--A`, {A.shape} (got {Ad.shape})")
    with options_named({"A0": "--A", "A1": "--Ad"}):
        doc = margin_report(A, Ad, tau=args.tau, lmi=not args.no_lmi)
    if args.json:
        print(dump_json(doc))
        return 0
    ex = doc["exact"]
    if ex["margin_s"] is None:
        print("exact margin: " + ("delay-independent (stable for every delay)"
                                  if ex["delay_independent"] else doc["message"]))
    else:
        print(f"exact margin: {ex['margin_s']:.6g} s")
    for lo, hi in ex["stable_intervals_s"]:
        print(f"  stable for tau in ({lo:.6g}, {'inf' if hi is None else format(hi, '.6g')})")
    for c in ex["crossings"][:8]:
        print(f"  crossing w = {c['omega_rad_s']:.6g} rad/s at tau = {c['tau_s']:.6g} s ({c['direction']})")
    for name, v in doc["lmi_margin_s"].items():
        st = doc["lmi_status"][name]
        text = st if v is None else format(v, ".6g") + " s" + (" (scan end)" if st == "whole_scan"
                                                               else "")
        print(f"LMI {name}: {text}")
    r = doc["rightmost_root"]
    print(f"rightmost root at tau = {r['tau_s']:.6g} s: {r['real_per_s']:.6g} +- {r['imag_rad_s']:.6g}j")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "margin", help="exact delay margin, LMI bounds and rightmost root of dx = A x + Ad x(t-tau)",
        description="Exact delay margin (Chen-Gu-Nett 1995) of dx/dt = A x(t) + Ad x(t - tau), "
                    "its crossings and stability intervals, the largest delays certified by the "
                    "Jensen, Wirtinger and Bessel-Legendre (N = 2, 3) LMIs, and the rightmost "
                    "characteristic root (Breda-Maset-Vermiglio).")
    p.add_argument("--A", required=True, metavar="MATRIX",
                   help="undelayed matrix: JSON '[[..],[..]]' or a .json/.csv file")
    p.add_argument("--Ad", required=True, metavar="MATRIX",
                   help="delayed matrix: JSON '[[..],[..]]' or a .json/.csv file")
    p.add_argument("--tau", type=float, default=None,
                   help="delay [s] of the rightmost root (default: the exact margin, or 0)")
    p.add_argument("--no-lmi", action="store_true", help="skip the LMI bounds (faster)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_run)
