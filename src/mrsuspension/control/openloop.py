"""Laws that are not compiled arithmetic: a commanded-current sequence and a
plain-Python callable.

* :class:`OpenLoop` (``open_loop``) replays a commanded current [A], one value
  per controller sample, *before* the actuator's delay and lag (the current
  the controller would have sent). Both engines run it. It replays the
  optimal current histories of :mod:`mrsuspension.optimal` and recorded
  commands.
* :class:`PythonLaw` wraps a callable ``f(t, state, road, memory) -> y`` for
  prototyping: ``t`` [s], ``state`` = [z_b, z_b - z_t, dz_b, dz_b - dz_t]
  (a fresh array), ``road`` = z_r [m], ``memory`` a dict kept per scenario
  for the law's own state; ``y`` a current [A] (``output="current"``) or a
  desired force [N] (``output="force"``, then the inverse damper model and
  the semi-active clip apply as for every force law). It runs on the numpy
  engine only (Python is called at every controller sample).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, ClassVar

import numpy as np

from ..errors import ParameterError
from ..model import StateSpace
from ..params import SigmoidDamper
from . import laws
from .base import Controller, PackedLaw

__all__ = ["OpenLoop", "PythonLaw", "read_current_file"]


def read_current_file(path) -> tuple[np.ndarray, np.ndarray]:
    """(time [s], current [A]) from a CSV with a header ``time,current``
    (units in brackets or as a suffix accepted, e.g. ``time [s],current [A]`` or
    ``time_s,current_A``)."""
    from ..records import read_record
    rec = read_record(path, required=("time", "current"), min_rows=1)
    return rec["time"], rec["current"]


@dataclass(frozen=True)
class OpenLoop(Controller):
    """Commanded current [A] at every controller sample, before the delay.

    Parameters
    ----------
    currents : array
        One current per controller sample from t = 0, within [0, I_max].
    sample_time : float, optional
        The samples' spacing [s]; when given it must equal the run's
        controller sample time.
    """

    currents: tuple = ()
    sample_time: float | None = None
    name: ClassVar[str] = "open_loop"

    def __post_init__(self) -> None:
        a = np.asarray(self.currents, dtype=float).ravel()
        if a.size == 0:
            raise ParameterError("`currents` is empty; give one current [A] per controller sample "
                                 "(e.g. --current-file FILE.csv)")
        if not np.all(np.isfinite(a)) or a.min() < 0:
            raise ParameterError("`currents` must be finite and non-negative [A]")
        object.__setattr__(self, "currents", tuple(a.tolist()))

    @classmethod
    def from_csv(cls, path) -> "OpenLoop":
        """From a ``time,current`` CSV at a constant sample time."""
        t, i = read_current_file(path)
        return cls.from_samples(t, i, where=path)

    @classmethod
    def from_samples(cls, time, currents, *, where="current sequence") -> "OpenLoop":
        """From the samples' times [s] and currents [A] (as :func:`read_current_file`
        returns them) at a constant sample time; ``where`` names them in an error."""
        t = np.asarray(time, dtype=float)
        if t.size >= 2:
            dt = np.diff(t)
            if np.ptp(dt) > 1e-6 * max(abs(dt.mean()), 1e-12) or dt.mean() <= 0:
                raise ParameterError(f"{where}: `time` must be equally spaced and increasing "
                                     "(one row per controller sample)")
            return cls(currents=currents, sample_time=float(dt.mean()))
        return cls(currents=currents)

    def pack(self, plant: StateSpace, damper: SigmoidDamper, control_dt: float,
             actuator=None) -> PackedLaw:
        a = np.asarray(self.currents)
        if self.sample_time is not None and abs(self.sample_time - control_dt) > 1e-9 * control_dt + 1e-12:
            raise ParameterError(f"the current sequence is sampled every {self.sample_time:g} s; run it "
                                 f"with `control_dt` = {self.sample_time:g} s (got {control_dt:g} s)")
        if a.max() > damper.max_current + 1e-12:
            raise ParameterError(f"`currents` reach {a.max():g} A, above the damper's `max_current` "
                                 f"= {damper.max_current:g} A")
        return PackedLaw(laws.KIND_OPEN_LOOP, np.zeros(1), outputs_current=True, profile=a)

    def describe(self) -> dict:
        return {"name": self.name, "n_samples": len(self.currents), "sample_time_s": self.sample_time}


@dataclass(frozen=True)
class PythonLaw(Controller):
    """A plain-Python law ``func(t, state, road, memory) -> y`` (numpy engine).

    Parameters
    ----------
    func : callable
        Called at every controller sample of every scenario.
    output : {"current", "force"}
        What ``func`` returns: a coil current [A] (clipped to [0, I_max]) or
        a desired force [N] (through the inverse damper model).
    label : str
        Name shown in results.
    """

    func: Callable = field(default=None)
    output: str = "current"
    label: str = "python"
    name: ClassVar[str] = "python"

    def __post_init__(self) -> None:
        if not callable(self.func):
            raise ParameterError("`func` must be callable as func(t, state, road, memory)")
        if self.output not in ("current", "force"):
            raise ParameterError(f"`output` must be 'current' or 'force' (got {self.output!r})")

    def pack(self, plant: StateSpace, damper: SigmoidDamper, control_dt: float,
             actuator=None) -> PackedLaw:
        return PackedLaw(laws.KIND_PYTHON, np.array([damper.max_current]),
                         outputs_current=self.output == "current", python_law=self.func)

    def describe(self) -> dict:
        return {"name": self.label, "output": self.output,
                "func": getattr(self.func, "__qualname__", repr(self.func))}
