"""The quarter car of Eq. 3-4: state-space matrices, right-hand side, outputs.

State ``X = [z_b, z_b - z_t, dz_b, dz_b - dz_t]`` (Eq. 4). The damper force
``u`` is the force of the controllable damper, positive when it resists
extension (dz_b > dz_t); it pushes the body down and the wheel up, as in Eq. 3.

Errata (docs/errata.md §1; checked by ``tests/test_model.py`` with sympy
from Eq. 3):

* ``B`` is printed ``[0, 0, -1/m_b, -1/m_t]``. Eq. 3 gives
  ``[0, 0, -1/m_b, -(1/m_b + 1/m_t)]``. With the corrected B the paper's
  ``H = [14.28, -1.25, 0, 35.6]`` gives H B = -1.00125, a normalisation to -1.
* ``D`` is printed ``+1/m_b``; for the output z''_b it is ``-1/m_b``.
* ``A``, ``E``, ``C`` and ``G`` as printed agree with Eq. 3.

The printed forms stay available through :func:`printed_matrices`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import Vehicle

__all__ = ["StateSpace", "state_space", "printed_matrices", "rhs", "outputs", "accelerations",
           "VEHICLE_FIELDS"]

#: Row order of the vehicle parameter vector used by :func:`rhs` (``Vehicle.as_array``).
VEHICLE_FIELDS = ("sprung_mass", "unsprung_mass", "spring_stiffness", "tire_stiffness",
                  "passive_damping")


@dataclass(frozen=True)
class StateSpace:
    """Matrices of Eq. 4: ``dX = A X + B u(t - tau) + E z_r``, ``Y = C X + D u + G z_r``.

    Shapes: A (4, 4), B (4, 1), E (4, 1), C (3, 4), D (3, 1), G (3, 1).
    Outputs Y = [body acceleration, suspension deflection, tyre deflection].
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    D: np.ndarray
    G: np.ndarray
    #: The parameters the matrices were built from (with c_s as used in A), when known.
    vehicle: Vehicle | None = None


def state_space(vehicle: Vehicle | None = None, *, passive_damping: bool = True) -> StateSpace:
    """Corrected matrices of Eq. 4 for ``vehicle`` (default: Table 3).

    Parameters
    ----------
    vehicle : Vehicle, optional
        Quarter-car parameters; Table 3 when omitted.
    passive_damping : bool
        Keep ``c_s`` in A and C (Eq. 3 keeps it beside the MR damper). False
        gives the car whose only damper is the controllable one.
    """
    v = vehicle or Vehicle()
    mb, mt, kb, kt = v.sprung_mass, v.unsprung_mass, v.spring_stiffness, v.tire_stiffness
    cs = v.passive_damping if passive_damping else 0.0
    A = np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, -kb / mb, 0.0, -cs / mb],
        [kt / mt, -kb / mt - kt / mt - kb / mb, 0.0, -cs / mt - cs / mb],
    ])
    B = np.array([[0.0], [0.0], [-1.0 / mb], [-(1.0 / mb + 1.0 / mt)]])
    E = np.array([[0.0], [0.0], [0.0], [-kt / mt]])
    C = np.array([[0.0, -kb / mb, 0.0, -cs / mb],
                  [0.0, 1.0, 0.0, 0.0],
                  [1.0, -1.0, 0.0, 0.0]])
    D = np.array([[-1.0 / mb], [0.0], [0.0]])
    G = np.array([[0.0], [0.0], [-1.0]])
    return StateSpace(A, B, E, C, D, G, v.with_(passive_damping=cs))


def printed_matrices(vehicle: Vehicle | None = None) -> StateSpace:
    """The matrices exactly as printed in the paper (with the B and D slips)."""
    v = vehicle or Vehicle()
    ss = state_space(v)
    B = np.array([[0.0], [0.0], [-1.0 / v.sprung_mass], [-1.0 / v.unsprung_mass]])
    D = np.array([[1.0 / v.sprung_mass], [0.0], [0.0]])
    return StateSpace(ss.A, B, ss.E, ss.C, D, ss.G, ss.vehicle)


def rhs(x, u, zr, pv):
    """Right-hand side of Eq. 3 in the state of Eq. 4, elementwise.

    Works on scalars (inside the compiled kernel) and on arrays over a batch
    (the numpy reference path) alike: ``x`` is indexable as ``x[0..3]``,
    ``pv`` as the rows of :data:`VEHICLE_FIELDS`.

    Parameters
    ----------
    x : array, (4,) or (4, n)
        State [z_b, z_b - z_t, dz_b, dz_b - dz_t] in m and m/s.
    u : float or array
        Controllable damper force [N] (positive resists extension).
    zr : float or array
        Road height [m].
    pv : array, (5,) or (5, n)
        Vehicle parameters in :data:`VEHICLE_FIELDS` order.

    Returns
    -------
    tuple of 4
        dX/dt.
    """
    fs = pv[2] * x[1] + pv[4] * x[3] + u    # suspension force on the body, downwards
    ft = pv[3] * (x[0] - x[1] - zr)         # tyre force k_t (z_t - z_r)
    return accelerations(x, fs, ft, pv)


def accelerations(x, fs, ft, pv):
    """dX/dt of Eq. 4 from the suspension force ``fs`` on the body (downwards) and
    the dynamic tyre load ``ft`` (pulling the wheel down), elementwise."""
    acc_b = -fs / pv[0]
    acc_t = (fs - ft) / pv[1]
    return x[2], x[3], acc_b, acc_b - acc_t


def outputs(x, u, zr, pv):
    """Outputs of Eq. 4, elementwise: body acceleration [m/s^2], suspension
    deflection [m], tyre deflection z_t - z_r [m], tyre dynamic load k_t (z_t - z_r) [N]."""
    mb = pv[0]
    kb = pv[2]
    kt = pv[3]
    cs = pv[4]
    acc_b = -(kb * x[1] + cs * x[3] + u) / mb
    tire_defl = x[0] - x[1] - zr
    return acc_b, x[1], tire_defl, kt * tire_defl
