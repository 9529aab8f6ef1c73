"""Units and references of what reproduce writes: fast checks without a reproduce run."""
from __future__ import annotations

import inspect

from mrsuspension._jsonutil import UNIT_SUFFIXES
from mrsuspension.sensing.sensors import SensorSet


def test_sensor_health_names_the_fallback_current_in_amperes():
    health = SensorSet().describe()["health"]
    assert "fallback_current_A" in health and "fallback_current_a" not in health
    assert "fallback_current_A".endswith(UNIT_SUFFIXES)


def test_targets_table_states_tyre_load_against_passive():
    from mrsuspension.report import control_benchmark

    src = inspect.getsource(control_benchmark._markdown)
    assert "tyre-load RMS / passive (no goal)" in src and "tire_load_rms_over_passive" in src


def test_degradation_delay_nulls_carry_a_note():
    from mrsuspension.experiments import reproduce

    src = inspect.getsource(reproduce)
    assert '"degradation_delay_note"' in src
