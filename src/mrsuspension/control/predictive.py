"""Delay-aware semi-active laws: the mixed skyhook-ADD and the laws on the
state predicted over the actuator delay.

* :class:`SkyhookADD` (``sh_add``) -- Savaresi & Spelta (2007), "Mixed
  sky-hook and ADD: approaching the filtering limits of a semi-active
  suspension", ASME J. Dyn. Sys., Meas., Control 129(4): on-off, the ADD
  rule in the acceleration-dominated band and the skyhook rule elsewhere.
* :class:`PredictiveLQR` (``pred_lqr``), :class:`PredictiveSkyhook`
  (``pred_skyhook``), :class:`PredictiveSkyhookADD` (``pred_sh_add``) -- the
  clipped-optimal LQR, skyhook and mixed skyhook-ADD acting on the state
  :func:`.predict.predict_over_delay` predicts one delay ahead with the
  nonlinear car and damper, the in-flight currents and the lag.

Simulation idealisation: like every law of the package, these read the full
state and the road height from the simulator; the road is only used for its
filtered velocity (the extrapolation over the delay). With sensors, the
observer's estimates take their place.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import nonnegative, positive
from ..actuator import lag_gains
from ..errors import ParameterError
from ..model import StateSpace, state_space
from ..params import Actuator, SigmoidDamper, Vehicle
from . import laws
from .base import Controller, PackedLaw
from .lqr import check_lqr_weights, lqr_gain
from .predict import PRED_LAYOUT, PRED_N_PARAMS, PRED_RING

__all__ = ["SkyhookADD", "PredictiveLQR", "PredictiveSkyhook", "PredictiveSkyhookADD"]


@dataclass(frozen=True)
class SkyhookADD(Controller):
    """Mixed skyhook-ADD (Savaresi & Spelta 2007), on-off between 0 A and I_max.

    Parameters
    ----------
    alpha : float
        Crossover [s]: the ADD rule decides where dz_b^2 <= alpha^2 ddz_b^2.
        Savaresi & Spelta place it near 1/omega of the frequency where the two
        rules filter alike (the invariant point between the body and wheel
        modes); default 0.15 s (ours, set on ISO-B road seeds 0-4 at 28 ms).
    on_current : float or None
        The "maximum damping" current [A]; None: the damper's I_max. The
        Sigmoid damper at 2 A is far harder than the c_max of Savaresi &
        Spelta's damper, so a lower value filters better; default 0.5 A (ours,
        set on ISO-B road seeds 0-4 at 28 ms).
    """

    alpha: float = 0.15
    on_current: float | None = 0.5
    name: ClassVar[str] = "sh_add"
    TUNABLE: ClassVar[dict] = {"alpha": (0.005, 0.5, "log"), "on_current": (0.05, 2.0, "log")}

    def __post_init__(self) -> None:
        positive("alpha", self.alpha, "s")
        if self.on_current is not None:
            positive("on_current", self.on_current, "A")

    def pack(self, plant: StateSpace, damper: SigmoidDamper, control_dt: float,
             actuator=None) -> PackedLaw:
        positive("control_dt", control_dt, "s")
        return PackedLaw(laws.KIND_SH_ADD, np.array([_on_current(self.on_current, damper), control_dt,
                                                     self.alpha]), outputs_current=True)


def _on_current(value: float | None, damper: SigmoidDamper) -> float:
    if value is None:
        return damper.max_current
    if value > damper.max_current:
        raise ParameterError(f"`on_current` = {value:g} A exceeds the damper's `max_current` = "
                             f"{damper.max_current:g} A")
    return float(value)


@dataclass(frozen=True)
class _Predictive(Controller):
    """Shared parameters of the predictor-based laws.

    Parameters
    ----------
    horizon : float or None
        Prediction horizon [s]; None (default) takes the scenario's actuator
        delay. Rounded to whole controller samples (at most 120); a positive
        horizon that rounds to none (half a sample or less), which would
        predict nothing, is refused.
    substeps : int
        RK4 substeps of the predictor per controller sample (default 1: one
        RK4 step per 1 ms sample; on ISO-B seeds 0-4 at 28 ms two substeps
        change the a_b RMS of pred_lqr and pred_skyhook by < 0.05 %; the
        plant's step makes the prediction exact, at 10x the cost).
    road_velocity_tau : float
        Time constant [s] of the first-order filter on the road velocity
        (backward difference of the road height) used to extrapolate the road
        over the horizon; default 0.01 s (ours, set on ISO-B road seeds 0-4 at
        28 ms and the Eq. 21 bump: on an ISO road the height's velocity is
        nearly white and a slower filter (0.1 s) predicts ~2 % better there,
        but it lags the bump's slope and raises the bump's a_b peak from 4.2
        to 7.5 m/s^2).
    model_vehicle, model_damper : optional
        The car and damper the law designs its gain with and the predictor
        steps; default: the scenario's model (``Scenario.model_vehicle``/
        ``model_damper``, else the plant: a perfect model). Give others to
        study model mismatch.
    """

    reads_preview: ClassVar[bool] = True

    horizon: float | None = None
    substeps: int = 1
    road_velocity_tau: float = 0.01
    model_vehicle: Vehicle | None = None
    model_damper: SigmoidDamper | None = None

    def __post_init__(self) -> None:
        if self.horizon is not None:
            nonnegative("horizon", self.horizon, "s")
        if not isinstance(self.substeps, (int, np.integer)) or isinstance(self.substeps, bool) \
                or not 1 <= self.substeps <= 100:
            raise ParameterError(f"`substeps` must be an integer in 1..100 (got {self.substeps!r})")
        positive("road_velocity_tau", self.road_velocity_tau, "s")
        if self.model_vehicle is not None and not isinstance(self.model_vehicle, Vehicle):
            raise ParameterError("`model_vehicle` must be a Vehicle")
        if self.model_damper is not None and not isinstance(self.model_damper, SigmoidDamper):
            raise ParameterError("`model_damper` must be a SigmoidDamper")

    # The base law on the predicted state: (mode, gains, alpha).
    def _base(self, plant: StateSpace) -> tuple[float, np.ndarray, float]:
        raise NotImplementedError

    def horizon_samples(self, control_dt: float, actuator: Actuator | None) -> int:
        """Horizon in controller samples (the actuator's delay unless ``horizon`` is set)."""
        tau = self.horizon if self.horizon is not None else (actuator.delay if actuator else 0.0)
        n = int(round(tau / control_dt))
        if n == 0 and self.horizon is not None and self.horizon > 0:
            raise ParameterError(f"`horizon` = {self.horizon:g} s rounds to no controller sample of "
                                 f"{control_dt:g} s and would predict nothing; give 0 for no prediction, "
                                 f"or one sample ({control_dt:g} s) or more")
        if n > PRED_RING:
            raise ParameterError(f"prediction horizon {tau:g} s = {n} samples exceeds {PRED_RING}; "
                                 "use a coarser `control_dt` or a shorter `horizon`")
        return n

    def pack(self, plant: StateSpace, damper: SigmoidDamper, control_dt: float,
             actuator=None) -> PackedLaw:
        positive("control_dt", control_dt, "s")
        act = actuator if actuator is not None else Actuator()
        n = self.horizon_samples(control_dt, act)
        veh = self.model_vehicle or plant.vehicle
        if veh is None:
            raise ParameterError("the plant model carries no vehicle parameters; give `model_vehicle`")
        dmp = self.model_damper or damper
        h = control_dt / self.substeps
        gr, gf = lag_gains(act.rise_time_constant, act.fall_time_constant, h)
        # The gain is designed on the model the predictor steps (the plant's when
        # no `model_vehicle` is given: then state_space(veh) equals `plant`).
        model = plant if self.model_vehicle is None else state_space(veh)
        mode, g, alpha = self._base(model)
        L = PRED_LAYOUT
        p = np.zeros(PRED_N_PARAMS)
        p[L["mode"]] = mode
        p[L["g"]:L["g"] + 4] = g
        p[L["imax"]] = _on_current(getattr(self, "on_current", None), dmp)
        p[L["n_pred"]] = n
        p[L["n_sub"]] = self.substeps
        p[L["h"]] = h
        p[L["gr"]] = gr
        p[L["gf"]] = gf
        p[L["pv"]:L["pd"]] = veh.plant_array()
        p[L["pd"]:L["pd"] + 8] = dmp.plant_array()  # the plant's reading of f0 (docs/errata.md §2)
        p[L["beta_v"]] = -math.expm1(-control_dt / self.road_velocity_tau)
        p[L["dtc"]] = control_dt
        p[L["alpha"]] = alpha
        return PackedLaw(laws.KIND_PREDICTIVE, p, outputs_current=True)


@dataclass(frozen=True)
class PredictiveLQR(_Predictive):
    """Clipped-optimal LQR on the state predicted over the delay (``pred_lqr``).

    The gain minimises the comfort-weighted cost of :func:`.lqr.lqr_gain`
    on the plant model; the desired force -K x^ at the predicted state x^ goes
    through the inverse damper model at x^ (clipped to [0, I_max], 0 A where
    it would need energy). Default weights (ours, set on road seeds 0-4 at
    28 ms, layout replace, by a random search): comfort first,
    q_body_acc = 1 s^4/m^2, q_deflection = 36 1/m^2, q_tire = 350 1/m^2,
    r = 2e-6 1/N^2.
    """

    q_body_acc: float = 1.0
    q_deflection: float = 36.0
    q_tire: float = 350.0
    r: float = 2e-6
    name: ClassVar[str] = "pred_lqr"
    TUNABLE: ClassVar[dict] = {"q_deflection": (1.0, 1e6, "log"), "q_tire": (1.0, 1e7, "log"),
                               "r": (1e-9, 1e-4, "log"), "road_velocity_tau": (0.002, 0.2, "log")}

    def __post_init__(self) -> None:
        super().__post_init__()
        check_lqr_weights(self)

    def gain(self, plant: StateSpace) -> np.ndarray:
        return lqr_gain(plant, self.q_body_acc, self.q_deflection, self.q_tire, self.r)

    def _base(self, plant):
        return 0.0, -self.gain(plant)[0], 0.0


@dataclass(frozen=True)
class PredictiveSkyhook(_Predictive):
    """Skyhook on the predicted state (``pred_skyhook``): desired force
    c_sky dz_b^ at the state one delay ahead. ``sky_damping`` [N s/m];
    default 3500 N s/m (ours, set on ISO-B road seeds 0-4 at 28 ms)."""

    sky_damping: float = 3500.0
    name: ClassVar[str] = "pred_skyhook"
    TUNABLE: ClassVar[dict] = {"sky_damping": (100.0, 2e4, "log"),
                               "road_velocity_tau": (0.002, 0.2, "log")}

    def __post_init__(self) -> None:
        super().__post_init__()
        nonnegative("sky_damping", self.sky_damping, "N s/m")

    def _base(self, plant):
        return 0.0, np.array([0.0, 0.0, self.sky_damping, 0.0]), 0.0


@dataclass(frozen=True)
class PredictiveSkyhookADD(_Predictive):
    """Mixed skyhook-ADD on the predicted state and predicted body acceleration
    (``pred_sh_add``). ``alpha`` [s] and ``on_current`` [A] as in
    :class:`SkyhookADD`; defaults 0.06 s and 0.5 A (ours, set on ISO-B road
    seeds 0-4 at 28 ms)."""

    alpha: float = 0.06
    on_current: float | None = 0.5
    name: ClassVar[str] = "pred_sh_add"
    TUNABLE: ClassVar[dict] = {"alpha": (0.005, 0.5, "log"), "on_current": (0.05, 2.0, "log"),
                               "road_velocity_tau": (0.002, 0.2, "log")}

    def __post_init__(self) -> None:
        super().__post_init__()
        positive("alpha", self.alpha, "s")
        if self.on_current is not None:
            positive("on_current", self.on_current, "A")

    def _base(self, plant):
        return 1.0, np.zeros(4), self.alpha
