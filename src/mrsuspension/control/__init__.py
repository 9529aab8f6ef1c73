"""Controllers: one interface (:class:`Controller`), one law per controller
(:mod:`.laws`), one registry (:mod:`.registry`) that the engines, the CLI,
sweeps and the tuner read, and :func:`make_controller` to build them by name."""
from __future__ import annotations

from . import preview
from .base import Controller, PackedLaw
from .lqr import ClippedLQR, lqr_gain
from .mpc import MPC
from .openloop import OpenLoop, PythonLaw
from .passive import Passive, PassiveMR
from .predictive import PredictiveLQR, PredictiveSkyhook, PredictiveSkyhookADD, SkyhookADD
from .registry import (LawSpec, closed_loop_names, controller_class, controller_names, law_spec, load_controller_file,
                       make_controller, parse_param, register_controller, register_law)
from .semiactive import ADD, Groundhook, Hybrid, Skyhook, SkyhookOnOff
from .smc import ComfortSlidingMode, PAPER_ALPHA, PAPER_BETA, PAPER_H, PAPER_K, PAPER_MU, SlidingMode

__all__ = ["Controller", "PackedLaw", "make_controller", "CONTROLLER_NAMES", "controller_names", "closed_loop_names",
           "controller_class", "register_law", "register_controller", "law_spec", "LawSpec",
           "parse_param", "load_controller_file", "Passive", "PassiveMR", "SlidingMode", "Skyhook",
           "SkyhookOnOff", "Groundhook", "Hybrid", "ADD", "ClippedLQR", "lqr_gain", "SkyhookADD",
           "PredictiveLQR", "MPC", "PredictiveSkyhook", "PredictiveSkyhookADD", "OpenLoop", "PythonLaw", "ComfortSlidingMode",
           "PAPER_H", "PAPER_K", "PAPER_ALPHA", "PAPER_BETA", "PAPER_MU", "preview"]


def _sliding(variant):
    def build(**kw):
        return SlidingMode(variant=variant, **kw)
    return build


for _name, _builder, _cls in (
        ("passive", Passive, None),
        ("passive_mr", PassiveMR, None),
        ("dd_smc", _sliding("dd_smc"), SlidingMode),
        ("smc", _sliding("smc"), SlidingMode),
        ("smith", _sliding("smith"), SlidingMode),
        ("skyhook", Skyhook, None),
        ("skyhook_onoff", SkyhookOnOff, None),
        ("groundhook", Groundhook, None),
        ("hybrid", Hybrid, None),
        ("add", ADD, None),
        ("clipped_lqr", ClippedLQR, None),
        ("sh_add", SkyhookADD, None),
        ("pred_lqr", PredictiveLQR, None),
        ("pred_skyhook", PredictiveSkyhook, None),
        ("pred_sh_add", PredictiveSkyhookADD, None),
        ("mpc", MPC, None),
        ("dd_smc_comfort", ComfortSlidingMode, None),
        ("open_loop", OpenLoop, None),
        ("python", PythonLaw, None)):
    register_controller(_name, _builder, cls=_cls)

#: The built-in controller names (``controller_names()`` also lists registered ones).
CONTROLLER_NAMES = controller_names()
