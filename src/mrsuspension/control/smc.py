"""The paper's sliding-mode family: Controller I (``dd_smc``), Controller II
(``smc``) and the Smith predictor (``smith``).

All three share one base law (Eq. 5-11) and differ only in how they treat
the delay (docs/errata.md §4): Controller I adds the integral compensator
over the commands of the last tau_d seconds (Eq. 5), Controller II drops it,
and Smith applies the base law to the state predicted tau_d ahead. At
tau_d = 0 the three coincide, which is why Tables 5-7 agree at 0 ms.

The design delay ``design_delay`` (tau_d) is the controller's belief; the
plant's actual delay lives in :class:`mrsuspension.params.Actuator`.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .._validate import finite_array, nonnegative, positive
from ..model import StateSpace
from ..params import SigmoidDamper
from . import laws
from .base import Controller, PackedLaw, _check_len
from ..errors import ParameterError

__all__ = ["SlidingMode", "ComfortSlidingMode", "comfort_surface", "PAPER_H", "PAPER_K", "PAPER_ALPHA", "PAPER_BETA", "PAPER_MU",
           "discretize_prediction"]

#: Section V: H = [14.28, -1.25, 0, 35.6], alpha = 0.15, beta = 34, mu = 0.01,
#: K = [-198.14, 182.06, 19.87, -3.67] (from the paper's feasp solution of Eq. 18).
PAPER_H = (14.28, -1.25, 0.0, 35.6)
PAPER_K = (-198.14, 182.06, 19.87, -3.67)
PAPER_ALPHA = 0.15
PAPER_BETA = 34.0
PAPER_MU = 0.01

Variant = Literal["dd_smc", "smc", "smith"]


def discretize_prediction(A: np.ndarray, B: np.ndarray, E: np.ndarray, dt: float, n: int):
    """Zero-order-hold matrices of the Smith prediction.

    Returns Phi = e^{A dt}, Gamma = int_0^dt e^{As} ds B, Phi^n, Phi^n Gamma
    and Gamma_E,n = int_0^{n dt} e^{As} ds E (the road held over the horizon).
    """
    nx = A.shape[0]
    M = np.zeros((nx + 2, nx + 2))
    M[:nx, :nx] = A
    M[:nx, nx] = B[:, 0]
    M[:nx, nx + 1] = E[:, 0]
    from scipy.linalg import expm  # scipy.linalg loads on first use
    F = expm(M * dt)
    Phi, Gamma = F[:nx, :nx], F[:nx, nx]
    Fn = expm(M * dt * n)
    PhiN, GammaEN = Fn[:nx, :nx], Fn[:nx, nx + 1]
    return Phi, Gamma, PhiN, PhiN @ Gamma, GammaEN


@dataclass(frozen=True)
class SlidingMode(Controller):
    """Sliding-mode controller of Eq. 5-11 in one of three delay treatments.

    Parameters
    ----------
    variant : {"dd_smc", "smc", "smith"}
        Controller I, Controller II or Smith compensation.
    H : 4 floats
        Sliding surface (Eq. 5). Paper: [14.28, -1.25, 0, 35.6].
    K : 4 floats
        Delay-dependent gain (Eq. 6, 11). Paper: [-198.14, 182.06, 19.87, -3.67].
    alpha, beta : float
        Reaching-law gains of Eq. 7 [N-equivalent units of s per second]. Paper: 0.15, 34.
    mu : float
        Boundary-layer thickness of Eq. 8. Paper: 0.01.
    design_delay : float
        tau_d [s], the delay the controller compensates (Controller I's window,
        Smith's prediction horizon). Default 28 ms, the measured worst case.
        Rounded to a whole number of controller samples.
    """

    variant: Variant = "dd_smc"
    H: tuple = PAPER_H
    K: tuple = PAPER_K
    alpha: float = PAPER_ALPHA
    beta: float = PAPER_BETA
    mu: float = PAPER_MU
    design_delay: float = 0.028

    def __post_init__(self) -> None:
        if self.variant not in ("dd_smc", "smc", "smith"):
            raise ParameterError(f"`variant` must be 'dd_smc', 'smc' or 'smith' (got {self.variant!r})")
        object.__setattr__(self, "H", tuple(finite_array("H", self.H, (4,)).tolist()))
        object.__setattr__(self, "K", tuple(finite_array("K", self.K, (4,)).tolist()))
        nonnegative("alpha", self.alpha)
        nonnegative("beta", self.beta)
        positive("mu", self.mu)
        d = nonnegative("design_delay", self.design_delay, "s")
        if d > 1.0:
            raise ParameterError(f"`design_delay` = {d:g} s is implausible; give it in seconds (e.g. 0.028)")

    @property
    def name(self) -> str:  # type: ignore[override]
        return self.variant

    def window_samples(self, control_dt: float) -> int:
        """N = tau_d / dt rounded; warns when tau_d is not a whole number of samples."""
        n = int(round(self.design_delay / control_dt))
        if abs(n * control_dt - self.design_delay) > 1e-9:
            warnings.warn(f"`design_delay` = {self.design_delay:g} s rounded to {n} samples of "
                          f"{control_dt:g} s = {n * control_dt:g} s", stacklevel=3)
        return n

    def pack(self, plant: StateSpace, damper: SigmoidDamper, control_dt: float,
             actuator=None) -> PackedLaw:
        A, B, E = plant.A, plant.B, plant.E
        H = np.asarray(self.H)
        K = np.asarray(self.K)
        hb = float(H @ B[:, 0])
        if abs(hb) < 1e-12:
            raise ParameterError("`H` gives H.B = 0: the sliding surface has no control authority "
                             "(Eq. 11 divides by H.B)")
        n = self.window_samples(control_dt)
        use_comp = 1.0 if self.variant == "dd_smc" else 0.0
        use_smith = 1.0 if self.variant == "smith" else 0.0
        Phi, Gamma, PhiN, PhiNGamma, GammaEN = discretize_prediction(A, B, E, control_dt, n)
        L = laws.SMC_LAYOUT
        p = np.zeros(L["gamma_e"] + 4)
        p[L["H"]:L["H"] + 4] = H
        p[L["K"]:L["K"] + 4] = K
        p[L["alpha"]] = self.alpha
        p[L["beta"]] = self.beta
        p[L["mu"]] = self.mu
        p[L["hb_inv"]] = 1.0 / hb
        p[L["he"]] = float(H @ E[:, 0])
        p[L["hb"]] = hb
        p[L["use_comp"]] = use_comp
        p[L["use_smith"]] = use_smith
        p[L["has_window"]] = 1.0 if n > 0 else 0.0
        p[L["dt"]] = control_dt
        p[L["hak"]:L["hak"] + 4] = H @ (A + B @ K[None, :])
        p[L["phin"]:L["phin"] + 16] = PhiN.ravel()
        p[L["phi"]:L["phi"] + 16] = Phi.ravel()
        p[L["gamma"]:L["gamma"] + 4] = Gamma
        p[L["phin_gamma"]:L["phin_gamma"] + 4] = PhiNGamma
        p[L["gamma_e"]:L["gamma_e"] + 4] = GammaEN
        return PackedLaw(laws.KIND_SMC, _check_len(p), window=n)

    def linearized_loop(self, plant_delay: float, plant: StateSpace | None = None):
        """This controller's closed loop inside the boundary layer, with an ideal
        actuator and ``plant_delay`` [s]: a :class:`.loops.LinearLoop`
        ``(A0, {A_k, tau_k})`` with the controller's internal states (P, or s)
        as extra states. Its exact margins are in :mod:`mrsuspension.design.loops`."""
        from .loops import controller_loop
        return controller_loop(self.variant, H=self.H, K=self.K, alpha=self.alpha, beta=self.beta,
                               mu=self.mu, design_delay=self.design_delay, plant_delay=plant_delay,
                               plant=plant)

    def describe(self) -> dict:
        return {"name": self.variant, "H": list(self.H), "K": list(self.K), "alpha": self.alpha,
                "beta": self.beta, "mu": self.mu, "design_delay": self.design_delay}


def comfort_surface(plant: StateSpace, q_body_acc: float, q_deflection: float, q_tire: float,
                    r: float) -> tuple[np.ndarray, np.ndarray]:
    """Sliding surface and gain from the comfort-weighted LQR (optimal sliding surface).

    With X the stabilising solution of the Riccati equation of
    :func:`.lqr.lqr_gain`'s cost, H = B^T X scaled so that H B = -1 (the
    paper's normalisation of Eq. 11) and K = -K_lqr: on the surface the car
    follows the comfort-optimal LQR loop, and the reaching law of Eq. 7 adds
    beta H x. Returns (H, K) as (4,) arrays.
    """
    from .lqr import lqr_solution
    K_lqr, X = lqr_solution(plant, q_body_acc, q_deflection, q_tire, r)
    K_lqr = K_lqr[0]
    H = (plant.B.T @ X)[0]
    hb = float(H @ plant.B[:, 0])
    if abs(hb) < 1e-12:
        raise ParameterError("the comfort LQR gives H.B = 0; change the weights")
    return H / -hb, -K_lqr


@dataclass(frozen=True)
class ComfortSlidingMode(SlidingMode):
    """Controller I redesigned for comfort (``dd_smc_comfort``).

    The law is the paper's delay-dependent sliding mode (Eq. 5-11, with the
    compensator of Eq. 5-6 over ``design_delay``), but the sliding surface H
    and the gain K come from the comfort-weighted LQR of the car
    (:func:`comfort_surface`, designed on the car with the MR damper
    replacing c_s unless ``design_layout`` = "parallel"), and Eq. 11's road
    feed-forward (HB)^-1 H E z_r, which asks ~196 kN per metre of road of a
    damper that gives ~1.4 kN and leaves the car riding on its tyre spring
    (the road term Eq. 12 omits), is off by default (``road_feedforward``).
    Give ``H`` and ``K`` to override the design. The exact delay margin of
    its linearised loop follows from :func:`mrsuspension.design.loops.margin_of`.

    Defaults (ours, set on ISO-B road seeds 0-4 at 28 ms, layout replace):
    the LQR weights of ``pred_lqr``, q_body_acc = 1, q_deflection = 36,
    q_tire = 350, r = 2e-6; reaching law alpha = 0, beta = 0.01 1/s. Every
    larger beta tried made comfort worse (beta = 0.3: a_b RMS 0.816 against
    0.669 m/s^2 at 28 ms; beta = 5: 0.908), because beta s adds beta H x, a
    stiff feedback of the body position through H = B^T X. With beta this
    small the reaching law only keeps s stable (the exact margin needs
    alpha/mu + beta > 0) and the law is the comfort LQR u = K x: Eq. 5-6's
    compensator makes ds/dt = HB (u - K x) free of the delay, but not the
    car, so it cannot recover what the delay costs (see ``pred_lqr``).
    """

    variant: Variant = "dd_smc"
    H: tuple | None = None
    K: tuple | None = None
    alpha: float = 0.0
    beta: float = 0.01
    mu: float = PAPER_MU
    q_body_acc: float = 1.0
    q_deflection: float = 36.0
    q_tire: float = 350.0
    r: float = 2e-6
    road_feedforward: bool = False
    design_layout: Literal["replace", "parallel"] = "replace"

    TUNABLE = {"q_deflection": (1.0, 1e5, "log"), "q_tire": (1.0, 1e6, "log"),
               "r": (1e-9, 1e-5, "log"), "beta": (0.0, 100.0, "linear")}

    def __post_init__(self) -> None:
        if self.variant != "dd_smc":
            raise ParameterError("`variant` of dd_smc_comfort is 'dd_smc' (the compensator is kept)")
        if self.design_layout not in ("replace", "parallel"):
            raise ParameterError(f"`design_layout` must be 'replace' or 'parallel' (got {self.design_layout!r})")
        from .lqr import check_lqr_weights
        check_lqr_weights(self)
        if self.H is None or self.K is None:
            from ..model import state_space
            from ..params import Vehicle
            plant = state_space(Vehicle(), passive_damping=self.design_layout == "parallel")
            H, K = comfort_surface(plant, self.q_body_acc, self.q_deflection, self.q_tire, self.r)
            if self.H is None:
                object.__setattr__(self, "H", tuple(H.tolist()))
            if self.K is None:
                object.__setattr__(self, "K", tuple(K.tolist()))
        super().__post_init__()

    @property
    def name(self) -> str:  # type: ignore[override]
        return "dd_smc_comfort"

    def pack(self, plant: StateSpace, damper: SigmoidDamper, control_dt: float,
             actuator=None) -> PackedLaw:
        packed = super().pack(plant, damper, control_dt, actuator)
        if self.road_feedforward:
            return packed
        p = packed.params.copy()
        p[laws.SMC_LAYOUT["he"]] = 0.0
        return PackedLaw(packed.kind, p, window=packed.window)

    def describe(self) -> dict:
        out = super().describe()
        out.update(name=self.name, road_feedforward=self.road_feedforward,
                   design_layout=self.design_layout, q_body_acc=self.q_body_acc,
                   q_deflection=self.q_deflection, q_tire=self.q_tire, r=self.r)
        return out
