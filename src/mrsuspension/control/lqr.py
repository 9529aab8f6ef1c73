"""Clipped-optimal LQR: the LQR force of the linear car, clipped by the damper.

The gain minimises J = int q_a ddz_b^2 + q_d (z_b - z_t)^2 + q_t (z_t - z_r)^2 + r u^2 dt
on Eq. 4 (road as disturbance, tyre deflection taken as z_b - (z_b - z_t)).
Since ddz_b = C_1 x + D_1 u, the cost has a state-input cross term; the
Riccati equation is solved by :func:`scipy.linalg.solve_continuous_are`
with its ``s`` argument.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import nonnegative, positive
from ..errors import ParameterError
from ..model import StateSpace
from ..params import SigmoidDamper
from . import laws
from .base import Controller, PackedLaw

__all__ = ["ClippedLQR", "lqr_gain", "lqr_solution", "check_lqr_weights"]


def lqr_gain(plant: StateSpace, q_body_acc: float, q_deflection: float, q_tire: float,
             r: float) -> np.ndarray:
    """LQR gain K (1, 4) for u = -K x with the cost of this module's docstring."""
    return lqr_solution(plant, q_body_acc, q_deflection, q_tire, r)[0]


def lqr_solution(plant: StateSpace, q_body_acc: float, q_deflection: float, q_tire: float,
                 r: float) -> tuple[np.ndarray, np.ndarray]:
    """(K (1, 4), X (4, 4)): the LQR gain and the stabilising Riccati solution."""
    C1, D1 = plant.C[0:1, :], plant.D[0:1, :]
    c2 = np.array([[0.0, 1.0, 0.0, 0.0]])
    c3 = np.array([[1.0, -1.0, 0.0, 0.0]])
    Q = q_body_acc * C1.T @ C1 + q_deflection * c2.T @ c2 + q_tire * c3.T @ c3
    N = q_body_acc * C1.T @ D1
    R = q_body_acc * D1.T @ D1 + r
    from scipy.linalg import LinAlgError, solve_continuous_are  # scipy.linalg loads on first design
    fix = (f"the LQR weights (q_body_acc={q_body_acc:g}, q_deflection={q_deflection:g}, q_tire={q_tire:g}, "
           f"r={r:g}) {{}}; give weights within a few orders of magnitude of the defaults "
           "(clipped_lqr: q_body_acc=1, q_deflection=1e4, q_tire=1e5, r=1e-6)")
    with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
        warnings.simplefilter("always")
        try:
            X = solve_continuous_are(plant.A, plant.B, Q, R, s=N)
            K = np.linalg.solve(R, plant.B.T @ X + N.T)
        except (ValueError, LinAlgError):
            X = K = np.full(1, np.nan)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(X))):
        raise ParameterError(fix.format("give no finite stabilising Riccati solution"))
    for w in caught:     # a solve that succeeded keeps its warnings
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return K, X


def check_lqr_weights(obj) -> None:
    """Validate the four weights of the cost on a controller dataclass."""
    nonnegative("q_body_acc", obj.q_body_acc)
    nonnegative("q_deflection", obj.q_deflection)
    nonnegative("q_tire", obj.q_tire)
    positive("r", obj.r)


@dataclass(frozen=True)
class ClippedLQR(Controller):
    """Clipped-optimal LQR (Tseng & Hedrick 1994 style).

    Parameters (weights of J, ours, chosen so 1 m/s^2, 1 cm of deflection,
    3 mm of tyre deflection and 1 kN weigh about alike):
    q_body_acc [s^4/m^2] = 1, q_deflection [1/m^2] = 1e4, q_tire [1/m^2] = 1e5,
    r [1/N^2] = 1e-6.
    """

    q_body_acc: float = 1.0
    q_deflection: float = 1e4
    q_tire: float = 1e5
    r: float = 1e-6
    name: ClassVar[str] = "clipped_lqr"

    def __post_init__(self) -> None:
        check_lqr_weights(self)

    def gain(self, plant: StateSpace) -> np.ndarray:
        return lqr_gain(plant, self.q_body_acc, self.q_deflection, self.q_tire, self.r)

    def pack(self, plant: StateSpace, damper: SigmoidDamper, control_dt: float,
             actuator=None) -> PackedLaw:
        return PackedLaw(laws.KIND_LINEAR, -self.gain(plant)[0])
