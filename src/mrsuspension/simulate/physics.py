"""One plant step, elementwise: the physics both engines share.

These functions run unchanged on scalars inside the compiled kernel and on
(n,) batch rows in the numpy reference, so the two engines cannot disagree
about the model (one definition of the physics for both engines). They are
defined in :mod:`mrsuspension.dynamics` (below the laws, so that the state
predictor and the observer's fallback use them too); this module is the
engines' view of them.
"""
from __future__ import annotations

from ..dynamics import (command_from_law, delayed_force_magnitude, desired_force, plant_outputs, rk4_step,
                        stage_force)
from ..model import outputs

__all__ = ["command_from_law", "desired_force", "stage_force", "rk4_step", "delayed_force_magnitude", "outputs",
           "plant_outputs"]
