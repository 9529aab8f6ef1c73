"""Controllers: one interface (:class:`Controller`), one law per controller
(:mod:`.laws`), and :func:`make_controller` to build them by name."""
from __future__ import annotations

from .base import Controller, PackedLaw
from .lqr import ClippedLQR, lqr_gain
from .passive import Passive, PassiveMR
from .semiactive import ADD, Groundhook, Hybrid, Skyhook, SkyhookOnOff
from .smc import PAPER_ALPHA, PAPER_BETA, PAPER_H, PAPER_K, PAPER_MU, SlidingMode

__all__ = ["Controller", "PackedLaw", "make_controller", "CONTROLLER_NAMES", "Passive",
           "PassiveMR", "SlidingMode", "Skyhook", "SkyhookOnOff", "Groundhook", "Hybrid", "ADD",
           "ClippedLQR", "lqr_gain", "PAPER_H", "PAPER_K", "PAPER_ALPHA", "PAPER_BETA", "PAPER_MU"]

_BUILDERS = {
    "passive": Passive,
    "passive_mr": PassiveMR,
    "dd_smc": lambda **kw: SlidingMode(variant="dd_smc", **kw),
    "smc": lambda **kw: SlidingMode(variant="smc", **kw),
    "smith": lambda **kw: SlidingMode(variant="smith", **kw),
    "skyhook": Skyhook,
    "skyhook_onoff": SkyhookOnOff,
    "groundhook": Groundhook,
    "hybrid": Hybrid,
    "add": ADD,
    "clipped_lqr": ClippedLQR,
}
CONTROLLER_NAMES = tuple(_BUILDERS)


def make_controller(name: str, **params) -> Controller:
    """Build a controller by name (see :data:`CONTROLLER_NAMES`) with keyword parameters."""
    try:
        builder = _BUILDERS[name]
    except KeyError:
        raise ValueError(f"unknown `controller` {name!r}; choose one of {', '.join(CONTROLLER_NAMES)}") from None
    try:
        return builder(**params)
    except TypeError as exc:
        raise TypeError(f"controller {name!r}: {exc}") from None
