"""Equations of motion of the vehicle: linear matrices and static equilibrium.

State ``x = [q, s, dq, ds]`` with the body coordinates ``q`` (heave z
[m], pitch theta [rad], roll phi [rad]; :attr:`VehicleModel.body_dofs`),
the corner strokes ``s_i = z_i - z_t,i`` [m] (body height above corner i
minus wheel height) and their rates. For the quarter car this is the state
of Eq. 4 of Zhu et al. (2022), ``[z_b, z_b - z_t, dz_b, dz_b - dz_t]``.

Forces (the sign convention of Eq. 3): the suspension force of corner i,
``f_i = k_i s_i + c_i ds_i + u_i + k_arb,i (s_i - s_p(i))`` with p(i) the
corner on the other end of the axle's anti-roll bar, pushes the body down and
the wheel up; the tyre force is ``k_t,i (z_t,i - z_r,i)``. With the corner
map T (``z_i = T_i q``) and the body mass matrix M = diag(m, I_y, I_x):

* ``M ddq = -T^T f`` (body),
* ``m_t,i ddz_t,i = f_i - k_t,i (z_t,i - z_r,i)`` (wheels),
* ``dds_i = T_i ddq - ddz_t,i``.

``tests/test_vehicle_model.py`` derives the same matrices from the
Lagrangian with sympy. The per-step elementwise form the engines run is
:mod:`.physics`; the plant adds to it, per corner, the tyre contact and
travel stops of :mod:`mrsuspension.dynamics` (:func:`corner_plant_arrays`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics import PLANT_FIELDS
from .params import GRAVITY, VehicleModel

_STATIC = PLANT_FIELDS.index("static_tire_load")

__all__ = ["VehicleStateSpace", "state_space", "static_equilibrium", "StaticEquilibrium",
           "corner_quarter_cars", "corner_plant_arrays"]


@dataclass(frozen=True)
class VehicleStateSpace:
    """``dx = A x + B u + E z_r``, ``y = C x + D u + G z_r`` of the passive vehicle.

    ``u`` (n_c,) are the controllable damper forces and ``z_r`` (n_c,) the
    road under each corner. Outputs ``y``: body accelerations (n_b: heave
    [m/s^2], pitch and roll [rad/s^2]), body vertical acceleration above each
    corner (n_c) [m/s^2], strokes (n_c) [m], tyre deflections z_t - z_r (n_c) [m].
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    D: np.ndarray
    G: np.ndarray
    n_body: int
    n_corners: int

    @property
    def output_names(self) -> tuple[str, ...]:
        nb, nc = self.n_body, self.n_corners
        return (tuple(f"body_acc_{j}" for j in range(nb)) + tuple(f"corner_acc_{i}" for i in range(nc))
                + tuple(f"stroke_{i}" for i in range(nc)) + tuple(f"tire_deflection_{i}" for i in range(nc)))


def _stiffness(vehicle: VehicleModel, passive_damping: bool):
    c = vehicle.corners
    k = np.diag([x.spring_stiffness for x in c])
    arb = vehicle.corner_anti_roll()
    partner = vehicle.partners()
    for i, kb in enumerate(arb):
        k[i, i] += kb
        k[i, partner[i]] -= kb
    cs = np.diag([x.passive_damping if passive_damping else 0.0 for x in c])
    mt = np.array([x.unsprung_mass for x in c])
    kt = np.array([x.tire_stiffness for x in c])
    return k, cs, mt, kt


def state_space(vehicle: VehicleModel, *, passive_damping: bool = True) -> VehicleStateSpace:
    """Matrices of the linear vehicle (the module docstring's equations).

    Parameters
    ----------
    vehicle : VehicleModel
    passive_damping : bool
        Keep each corner's c_s (False: the MR dampers replace them).
    """
    T = vehicle.corner_map()
    nc, nb = T.shape
    minv = np.diag(1.0 / vehicle.body_inertia)
    K, Cs, mt, kt = _stiffness(vehicle, passive_damping)
    mtinv = np.diag(1.0 / mt)
    Kt = np.diag(kt)
    W = T @ minv @ T.T + mtinv          # stroke acceleration per unit suspension force
    n = nb + nc
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:n + nb, nb:n] = -minv @ T.T @ K
    A[n:n + nb, n + nb:] = -minv @ T.T @ Cs
    A[n + nb:, :nb] = mtinv @ Kt @ T
    A[n + nb:, nb:n] = -(W @ K + mtinv @ Kt)
    A[n + nb:, n + nb:] = -W @ Cs
    B = np.zeros((2 * n, nc))
    B[n:n + nb] = -minv @ T.T
    B[n + nb:] = -W
    E = np.zeros((2 * n, nc))
    E[n + nb:] = -mtinv @ Kt
    # Outputs.
    acc = A[n:n + nb]
    C = np.vstack([acc, T @ acc, np.hstack([np.zeros((nc, nb)), np.eye(nc), np.zeros((nc, n))]),
                   np.hstack([T, -np.eye(nc), np.zeros((nc, n))])])
    D = np.vstack([B[n:n + nb], T @ B[n:n + nb], np.zeros((2 * nc, nc))])
    G = np.vstack([np.zeros((nb + 2 * nc, nc)), -np.eye(nc)])
    return VehicleStateSpace(A, B, E, C, D, G, nb, nc)


@dataclass(frozen=True)
class StaticEquilibrium:
    """The car at rest on a flat road under gravity.

    Attributes
    ----------
    tire_load : ndarray (n_c,)
        Static tyre contact force of each corner [N].
    sprung_load : ndarray (n_c,)
        Static suspension force of each corner [N] (the body weight it carries).
    """

    tire_load: np.ndarray
    sprung_load: np.ndarray


def static_equilibrium(vehicle: VehicleModel) -> StaticEquilibrium:
    """Static corner loads from the linear model (exact for the statically
    indeterminate full car too: the springs and bars share the weight)."""
    ss = state_space(vehicle)
    nb, nc = ss.n_body, ss.n_corners
    n = nb + nc
    # Gravity enters the accelerations as -g on the heave and on every wheel.
    grav = np.zeros(2 * n)
    grav[n] = -GRAVITY
    T = vehicle.corner_map()
    grav[n + nb:] = -GRAVITY * T[:, 0] + GRAVITY      # dds = T ddq - ddz_t
    # A x + grav = 0 on the position block (velocities zero).
    A_pos = ss.A[n:, :n]
    x = np.linalg.solve(A_pos, -grav[n:])
    K, _, mt, kt = _stiffness(vehicle, True)
    s = x[nb:]
    spring = K @ s                                   # suspension force (downwards on the body) [N]
    sprung_load = -spring
    tire_load = sprung_load + mt * GRAVITY
    return StaticEquilibrium(tire_load=tire_load, sprung_load=sprung_load)


def corner_quarter_cars(vehicle: VehicleModel, *, passive_damping: bool = True):
    """The quarter car each corner's controller designs for.

    Sprung mass: the corner's static share of the body weight
    (:func:`static_equilibrium`) divided by g, with the corner's spring, c_s,
    unsprung mass and tyre (stiffness, damping c_t and contact) and its travel
    stops, so that a law's model and predictor, and an observer, see the
    corner's own plant as on the quarter car. For the quarter kind this is
    the car itself.

    Returns
    -------
    tuple of mrsuspension.params.Vehicle
    """
    from ..params import Vehicle
    if vehicle.kind == "quarter":
        masses = [vehicle.sprung_mass]
    else:
        masses = static_equilibrium(vehicle).sprung_load / GRAVITY
    return tuple(Vehicle(sprung_mass=float(m), unsprung_mass=c.unsprung_mass,
                         spring_stiffness=c.spring_stiffness, tire_stiffness=c.tire_stiffness,
                         passive_damping=c.passive_damping if passive_damping else 0.0,
                         tire_damping=c.tire_damping, tire_contact=c.tire_contact, stops=c.stops)
                 for m, c in zip(masses, vehicle.corners))


def corner_plant_arrays(vehicle: VehicleModel) -> np.ndarray:
    """(n_c, len(PLANT_FIELDS)) plant vector of every corner (:data:`mrsuspension.dynamics.PLANT_FIELDS`).

    Each row is :meth:`mrsuspension.params.Vehicle.plant_array` of the corner's
    quarter car (:func:`corner_quarter_cars`), its static tyre load replaced by
    the vehicle's own (:func:`static_equilibrium`): the rows that
    :func:`mrsuspension.dynamics.tire_force` and
    :func:`~mrsuspension.dynamics.stop_force` read for that corner.
    """
    static = static_equilibrium(vehicle).tire_load
    rows = []
    for q, f in zip(corner_quarter_cars(vehicle), static):
        pv = q.plant_array()
        pv[_STATIC] = f
        rows.append(pv)
    return np.array(rows)
