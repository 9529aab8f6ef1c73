"""Plain data for the report: controllers with estimated states beside the same
controllers with true states (how much of their gain survives the sensing)."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import ParameterError
from .faults import FaultSchedule
from ..estimation.health import STATUS_FIELDS
from .kalman import KalmanObserver
from .sensors import SensorSet

__all__ = ["sensing_comparison", "sensing_markdown", "FAULT_COUNTERS"]


def sensing_comparison(controllers: Sequence[str] = ("skyhook", "clipped_lqr", "smith"), *,
                       seeds: Sequence[int] = tuple(range(100, 106)), road: str = "iso-B",
                       speed: float = 20.0, delay: float = 0.028, layout: str = "replace",
                       t_end: float = 10.0, metrics_start: float = 2.0, dt: float = 1e-4,
                       control_dt: float = 1e-3, sensors: SensorSet | None = None,
                       observer: KalmanObserver | None = None, params: dict | None = None,
                       engine: str = "auto", faults: FaultSchedule | None = None) -> dict:
    """Body-acceleration RMS of each controller with true and with estimated
    states, against the passive car, on the same roads and seeds.

    Parameters
    ----------
    controllers : names
        Built with :func:`mrsuspension.control.make_controller` (``params[name]``
        as keyword arguments; ``design_delay`` defaults to ``delay`` for the
        sliding-mode family).
    seeds : ints
        Road seeds (report on seeds >= 100; 0-4 are for tuning).
    road, speed, delay, layout : scenario
        Default: ISO 8608 class B at 20 m/s, 28 ms, the MR damper replacing c_s.
    t_end, metrics_start : float
        Duration and the start of the RMS window [s].
    sensors, observer : optional
        Default :class:`SensorSet` (ADXL357 noise) and :class:`KalmanObserver`.
    engine : {"auto", "numpy", "numba"}
        Of the true-state and the estimated runs alike.
    faults : FaultSchedule, optional
        Also run every controller with estimated states and these sensor
        faults, in the batch of the unfaulted estimated runs (same roads, same
        sensor noise per seed): the result's ``faults`` entry.

    Returns
    -------
    dict
        ``settings``; ``passive`` {``body_acc_rms_m_s2``}; ``controllers``: one
        entry per name with ``true`` and ``estimated`` {``body_acc_rms_m_s2``,
        ``gain_over_passive_fraction``, ``status``} and
        ``gain_retained_fraction`` (estimated gain / true gain; None when the
        true gain is not positive); ``best``: the name with the largest
        true-state gain (the controller that won in simulation); with
        ``faults``, ``faults``: the schedule and, per controller, the
        unfaulted and faulted estimated-state metrics, their ratios, the fault
        counters summed over the seeds and the share of time in the fallback.
    """
    from ..control import make_controller
    from ..params import Actuator
    from ..roads import make_road
    from ..simulate import Scenario, kernel_available, simulate
    from .closed_loop import simulate_sensed

    if layout not in ("parallel", "replace"):
        raise ParameterError(f"`layout` must be 'parallel' or 'replace' (got {layout!r})")
    seeds = [int(s) for s in seeds]
    if not seeds or not controllers:
        raise ParameterError("`controllers` and `seeds` must not be empty")
    sensors = sensors or SensorSet(sample_time=control_dt)
    params = params or {}
    act = Actuator(delay=delay, max_delay=max(0.1, delay + 0.01))

    def scen(name):
        kw = dict(params.get(name, {}))
        if name in ("dd_smc", "smc", "smith"):
            kw.setdefault("design_delay", delay)
        ctrl = make_controller(name, **kw)
        return [Scenario(controller=ctrl, road=make_road(road, speed=speed, seed=s), actuator=act,
                         passive_damping=layout == "parallel") for s in seeds]

    names = list(controllers)
    batch = [sc for name in names for sc in scen(name)]
    passive = scen("passive")
    if engine == "auto":
        engine = "numba" if kernel_available() else "numpy"
    kw = dict(t_end=t_end, dt=dt, control_dt=control_dt, record=False, metrics_start=metrics_start)
    true = simulate(batch + passive, engine=engine, **kw)
    if faults is not None and not isinstance(faults, FaultSchedule):
        raise ParameterError(f"`faults` must be a FaultSchedule (got {type(faults).__name__})")
    sensed = simulate_sensed(batch + (batch if faults is not None else []), sensors, observer,
                             faults=[None] * len(batch) + ([faults] * len(batch) if faults is not None else []),
                             engine=engine, **kw)
    est = sensed.result
    ns = len(seeds)
    a_pass = float(np.mean(true.summary["body_acc_rms"][len(batch):]))
    rows = []
    for i, name in enumerate(names):
        sl = slice(i * ns, (i + 1) * ns)
        a_true = float(np.mean(true.summary["body_acc_rms"][sl]))
        a_est = float(np.mean(est.summary["body_acc_rms"][sl]))
        g_true = (a_pass - a_true) / a_pass
        g_est = (a_pass - a_est) / a_pass
        rows.append({
            "controller": name,
            "true": {"body_acc_rms_m_s2": a_true, "gain_over_passive_fraction": g_true,
                     "status": "ok" if all(s == "ok" for s in true.status[sl]) else "diverged"},
            "estimated": {"body_acc_rms_m_s2": a_est, "gain_over_passive_fraction": g_est,
                          "status": "ok" if all(s == "ok" for s in est.status[sl]) else "diverged"},
            "gain_retained_fraction": g_est / g_true if g_true > 0 else None,
        })
    best = max(rows, key=lambda r: r["true"]["gain_over_passive_fraction"])["controller"]
    extra = {} if faults is None else {"faults": _fault_rows(names, ns, est, sensed.status, faults,
                                                                t_end=t_end, control_dt=control_dt)}
    return extra | {
        "settings": {"road": road, "speed_m_s": speed, "delay_s": delay, "layout": layout, "seeds": seeds,
                     "t_end_s": t_end, "metrics_start_s": metrics_start, "dt_s": dt, "control_dt_s": control_dt,
                     "sensors": sensors.describe(), "engine_true": engine, "engine_estimated": est.engine,
                     "observer": "Kalman, steady-state gain" if observer is None or observer.kind == "steady"
                     else "Kalman, time-varying gain"},
        "passive": {"body_acc_rms_m_s2": a_pass},
        "controllers": rows,
        "best": best,
    }


#: Fault counters summed over the seeds in the faulted rows (:data:`.health.STATUS_FIELDS` names).
FAULT_COUNTERS = tuple(name for name, _ in STATUS_FIELDS if name not in ("mode", "fault_flags"))
_FAULT_METRICS = (("body_acc_rms_m_s2", "body_acc_rms"), ("tire_load_rms_N", "tire_load_rms"),
                  ("deflection_rms_m", "deflection_rms"))


def _fault_rows(names, ns: int, est, status, faults: FaultSchedule, *, t_end: float, control_dt: float) -> dict:
    """Each controller with estimated states, unfaulted (the first ``len(names) * ns``
    scenarios of ``est``) and faulted (the rest): mean metrics over the seeds, the
    faulted/unfaulted ratios (of the means; per seed: min and max), the fault
    counters summed over the seeds and the share of the record in the fallback."""
    n0 = len(names) * ns
    rows = []
    for i, name in enumerate(names):
        clean = slice(i * ns, (i + 1) * ns)
        bad = slice(n0 + i * ns, n0 + (i + 1) * ns)
        row = {"controller": name, "unfaulted": {}, "faulted": {}, "faulted_over_unfaulted": {"unit": "ratio"}}
        for key, col in _FAULT_METRICS:
            a, b = est.summary[col][clean], est.summary[col][bad]
            row["unfaulted"][key] = float(np.mean(a))
            row["faulted"][key] = float(np.mean(b))
            ratio = row["faulted_over_unfaulted"]
            ratio[col] = float(np.mean(b) / np.mean(a))
            ratio[f"{col}_per_seed_min"] = float(np.min(b / a))
            ratio[f"{col}_per_seed_max"] = float(np.max(b / a))
        for part, sl in (("unfaulted", clean), ("faulted", bad)):
            row[part]["status"] = "ok" if all(s == "ok" for s in est.status[sl]) else "diverged"
        st = status[bad]
        row["counters_summed_over_seeds"] = {k: int(sum(d[k] for d in st)) for k in FAULT_COUNTERS}
        row["fallback_time_fraction"] = float(np.mean([d["fallback_samples"] for d in st]) * control_dt / t_end)
        row["unfaulted_fallback_samples"] = int(sum(d["fallback_samples"] for d in status[clean]))
        rows.append(row)
    return {"schedule": faults.describe(), "controllers": rows,
            "note": ("counters and the fallback share cover the whole record; the RMS values start at "
                     "metrics_start_s; unfaulted and faulted runs share the roads and the sensor noise")}


def sensing_markdown(data: dict) -> str:
    """The report section of :func:`sensing_comparison`'s result."""
    st = data["settings"]
    sens = st["sensors"]
    s = ["## With the sensors a car has: estimated states against true states", ""]
    s.append(f"The best predictor-based law with the production sensor set (body and wheel accelerometers "
             f"at {sens['body_acc']['noise_density_m_s2_per_sqrt_hz']:.3g} (m/s²)/√Hz, the noise density of "
             f"the ADXL357 data sheet, biases {sens['body_acc']['bias_m_s2']:g} and "
             f"{sens['wheel_acc']['bias_m_s2']:g} m/s², a stroke sensor) and the Kalman observer "
             f"({st['observer']}) in place of the true state and road height, beside the same law with "
             f"the true state: {st['road']} at {st['speed_m_s']:g} m/s, {1000 * st['delay_s']:.0f} ms, "
             f"layout {st['layout']}, seeds {st['seeds'][0]}–{st['seeds'][-1]}, {st['t_end_s']:g} s, "
             f"a_b RMS from {st['metrics_start_s']:g} s.")
    s.append("")
    s.append("| controller | a_b RMS, true state [m/s²] | a_b RMS, estimated [m/s²] | gain over passive kept |")
    s.append("|---|---:|---:|---:|")
    for c in data["controllers"]:
        kept = c["gain_retained_fraction"]
        s.append(f"| {c['controller']} | {c['true']['body_acc_rms_m_s2']:.3f} | "
                 f"{c['estimated']['body_acc_rms_m_s2']:.3f} | "
                 + (f"{100 * kept:.0f} %" if kept is not None else "–") + " |")
    s.append(f"| passive | {data['passive']['body_acc_rms_m_s2']:.3f} | | |")
    s.append("")
    return "\n".join(s)
