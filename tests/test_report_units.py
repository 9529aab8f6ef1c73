"""Units and references of what reproduce writes: fast checks without a reproduce run."""
from __future__ import annotations

from mrsuspension._jsonutil import UNIT_SUFFIXES
from mrsuspension.sensing.sensors import SensorSet


def test_sensor_health_names_the_fallback_current_in_amperes():
    health = SensorSet().describe()["health"]
    assert "fallback_current_A" in health and "fallback_current_a" not in health
    assert "fallback_current_A".endswith(UNIT_SUFFIXES)



def test_every_unit_key_of_the_sensor_settings_spells_its_unit_as_the_package_does():
    """Every key of SensorSet.describe() that carries a unit ends with one of the package's
    unit suffixes, case included (the skyhook fallback's damping was `sky_damping_n_s_m`)."""
    def keys(d):
        for k, v in d.items():
            yield k
            if isinstance(v, dict):
                yield from keys(v)
    unitless = {"innovation_sigma", "innovation_samples", "recovery_samples", "fallback", "fallback_source",
                "source", "health", "body_acc", "wheel_acc", "stroke", "deflection", "faults", "seed"}
    got = [k for k in keys(SensorSet().describe()) if k not in unitless]
    assert got and all(k.endswith(UNIT_SUFFIXES) for k in got), [k for k in got if not k.endswith(UNIT_SUFFIXES)]
    assert "sky_damping_N_s_m" in SensorSet().describe()["health"]
