"""Argument helpers shared by the subcommands."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from .._jsonutil import dumps
from ..errors import ParameterError

__all__ = ["parse_values", "dump_json", "output_dir", "output_file", "record_plan", "RECORD_BUDGET"]

#: Samples (scenarios x recorded times) the CLI keeps by default: about 350 MB of series.
RECORD_BUDGET = 4e6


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
        raise ParameterError(f"`{name}` must be a number, a comma list or an inclusive range "
                         f"start:stop:step with step > 0 (got {text!r})") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise ParameterError(f"`{name}` must contain finite numbers (got {text!r})")
    return values


def dump_json(obj, **kw) -> str:
    """JSON with numpy types converted and non-finite floats as null."""
    return dumps(obj, **kw)


def _writable_parent(path: Path, option: str) -> None:
    """The nearest existing ancestor of ``path`` must be a writable directory."""
    parent = path.parent if str(path.parent) else Path(".")
    while not parent.exists():
        if parent.parent == parent:
            break
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise ParameterError(f"`{option}` {str(path)!r}: {str(parent)!r} is a file, not a directory; "
                             "choose another path")
    if parent.exists() and not os.access(parent, os.W_OK | os.X_OK):
        raise ParameterError(f"`{option}` {str(path)!r}: directory {str(parent)!r} is not writable; "
                             "choose another path")


def output_dir(path, option: str) -> Path | None:
    """Check an output directory option before any computation.

    ``path`` may exist as a directory or not exist yet (it is created later);
    an existing file, or a parent that is a file or not writable, raises
    :class:`~mrsuspension.errors.ParameterError` naming ``option``.
    """
    if path is None:
        return None
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise ParameterError(f"`{option}` {str(p)!r} is an existing file; it must be a directory "
                                 "(give a new or existing directory)")
        if not os.access(p, os.W_OK | os.X_OK):
            raise ParameterError(f"`{option}` {str(p)!r} is not writable; choose another directory")
        return p
    _writable_parent(p, option)
    return p


def output_file(path, option: str, suffixes: tuple[str, ...] = ()) -> Path | None:
    """Check an output file option before any computation.

    A directory, a suffix not in ``suffixes`` (when given), or a parent that
    is a file or not writable raises :class:`~mrsuspension.errors.ParameterError`.
    """
    if path is None:
        return None
    p = Path(path)
    if p.is_dir() or str(path).endswith(("/", os.sep)):
        raise ParameterError(f"`{option}` {str(p)!r} is a directory; give a file name "
                             f"(e.g. {str(p / ('out' + (suffixes[0] if suffixes else '')))!r})")
    if suffixes and p.suffix.lower() not in suffixes:
        raise ParameterError(f"`{option}` must end in {' or '.join(suffixes)} (got {str(p)!r})")
    if p.exists() and not os.access(p, os.W_OK):
        raise ParameterError(f"`{option}` {str(p)!r} is not writable; choose another file")
    _writable_parent(p, option)
    return p


def _seeds(text: str | None) -> list[int]:
    if text is None:
        return [0]
    vals = parse_values(text, "--seeds")
    if len(vals) == 1 and "," not in text:
        n = int(vals[0])
        if n < 1 or n != vals[0]:
            raise ParameterError(f"`--seeds` must be a positive count or a comma list (got {text!r})")
        return list(range(n))
    return [int(v) for v in vals]


def record_plan(option: str, n_scenarios: int, t_end: float, dt: float) -> tuple[bool, int]:
    """(record, record_every) for ``--record-every``: an integer, or 'auto' (see the option's help)."""
    if str(option) != "auto":
        try:
            every = int(option)
        except ValueError:
            every = 0
        if every < 1:
            raise ParameterError(f"`--record-every` must be a positive integer or 'auto' (got {option!r})")
        return True, every
    steps = max(1.0, t_end / dt) if dt > 0 else 1.0
    every = max(1, int(np.ceil(n_scenarios * steps / RECORD_BUDGET)))
    if every > 1 and every * dt > 1e-3 + 1e-12:  # decimate never below 1 kHz; dt itself may be coarser
        return False, 1
    return True, every
