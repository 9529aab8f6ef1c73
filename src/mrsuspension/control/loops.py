"""Linearised closed loops of the paper's controllers (inside the boundary layer).

The loops live beside the control laws they linearise, so the exact margins
of :mod:`mrsuspension.design.loops` follow the code that runs
(``SlidingMode.linearized_loop``).

Inside the boundary layer ``|s| <= mu`` the saturation of Eq. 8 is linear,
``sat(s/mu) = s/mu``, so the reaching law of Eq. 7 is ``ds = -c s`` with
``c = alpha/mu + beta``. With an ideal actuator (the desired force ``u`` acts
on the plant unsaturated, after the plant delay ``tau``) and ``z_r = 0``, each
controller's loop is a linear system with discrete delays
``dxi = A0 xi + sum_k A_k xi(t - tau_k)`` (:class:`LinearLoop`).

Plant (Eq. 4): ``dx = A x + B u(t - tau)``; ``hb = H B`` (a scalar).

* **Controller II** (``smc``, Eq. 5-11 without the compensator):
  ``s = H x + P``, ``dP = -H (A + B K) x`` (Eq. 6), ``u = K x - c s / hb``
  (Eq. 11). States ``[x, P]``, one delay ``tau``.
* **Controller I** (``dd_smc``): ``s = H x + hb q + P`` with
  ``q(t) = int_{t - tau_d}^{t} u`` (Eq. 5, docs/errata.md §4), same P and u.
  The realisation ``[x, P, q]`` with ``dq = u(t) - u(t - tau_d)`` is exact on
  trajectories but adds a spurious root at ``s = 0`` for every delay (the
  invariant ``q - int u = const``: the q-row of the characteristic matrix
  is ``s e_q - (1 - e^{-s tau_d}) g``, which vanishes at s = 0). We remove
  it analytically by using ``s`` itself as the state:
  ``ds = -c s + hb (u(t - tau) - u(t - tau_d))``, ``u = K x - c s / hb``;
  P is then a function of (x, s, the history) and adds no mode. States
  ``[x, s]`` (the default ``realisation="reduced"``); ``"augmented"`` gives
  ``[x, P, q]`` for comparison. With ``tau_d = tau``, ``ds = -c s`` and the
  sliding dynamics are Eq. 12, ``dx = A x + B K x(t - tau)``.
* **Smith**: the base law of Controller II on the predicted state
  ``xhat(t) = e^{A tau_d} x(t) + int_{t - tau_d}^{t} e^{A (t - th)} B u(th) dth``.
  Modelled in its *continuous distributed-delay limit* (not the simulator's
  1 ms finite sum; the two differ by O(dt_c)). Differentiating gives
  ``dxhat = A xhat + B u + e^{A tau_d} B (u(t - tau) - u(t - tau_d))``, so the
  states ``[x, xhat, P]`` carry discrete delays only and no spurious mode
  (the plant's own eigenvalues stay roots, as they must for a Smith
  predictor). With ``tau_d = tau`` the prediction is exact and the
  ``[xhat, P]`` loop is delay-free.

The plant-delay term is always rank one, ``b f^T x(t - tau)``; with a fixed
``tau_d`` the margin in ``tau`` is therefore exact through
:func:`mrsuspension.design.exact.channel_delay_margin`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .._validate import finite_array, nonnegative, positive
from ..model import StateSpace, state_space
from ..errors import ParameterError
__all__ = ["LinearLoop", "eq12_loop", "smc_loop", "dd_smc_loop", "smith_loop",
           "controller_loop", "reaching_rate"]

Variant = Literal["dd_smc", "smc", "smith"]


@dataclass(frozen=True)
class LinearLoop:
    """A linear delay system ``dxi = A0 xi + sum_k A_k xi(t - tau_k)``.

    Attributes
    ----------
    A0 : ndarray (m, m)
        Undelayed matrix [1/s].
    delayed : tuple of (ndarray, float)
        ``(A_k, tau_k)`` pairs; ``delayed[plant_index]`` is the plant-delay term.
    plant_index : int
        Index of the plant-delay term in ``delayed``.
    b, f : ndarray (m,)
        The plant-delay term is ``outer(b, f)`` (input column, control-law row).
    states : tuple of str
        Names of the components of xi.
    name : str
    """

    A0: np.ndarray
    delayed: tuple
    plant_index: int
    b: np.ndarray
    f: np.ndarray
    states: tuple
    name: str

    def terms(self) -> tuple[np.ndarray, list]:
        """``(A0, [(A_k, tau_k), ...])`` for :mod:`mrsuspension.design.spectral` and ``.exact``."""
        return self.A0, [(Ak, tk) for Ak, tk in self.delayed]

    @property
    def fixed_terms(self) -> list:
        """The delayed terms other than the plant's (e.g. the design delay)."""
        return [(Ak, tk) for k, (Ak, tk) in enumerate(self.delayed) if k != self.plant_index]

    def matched(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A0, A1)`` with every delay equal to the plant's (``tau_d = tau``)."""
        return self.A0, sum((Ak for Ak, _ in self.delayed), np.zeros_like(self.A0))


def reaching_rate(alpha: float, mu: float, beta: float) -> float:
    """``c = alpha / mu + beta`` [1/s]: Eq. 7 inside the boundary layer, ``ds = -c s``."""
    return positive("alpha / mu + beta", nonnegative("alpha", alpha) / positive("mu", mu)
                    + nonnegative("beta", beta), "1/s")


def _plant(plant: StateSpace | None) -> tuple[np.ndarray, np.ndarray]:
    ss = plant if plant is not None else state_space()
    if not isinstance(ss, StateSpace):
        raise TypeError(f"`plant` must be a model.StateSpace (got {type(ss).__name__})")
    return np.asarray(ss.A, float), np.asarray(ss.B, float)[:, 0]


def _gains(H, K, n: int, b0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    H = finite_array("H", H).reshape(-1)
    K = finite_array("K", K).reshape(-1)
    if H.shape != (n,) or K.shape != (n,):
        raise ParameterError(f"`H` and `K` must have {n} entries, one per state "
                         f"(got {H.size} and {K.size})")
    hb = float(H @ b0)
    if abs(hb) < 1e-12:
        raise ParameterError("`H` gives H.B = 0: the sliding surface has no control authority "
                         "(Eq. 11 divides by H.B)")
    return H, K, hb


def eq12_loop(K, plant: StateSpace | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B K)`` of the sliding mode of Eq. 12, ``dx = A x + B K x(t - tau)``."""
    A, b0 = _plant(plant)
    K = finite_array("K", K).reshape(-1)
    if K.shape != (A.shape[0],):
        raise ParameterError(f"`K` must have {A.shape[0]} entries (got {K.size})")
    return A, np.outer(b0, K)


def smc_loop(H, K, alpha: float, beta: float, mu: float, plant_delay: float,
             plant: StateSpace | None = None) -> LinearLoop:
    """Controller II inside the boundary layer; states ``[x, P]``.

    Parameters
    ----------
    H, K : array (4,)
        Sliding surface and gain of Eq. 5, 6, 11.
    alpha, beta, mu : float
        Reaching law (Eq. 7-8).
    plant_delay : float
        tau [s], the actuator's delay.
    plant : model.StateSpace, optional
        Eq. 4 (corrected B); Table 3 when omitted.
    """
    A, b0 = _plant(plant)
    n = A.shape[0]
    H, K, hb = _gains(H, K, n, b0)
    c = reaching_rate(alpha, mu, beta)
    tau = nonnegative("plant_delay", plant_delay, "s")
    A0 = np.zeros((n + 1, n + 1))
    A0[:n, :n] = A
    A0[n, :n] = -H @ (A + np.outer(b0, K))               # Eq. 6
    g = np.concatenate([K - (c / hb) * H, [-(c / hb)]])  # u = K x - (c/hb)(H x + P), Eq. 11
    b = np.concatenate([b0, [0.0]])
    states = tuple(f"x{i + 1}" for i in range(n)) + ("P",)
    return LinearLoop(A0, ((np.outer(b, g), tau),), 0, b, g, states, "smc")


def dd_smc_loop(H, K, alpha: float, beta: float, mu: float, design_delay: float,
                plant_delay: float, plant: StateSpace | None = None, *,
                realisation: Literal["reduced", "augmented"] = "reduced") -> LinearLoop:
    """Controller I inside the boundary layer.

    ``realisation="reduced"`` (default): states ``[x, s]``, no spurious root.
    ``"augmented"``: states ``[x, P, q]``, with the spurious root at s = 0
    explained in the module docstring (use it only to compare).
    """
    A, b0 = _plant(plant)
    n = A.shape[0]
    H, K, hb = _gains(H, K, n, b0)
    c = reaching_rate(alpha, mu, beta)
    tau = nonnegative("plant_delay", plant_delay, "s")
    tau_d = nonnegative("design_delay", design_delay, "s")
    if realisation == "reduced":
        A0 = np.zeros((n + 1, n + 1))
        A0[:n, :n] = A
        A0[n, n] = -c
        g = np.concatenate([K, [-(c / hb)]])             # u = K x - (c/hb) s
        b = np.concatenate([b0, [hb]])                    # x and s both see u(t - tau)
        e_s = np.zeros(n + 1)
        e_s[n] = hb
        states = tuple(f"x{i + 1}" for i in range(n)) + ("s",)
        delayed = ((np.outer(b, g), tau), (-np.outer(e_s, g), tau_d))
        return LinearLoop(A0, delayed, 0, b, g, states, "dd_smc")
    if realisation != "augmented":
        raise ParameterError(f"`realisation` must be 'reduced' or 'augmented' (got {realisation!r})")
    m = n + 2
    g = np.concatenate([K - (c / hb) * H, [-(c / hb), -c]])  # s = H x + P + hb q
    A0 = np.zeros((m, m))
    A0[:n, :n] = A
    A0[n, :n] = -H @ (A + np.outer(b0, K))
    A0[n + 1, :] = g                                          # dq = u(t) - u(t - tau_d)
    b = np.concatenate([b0, [0.0, 0.0]])
    e_q = np.zeros(m)
    e_q[n + 1] = 1.0
    states = tuple(f"x{i + 1}" for i in range(n)) + ("P", "q")
    delayed = ((np.outer(b, g), tau), (-np.outer(e_q, g), tau_d))
    return LinearLoop(A0, delayed, 0, b, g, states, "dd_smc_augmented")


def smith_loop(H, K, alpha: float, beta: float, mu: float, design_delay: float,
               plant_delay: float, plant: StateSpace | None = None) -> LinearLoop:
    """Smith predictor + Controller II base law; states ``[x, xhat, P]``.

    Continuous distributed-delay limit of the prediction (module docstring).
    """
    A, b0 = _plant(plant)
    n = A.shape[0]
    H, K, hb = _gains(H, K, n, b0)
    c = reaching_rate(alpha, mu, beta)
    tau = nonnegative("plant_delay", plant_delay, "s")
    tau_d = nonnegative("design_delay", design_delay, "s")
    m = 2 * n + 1
    from scipy.linalg import expm  # scipy.linalg loads on first use
    Ad_b = expm(A * tau_d) @ b0
    g = np.concatenate([np.zeros(n), K - (c / hb) * H, [-(c / hb)]])  # u = K xhat - (c/hb) s
    A0 = np.zeros((m, m))
    A0[:n, :n] = A
    A0[n:2 * n, n:2 * n] = A
    A0[2 * n, n:2 * n] = -H @ (A + np.outer(b0, K))                  # Eq. 6 on xhat
    A0 += np.outer(np.concatenate([np.zeros(n), b0, [0.0]]), g)       # dxhat = A xhat + B u + ..
    b = np.concatenate([b0, Ad_b, [0.0]])
    e_d = np.concatenate([np.zeros(n), Ad_b, [0.0]])
    states = tuple(f"x{i + 1}" for i in range(n)) + tuple(f"xhat{i + 1}" for i in range(n)) + ("P",)
    delayed = ((np.outer(b, g), tau), (-np.outer(e_d, g), tau_d))
    return LinearLoop(A0, delayed, 0, b, g, states, "smith")


def controller_loop(variant: Variant, *, H, K, alpha: float, beta: float, mu: float,
                    design_delay: float, plant_delay: float,
                    plant: StateSpace | None = None) -> LinearLoop:
    """The loop of ``variant`` ("dd_smc", "smc", "smith"); ``design_delay`` unused by smc."""
    if variant == "smc":
        return smc_loop(H, K, alpha, beta, mu, plant_delay, plant)
    if variant == "dd_smc":
        return dd_smc_loop(H, K, alpha, beta, mu, design_delay, plant_delay, plant)
    if variant == "smith":
        return smith_loop(H, K, alpha, beta, mu, design_delay, plant_delay, plant)
    raise ParameterError(f"`variant` must be 'dd_smc', 'smc' or 'smith' (got {variant!r})")
