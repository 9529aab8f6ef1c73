"""The result of a batched simulation."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import DivergedSimulationError
from . import running as _running

__all__ = ["SimulationResult", "SUMMARY_KEYS", "RUNNING_KEYS", "ScenarioStatus", "status_messages",
           "RUNNING_METRICS", "running_metrics", "PLANT_METRICS"]

#: The one set of metric keys: unit-named key -> key of the engines' running
#: ``SimulationResult.summary`` (accumulated at every plant step).
RUNNING_METRICS = {
    "body_acc_rms_m_s2": "body_acc_rms",
    "deflection_rms_m": "deflection_rms",
    "tire_deflection_rms_m": "tire_deflection_rms",
    "tire_load_rms_N": "tire_load_rms",
    "body_acc_peak_m_s2": "body_acc_peak",
    "deflection_peak_m": "deflection_peak",
    "tire_deflection_peak_m": "tire_deflection_peak",
}


#: Running metrics every engine accumulates per scenario (SI units).
SUMMARY_KEYS = ("body_acc_rms", "deflection_rms", "tire_deflection_rms", "tire_load_rms",
                "body_acc_peak", "deflection_peak", "tire_deflection_peak")

#: Series-free metrics the engines accumulate too (``SimulationResult.running``).
RUNNING_KEYS = ("tire_load_peak", "body_acc_weighted_rms", "lift_off_fraction", "body_acc_settling_time",
                "deflection_settling_time", "tire_deflection_settling_time", "tire_load_settling_time")

#: Tyre-contact and travel-stop metrics every engine accumulates (in ``running``,
#: unit-named; :data:`.running.PLANT_METRICS`).
PLANT_METRICS = _running.PLANT_METRICS


def status_messages(diverged_at: np.ndarray, bounds: str, stop_times=None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(status, message) per scenario from its divergence time (NaN: completed);
    ``bounds`` names the bounds the state left, for the message; ``stop_times``
    (time on the compression stop [s], on the rebound stop [s], stop-force peak
    [N], each (n,)) adds to a completed run's message that it hit the stops."""
    status, message = [], []
    for i, t in enumerate(diverged_at):
        if np.isnan(t):
            status.append("ok")
            message.append("completed" + ("" if stop_times is None else _stop_note(stop_times, i)))
        else:
            status.append("diverged")
            message.append(f"diverged at t = {t:.4f} s: the state left the bounds {bounds} or became "
                           "non-finite; later samples hold the last bounded state")
    return tuple(status), tuple(message)


def _stop_note(stop_times, i: int) -> str:
    comp, reb, peak = (float(np.asarray(v)[i]) for v in stop_times)
    hit = [f"{name} stop for {tt:.4f} s" for name, tt in (("compression", comp), ("rebound", reb)) if tt > 0]
    if not hit:
        return ""
    return f"; hit the travel stops ({', '.join(hit)}; peak stop force {peak:.0f} N)"


class ScenarioStatus:
    """``success``, ``n`` and ``raise_if_diverged`` of a result with ``status`` and ``message``."""

    @property
    def success(self) -> bool:
        """True when every scenario stayed finite and bounded."""
        return all(s == "ok" for s in self.status)

    @property
    def n(self) -> int:
        return len(self.status)

    def raise_if_diverged(self):
        """Raise :class:`DivergedSimulationError` listing diverged scenarios."""
        bad = [f"#{i}: {m}" for i, (s, m) in enumerate(zip(self.status, self.message)) if s != "ok"]
        if bad:
            raise DivergedSimulationError("; ".join(bad))
        return self


@dataclass(frozen=True)
class SimulationResult(ScenarioStatus):
    """Time series and status of every scenario of a batch.

    Arrays are (n_scenarios, n_times) unless noted; they are None when the
    run was asked for metrics only (``record=False``).

    Attributes
    ----------
    time : ndarray (n_times,)
        Recorded times [s].
    states : ndarray (n, n_times, 4)
        [z_b, z_b - z_t, dz_b, dz_b - dz_t] [m, m, m/s, m/s].
    body_acceleration, suspension_deflection, tire_deflection : ndarray
        ddz_b [m/s^2], z_b - z_t [m], z_t - z_r [m].
    tire_load : ndarray
        Tyre dynamic load k_t (z_t - z_r) [N].
    road : ndarray
        z_r [m].
    desired_force : ndarray
        The law's desired force [N]; for a current law, the Sigmoid force its
        commanded current gives at the sampled state.
    current_command, current_applied : ndarray
        Coil current [A] commanded and reaching the damper (after delay and
        lag). With an ideal actuator these hold forces [N].
    damper_force : ndarray
        Controllable force acting on the car [N] (0 for the passive car).
    status : tuple of str
        "ok" or "diverged" per scenario.
    message : tuple of str
        Human-readable status per scenario.
    diverged_at : ndarray (n,)
        Time of divergence [s]; NaN where the scenario stayed finite.
    summary : dict of ndarray (n,)
        Running metrics (:data:`SUMMARY_KEYS`) from ``metrics_start`` on,
        accumulated at every plant step; for a diverged scenario, up to the
        divergence.
    scenarios : tuple
        The scenarios, in order.
    engine : str
        "numpy" or "numba".
    running : dict of ndarray (n,)
        Metrics the engines accumulate at every plant step so that a
        metrics-only run needs no series (:data:`RUNNING_KEYS`,
        :mod:`.running`): ``tire_load_peak`` [N], ``body_acc_weighted_rms``
        (ISO 2631-1 Wk at the plant rate, from ``metrics_start``; NaN when
        1/dt <= 200 Hz) [m/s^2], ``lift_off_fraction``, and
        ``<signal>_settling_time`` [s] from the road's excitation start (NaN
        where the response did not settle in the +-5 % band of its peak;
        absent when every road of the batch is stationary,
        :func:`.running.tracks_settling`), and the tyre-contact and travel-stop metrics of :data:`PLANT_METRICS`.
    metrics_start : float
        Time [s] of the first plant step the running metrics count (``metrics_start``
        rounded up to a whole plant step); the metrics computed from the recorded
        series (:func:`mrsuspension.summary.scenario_metrics`) use the same window.
    """

    time: np.ndarray
    states: np.ndarray | None
    body_acceleration: np.ndarray | None
    suspension_deflection: np.ndarray | None
    tire_deflection: np.ndarray | None
    tire_load: np.ndarray | None
    road: np.ndarray | None
    desired_force: np.ndarray | None
    current_command: np.ndarray | None
    current_applied: np.ndarray | None
    damper_force: np.ndarray | None
    status: tuple
    message: tuple
    diverged_at: np.ndarray
    summary: dict
    scenarios: tuple
    engine: str = "numpy"
    running: dict = field(default_factory=dict)
    metrics_start: float = 0.0

    def metrics(self, i: int = 0) -> dict:
        """Summary metrics of scenario ``i`` as a JSON-ready dict under unit-named keys
        (``body_acc_rms_m_s2``, ...; :data:`RUNNING_METRICS`);
        None for every metric of a diverged scenario."""
        out = running_metrics(self, i)
        out["status"] = self.status[i]
        out["diverged_at_s"] = None if np.isnan(self.diverged_at[i]) else float(self.diverged_at[i])
        return out


def running_metrics(result: "SimulationResult", i: int) -> dict:
    """The running metrics of scenario ``i`` under their unit-named keys.

    A diverged scenario gets None for every metric (its partial sums up to
    the divergence mean nothing).
    """
    ok = result.status[i] == "ok"
    out = {k: float(result.summary[v][i]) if ok else None for k, v in RUNNING_METRICS.items()}
    # Tyre contact and travel stops (PLANT_METRICS), where the engine accumulates them.
    for k in PLANT_METRICS:
        if k in result.running:
            v = float(result.running[k][i])
            out[k] = (int(v) if k == "lift_off_count" else v) if ok and np.isfinite(v) else None
    return out
