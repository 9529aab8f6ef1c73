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
from .simulate.result import RUNNING_METRICS, running_metrics

__all__ = ["scenario_metrics", "running_metrics", "series_start", "SIGNALS", "RUNNING_METRICS", "METRIC_UNITS",
           "metric_key"]

#: (result attribute, key prefix, unit suffix)
SIGNALS = (
    ("body_acceleration", "body_acc", "m_s2"),
    ("suspension_deflection", "deflection", "m"),
    ("tire_deflection", "tire_deflection", "m"),
    ("tire_load", "tire_load", "N"),
)

#: SI unit of each running metric, for tables, plots and Parquet metadata.
METRIC_UNITS = {"body_acc_rms_m_s2": "m/s^2", "deflection_rms_m": "m", "tire_deflection_rms_m": "m",
                "tire_load_rms_N": "N", "body_acc_peak_m_s2": "m/s^2", "deflection_peak_m": "m",
                "tire_deflection_peak_m": "m"}


def metric_key(name: str) -> str:
    """The unit-named key of a running metric; raises for anything else.

    The bare engine names (``body_acc_rms``) are refused with the unit-named
    spelling, so that every door uses one set of keys.
    """
    if name in RUNNING_METRICS:
        return name
    from .errors import ParameterError
    bare = {v: k for k, v in RUNNING_METRICS.items()}
    if name in bare:
        raise ParameterError(f"metric {name!r} needs its unit: write {bare[name]!r}")
    raise ParameterError(f"unknown metric {name!r}; choose from {', '.join(RUNNING_METRICS)}")


def scenario_metrics(result: SimulationResult, i: int, *, excitation_start: float = 0.0,
                     settling: bool = True, weighted: bool = True, rel_band: float = 0.05) -> dict:
    """Metrics of scenario ``i``.

    Keys: ``<signal>_rms_<unit>``, ``<signal>_peak_<unit>``,
    ``<signal>_settling_time_s`` (from ``excitation_start``; None where it did
    not settle; absent on a stationary road, :attr:`mrsuspension.roads.Road.stationary`),
    ``body_acc_weighted_rms_m_s2`` (ISO 2631-1 Wk),
    ``comfort_class``, ``tire_load_rms_over_static``, ``wheel_lift_off``,
    ``status``, ``diverged_at_s``. Every metric of a diverged scenario is
    None (null in JSON).

    RMS and peaks come from the engine's running metrics (every plant step).
    Settling, Wk, the tyre-load peak and index come from the recorded series
    (Wk, the tyre-load peak and index over the running metrics' window, from the
    run's ``metrics_start``: :func:`series_start`), or,
    for a metrics-only result (``record=False``; Wk also for records of 200 Hz
    or less, or of 64 samples or fewer), from the engine's running
    accumulators, which follow the same definitions at every plant step
    (settling only for the default band and the road's own excitation start).
    """
    # A stationary road (random, sine) excites the car to the end: nothing settles, so
    # there is no settling time (and the engine does not track one).
    settling = settling and not getattr(result.scenarios[i].road, "stationary", False)
    # RMS and peaks from the running metrics, accumulated at every plant step
    # whatever the recording decimation.
    out: dict = running_metrics(result, i)
    if result.states is not None and result.status[i] == "ok":
        t = result.time
        fs = 1.0 / (t[1] - t[0])
        # The series' metrics over the running metrics' window (from metrics_start).
        start = series_start(result)
        out["tire_load_peak_N"] = float(metrics.peak(result.tire_load[i], t=t, start=start))
        if settling:
            for attr, key, unit in SIGNALS:
                st = metrics.settling(t, getattr(result, attr)[i], start=excitation_start, rel_band=rel_band)
                out[f"{key}_settling_time_s"] = None if np.isnan(st.time) else float(st.time)
        if weighted and t.size > 64 and fs > 200.0:
            c = metrics.comfort(result.body_acceleration[i], fs, start=start)
            out["body_acc_weighted_rms_m_s2"] = float(c.weighted_rms)
            out["comfort_class"] = " / ".join(c.labels)
        elif weighted and np.isfinite(result.running.get("body_acc_weighted_rms", np.full(i + 1, np.nan))[i]):
            # records too coarse or short for Wk: the engine's running value (the plant rate)
            aw = float(result.running["body_acc_weighted_rms"][i])
            out["body_acc_weighted_rms_m_s2"] = aw
            out["comfort_class"] = " / ".join(metrics.comfort_class(aw))
        veh = result.scenarios[i].vehicle
        tl = metrics.tire_load_index(result.tire_load[i], veh, t=t, start=start)
        out["tire_load_rms_over_static"] = float(tl.relative_rms)
        out["wheel_lift_off"] = bool(tl.lifted_off)
        out["lift_off_fraction"] = float(tl.lift_off_fraction)
    if result.states is not None and result.status[i] != "ok":
        # a diverged run has no meaningful metric: null, never a huge or zero number
        out |= {"tire_load_peak_N": None, "tire_load_rms_over_static": None, "wheel_lift_off": None,
                "lift_off_fraction": None}
        if settling:
            out |= {f"{key}_settling_time_s": None for _, key, _ in SIGNALS}
    if result.states is None:
        _running_series_metrics(out, result, i, excitation_start, settling, weighted, rel_band)
    out["status"] = result.status[i]
    out["diverged_at_s"] = None if np.isnan(result.diverged_at[i]) else float(result.diverged_at[i])
    return out


def series_start(result) -> float | None:
    """The start [s] of the window the running metrics of ``result`` count (its
    ``metrics_start``), for the metrics computed from its recorded series; None
    (every sample) when that is 0. A hair early (1e-9 of the record spacing), so
    that the record of the first counted plant step is in the window whatever the
    rounding of its time."""
    start = float(getattr(result, "metrics_start", 0.0))
    if start <= 0.0:
        return None
    t = result.time
    return start - (1e-9 * (t[1] - t[0]) if t.size > 1 else 0.0)


def _running_series_metrics(out: dict, result: SimulationResult, i: int, excitation_start: float,
                            settling: bool, weighted: bool, rel_band: float) -> None:
    """Without series: the same metrics from the engine's running accumulators
    (every plant step; :mod:`mrsuspension.simulate.running`), where they were
    accumulated with the same definition (band, excitation start)."""
    s = result.running
    if "tire_load_peak" not in s:
        return
    if result.status[i] != "ok":
        # a diverged run has no meaningful metric: null, as with series
        out |= {"tire_load_peak_N": None, "tire_load_rms_over_static": None, "wheel_lift_off": None,
                "lift_off_fraction": None}
        if settling:
            out |= {f"{key}_settling_time_s": None for _, key, _ in SIGNALS}
        return
    out["tire_load_peak_N"] = float(s["tire_load_peak"][i])
    road_start = float(getattr(result.scenarios[i].road, "start", 0.0))
    if (settling and rel_band == 0.05 and abs(excitation_start - road_start) <= 1e-12
            and f"{SIGNALS[0][1]}_settling_time" in s):
        for _, key, _ in SIGNALS:
            st = float(s[f"{key}_settling_time"][i])
            out[f"{key}_settling_time_s"] = None if np.isnan(st) else st
    aw = float(s["body_acc_weighted_rms"][i])
    if weighted and np.isfinite(aw):
        out["body_acc_weighted_rms_m_s2"] = aw
        out["comfort_class"] = " / ".join(metrics.comfort_class(aw))
    static = result.scenarios[i].vehicle.static_tire_load
    out["tire_load_rms_over_static"] = float(result.summary["tire_load_rms"][i]) / static
    out["lift_off_fraction"] = float(s["lift_off_fraction"][i])
    out["wheel_lift_off"] = bool(s["lift_off_fraction"][i] > 0)
