"""The one JSON cleaner of the package: numpy types to Python, NaN/inf to null.

Every JSON document the package writes (CLI output, ``results.json``, sweep
manifests and reports) goes through :func:`clean` so that no ``NaN`` reaches
a file (strict JSON has none) and numpy scalars serialise.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["clean", "dumps", "json_float", "bare_numeric_keys", "UNIT_SUFFIXES", "DIMENSIONLESS_KEYS"]


def json_float(x) -> float | None:
    """A float for JSON, or None for None, NaN and inf."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def clean(obj):
    """``obj`` with numpy types converted and non-finite floats replaced by None.

    Dict keys become strings; tuples become lists; paths become strings.
    """
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return clean(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.floating, float)):
        return json_float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(obj, **kw) -> str:
    """Strict JSON (``allow_nan=False``) of :func:`clean` (``obj``)."""
    return json.dumps(clean(obj), allow_nan=False, **kw)


#: Unit suffixes of JSON and Parquet keys (SI, plus ms/cm/kN where a table prints them).
UNIT_SUFFIXES = ("_s", "_ms", "_m", "_cm", "_mm", "_m_s3", "_m_s2", "_m_s", "_N", "_kN", "_hz", "_Hz", "_A", "_kg",
                 "_N_per_m", "_kN_per_m", "_Ns_per_m", "_N_per_A", "_Ns_per_m_per_A", "_s_per_m",
                 "_per_s", "_per_s2", "_per_m", "_rad_s", "_m3", "_m_per_s", "_km_per_h",
                 "_1_s2", "_N_m", "_W",
                 # dimensionless, said so by the name
                 "_fraction", "_normalised", "_ratio", "_pct", "_over_static", "_index")
#: Dimensionless numbers and gain vectors known by their symbol (Eq. 5-11; fit statistics).
DIMENSIONLESS_KEYS = frozenset({"r2", "nrmse", "rho1", "ci_inflation", "gamma", "K", "H", "alpha", "beta",
                                "mu", "max_eig_lmi", "min_eig_lyapunov", "confidence", "gains",
                                "S", "spearman",
                                # control benchmark: relative a_b RMS increase from 0 to 28 ms
                                "delay_cost_28ms",
                                # optimal bound: the cost is the weighted sum of mean squares (its
                                # unit is set by the weights); gap_cost is a ratio minus one;
                                # solver tolerances are relative
                                "cost", "start_cost", "gap_cost", "tol", "rtol",
                                # sensor health: the innovation bound in standard deviations
                                "innovation_sigma"})


def bare_numeric_keys(doc, path: str = "") -> list[str]:
    """Paths of keys in ``doc`` that hold a float (or floats) without naming a unit.

    A float is named when its key ends in one of :data:`UNIT_SUFFIXES`, is in
    :data:`DIMENSIONLESS_KEYS`, sits in a mapping under a unit-named key
    (``{"lmi_margin_s": {"jensen": 1.4}}``) or in a mapping that carries its
    own ``"unit"``; ``x_over_y`` names a ratio of like quantities. Integers (counts, seeds, indices) need no unit.
    """
    out: list[str] = []

    def floats(v) -> bool:
        if isinstance(v, bool):
            return False
        if isinstance(v, float):
            return True
        return isinstance(v, list) and any(floats(x) for x in v)

    def named(key: str) -> bool:
        # "a_over_b" is a ratio of two like quantities (dimensionless)
        return key.endswith(UNIT_SUFFIXES) or key in DIMENSIONLESS_KEYS or "_over_" in key

    def walk(o, p: str, covered: bool) -> None:
        if isinstance(o, dict):
            self_described = "unit" in o
            for k, v in o.items():
                k = str(k)
                here = f"{p}.{k}" if p else k
                ok = covered or self_described or named(k)
                if floats(v) and not ok and not isinstance(v, dict):
                    out.append(here)
                walk(v, here, covered or named(k))
        elif isinstance(o, list):
            for j, v in enumerate(o):
                walk(v, f"{p}[{j}]", covered)

    walk(doc, path, False)
    return out
