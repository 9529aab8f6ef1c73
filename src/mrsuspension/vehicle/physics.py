"""One plant step of the vehicle, elementwise: the physics both vehicle engines share.

Every function here indexes its arguments by row and loops over the corners
and body coordinates, so the same source runs on one scenario's 1-D arrays
inside the compiled kernel (:mod:`.kernel`) and on (rows, n) batch arrays
in the numpy reference (:mod:`.engine`). The damper force at every RK4 stage
is :func:`mrsuspension.simulate.physics.stage_force` -- the quarter car's
own elementwise definition (Eq. 1-2 with the semi-active clip) -- called per
corner.

Layouts (``nb`` body coordinates, ``nc`` corners, ``nx = 2 (nb + nc)``):

* ``x`` (nx,): ``[q (nb), s (nc), dq (nb), ds (nc)]`` (:mod:`.model`);
* ``T`` (nc, nb): corner map; ``mass`` (nb,): body mass and inertias;
* ``cp`` (nc, 5): per corner ``[m_t, k, c_s, k_t, k_arb]``;
* ``pc`` (nc, len(PLANT_FIELDS)): per corner plant vector
  (:data:`mrsuspension.dynamics.PLANT_FIELDS`, :func:`.model.corner_plant_arrays`):
  of it the tyre stiffness, tyre damping, contact flag, static tyre load and
  stops are read; with a linear undamped tyre and no stops the step is the
  linear one to the bit;
* ``pd`` (nc, 8): per corner damper (``damper.DAMPER_FIELDS``);
* ``partner`` (nc,) int: the anti-roll bar partner (itself: no bar);
* ``fd``, ``fr`` (nc,): the delayed force magnitude of each corner and its
  force-reading flag (1: Eq. 3 read literally, ``|F_MRD(t - tau)| sgn(ds)``;
  0: the current reading, for which ``fd`` is not read). With ``fr`` = 0 the
  blend of :func:`~mrsuspension.simulate.physics.stage_force` multiplies by
  exact 1 and 0, so the current reading's numbers are unchanged to the bit.
"""
from __future__ import annotations

from ..dynamics import stop_force, tire_force
from ..simulate.physics import stage_force

__all__ = ["corner_value", "corner_state", "corner_forces", "vehicle_rhs", "vehicle_rk4"]

CP_MT, CP_K, CP_C, CP_KT, CP_ARB = 0, 1, 2, 3, 4
N_CP = 5


def corner_value(v, off, T, nb, i):
    """``sum_j T[i, j] v[off + j]``: body height (or velocity, acceleration) above corner i."""
    z = T[i, 0] * v[off]
    for j in range(1, nb):
        z = z + T[i, j] * v[off + j]
    return z


def corner_state(x, T, nb, nc, i):
    """The quarter-car state ``(z_i, s_i, dz_i, ds_i)`` of corner i (body height above
    the corner, stroke, and their rates)."""
    nv = nb + nc
    return (corner_value(x, 0, T, nb, i), x[nb + i], corner_value(x, nv, T, nb, i), x[nv + nb + i])


def corner_forces(applied, fd, x, pd, ud, ideal, fr, nb, nc, u):
    """Controllable damper force of every corner at state ``x`` into ``u`` (nc,) [N]."""
    for i in range(nc):
        u[i] = stage_force(applied[i], fd[i], x[nb + i], x[2 * nb + nc + i], pd[i], ud[i], ideal[i], fr[i])


def vehicle_rhs(x, u, zr, zrd, T, mass, cp, pc, partner, nb, nc, fs, out):
    """dx/dt into ``out`` (nx,) for damper forces ``u``, corner roads ``zr`` (nc,) and
    road velocities ``zrd`` (nc,) [m/s] (read by the tyre damping only).

    ``fs`` (nc,) is scratch; it holds the suspension forces (stops included) on
    return. The body sums run over the corners in their order, so a full car
    whose left and right corners carry bit-equal forces gets exactly zero roll
    moment (y_L f + (-y_L) f = 0).
    """
    nv = nb + nc
    for i in range(nc):
        s = x[nb + i]
        fs[i] = (cp[i, CP_K] * s + cp[i, CP_C] * x[nv + nb + i] + u[i] + cp[i, CP_ARB] * (s - x[nb + partner[i]])
                 + stop_force(s, pc[i]))
    for j in range(nb):
        g = T[0, j] * (-fs[0])
        for i in range(1, nc):
            g = g + T[i, j] * (-fs[i])
        out[nv + j] = g / mass[j]
        out[j] = x[nv + j]
    for i in range(nc):
        out[nb + i] = x[nv + nb + i]
        ft, _ = tire_force(corner_state(x, T, nb, nc, i), zr[i], zrd[i], pc[i])
        acc_t = (fs[i] - ft) / cp[i, CP_MT]
        out[nv + nb + i] = corner_value(out, nv, T, nb, i) - acc_t


def vehicle_rk4(x, h, applied, fd, zr0, zrm, zr1, T, mass, cp, pc, pd, ud, ideal, fr, partner, nb, nc,
                w, u, fs, f1, xn):
    """Classical RK4 over one plant step with the applied currents (and, under
    the force reading, the delayed force magnitudes ``fd``) held.

    The damper forces are evaluated at every stage (4 per corner and step);
    the road at t, t + h/2 and t + h, its velocity (for the tyre damping) as
    the difference of those samples around each stage (as
    :func:`mrsuspension.dynamics.rk4_step`). Scratch ``w`` (5, nx): the stage
    derivatives k1..k4 and the stage state; ``u``, ``fs`` (nc,). On return
    ``xn`` holds the new state, ``f1`` the damper forces at the step's start
    and ``w[0]`` the derivative at the step's start (the accelerations of
    the outputs at t).
    """
    nx = 2 * (nb + nc)
    hh = 0.5 * h
    v_first = [(zrm[i] - zr0[i]) / hh for i in range(nc)]
    v_mid = [(zr1[i] - zr0[i]) / h for i in range(nc)]
    v_last = [(zr1[i] - zrm[i]) / hh for i in range(nc)]
    corner_forces(applied, fd, x, pd, ud, ideal, fr, nb, nc, f1)
    vehicle_rhs(x, f1, zr0, v_first, T, mass, cp, pc, partner, nb, nc, fs, w[0])
    for r in range(nx):
        w[4, r] = x[r] + hh * w[0, r]
    corner_forces(applied, fd, w[4], pd, ud, ideal, fr, nb, nc, u)
    vehicle_rhs(w[4], u, zrm, v_mid, T, mass, cp, pc, partner, nb, nc, fs, w[1])
    for r in range(nx):
        w[4, r] = x[r] + hh * w[1, r]
    corner_forces(applied, fd, w[4], pd, ud, ideal, fr, nb, nc, u)
    vehicle_rhs(w[4], u, zrm, v_mid, T, mass, cp, pc, partner, nb, nc, fs, w[2])
    for r in range(nx):
        w[4, r] = x[r] + h * w[2, r]
    corner_forces(applied, fd, w[4], pd, ud, ideal, fr, nb, nc, u)
    vehicle_rhs(w[4], u, zr1, v_last, T, mass, cp, pc, partner, nb, nc, fs, w[3])
    h6 = h / 6.0
    for r in range(nx):
        xn[r] = x[r] + h6 * (w[0, r] + 2.0 * w[1, r] + 2.0 * w[2, r] + w[3, r])
