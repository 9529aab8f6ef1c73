"""A scenario, and a batch of them packed into arrays for the engines.

A scenario is one (car, damper, actuator, controller, road) tuple. The engines
never see these objects: :func:`pack_batch` turns a sequence of scenarios
into the flat parameter arrays (batch on the last axis) that both the numpy
reference and the compiled kernel step.
"""
from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .._validate import batch, finite_array, flag, positive_int
from ..actuator import lag_gains
from ..control import Controller, Passive
from ..control import laws
from ..control.registry import law_spec
from ..dynamics import PLANT_FIELDS
from ..errors import ParameterError, ParameterTypeError
from ..model import state_space
from ..params import Actuator, SigmoidDamper, Vehicle

__all__ = ["Scenario", "Batch", "pack_batch", "packed_law", "pack_corner", "corner_actuator", "CornerPack", "StepGrid", "make_grid", "whole_steps",
           "DIVERGENCE_LIMITS"]

#: |state| beyond these marks a scenario as diverged: 1 m of body travel or
#: suspension stroke, 50 m/s of velocity -- far outside any physical car.
DIVERGENCE_LIMITS = (1.0, 1.0, 50.0, 50.0)


@dataclass(frozen=True)
class Scenario:
    """One simulation case.

    Parameters
    ----------
    controller : Controller
        From :func:`mrsuspension.control.make_controller`. Default: passive (c_s alone).
    road : Road
        From :mod:`mrsuspension.roads` (anything with ``stream(dt).next(n)``).
    vehicle, damper, actuator : parameter dataclasses
        Table 3 and no delay by default.
    passive_damping : bool
        Keep c_s beside the MR damper, as Eq. 3 does (default). False: the MR
        damper replaces c_s (docs/errata.md §2). The passive controller always
        has c_s.
    delay_profile : array, optional
        Time-varying delay tau(t) [s] at each controller sample (Fig. 9); it
        replaces ``actuator.delay`` and must stay within ``actuator.max_delay``.
    ideal_actuator : bool
        Apply the desired force itself (delayed and lagged as the actuator
        says), without the damper's limits: for tests of the control law.
    x0 : 4 floats, optional
        Initial state [m, m, m/s, m/s]; zero by default.
    label : str
        Free text carried to the result.
    model_vehicle, model_damper : optional
        The model the law is designed and predicts with (its gain, predictor,
        inverse damper model) when it differs from the plant: model mismatch.
        Default: the plant's own ``vehicle`` and ``damper``. The layout rule
        (c_s dropped when the MR damper replaces it) applies to the model too.
    preview : PreviewSensor, optional
        A preview sensor (:class:`mrsuspension.preview_sensor.PreviewSensor`): the
        law is given the window of road heights it reports ahead of the wheel
        at every controller sample (:mod:`mrsuspension.control.preview`).
        Default: none.
    """

    controller: Controller = field(default_factory=Passive)
    road: Any = None
    vehicle: Vehicle = field(default_factory=Vehicle)
    damper: SigmoidDamper = field(default_factory=SigmoidDamper)
    actuator: Actuator = field(default_factory=Actuator)
    passive_damping: bool = True
    delay_profile: Any = None
    ideal_actuator: bool = False
    x0: Any = None
    label: str = ""
    model_vehicle: Vehicle | None = None
    model_damper: SigmoidDamper | None = None
    preview: Any = None

    def __post_init__(self) -> None:
        if self.preview is not None:
            from ..preview_sensor import PreviewSensor
            if not isinstance(self.preview, PreviewSensor):
                raise ParameterTypeError(f"`preview` must be a PreviewSensor (got {type(self.preview).__name__})")
        for name, cls in (("vehicle", Vehicle), ("damper", SigmoidDamper), ("actuator", Actuator),
                          ("model_vehicle", Vehicle), ("model_damper", SigmoidDamper)):
            value = getattr(self, name)
            if not isinstance(value, cls) and not (value is None and name.startswith("model_")):
                article = "an" if cls.__name__[0] in "AEIOU" else "a"
                raise ParameterTypeError(f"`{name}` must be {article} {cls.__name__} from mrsuspension.params "
                                         f"(got {type(value).__name__})")
        for name in ("passive_damping", "ideal_actuator"):
            object.__setattr__(self, name, flag(name, getattr(self, name)))
        if not isinstance(self.label, str):
            raise ParameterTypeError(f"`label` must be a string (got {type(self.label).__name__})")
        if self.road is None:
            from ..roads import Bump
            object.__setattr__(self, "road", Bump())
        if not hasattr(self.road, "stream"):
            raise ParameterTypeError(f"`road` must be a road from mrsuspension.roads (got {type(self.road).__name__})")
        if not hasattr(self.controller, "pack"):
            raise ParameterTypeError(f"`controller` must be a Controller (got {type(self.controller).__name__})")
        if self.x0 is not None:
            object.__setattr__(self, "x0", tuple(finite_array("x0", self.x0, (4,)).tolist()))
        if self.delay_profile is not None:
            object.__setattr__(self, "delay_profile", checked_delay_profile(
                self.delay_profile, self.actuator.max_delay, "actuator.max_delay"))

    @property
    def plant_vehicle(self) -> Vehicle:
        """The car the plant integrates: c_s dropped when the MR damper replaces it."""
        return self._layout(self.vehicle)

    @property
    def design_vehicle(self) -> Vehicle:
        """The car the law is designed with: :attr:`plant_vehicle`, or ``model_vehicle``
        under the same layout."""
        return self.plant_vehicle if self.model_vehicle is None else self._layout(self.model_vehicle)

    @property
    def design_damper(self) -> SigmoidDamper:
        """The damper model of the law: ``model_damper``, else the plant's."""
        return self.damper if self.model_damper is None else self.model_damper

    def _layout(self, vehicle: Vehicle) -> Vehicle:
        if self.passive_damping or isinstance(self.controller, Passive):
            return vehicle
        return vehicle.with_(passive_damping=0.0)


@dataclass(frozen=True)
class StepGrid:
    """The fixed time grid shared by a batch."""

    dt: float
    control_dt: float
    n_steps: int
    substeps: int
    record_every: int

    @property
    def n_control(self) -> int:
        return self.n_steps // self.substeps + 1

    @property
    def n_record(self) -> int:
        return self.n_steps // self.record_every + 1


def whole_steps(t_end: float, dt: float) -> int:
    """The number of plant steps of ``dt`` in ``t_end`` (both positive [s]), or raise
    unless it is a whole number. The readers of what a user types (the CLI's ``--t-end``,
    study and tune files, the bound's record) call it: a remainder there was rounded
    off unsaid (``--t-end 0.01005`` ran 0.01 s and reported 0.01005 s).
    :func:`make_grid` rounds a computed ``t_end`` to the nearest step (the result's
    ``time`` gives the end it ran to)."""
    n = int(round(t_end / dt))
    if abs(t_end / dt - n) > 1e-6 + 1e-12 * n:
        lo, hi = math.floor(t_end / dt), math.ceil(t_end / dt)
        raise ParameterError(f"`t_end` ({t_end:.10g} s) must be a whole number of steps of `dt` ({dt:g} s); "
                             f"give {lo * dt:.10g} or {hi * dt:.10g}")
    return n


def make_grid(t_end: float, dt: float, control_dt: float, record_every: int, *, exact: bool = False) -> StepGrid:
    """Validate the step sizes and build the grid: ``t_end`` rounded to the nearest plant
    step, or with ``exact`` refused unless it is a whole number of them (:func:`whole_steps`)."""
    for name, v in (("t_end", t_end), ("dt", dt), ("control_dt", control_dt)):
        if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ParameterError(f"`{name}` must be a positive number of seconds (got {v!r})")
    if dt > 5e-3:
        raise ParameterError(f"`dt` = {dt:g} s is too coarse for the 13 Hz wheel mode with RK4; use <= 5 ms")
    sub = control_dt / dt
    if abs(sub - round(sub)) > 1e-6 or round(sub) < 1:
        raise ParameterError(f"`control_dt` ({control_dt:g} s) must be a whole multiple of `dt` ({dt:g} s)")
    n = whole_steps(t_end, dt) if exact else int(round(t_end / dt))
    if n < 1:
        raise ParameterError(f"`t_end` ({t_end:g} s) must cover at least one step of `dt` ({dt:g} s)")
    return StepGrid(float(dt), float(control_dt), n, int(round(sub)), positive_int("record_every", record_every))


@dataclass
class Batch:
    """Arrays of a packed batch (batch on the last axis)."""

    n: int
    pv: np.ndarray            # (len(PLANT_FIELDS), n) vehicle of the plant (Vehicle.plant_array)
    pd: np.ndarray            # (16, n) damper of the plant (rows 0-7), of the law's model (8-15)
    kind: np.ndarray          # (n,) int64 law kind
    params: np.ndarray        # (P, n) law parameters, P the longest vector of the batch
    window: np.ndarray        # (n,) int64
    outputs_current: np.ndarray  # (n,) float 0/1
    uses_damper: np.ndarray   # (n,) float 0/1
    ideal: np.ndarray         # (n,) float 0/1
    force_reading: np.ndarray # (n,) float 0/1
    delay_steps: np.ndarray   # (n_control, n) int64: delay in plant steps at each control sample;
                              # (1, n), the one delay, when no scenario has a delay profile
    gain_rise: np.ndarray     # (n,)
    gain_fall: np.ndarray     # (n,)
    x0: np.ndarray            # (4, n)
    cmd_len: int              # ring-buffer lengths
    force_len: int
    hist_len: int
    limits: np.ndarray        # (4,)
    profile: np.ndarray       # (n_control, n) open-loop currents [A] ((1, n) zeros when none)
    python_laws: tuple        # per scenario: the plain-Python law or None


def pack_batch(scenarios: Sequence[Scenario], grid: StepGrid) -> Batch:
    """Pack scenarios into engine arrays; validates what depends on the grid."""
    scenarios = batch(scenarios, Scenario)
    n = len(scenarios)
    pv = np.empty((len(PLANT_FIELDS), n))
    pd = np.empty((16, n))
    kind = np.empty(n, dtype=np.int64)
    params = np.zeros((laws.P_MAX, n))
    window = np.zeros(n, dtype=np.int64)
    oc = np.zeros(n)
    ud = np.zeros(n)
    ideal = np.zeros(n)
    fr = np.zeros(n)
    # One row per controller sample only where a delay varies (20 s of 1850 scenarios
    # would be 296 MB of a constant otherwise).
    varying = any(sc.delay_profile is not None for sc in scenarios)
    delay_steps = np.zeros((grid.n_control if varying else 1, n), dtype=np.int64)
    gr = np.ones(n)
    gf = np.ones(n)
    x0 = np.zeros((4, n))
    max_delay = 0.0
    profiles: dict[int, np.ndarray] = {}
    python_laws: list = [None] * n
    used = 1
    packs: dict = {}
    for i, sc in enumerate(scenarios):
        veh = sc.plant_vehicle
        pv[:, i] = veh.plant_array()
        pd[:8, i] = sc.damper.plant_array()  # f0 at rest: docs/errata.md §2
        pd[8:, i] = sc.design_damper.plant_array()
        cp = pack_corner(packs, sc.controller, sc.design_vehicle, sc.design_damper, sc.actuator, grid,
                         ideal_actuator=sc.ideal_actuator, scenario=i)
        packed = cp.packed
        kind[i] = packed.kind
        if cp.profile is not None:
            profiles[i] = cp.profile
        if packed.kind == laws.KIND_PYTHON:
            python_laws[i] = packed.python_law
        params[: packed.params.size, i] = packed.params
        used = max(used, packed.params.size)
        window[i] = packed.window
        oc[i] = float(packed.outputs_current)
        ud[i] = float(packed.uses_damper)
        ideal[i] = float(cp.ideal)
        fr[i] = float(cp.force_reading)
        if sc.delay_profile is None:
            delay_steps[:, i] = cp.delay_steps
        else:
            delay_steps[:, i] = delay_profile_steps(sc.delay_profile, grid)
        gr[i], gf[i] = cp.gain_rise, cp.gain_fall
        if sc.x0 is not None:
            x0[:, i] = sc.x0
        max_delay = max(max_delay, sc.actuator.max_delay)
    return Batch(
        n=n, pv=pv, pd=pd, kind=kind, params=np.ascontiguousarray(params[:used]), window=window, outputs_current=oc,
        uses_damper=ud, ideal=ideal, force_reading=fr, delay_steps=delay_steps, gain_rise=gr,
        gain_fall=gf, x0=x0,
        cmd_len=int(math.ceil(max_delay / grid.control_dt)) + 2,
        force_len=int(math.ceil(max_delay / grid.dt)) + 2,
        hist_len=int(window.max()) + 1,
        limits=np.asarray(DIVERGENCE_LIMITS, dtype=float),
        profile=_profile_array(profiles, grid.n_control, n),
        python_laws=tuple(python_laws),
    )


def checked_delay_profile(value, max_delay: float, limit: str) -> np.ndarray:
    """A delay profile tau(t) [s] (one delay per controller sample), validated and made
    read-only; ``limit`` names the bound ``max_delay`` [s] in the message (the
    quarter car's and the vehicles' scenarios share this check)."""
    prof = finite_array("delay_profile", value)
    if prof.ndim != 1:
        raise ParameterError("`delay_profile` must be one-dimensional (one delay per controller sample)")
    if prof.size and (prof.min() < 0 or prof.max() > max_delay):
        raise ParameterError(
            f"`delay_profile` must stay within [0, {limit} = {max_delay:g} s] "
            f"(got {prof.min():g} .. {prof.max():g} s); raise `max_delay`")
    prof.setflags(write=False)
    return prof


def read_delay_file(path, control_dt: float, t_end: float) -> np.ndarray:
    """A delay profile tau(t) [s] on the controller grid from a CSV file with the
    columns ``time`` and ``delay`` (units in brackets or as a suffix, e.g. ``time [s],delay [ms]`` or
    ``time_s,delay_ms``).

    The delay at controller sample j is the file's value at its last time at or
    before j ``control_dt`` (held between the file's samples). The file must
    start at t = 0 and reach ``t_end``: it is never extrapolated.

    Raises
    ------
    ParameterError
        Naming the file, when it does not start at 0, ends before ``t_end``
        or holds a negative or implausible (beyond 1 s) delay.
    """
    from ..records import read_record
    rec = read_record(path, required=("time", "delay"), min_rows=1)
    t, d = rec["time"], rec["delay"]
    n = int(round(t_end / control_dt)) + 1
    if abs(t[0]) > 1e-9:
        raise ParameterError(f"delay file {str(path)!r} starts at t = {t[0]:g} s; it must start at 0")
    if t[-1] < t_end - 1e-9:
        raise ParameterError(f"delay file {str(path)!r} ends at t = {t[-1]:g} s; the run needs delays up to "
                             f"t_end = {t_end:g} s: extend the file or shorten t_end")
    if d.min() < 0:
        raise ParameterError(f"delay file {str(path)!r} holds a negative delay ({d.min():g} s)")
    from .._validate import PLAUSIBLE
    limit = PLAUSIBLE["delay"][1]
    if d.max() > limit:
        k = int(np.argmax(d))
        raise ParameterError(f"delay file {str(path)!r}, line {rec.line_of(k)}: delay {d.max():g} s is implausible "
                             f"for a damper (limit {limit:g} s); check the unit in the header, e.g. 'delay [ms]'")
    idx = np.searchsorted(t, np.arange(n) * control_dt + 1e-9, side="right") - 1
    return np.ascontiguousarray(d[idx])


def delay_profile_steps(prof: np.ndarray, grid: StepGrid) -> np.ndarray:
    """The profile's delays in plant steps at the run's controller samples."""
    if prof.size < grid.n_control:
        raise ParameterError(f"`delay_profile` has {prof.size} samples; the run needs "
                             f"{grid.n_control} (one per controller sample)")
    return np.rint(prof[: grid.n_control] / grid.dt).astype(np.int64)


def open_loop_profile(packed, grid: StepGrid, scenario: int) -> np.ndarray:
    """The open-loop currents of a packed ``open_loop`` law for the run's controller
    samples; refused in one line when the sequence is shorter than the run."""
    prof = np.asarray(packed.profile, dtype=float)
    if prof.size < grid.n_control:
        raise ParameterError(
            f"`scenarios[{scenario}]`: the open-loop current sequence has {prof.size} samples; the run "
            f"needs {grid.n_control} (one per controller sample up to t_end); shorten `t_end`")
    return prof[: grid.n_control]


def packed_law(packs: dict, controller, vehicle: Vehicle, damper: SigmoidDamper, actuator, control_dt: float):
    """``controller.pack`` on the state space of ``vehicle`` (the car the law is
    designed with), with ``damper`` and ``actuator``; kept in ``packs`` (one dict
    per batch) so that the scenarios or corners sharing controller, car, damper and
    actuator (a batch of many road seeds) design the law once. Packing is a
    function of these alone; a law with unhashable fields is packed each time.
    Controllers written before the actuator argument existed take three arguments."""
    try:
        key = (controller, vehicle, damper, actuator, control_dt)
        hash(key)
    except TypeError:
        key = None
    if key is not None and key in packs:
        return packs[key]
    pack = controller.pack
    if "actuator" in inspect.signature(pack).parameters:
        out = pack(state_space(vehicle), damper, control_dt, actuator=actuator)
    else:
        out = pack(state_space(vehicle), damper, control_dt)
    if key is not None:
        packs[key] = out
    return out


@dataclass(frozen=True)
class CornerPack:
    """One corner's law and actuator as both engines store them (:func:`pack_corner`)."""

    packed: Any                  # the law's PackedLaw (kind, params, window, flags, python_law)
    profile: np.ndarray | None   # an open-loop law's currents for the run's controller samples
    ideal: bool                  # an ideal force actuator
    force_reading: bool          # the delayed force magnitude reading of Eq. 3
    delay_steps: int             # the actuator's constant delay [plant steps]
    gain_rise: float             # the lag's gains per plant step
    gain_fall: float


def pack_corner(packs: dict, controller, vehicle: Vehicle, damper: SigmoidDamper, actuator, grid: StepGrid,
                *, ideal_actuator: bool, scenario: int) -> CornerPack:
    """Pack one corner (the quarter car's one, or a vehicle corner) for either engine: the law
    designed on ``vehicle`` and ``damper`` (:func:`packed_law`), its kind checked against the
    registry (an unknown kind is refused, never run as a 0 A damper), an open-loop sequence
    checked against the run, a current law refused on an ideal force actuator, and the
    actuator's delay and lag on the plant grid. ``scenario`` names the scenario in messages."""
    packed = packed_law(packs, controller, vehicle, damper, actuator, grid.control_dt)
    law_spec(packed.kind)
    if ideal_actuator and packed.outputs_current:
        raise ParameterError(f"`ideal_actuator` needs a force law; {controller.name!r} commands a current")
    profile = open_loop_profile(packed, grid, scenario) if packed.kind == laws.KIND_OPEN_LOOP else None
    return CornerPack(packed, profile, bool(ideal_actuator), *corner_actuator(actuator, grid))


def corner_actuator(actuator, grid: StepGrid) -> tuple[bool, int, float, float]:
    """A corner's actuator on the plant grid: (force reading, constant delay [plant steps],
    lag gains rise and fall per plant step), as both engines store them."""
    gr, gf = lag_gains(actuator.rise_time_constant, actuator.fall_time_constant, grid.dt)
    return actuator.reading == "force", int(round(actuator.delay / grid.dt)), gr, gf


def _profile_array(profiles: dict, n_control: int, n: int) -> np.ndarray:
    if not profiles:
        return np.zeros((1, n))
    out = np.zeros((n_control, n))
    for i, prof in profiles.items():
        out[:, i] = prof
    return out
