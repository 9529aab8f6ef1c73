"""Channel order of every measurement vector of the sensing package."""
from __future__ import annotations

__all__ = ["SENSOR_CHANNELS"]

#: Channel order of every measurement vector: body acceleration [m/s^2],
#: wheel acceleration [m/s^2], suspension deflection [m].
SENSOR_CHANNELS = ("body_acc", "wheel_acc", "deflection")
