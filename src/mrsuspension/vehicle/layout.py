"""Layout of the vehicle engines' running accumulators and recorded channels
(shared by the numpy reference, the kernel body and the result builder)."""
from __future__ import annotations

from ..simulate.running import N_CONTACT, SETTLING_FIELDS, SETTLING_SIGNALS, WK_SECTIONS

__all__ = ["NB_MAX", "NC_MAX", "N_ACC", "ACC_COUNT", "CORNER_ACC", "CORNER_SQ", "CORNER_PEAK", "CORNER_LIFT",
           "CORNER_CONTACT", "CORNER_WK", "CORNER_SETTLING",
           "WEIGHTED", "WEIGHTED_ACC", "WEIGHTED0", "CHANNELS", "N_CH", "acc_index"]

NB_MAX, NC_MAX = 3, 4
#: Running accumulators per corner, in column order: sums of squares, peaks, the
#: lift-off sample count, the N_CONTACT rows of the corner's contact state
#: (:func:`mrsuspension.simulate.running.contact_step`: flights and stops), then
#: the quarter car's: the Wk-weighted sum of squares of the body acceleration
#: above the corner and the Wk filter's states
#: (:func:`mrsuspension.simulate.running.wk_step`), and the settling states of
#: its four signals (:func:`~mrsuspension.simulate.running.settling_step`,
#: SETTLING_FIELDS rows per signal in the order of SETTLING_SIGNALS).
CORNER_ACC = (("acc_sq", "defl_sq", "tdefl_sq", "load_sq", "acc_peak", "defl_peak", "tdefl_peak",
               "load_peak", "lift_off") + tuple(f"contact_{r}" for r in range(N_CONTACT))
              + ("wk_sum",) + tuple(f"wk_{r}" for r in range(2 * WK_SECTIONS))
              + tuple(f"settling_{sig}_{f}" for sig in SETTLING_SIGNALS for f in range(SETTLING_FIELDS)))
#: Offsets within a corner's accumulators of the sums of squares and of the peaks of
#: its four signals (body acceleration above the corner, deflection, tyre deflection,
#: tyre load), and of the lift-off count.
CORNER_SQ = tuple(CORNER_ACC.index(k) for k in ("acc_sq", "defl_sq", "tdefl_sq", "load_sq"))
CORNER_PEAK = tuple(CORNER_ACC.index(k) for k in ("acc_peak", "defl_peak", "tdefl_peak", "load_peak"))
CORNER_LIFT = CORNER_ACC.index("lift_off")
#: Offset of the contact state within a corner's accumulators.
CORNER_CONTACT = CORNER_ACC.index("contact_0")
#: Offsets of the Wk filter's states and of the settling states within a corner's accumulators.
CORNER_WK = CORNER_ACC.index("wk_0")
CORNER_SETTLING = CORNER_ACC.index(f"settling_{SETTLING_SIGNALS[0]}_0")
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
