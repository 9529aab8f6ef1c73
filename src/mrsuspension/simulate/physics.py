"""One plant step, elementwise: the physics both engines share.

These functions run unchanged on scalars inside the compiled kernel and on
(n,) batch rows in the numpy reference, so the two engines cannot disagree
about the model (one definition of the physics for both engines).
"""
from __future__ import annotations

import numpy as np

from ..damper import inverse_current, sigmoid_force
from ..dynamics import plant_outputs, rk4_step, stage_force
from ..model import outputs

__all__ = ["command_from_law", "desired_force", "stage_force", "rk4_step", "delayed_force_magnitude", "outputs",
           "plant_outputs"]


def command_from_law(y, x, pd, outputs_current, ideal):
    """What goes into the actuator's delay line for a law output ``y``.

    A current law's output is the current; a force law's output goes through
    the inverse damper model (clipped to [0, I_max], 0 A where it would need
    energy input); with an ideal actuator the force itself is the command.
    """
    mapped = inverse_current(y, x[1], x[3], pd)
    return outputs_current * y + (1.0 - outputs_current) * (ideal * y + (1.0 - ideal) * mapped)


def desired_force(y, x, pd, outputs_current):
    """The desired force recorded for a law output ``y``: ``y`` itself for a force
    law, the Sigmoid force its commanded current gives at the sampled state for a
    current law."""
    return outputs_current * sigmoid_force(y, x[1], x[3], pd) + (1.0 - outputs_current) * y


def delayed_force_magnitude(current, x, pd):
    """|F_MRD| now, stored for the delayed-force reading of Eq. 3."""
    return np.abs(sigmoid_force(current, x[1], x[3], pd))
