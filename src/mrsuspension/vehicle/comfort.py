"""Vehicle metrics: heave, pitch and roll, ISO 2631-1 multi-axis a_v at the driver seat, per corner.

ISO 2631-1:1997 for comfort of a seated person (Section 8.2, Table 1 of
the axis multiplying factors): the vertical acceleration at the seat point
weighted with Wk (k_z = 1), the pitch and roll accelerations weighted with We
(k_ry = 0.40 m/rad for pitch, k_rx = 0.63 m/rad for roll), combined as the
vibration total value (Eq. 9 of the standard)

    a_v = sqrt(k_z^2 a_wz^2 + k_ry^2 a_w,pitch^2 + k_rx^2 a_w,roll^2)  [m/s^2].

The seat's vertical acceleration is ``ddz - x_s ddtheta + y_s ddphi`` at the
seat point (x_s, y_s) (:attr:`VehicleModel.seat_position`). The model has
no longitudinal or lateral body motion, so the x and y translational terms
of the standard (and the fore-aft acceleration that pitch gives a seat above
the pitch axis) are absent; a_v here is a lower bound of the standard's.
The filters are those of :mod:`mrsuspension.metrics` (Annex A, Table A.2).

Two ways to the same numbers: :func:`vibration_total_value` filters recorded
series after the run (``scipy.signal.sosfilt`` at the recording rate); the
vehicle engines filter the same signals at every plant step while they run
(:func:`mrsuspension.simulate.running.wk_step`, the quarter car's running Wk,
on the Wk and We sections at the plant rate), so a run without records has
them too (:func:`running_total_value`). :func:`scenario_metrics` takes the
records where there are any (as the quarter car's metrics do), else the
running values.
"""
from __future__ import annotations

import math

import numpy as np

from .. import metrics as qmetrics
from ..summary import scenario_metrics as quarter_metrics, series_start

__all__ = ["AXIS_FACTORS", "seat_geometry", "seat_acceleration", "vibration_total_value", "running_total_value",
           "total_value", "scenario_metrics"]

#: ISO 2631-1:1997 Table 1 (comfort, seated, seat surface): vertical z [-],
#: pitch about y and roll about x [m/rad].
AXIS_FACTORS = {"heave": 1.0, "pitch": 0.40, "roll": 0.63}

_BODY_UNITS = {"heave": "m_s2", "pitch": "rad_s2", "roll": "rad_s2"}


def seat_geometry(seat_position, body_dofs) -> np.ndarray:
    """(nb,) the seat's vertical acceleration per body acceleration: 1 for heave,
    -x_s [m/rad] for pitch, y_s for roll (the seat at (x_s, y_s))."""
    x, y = seat_position
    geo = {"heave": 1.0, "pitch": -x, "roll": y}
    return np.array([geo[name] for name in body_dofs], dtype=float)


def seat_acceleration(body_acceleration: np.ndarray, seat_position, body_dofs) -> np.ndarray:
    """Vertical acceleration at the seat point [m/s^2] from (..., nt, nb) body accelerations."""
    geo = seat_geometry(seat_position, body_dofs)
    return sum(geo[j] * body_acceleration[..., j] for j in range(len(body_dofs)))


def total_value(seat_a_wz: float, rotational: dict) -> dict:
    """The metric keys of ISO 2631-1 Eq. 9 from the weighted RMS values: ``seat_a_wz``
    [m/s^2] and ``rotational`` {"pitch": a_w, "roll": a_w} [rad/s^2] (the DOFs present)."""
    out = {"seat_a_wz_m_s2": float(seat_a_wz)}
    total = (AXIS_FACTORS["heave"] * out["seat_a_wz_m_s2"]) ** 2
    for name, aw in rotational.items():
        out[f"{name}_a_w_rad_s2"] = float(aw)
        total += (AXIS_FACTORS[name] * float(aw)) ** 2
    out["a_v_m_s2"] = math.sqrt(total)
    out["comfort_class"] = " / ".join(qmetrics.comfort_class(out["a_v_m_s2"]))
    return out


def vibration_total_value(body_acceleration: np.ndarray, fs: float, seat_position, body_dofs,
                          *, start: float | None = None) -> dict:
    """ISO 2631-1 a_v and its weighted components (module docstring).

    Parameters
    ----------
    body_acceleration : ndarray (nt, nb)
        Heave [m/s^2], pitch, roll [rad/s^2] accelerations sampled at ``fs``.
    fs : float
        Sampling rate [Hz] (> 200 Hz for Wk).
    seat_position : (float, float)
    body_dofs : tuple of str
    start : float, optional
        Skip the weighted signals before ``start`` [s].

    Returns
    -------
    dict
        ``a_v_m_s2``, ``seat_a_wz_m_s2`` and, where present,
        ``pitch_a_w_rad_s2``, ``roll_a_w_rad_s2``.
    """
    seat = seat_acceleration(body_acceleration, seat_position, body_dofs)
    awz = float(qmetrics.rms(qmetrics.wk_filter(seat, fs), fs=fs if start is not None else None, start=start))
    rot = {name: float(qmetrics.rms(qmetrics.we_filter(body_acceleration[..., j], fs),
                                    fs=fs if start is not None else None, start=start))
           for j, name in enumerate(body_dofs) if name != "heave"}
    return total_value(awz, rot)


def running_total_value(result, i: int) -> dict:
    """:func:`vibration_total_value`'s keys for scenario ``i`` from the engine's running
    weighted RMS values (every plant step from ``metrics_start``; ``result.summary["comfort"]``);
    {} where the plant rate is 200 Hz or less (the weightings are not defined)."""
    w = result.summary["comfort"]
    if not np.isfinite(w["seat_a_wz"][i]):
        return {}
    return total_value(w["seat_a_wz"][i], {name: w[f"{name}_a_w"][i] for name in result.body_dofs
                                           if name != "heave"})


def scenario_metrics(result, i: int, *, excitation_start: float = 0.0) -> dict:
    """Metrics of scenario ``i`` of a :class:`~.result.VehicleResult`.

    ``metrics``: ``<dof>_acc_rms_<unit>``, ``<dof>_acc_peak_<unit>`` for
    heave (m_s2), pitch and roll (rad_s2) from the running metrics (every
    plant step); ``a_v_m_s2``, its components and ``comfort_class`` from the
    recorded series (:func:`vibration_total_value`), or without series (or with
    series too coarse for the weightings, 200 Hz or less, or of 64 samples or
    fewer) from the running weighted values (:func:`running_total_value`);
    ``status``, ``diverged_at_s``. ``corners``: per corner name the quarter
    car's keys (:func:`mrsuspension.summary.scenario_metrics`: the tyre-contact
    and travel-stop keys ``lift_off_time_s``, ``lift_off_count``,
    ``longest_flight_s``, ``tire_force_min_N``, ``stop_contact_time_s``,
    ``stop_force_peak_N`` among them) plus ``tire_load_peak_N`` and
    ``lift_off_fraction``.
    """
    body = {}
    for name in result.body_dofs:
        unit = _BODY_UNITS[name]
        body[f"{name}_acc_rms_{unit}"] = float(result.summary["body"][name]["acc_rms"][i])
        body[f"{name}_acc_peak_{unit}"] = float(result.summary["body"][name]["acc_peak"][i])
    t = result.time
    if result.body_acceleration is not None and t.size > 64 and 1.0 / (t[1] - t[0]) > 200.0:
        veh = result.scenarios[i].vehicle
        body.update(vibration_total_value(result.body_acceleration[i], 1.0 / (t[1] - t[0]),
                                          veh.seat_position, result.body_dofs, start=series_start(result)))
    else:      # no series, or too coarse or short for the weightings: the running values
        body.update(running_total_value(result, i))
    ok = result.status[i] == "ok"
    if not ok:
        # a diverged run has no meaningful metric: null (as the quarter car's), never a
        # huge number with a comfort class
        body = dict.fromkeys(body)
    body["status"] = result.status[i]
    body["diverged_at_s"] = None if np.isnan(result.diverged_at[i]) else float(result.diverged_at[i])
    corners = {}
    for c, name in enumerate(result.corner_names):
        q = quarter_metrics(result.corner(c), i, excitation_start=excitation_start)
        s = result.summary["corners"][name]
        q["tire_load_peak_N"] = float(s["tire_load_peak"][i]) if ok else None
        q["lift_off_fraction"] = float(s["lift_off_fraction"][i]) if ok else None
        q["wheel_lift_off"] = bool(s["lift_off_fraction"][i] > 0) if ok else None
        q["static_tire_load_N"] = float(result.static_tire_load[i, c])
        q.pop("status", None)
        q.pop("diverged_at_s", None)
        corners[name] = q
    return {"metrics": body, "corners": corners}
