"""The result of a batched vehicle simulation, and its view corner by corner.

:meth:`VehicleResult.corner` returns a quarter-car
:class:`~mrsuspension.simulate.SimulationResult` of one corner (its states
``[z_i, s_i, dz_i, ds_i]``, the body acceleration above it, its tyre load
...), so :func:`mrsuspension.summary.scenario_metrics` gives every corner the
quarter car's metric keys; :meth:`VehicleResult.metrics` adds the body's
(heave, pitch, roll, ISO 2631-1 a_v; :mod:`.comfort`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..simulate.result import PLANT_METRICS, ScenarioStatus, SimulationResult, status_messages
from ..simulate.running import SETTLING_SIGNALS, corner_metrics, weighted_rms
from .layout import ACC_COUNT, CHANNELS, CORNER_ACC, acc_index
from .model import corner_quarter_cars

__all__ = ["VehicleResult", "build_result", "vehicle_messages"]


@dataclass(frozen=True)
class VehicleResult(ScenarioStatus):
    """Time series, running metrics and status of every scenario of a vehicle batch.

    Attributes
    ----------
    time : ndarray (n_times,)
        Recorded times [s].
    states : ndarray (n, n_times, nx) or None
        ``[q, s, dq, ds]`` (:mod:`.model`).
    body_acceleration : ndarray (n, n_times, nb) or None
        Heave [m/s^2], pitch and roll [rad/s^2] accelerations.
    corner_series : dict of ndarray (n, n_times, nc), or None values
        :data:`.layout.CHANNELS`: body vertical acceleration above the corner
        [m/s^2], tyre dynamic load [N] (k_t (z_t - z_r) + c_t (dz_t - dz_r),
        with the unilateral tyre at most the static load), road [m], desired
        force [N], current command and applied [A], damper force [N].
    summary : dict
        ``"body"``: per DOF name, ``acc_rms`` and ``acc_peak``; ``"corners"``:
        per corner name, the quarter car's :data:`~mrsuspension.simulate.SUMMARY_KEYS`
        plus ``tire_load_peak``, ``lift_off_fraction`` and the tyre-contact and
        travel-stop metrics of :data:`~mrsuspension.simulate.result.PLANT_METRICS`
        (``lift_off_time_s``, ``lift_off_count``, ``longest_flight_s``,
        ``tire_force_min_N``, ``stop_contact_time_s``, ``stop_force_peak_N``, ...)
        and the quarter car's running ``body_acc_weighted_rms`` (Wk) and
        ``<signal>_settling_time`` (:data:`~mrsuspension.simulate.running.SETTLING_SIGNALS`);
        ``"comfort"``: the ISO 2631-1 running weighted RMS values of :mod:`.comfort`,
        ``seat_a_wz`` [m/s^2] and per rotational DOF ``<dof>_a_w`` [rad/s^2]
        (NaN where the plant rate is 200 Hz or less); arrays (n,).
    status, message, diverged_at
        As :class:`~mrsuspension.simulate.SimulationResult`; a completed run
        that hit a travel stop says so in its message (each corner's time on
        each stop it touched, and the largest stop force).
    wheelbase_delay_s : ndarray (n,)
        L / v of each scenario; ``wheelbase_delay_applied_s`` the whole number
        of road steps actually used.
    preview_covers_delay : ndarray (n, nc) bool
        Where the rear corner's wheelbase window (L / v, whole controller
        samples) reaches past its actuator delay (the scenario's delay profile's
        longest delay over the run, when it has one; True also where no preview
        is used).
    sensing : dict or None
        With sensors in the loop (``run_vehicles(sensors=...)``): ``status``,
        per scenario a tuple of each corner's mode and fault counters
        (:mod:`mrsuspension.estimation.health` names, as the quarter car's
        :class:`~mrsuspension.sensing.closed_loop.SensedResult`); with
        ``record_sensing`` also ``control_time_s`` (n_control,),
        ``measurements`` (n, nc, n_control, 3), ``estimates`` (n, nc,
        n_control, 7), ``modes`` (n, nc, n_control) and ``body_velocity_m_s``
        (n, nc, n_control), the body velocity each law read
        (:func:`mrsuspension.estimation.sample.body_velocity`), and with the
        wheelbase preview ``wheelbase_track_m`` (n, nc, n_control): the road
        height each rear corner's window holds for each sample (the front
        corner's reconstructed road, :func:`mrsuspension.estimation.sample.track_point`;
        0 for the corners without one). None without sensors.
    metrics_start : float
        Time [s] of the first plant step the running metrics count; the metrics
        computed from the recorded series (:meth:`metrics`) use the same window.
    """

    time: np.ndarray
    states: np.ndarray | None
    body_acceleration: np.ndarray | None
    corner_series: dict
    summary: dict
    status: tuple
    message: tuple
    diverged_at: np.ndarray
    scenarios: tuple
    engine: str
    kind: str
    body_dofs: tuple
    corner_names: tuple
    static_tire_load: np.ndarray
    wheelbase_delay_s: np.ndarray
    wheelbase_delay_applied_s: np.ndarray
    preview_covers_delay: np.ndarray
    sensing: dict | None = None
    metrics_start: float = 0.0
    _corners: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def corner(self, c: int | str) -> SimulationResult:
        """Corner ``c`` (index or name) of every scenario as a quarter-car result.

        Built on the first call and kept (the metrics of every scenario read
        every corner): the same object on each call, to be treated as read-only.
        """
        i = self.corner_names.index(c) if isinstance(c, str) else int(c)
        if i not in self._corners:
            self._corners[i] = self._corner(i)
        return self._corners[i]

    def _corner(self, i: int) -> SimulationResult:
        name = self.corner_names[i]
        summ = {k: v.copy() for k, v in self.summary["corners"][name].items()
                if k in ("body_acc_rms", "deflection_rms", "tire_deflection_rms", "tire_load_rms",
                         "body_acc_peak", "deflection_peak", "tire_deflection_peak")}
        qcars = []
        from ..simulate import Scenario
        for sc in self.scenarios:
            qc = corner_quarter_cars(sc.vehicle)[i]
            corner = sc.vehicle.corners[i]
            qcars.append(Scenario(vehicle=qc, damper=corner.damper, actuator=corner.actuator,
                                  road=sc.road.base, label=f"{sc.label} {name}".strip()))
        series = dict.fromkeys(("states", "body_acceleration", "suspension_deflection", "tire_deflection",
                                "tire_load", "road", "desired_force", "current_command",
                                "current_applied", "damper_force"))
        if self.states is not None:
            sc0 = self.scenarios[0].vehicle
            nb, nc = sc0.n_body, sc0.n_corners
            nv = nb + nc
            X = self.states
            # Each scenario's own corner map: a batch may mix geometries (CG, wheelbase,
            # track), and the body above corner i is T_i q of that scenario's car.
            rows = np.array([sc.vehicle.corner_map()[i] for sc in self.scenarios])
            z = np.empty(X.shape[:2])
            dz = np.empty(X.shape[:2])
            for row in np.unique(rows, axis=0):
                same = np.flatnonzero((rows == row).all(axis=1))
                z[same] = X[same, :, :nb] @ row
                dz[same] = X[same, :, nv:nv + nb] @ row
            states = np.stack((z, X[:, :, nb + i], dz, X[:, :, nv + nb + i]), axis=-1)
            cs = self.corner_series
            road = cs["road"][:, :, i]
            series.update(states=states, body_acceleration=cs["body_acceleration"][:, :, i],
                          suspension_deflection=states[:, :, 1].copy(),
                          tire_deflection=states[:, :, 0] - states[:, :, 1] - road,
                          tire_load=cs["tire_load"][:, :, i], road=road,
                          desired_force=cs["desired_force"][:, :, i],
                          current_command=cs["current_command"][:, :, i],
                          current_applied=cs["current_applied"][:, :, i],
                          damper_force=cs["damper_force"][:, :, i])
        own = self.summary["corners"][name]
        # (no settling times on stationary roads: mrsuspension.simulate.running.tracks_settling)
        running = {k: own[k].copy() for k in PLANT_METRICS + _CORNER_RUNNING if k in own}
        return SimulationResult(time=self.time, status=self.status, message=self.message,
                                diverged_at=self.diverged_at.copy(), summary=summ, scenarios=tuple(qcars),
                                engine=self.engine, running=running, metrics_start=self.metrics_start, **series)

    def metrics(self, i: int = 0, *, excitation_start: float = 0.0) -> dict:
        """JSON-ready metrics of scenario ``i``: the body's and each corner's (:mod:`.comfort`)."""
        from .comfort import scenario_metrics
        return scenario_metrics(self, i, excitation_start=excitation_start)


#: The quarter car's running metrics a corner hands to its quarter-car view
#: (:func:`mrsuspension.summary.scenario_metrics` reads them without series).
_CORNER_RUNNING = ("tire_load_peak", "lift_off_fraction", "body_acc_weighted_rms") + tuple(
    f"{key}_settling_time" for key in SETTLING_SIGNALS)


def _stop_note(corners: dict, i: int) -> str:
    """"; hit the travel stops (<corner> <stop> stop for <t> s, ...; peak stop force <F> N)"
    for scenario ``i``, or "" when no corner touched a stop."""
    hit, peak = [], 0.0
    for name, c in corners.items():
        for stop in ("compression", "rebound"):
            t = float(c[f"{stop}_stop_time_s"][i])
            if t > 0:
                hit.append(f"{name} {stop} stop for {t:.4f} s")
        peak = max(peak, float(c["stop_force_peak_N"][i]))
    return f"; hit the travel stops ({', '.join(hit)}; peak stop force {peak:.3g} N)" if hit else ""


def vehicle_messages(diverged_at: np.ndarray, corners: dict) -> tuple[tuple, tuple]:
    """(status, message) per scenario of a vehicle batch: its divergence time and,
    for a completed run, the stops each corner (``corners``: name -> metrics) touched."""
    status, message = status_messages(diverged_at, "(1 m of travel or stroke, 1 rad, 50 m/s or rad/s)")
    return tuple(status), tuple(m + (_stop_note(corners, i) if st_ == "ok" else "")
                                for i, (st_, m) in enumerate(zip(status, message)))


def build_result(scenarios, grid, b, st, rec, engine: str, sensing=None, metrics_start_step: int = 0) -> VehicleResult:
    veh = scenarios[0].vehicle
    count = np.maximum(st.acc[:, ACC_COUNT], 1.0)
    acc = st.acc
    body = {}
    for j, name in enumerate(veh.body_dofs):
        body[name] = {"acc_rms": np.sqrt(acc[:, acc_index("body_sq", j)] / count),
                      "acc_peak": acc[:, acc_index("body_peak", j)].copy()}
    corners = {}
    starts = np.array([sc.road.start for sc in scenarios])
    for i, name in enumerate(veh.corner_names):
        base = acc_index(CORNER_ACC[0], i)
        corners[name] = corner_metrics(acc[:, base:base + len(CORNER_ACC)].T, count,
                                       t_end=grid.n_steps * grid.dt, dt=grid.dt, static_load=b.static_load[:, i],
                                       has_wk=b.has_wk, settling=b.settling, rel_band=b.rel_band,
                                       settle_start=b.settle_start, start_s=starts)
    comfort = {"seat_a_wz": weighted_rms(acc[:, acc_index("weighted_sum", 0)], count, b.has_wk)}
    for j, dof in enumerate(veh.body_dofs):
        if dof != "heave":
            comfort[f"{dof}_a_w"] = weighted_rms(acc[:, acc_index("weighted_sum", j)], count, b.has_wk)
    status, message = vehicle_messages(st.diverged_at, corners)
    time = np.arange(grid.n_record) * grid.dt * grid.record_every
    if rec is None:
        states = body_acc = None
        cseries = dict.fromkeys(CHANNELS)
    else:
        states, body_acc, rc = rec
        cseries = {name: rc[:, :, c, :] for c, name in enumerate(CHANNELS)}
    ds = 0.5 * grid.dt
    return VehicleResult(
        time=time, states=states, body_acceleration=body_acc, corner_series=cseries,
        summary={"body": body, "corners": corners, "comfort": comfort}, status=tuple(status), message=tuple(message),
        diverged_at=st.diverged_at.copy(), scenarios=tuple(scenarios), engine=engine, kind=veh.kind,
        body_dofs=veh.body_dofs, corner_names=veh.corner_names, static_tire_load=b.static_load.copy(),
        wheelbase_delay_s=b.wheelbase_delay_s.copy(),
        wheelbase_delay_applied_s=b.wheelbase_delay_samples * ds,
        preview_covers_delay=b.preview_covers.copy(), sensing=_sensing(sensing, b, grid, st),
        metrics_start=metrics_start_step * grid.dt)


def _sensing(hook, b, grid, st) -> dict | None:
    """The ``sensing`` entry of a vehicle result from the batch's sensing hook (rows s * nc + i)."""
    if hook is None or not hook._ready:
        return None
    from ..estimation.health import status_dict
    n, nc = b.n, b.nc
    status = tuple(tuple(status_dict(hook.fs[s * nc + i]) for i in range(nc)) for s in range(n))
    out = {"status": status}
    if hook.record:
        n_ctrl = hook.meas_rec.shape[0]
        out |= {"control_time_s": np.arange(n_ctrl) * grid.control_dt,
                "measurements": np.transpose(hook.meas_rec, (2, 0, 1)).reshape(n, nc, n_ctrl, 3),
                "estimates": np.transpose(hook.est_rec, (2, 0, 1)).reshape(n, nc, n_ctrl, -1),
                "modes": hook.mode_rec.T.reshape(n, nc, n_ctrl).copy(),
                "body_velocity_m_s": hook.bv_rec.T.reshape(n, nc, n_ctrl).copy()}
        if (st.preview.source >= 0).any():
            out["wheelbase_track_m"] = np.where((st.preview.source >= 0)[:, :, None], st.preview.heights, 0.0)
    return out
