"""Reduce a :class:`~mrsuspension.simulate.SimulationResult` to per-scenario
metric dictionaries whose keys name the quantity and its SI unit.

This is the one place the CLI, the experiments and the sweeps turn time
series into numbers, so that "peak" or "settling time" means the same
everywhere (definitions in :mod:`mrsuspension.metrics`).
"""
from __future__ import annotations

import numpy as np

from . import metrics
from .simulate import SimulationResult

__all__ = ["scenario_metrics", "SIGNALS"]

#: (result attribute, key prefix, unit suffix)
SIGNALS = (
    ("body_acceleration", "body_acc", "m_s2"),
    ("suspension_deflection", "deflection", "m"),
    ("tire_deflection", "tire_deflection", "m"),
    ("tire_load", "tire_load", "N"),
)


def scenario_metrics(result: SimulationResult, i: int, *, excitation_start: float = 0.0,
                     settling: bool = True, weighted: bool = True, rel_band: float = 0.05) -> dict:
    """Metrics of scenario ``i``.

    Keys: ``<signal>_rms_<unit>``, ``<signal>_peak_<unit>``,
    ``<signal>_settling_time_s`` (from ``excitation_start``; None where it did
    not settle), ``body_acc_weighted_rms_m_s2`` (ISO 2631-1 Wk),
    ``comfort_class``, ``tire_load_rms_over_static``, ``wheel_lift_off``,
    ``status``, ``diverged_at_s``.

    RMS and peaks come from the engine's running metrics (every plant step);
    the series-based values (settling, Wk, tyre-load index) need a recorded
    result and are left out without one (``record=False``).
    """
    out: dict = {}
    # RMS and peaks from the running metrics, accumulated at every plant step
    # whatever the recording decimation.
    s = result.summary
    for key, unit in (("body_acc", "m_s2"), ("deflection", "m"), ("tire_deflection", "m")):
        out[f"{key}_rms_{unit}"] = float(s[f"{key}_rms"][i])
        out[f"{key}_peak_{unit}"] = float(s[f"{key}_peak"][i])
    out["tire_load_rms_N"] = float(s["tire_load_rms"][i])
    if result.states is not None:
        t = result.time
        fs = 1.0 / (t[1] - t[0])
        out["tire_load_peak_N"] = float(metrics.peak(result.tire_load[i]))
        if settling:
            for attr, key, unit in SIGNALS:
                st = metrics.settling(t, getattr(result, attr)[i], start=excitation_start, rel_band=rel_band)
                out[f"{key}_settling_time_s"] = None if np.isnan(st.time) else float(st.time)
        if weighted and t.size > 64 and fs > 200.0:
            c = metrics.comfort(result.body_acceleration[i], fs)
            out["body_acc_weighted_rms_m_s2"] = float(c.weighted_rms)
            out["comfort_class"] = " / ".join(c.labels)
        veh = result.scenarios[i].vehicle
        tl = metrics.tire_load_index(result.tire_load[i], veh, t=t)
        out["tire_load_rms_over_static"] = float(tl.relative_rms)
        out["wheel_lift_off"] = bool(tl.lifted_off)
        out["lift_off_fraction"] = float(tl.lift_off_fraction)
    out["status"] = result.status[i]
    out["diverged_at_s"] = None if np.isnan(result.diverged_at[i]) else float(result.diverged_at[i])
    return out
