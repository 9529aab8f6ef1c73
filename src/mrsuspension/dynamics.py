"""The plant's step, elementwise: the one definition of Eq. 3-4 integrated by
RK4 with the damper force at every stage, with the plant's tyre contact and
travel stops.

It sits below :mod:`mrsuspension.control` so that the simulator's engines
(:mod:`mrsuspension.simulate.physics`) and the state predictor of the
delay-aware laws (:mod:`mrsuspension.control.predict`) step the same model.
The functions run unchanged on scalars inside compiled code and on (n,)
batch rows in the numpy reference.
"""
from __future__ import annotations

import numpy as np

from .damper import damper_force, inverse_current, sigmoid_force
from .model import VEHICLE_FIELDS, accelerations

__all__ = ["stage_force", "rk4_step", "tire_force", "stop_force", "plant_rhs", "plant_outputs",
           "command_from_law", "desired_force", "delayed_force_magnitude", "PLANT_FIELDS"]

#: Rows of the plant's vehicle vector (``Vehicle.plant_array``): Eq. 3's five,
#: then the tyre damping c_t, the unilateral-tyre flag (0/1), the static tyre
#: load [N] and the travel stops (free travel in compression and rebound [m],
#: stiffness [N/m], progression [N/m^3]).
PLANT_FIELDS = VEHICLE_FIELDS + ("tire_damping", "unilateral", "static_tire_load", "stop_free_compression",
                                 "stop_free_rebound", "stop_stiffness", "stop_progression")


def tire_force(x, zr, zrd, pv):
    """Dynamic tyre load [N] (the total tyre force's fall below the static load).

    Linear (Eq. 3): ``F_lin = k_t (z_t - z_r) + c_t (dz_t - dz_r)``, any sign.
    Unilateral: the total force ``F_static - F`` cannot pull, so
    ``F = min(F_lin, F_static)`` (the wheel flies when it reaches F_static).
    The flag blends the two exactly (0 gives ``F_lin`` to the bit).

    Returns
    -------
    (load, load_linear) : the dynamic load with contact and without.
    """
    lin = pv[3] * (x[0] - x[1] - zr) + pv[5] * ((x[2] - x[3]) - zrd)
    return (1.0 - pv[6]) * lin + pv[6] * np.minimum(lin, pv[7]), lin


def stop_force(defl, pv):
    """Force [N] of the travel stops at suspension deflection ``defl`` = z_b - z_t
    from the static equilibrium, positive downwards on the body (as the
    suspension force of :func:`mrsuspension.model.rhs`): beyond the free travel
    ``stiffness d + progression d^3`` at the penetration d (zero without stops)."""
    dc = np.maximum(-defl - pv[8], 0.0)
    dr = np.maximum(defl - pv[9], 0.0)
    return pv[10] * (dr - dc) + pv[11] * (dr * dr * dr - dc * dc * dc)


def plant_rhs(x, u, zr, zrd, pv):
    """Right-hand side of the plant: Eq. 3 (:func:`mrsuspension.model.rhs`) with the
    stops' force beside the suspension's and the tyre contact of :func:`tire_force`;
    ``zrd`` the road velocity [m/s], ``pv`` the rows of :data:`PLANT_FIELDS`.
    With a linear undamped tyre and no stops it is Eq. 3 to the bit."""
    fs = pv[2] * x[1] + pv[4] * x[3] + u + stop_force(x[1], pv)
    ft, _ = tire_force(x, zr, zrd, pv)
    return accelerations(x, fs, ft, pv)


def plant_outputs(x, u, zr, zrd, pv):
    """Outputs of the plant at one instant, elementwise.

    Returns
    -------
    (acc_b, defl, tire_defl, load, lift, f_stop)
        Body acceleration [m/s^2], suspension deflection [m], tyre deflection
        z_t - z_r [m], dynamic tyre load [N] (with contact), the linear tyre
        load above the static load [N] (>= 0 while the wheel is off the road:
        the lift-off margin) and the stops' force [N].
    """
    f_stop = stop_force(x[1], pv)
    acc_b = -(pv[2] * x[1] + pv[4] * x[3] + u + f_stop) / pv[0]
    tire_defl = x[0] - x[1] - zr
    load, lin = tire_force(x, zr, zrd, pv)
    return acc_b, x[1], tire_defl, load, lin - pv[7], f_stop


def stage_force(applied, f_delayed, stroke, rate, pd, uses_damper, ideal, force_reading):
    """Controllable force [N] at an RK4 stage.

    * current reading: F_MRD(I(t - tau), x(t), xdot(t)) with the semi-active clip;
    * force reading (Eq. 3 literally): |F_MRD|(t - tau) sgn(xdot(t));
    * ideal actuator: the (delayed) command itself.
    """
    mr = (1.0 - force_reading) * damper_force(applied, stroke, rate, pd) \
        + force_reading * f_delayed * np.sign(rate)
    return uses_damper * (ideal * applied + (1.0 - ideal) * mr)


def rk4_step(x, h, applied, f_delayed, zr0, zrm, zr1, pv, pd, uses_damper, ideal, force_reading):
    """Classical RK4 over one plant step with the actuator output held.

    The damper force is evaluated at every stage (4 damper evaluations per
    step); the road is sampled at t, t + h/2 and t + h, its velocity (for the
    tyre damping) is the difference of those samples around each stage.
    ``pv`` holds the rows of :data:`PLANT_FIELDS`.

    Returns
    -------
    (x0, x1, x2, x3, force) : new state and the force at the step's start.
    """
    hh = 0.5 * h
    v_first = (zrm - zr0) / hh
    v_mid = (zr1 - zr0) / h
    v_last = (zr1 - zrm) / hh
    f1 = stage_force(applied, f_delayed, x[1], x[3], pd, uses_damper, ideal, force_reading)
    a0, a1, a2, a3 = plant_rhs(x, f1, zr0, v_first, pv)
    s = (x[0] + hh * a0, x[1] + hh * a1, x[2] + hh * a2, x[3] + hh * a3)
    f = stage_force(applied, f_delayed, s[1], s[3], pd, uses_damper, ideal, force_reading)
    b0, b1, b2, b3 = plant_rhs(s, f, zrm, v_mid, pv)
    s = (x[0] + hh * b0, x[1] + hh * b1, x[2] + hh * b2, x[3] + hh * b3)
    f = stage_force(applied, f_delayed, s[1], s[3], pd, uses_damper, ideal, force_reading)
    c0, c1, c2, c3 = plant_rhs(s, f, zrm, v_mid, pv)
    s = (x[0] + h * c0, x[1] + h * c1, x[2] + h * c2, x[3] + h * c3)
    f = stage_force(applied, f_delayed, s[1], s[3], pd, uses_damper, ideal, force_reading)
    d0, d1, d2, d3 = plant_rhs(s, f, zr1, v_last, pv)
    h6 = h / 6.0
    return (x[0] + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
            x[1] + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            x[2] + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
            x[3] + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
            f1)


def command_from_law(y, x, pd, outputs_current, ideal):
    """What goes into the actuator's delay line for a law output ``y``.

    A current law's output is the current; a force law's output goes through
    the inverse damper model (clipped to [0, I_max], 0 A where it would need
    energy input); with an ideal actuator the force itself is the command.
    """
    mapped = inverse_current(y, x[1], x[3], pd)
    return outputs_current * y + (1.0 - outputs_current) * (ideal * y + (1.0 - ideal) * mapped)


def desired_force(y, x, pd, outputs_current):
    """The desired force recorded for a law output ``y``: ``y`` itself for a force
    law, the Sigmoid force its commanded current gives at the sampled state for a
    current law."""
    return outputs_current * sigmoid_force(y, x[1], x[3], pd) + (1.0 - outputs_current) * y


def delayed_force_magnitude(current, x, pd):
    """|F_MRD| now, stored for the delayed-force reading of Eq. 3."""
    return np.abs(sigmoid_force(current, x[1], x[3], pd))
