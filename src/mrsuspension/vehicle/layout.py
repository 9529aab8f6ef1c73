"""Layout of the vehicle engines' running accumulators and recorded channels
(shared by the numpy reference, the kernel body and the result builder)."""
from __future__ import annotations

from ..simulate.running import (CORNER_ACC, CORNER_CONTACT, CORNER_LIFT, CORNER_PEAK, CORNER_SETTLING, CORNER_SQ,
                                CORNER_WK, WK_SECTIONS)

__all__ = ["NB_MAX", "NC_MAX", "VEHICLE_LANES", "vehicle_lanes", "N_ACC", "ACC_COUNT", "CORNER_ACC", "CORNER_SQ", "CORNER_PEAK", "CORNER_LIFT",
           "CORNER_CONTACT", "CORNER_WK", "CORNER_SETTLING",
           "WEIGHTED", "WEIGHTED_ACC", "WEIGHTED0", "CHANNELS", "N_CH", "acc_index"]

NB_MAX, NC_MAX = 3, 4
#: Scenarios per lane group of the vehicle kernel (:mod:`.kernel`): four, one AVX2
#: register of doubles; the quarter car's kernel runs eight
#: (:data:`mrsuspension.engine.lanes.LANES`).
VEHICLE_LANES = 4


def vehicle_lanes(nc: int) -> int:
    """Scenarios per lane group of the kernel of a structure with ``nc`` corners:
    :data:`VEHICLE_LANES`, or eight for the one corner (the quarter car's width, so
    its predictor laws predict eight scenarios at once as there, rather than four
    scenarios twice)."""
    return 8 if nc == 1 else VEHICLE_LANES


# Running accumulators per corner: the quarter car's (CORNER_ACC and its offsets,
# mrsuspension.simulate.running), in the same row order.
#: The ISO 2631-1 weighted channels of the body (:mod:`.comfort`): the seat's
#: vertical acceleration (Wk), pitch and roll (We), each with the weighted sum of
#: squares and the filter's states (the We sections padded to WK_SECTIONS).
WEIGHTED = ("seat", "pitch", "roll")
WEIGHTED_ACC = 1 + 2 * WK_SECTIONS
#: Running accumulators: per body DOF (sum of squares, peak), per corner CORNER_ACC,
#: per weighted channel WEIGHTED_ACC, and the count.
WEIGHTED0 = 2 * NB_MAX + len(CORNER_ACC) * NC_MAX
N_ACC = WEIGHTED0 + len(WEIGHTED) * WEIGHTED_ACC + 1
ACC_COUNT = N_ACC - 1
#: Recorded per-corner channels.
CHANNELS = ("body_acceleration", "tire_load", "road", "desired_force", "current_command",
            "current_applied", "damper_force")
N_CH = len(CHANNELS)


def acc_index(kind: str, i: int = 0) -> int:
    """Index of accumulator ``kind`` ("body_sq", "body_peak" with DOF i; "weighted_sum",
    "weighted_state" with channel i of :data:`WEIGHTED`; or a :data:`CORNER_ACC` name
    with corner i) in the (n, N_ACC) array."""
    if kind == "body_sq":
        return i
    if kind == "body_peak":
        return NB_MAX + i
    if kind == "weighted_sum":
        return WEIGHTED0 + WEIGHTED_ACC * i
    if kind == "weighted_state":
        return WEIGHTED0 + WEIGHTED_ACC * i + 1
    return 2 * NB_MAX + len(CORNER_ACC) * i + CORNER_ACC.index(kind)
