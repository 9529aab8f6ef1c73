"""Argument helpers shared by the subcommands."""
from __future__ import annotations

import json
import math

import numpy as np

__all__ = ["parse_values", "dump_json"]


def parse_values(text: str, name: str) -> list[float]:
    """Parse ``"28"``, ``"0,5,28"`` or an inclusive range ``"0:45:5"`` into floats.

    Raises ValueError naming the option ``name`` on anything else.
    """
    text = str(text).strip()
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            lo, hi, step = parts
            if step <= 0 or hi < lo:
                raise ValueError
            n = int(math.floor((hi - lo) / step + 1e-9)) + 1
            values = [lo + i * step for i in range(n)]
        else:
            values = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise ValueError(f"`{name}` must be a number, a comma list or an inclusive range "
                         f"start:stop:step with step > 0 (got {text!r})") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise ValueError(f"`{name}` must contain finite numbers (got {text!r})")
    return values


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def dump_json(obj, **kw) -> str:
    """JSON with numpy types converted and non-finite floats as null."""
    return json.dumps(_clean(obj), allow_nan=False, **kw)
