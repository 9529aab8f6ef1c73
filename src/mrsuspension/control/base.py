"""The controller interface the simulator calls.

A controller is a frozen dataclass of parameters plus one pure step function
(:mod:`.laws`). The simulator knows no particular controller: it asks each
for :meth:`Controller.pack`, which returns the law's kind, its parameter
vector and its window length, then calls :func:`.laws.apply_law` at every
controller sample with the measured state, the road and the law's own state.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..model import StateSpace
from ..params import SigmoidDamper
from . import laws
from ..errors import ParameterError

__all__ = ["Controller", "PackedLaw"]


@dataclass(frozen=True)
class PackedLaw:
    """What the simulator needs of a controller for one scenario.

    Attributes
    ----------
    kind : int
        Law selector of :func:`.laws.apply_law`.
    params : ndarray, (P,)
        Parameter vector, P <= ``laws.P_MAX``.
    window : int
        Number of controller samples after which the law's output is handed
        back to it as ``u_old`` (0: never).
    outputs_current : bool
        The law returns a coil current [A] instead of a desired force [N].
    uses_damper : bool
        False for the passive car with c_s alone (no controllable damper).
    profile : ndarray or None
        For the open-loop kind: the commanded current [A] at every controller
        sample (the engine reads it instead of calling a law).
    python_law : callable or None
        For the plain-Python kind: ``f(t, state, road, memory) -> y`` (numpy
        engine only).
    """

    kind: int
    params: np.ndarray
    window: int = 0
    outputs_current: bool = False
    uses_damper: bool = True
    profile: np.ndarray | None = None
    python_law: object = None


@dataclass(frozen=True)
class Controller:
    """Base class. Subclasses set ``name`` and implement :meth:`pack`."""

    name: ClassVar[str] = "controller"
    #: Whether the law reads the preview window of a preview source (the
    #: predictor-based laws of :mod:`.predictive` do; a user's law may).
    reads_preview: ClassVar[bool] = False

    def pack(self, plant: StateSpace, damper: SigmoidDamper, control_dt: float,
             actuator=None) -> PackedLaw:
        """Parameters of the step law for a scenario.

        Parameters
        ----------
        plant : StateSpace
            The model the controller assumes (Eq. 4 with the scenario's car).
        damper : SigmoidDamper
            The damper (for its current limit).
        control_dt : float
            Controller sample time [s].
        actuator : Actuator, optional
            The scenario's actuator (delay, lag): the predictor-based laws
            predict over its delay with its lag. Laws that ignore the delay
            ignore it.
        """
        raise NotImplementedError

    def describe(self) -> dict:
        """Name and parameters, JSON-ready."""
        from dataclasses import asdict
        out = {"name": self.name}
        for k, v in asdict(self).items():
            out[k] = np.asarray(v).tolist() if isinstance(v, (tuple, list, np.ndarray)) else v
        return out


def _check_len(params: np.ndarray) -> np.ndarray:
    if params.size > laws.P_MAX:
        raise ParameterError(f"controller parameter vector too long ({params.size} > {laws.P_MAX})")
    return params
