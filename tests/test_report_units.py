"""Units and references of what reproduce writes: fast checks without a reproduce run."""
from __future__ import annotations

from mrsuspension._jsonutil import UNIT_SUFFIXES
from mrsuspension.sensing.sensors import SensorSet


def test_sensor_health_names_the_fallback_current_in_amperes():
    health = SensorSet().describe()["health"]
    assert "fallback_current_A" in health and "fallback_current_a" not in health
    assert "fallback_current_A".endswith(UNIT_SUFFIXES)

