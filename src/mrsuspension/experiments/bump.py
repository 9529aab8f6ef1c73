"""Bump experiment: Table 4 and Figs. 6-8 (and Figs. 9-10 with a random delay)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..actuator import random_delay_profile
from ..roads import Bump
from ..simulate import simulate
from ..summary import scenario_metrics
from .setup import ALL_CONTROLLERS, PAPER_CONTROLLERS, Setup, scenario

__all__ = ["BumpData", "run_bump", "run_time_varying", "BUMP_KEYS"]

#: results.json keys of the bump experiment and the summary keys they come from.
BUMP_KEYS = {
    "body_acc_peak_m_s2": "body_acc_peak_m_s2",
    "body_acc_settling_time_s": "body_acc_settling_time_s",
    "deflection_peak_m": "deflection_peak_m",
    "deflection_settling_time_s": "deflection_settling_time_s",
    "tire_deflection_peak_m": "tire_deflection_peak_m",
    "tire_deflection_settling_time_s": "tire_deflection_settling_time_s",
}


@dataclass(frozen=True)
class BumpData:
    """Metrics and decimated time series of a bump run.

    ``metrics[ctrl]`` holds the :data:`BUMP_KEYS` plus the full summary under
    ``"all"``; ``series[ctrl]`` holds body acceleration [m/s^2], suspension
    and tyre deflection [m] and the applied current [A] at ``time`` [s].
    """

    delay: float
    setup: Setup
    controllers: tuple
    metrics: dict
    time: np.ndarray
    series: dict
    delay_profile: np.ndarray | None = None


def _collect(res, names, start, setup, delay, profile=None, record_every=1) -> BumpData:
    metrics, series = {}, {}
    for i, name in enumerate(names):
        m = scenario_metrics(res, i, excitation_start=start)
        metrics[name] = {k: m[v] for k, v in BUMP_KEYS.items()} | {"status": m["status"], "all": m}
        # Copies, not views: a view would keep every recorded channel of the batch alive.
        series[name] = {"body_acceleration": res.body_acceleration[i].copy(),
                        "suspension_deflection": res.suspension_deflection[i].copy(),
                        "tire_deflection": res.tire_deflection[i].copy(),
                        "current_applied": res.current_applied[i].copy()}
    return BumpData(delay, setup, tuple(names), metrics, res.time, series, profile)


def run_bump(setup: Setup = Setup(), *, delay: float = 0.028, controllers=ALL_CONTROLLERS,
             t_end: float = 3.0, bump: Bump | None = None) -> BumpData:
    """Every controller over the Eq. 21 bump at one actuator delay, as one batch.

    The SMC family's design delay equals ``delay`` (28 ms, Section V).
    Settling times are measured from the bump's start (metrics.settling).
    """
    bump = bump or Bump()
    names = tuple(controllers)
    scs = [scenario(n, bump, setup, delay=delay) for n in names]
    res = simulate(scs, t_end=t_end, dt=setup.dt, control_dt=setup.control_dt, engine=setup.engine)
    return _collect(res, names, bump.start, setup, delay)


def run_time_varying(setup: Setup = Setup(), *, max_delay: float = 0.030, design_delay: float = 0.028,
                     controllers=PAPER_CONTROLLERS, t_end: float = 3.0, seed: int = 0) -> BumpData:
    """Figs. 9-10: the bump with a random delay bounded by ``max_delay`` (< 30 ms).

    The delay is redrawn uniformly on [0, max_delay] every 10 ms
    (:func:`mrsuspension.actuator.random_delay_profile`); the controllers
    assume ``design_delay``.
    """
    bump = Bump()
    profile = random_delay_profile(max_delay, t_end + setup.control_dt, setup.control_dt, seed=seed)
    names = tuple(controllers)
    scs = [scenario(n, bump, setup, delay=0.0, design_delay=design_delay, delay_profile=profile)
           for n in names]
    res = simulate(scs, t_end=t_end, dt=setup.dt, control_dt=setup.control_dt, engine=setup.engine)
    return _collect(res, names, bump.start, setup, max_delay, profile)
