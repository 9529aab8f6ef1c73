"""Actuator dynamics between the controller's current command and the damper.

The simulator keeps the ring buffers (one slot per controller sample for
currents, one per plant step for forces); this module holds the pieces of
actuator physics both engines share, written elementwise so they run on
scalars in the compiled kernel and on batch arrays in the numpy reference:

* :func:`lag_gains` / :func:`lag_step` -- the asymmetric first-order lag of
  Section IV (residual magnetism makes the fall slower than the rise, Tables
  1-2), integrated exactly over one plant step of held input;
* :func:`random_delay_profile` -- the bounded random delay of Fig. 9.
"""
from __future__ import annotations

import numpy as np

from ._validate import positive

__all__ = ["lag_gains", "lag_step", "random_delay_profile"]


def lag_gains(rise_time_constant: float, fall_time_constant: float, dt: float) -> tuple[float, float]:
    """Per-step gains 1 - exp(-dt/T) of the exact discretisation of the lag.

    A zero time constant means no lag (gain 1).
    """
    def g(T: float) -> float:
        return 1.0 if T <= 0.0 else float(-np.expm1(-dt / T))
    return g(rise_time_constant), g(fall_time_constant)


def lag_step(current, target, gain_rise, gain_fall):
    """One plant step of dI/dt = (target - I)/T, T = T_rise if rising else T_fall."""
    rising = target > current
    gain = gain_rise * rising + gain_fall * (1.0 - rising)
    # Written around the target so that gain = 1 (no lag) returns the target bit for bit.
    return target + (1.0 - gain) * (current - target)


def random_delay_profile(max_delay: float, duration: float, sample_time: float, *,
                         seed: int = 0, hold: float = 0.01) -> np.ndarray:
    """A random, time-varying delay bounded by ``max_delay`` [s] (Fig. 9).

    The paper drives the delay with "white noise" bounded below 30 ms. We draw
    independent uniform values on [0, max_delay] and hold each for ``hold``
    seconds (white at the scale of ``hold``), sampled every ``sample_time``.

    Returns
    -------
    ndarray, (ceil(duration / sample_time),)
        Delay [s] at each controller sample.
    """
    positive("max_delay", max_delay, "s")
    positive("duration", duration, "s")
    positive("sample_time", sample_time, "s")
    positive("hold", hold, "s")
    n = int(np.ceil(duration / sample_time))
    per = max(1, int(round(hold / sample_time)))
    rng = np.random.default_rng(seed)
    values = rng.uniform(0.0, max_delay, size=n // per + 1)
    return np.repeat(values, per)[:n]
