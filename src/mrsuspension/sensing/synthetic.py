"""Synthetic sensor records for testing the runtime's measurement handling.

:func:`linear_car_record` draws a record from the linear car the observer
itself assumes, so a test of the runtime exercises its handling of the
measurements (faults, masking, resets), not model error.
"""
from __future__ import annotations

import numpy as np

from ..params import Vehicle
from .kalman import design_observer
from ..estimation.observer import NX

__all__ = ["linear_car_record"]


def linear_car_record(sensors, n: int, *, seed: int = 2024, sky_damping: float = 1500.0,
                      vehicle=None) -> np.ndarray:
    """A synthetic sensor record (n, 3) at the sensors' sample time: the linear
    car of Eq. 4 (MR damper replacing c_s by default) driven by the observer's
    own process noise (ISO 8608 class B at 20 m/s, :class:`~.kalman.KalmanObserver`
    defaults) under a semi-active skyhook-like force ``sky_damping`` [N s/m] on
    the true body velocity, measured with the sensors' noise and bias.

    Drawn from ``numpy.random.default_rng(seed)``; the observer is exact for
    this car, so the record tests the runtime's handling of the measurements,
    not the model.
    """
    d = design_observer(vehicle or Vehicle(passive_damping=0.0), sensors)
    rng = np.random.default_rng(seed)
    w, V = np.linalg.eigh(d.Q)
    Lq = V * np.sqrt(np.clip(w, 0, None))
    xi = np.zeros(NX)
    xi[5:7] = [s.bias for s in (sensors.body_acc, sensors.wheel_acc)]
    meas = np.empty((n, 3))
    for k in range(n):
        u = max(0.0, sky_damping * xi[2] * np.sign(xi[3])) * np.sign(xi[3])
        meas[k] = d.C @ xi + d.D * u + rng.standard_normal(3) * np.sqrt(d.R)
        step = rng.standard_normal(NX) @ Lq.T
        step[5:7] = 0.0
        xi = d.Phi @ xi + d.Gamma * u + step
    return meas
