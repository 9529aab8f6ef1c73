"""The controller runtime: sensors in, coil current out, one sample at a time.

:class:`Runtime` runs what a rig loop or an ECU runs at every controller sample:
the Kalman observer's update with the new measurements, the controller's law on
the estimated state and road, the inverse damper model, the command ring buffer
(the actuator delay the controller assumes), the lag model and the
applied-force estimate, and the observer's prediction. The whole step is one
elementwise function, :func:`runtime_step` (time-varying gain:
:func:`runtime_step_tv`), built from the same law, damper and observer
definitions the simulator runs; :mod:`mrsuspension.export` translates the same
source to C.

The step allocates nothing: the state lives in arrays made once
(``hdr`` settings, ``op`` observer, ``os`` estimate, ``p``/``cs`` law, ``pd``
damper, ``rs`` ring buffers and counters, ``fp``/``fs`` plausibility and
health settings and state, :mod:`mrsuspension.estimation.health`).
:meth:`Runtime.status` gives the mode and the fault counters by name.
"""
from __future__ import annotations

import inspect
import os
import warnings
from dataclasses import dataclass

import numpy as np

from ..actuator import lag_gains
from ..control import Controller, Passive
from ..control import laws
from ..control.laws import none_law
from ..control.preview import PREVIEW_AT, load_window
from .._validate import plausible
from ..errors import ParameterError
from ..model import state_space
from ..params import Actuator, SigmoidDamper, Vehicle
from ..estimation import health
from ..estimation.health import (G_PPOST, S_MASK, S_MODE, S_RESET_NOW, fallback_command, guarded_correct,
                               health_arrays, measurement_check, status_dict)
from ..sensing.kalman import KalmanObserver, ObserverDesign, design_observer
from ..estimation.observer import (C_P, NX, OS_LEN, applied_force_estimate, covariance_predict, kalman_gain,
                                observer_predict)
from ..sensing.sensors import SensorSet
from ..dynamics import command_from_law

__all__ = ["Runtime", "runtime_step", "runtime_step_tv", "RuntimeLayout", "LAW",
           "H_OC", "H_UD", "H_DELAY", "H_CMDLEN", "H_HISTLEN", "H_WINDOW", "H_GR", "H_GF",
           "H_CMDOFF", "H_HISTOFF", "HDR_LEN", "RS_J", "RS_IAPP", "RS_U", "RS_RING"]

# hdr layout: settings of one runtime.
#: Longest preview window of a runtime (points: 2 s at 1 ms, the preview sensor's longest look-ahead).
MAX_PREVIEW_POINTS = 2001

H_OC = 0        # 1.0: the law outputs a current [A]; 0.0: a desired force [N]
H_UD = 1        # 1.0: the car has the controllable damper
H_DELAY = 2     # actuator delay the controller assumes, in samples
H_CMDLEN = 3    # command ring length (>= delay + 1)
H_HISTLEN = 4   # law-output ring length (window + 1)
H_WINDOW = 5    # the law's window (u_old = its output `window` samples ago)
H_GR = 6        # lag gain per sample, rising current
H_GF = 7        # lag gain per sample, falling current
H_CMDOFF = 8    # offset of the command ring in rs
H_HISTOFF = 9   # offset of the law-output ring in rs
HDR_LEN = 10

# rs layout: counters, then the rings.
RS_J = 0        # sample counter
RS_IAPP = 1     # applied-current estimate [A]
RS_U = 2        # applied-force estimate [N] of the last prediction
RS_RING = 3

#: Placeholder for the law; each runtime's step is a copy of
#: :func:`runtime_step` whose globals hold its controller's registered law
#: function here (:func:`mrsuspension.control.registry.law_spec`).
LAW = none_law


def runtime_step(hdr, op, os, p, cs, pd, rs, meas, fp, fs):
    """One controller sample: measurements [m/s^2, m/s^2, m] -> coil current [A].

    Order: plausibility of each reading, observer update with the readings in
    use and the force estimate of the last prediction, observer health and
    mode (:func:`mrsuspension.estimation.health.guarded_correct`, state and
    counters in ``fs``); law on the estimate (``os[0:4]`` the state, ``os[4]``
    the road); inverse damper model at the estimated stroke and rate (Eq. 1-2,
    0 A where the force would need energy input); in the fallback mode the
    fallback's command instead (:func:`mrsuspension.estimation.health.fallback_command`,
    which the sensed simulation calls too); command ring; the delayed
    command through the lag model; applied force (Sigmoid damper with the
    semi-active clip) and the observer's prediction over the sample.
    """
    guarded_correct(op, os, meas, rs[RS_U], fp, fs)
    j = rs[RS_J]
    window = hdr[H_WINDOW]
    hist_len = hdr[H_HISTLEN]
    back = j - window
    u_old = (window > 0.0) * (back >= 0.0) * rs[int(hdr[H_HISTOFF] + (back + hist_len) % hist_len)]
    y = LAW(p, cs, os, os[4], u_old)
    rs[int(hdr[H_HISTOFF] + j % hist_len)] = y
    cmd = fallback_command(fp, fs, os, pd, command_from_law(y, os, pd, hdr[H_OC], 0.0))
    cmd_len = hdr[H_CMDLEN]
    rs[int(hdr[H_CMDOFF] + j % cmd_len)] = cmd
    jd = j - hdr[H_DELAY]
    target = (jd >= 0.0) * rs[int(hdr[H_CMDOFF] + (jd + cmd_len) % cmd_len)]
    i_app, u = applied_force_estimate(rs[RS_IAPP], target, hdr[H_GR], hdr[H_GF], os[1], os[3], pd, hdr[H_UD])
    rs[RS_IAPP] = i_app
    observer_predict(op, os, u)
    rs[RS_U] = u
    rs[RS_J] = j + 1.0
    return cmd


def runtime_step_tv(hdr, op, os, p, cs, pd, rs, meas, fp, fs, cov, cq):
    """:func:`runtime_step` with the time-varying gain: plausibility, then the
    Riccati update of the channels in use, before; covariance prediction after
    (the steady posterior covariance after an observer reset)."""
    measurement_check(fp, fs, meas)
    kalman_gain(op, cov, cq, fs[S_MASK:S_MASK + 3])
    cmd = runtime_step(hdr, op, os, p, cs, pd, rs, meas, fp, fs)
    if fs[S_RESET_NOW] > 0.5:
        for k in range(NX * NX):
            cov[C_P + k] = fp[G_PPOST + k]
    covariance_predict(op, cov, cq)
    return cmd


_STEP_CACHE: dict = {}


def _law_module(law):
    """A module whose :func:`runtime_step` and :func:`runtime_step_tv` are this
    module's source with ``LAW`` = ``law``: written once to the kernel directory
    and imported (:func:`mrsuspension.engine.jit.generated_module`)."""
    from ..engine import jit

    text = "\n".join([
        '"""runtime_step specialised on one law (generated by mrsuspension.runtime.runtime)."""',
        "from mrsuspension.runtime import runtime as _base",
        "",
        "globals().update({k: v for k, v in vars(_base).items() if not k.startswith('__')})",
        "LAW = None  # set on import: the law of this runtime",
        "", "",
        inspect.getsource(runtime_step), "",
        inspect.getsource(runtime_step_tv)])
    return jit.generated_module("runtime_step", text, (os.path.abspath(__file__),), {"LAW": law})


def specialised_step(kind: int, time_varying: bool):
    """A copy of :func:`runtime_step` (or :func:`runtime_step_tv`) whose law is
    the registered law of ``kind`` (what the runtime runs and the C export translates).

    Raises
    ------
    ParameterError
        For kinds whose output the simulator supplies (open loop, plain-Python laws).
    """
    from ..control.registry import law_spec

    spec = law_spec(kind)
    if spec.func is None:
        raise ParameterError(f"controller law {spec.name!r} has no step function (its output comes from "
                             "the simulator); the runtime runs registered elementwise laws only")
    key = (spec.func, bool(time_varying))
    if key not in _STEP_CACHE:
        module = _law_module(spec.func)
        fn = module.runtime_step_tv if time_varying else module.runtime_step
        _STEP_CACHE[key] = fn
    return _STEP_CACHE[key]


@dataclass(frozen=True)
class RuntimeLayout:
    """The arrays of one runtime, as built (read-only copies for export)."""

    hdr: np.ndarray
    op: np.ndarray
    os: np.ndarray
    p: np.ndarray
    cs: np.ndarray
    pd: np.ndarray
    rs: np.ndarray
    fp: np.ndarray
    fs: np.ndarray
    cov: np.ndarray | None
    cq: np.ndarray | None


class Runtime:
    """A controller with its observer, stepped by measurements.

    Parameters
    ----------
    controller : Controller
        Any controller (``make_controller(name, ...)``).
    observer : KalmanObserver, optional
        Observer settings (steady-state gain by default).
    sample_time : float
        Controller sample time [s] (default 1 ms).
    vehicle, damper, actuator : parameter dataclasses, optional
        The car (Table 3), damper (Table 3) and the actuator delay and lag the
        controller assumes (no delay).
    passive_damping : bool
        c_s beside the MR damper (True, Eq. 3) or the MR damper replacing it.
    sensors : SensorSet, optional
        Noise levels for the gain, plausibility limits and the health and
        fallback settings; sample time must equal ``sample_time``.
    backend : {"auto", "numba", "python"}
        ``"numba"`` compiles the step from its source (the kernel's
        :func:`compiled`), ``"python"`` runs the source as it is, ``"auto"``
        takes numba when it imports.
    preview_points : int
        Points of the preview window the caller hands in with
        :meth:`set_preview` (now and the next ``preview_points - 1`` samples;
        0, the default: no preview). The law reads it through the preview
        channel (:mod:`mrsuspension.control.preview`); the C export gets
        ``mrs_set_preview``.

    Notes
    -----
    The delay the controller assumes is rounded to whole samples (a warning
    says so). The force-reading delay of Eq. 3 is not modelled by the observer.
    """

    def __init__(self, controller: Controller, observer: KalmanObserver | None = None,
                 sample_time: float = 1e-3, *, vehicle: Vehicle | None = None,
                 damper: SigmoidDamper | None = None, actuator: Actuator | None = None,
                 passive_damping: bool = True, sensors: SensorSet | None = None,
                 backend: str = "auto", preview_points: int = 0):
        if not hasattr(controller, "pack"):
            raise ParameterError(f"`controller` must be a Controller (got {type(controller).__name__})")
        sample_time = plausible("sample_time", sample_time, "sample_time")
        if backend not in ("auto", "numba", "python"):
            raise ParameterError(f"`backend` must be 'auto', 'numba' or 'python' (got {backend!r})")
        if not isinstance(preview_points, (int, np.integer)) or isinstance(preview_points, bool) \
                or not 0 <= preview_points <= MAX_PREVIEW_POINTS:
            raise ParameterError(f"`preview_points` must be an integer in 0..{MAX_PREVIEW_POINTS} (got "
                                 f"{preview_points!r}): the window's points, now included")
        self.preview_points = int(preview_points)
        self.controller = controller
        self.observer = observer or KalmanObserver()
        self.sample_time = float(sample_time)
        vehicle = vehicle or Vehicle()
        self.damper = damper or SigmoidDamper()
        self.actuator = actuator or Actuator()
        self.sensors = sensors or SensorSet(sample_time=self.sample_time)
        plant_vehicle = vehicle if (passive_damping or isinstance(controller, Passive)) \
            else vehicle.with_(passive_damping=0.0)
        self.vehicle = plant_vehicle
        self.passive_damping = bool(passive_damping)
        packed = controller.pack(state_space(plant_vehicle), self.damper, self.sample_time, self.actuator)
        self.packed = packed
        self.design: ObserverDesign = design_observer(plant_vehicle, self.sensors, self.observer,
                                                      self.sample_time)
        delay = self.actuator.delay / self.sample_time
        n_delay = int(round(delay))
        if abs(n_delay - delay) > 1e-6:
            warnings.warn(f"actuator delay {self.actuator.delay:g} s rounded to {n_delay} samples of "
                          f"{self.sample_time:g} s", stacklevel=2)
        gr, gf = lag_gains(self.actuator.rise_time_constant, self.actuator.fall_time_constant,
                           self.sample_time)
        cmd_len = n_delay + 1
        hist_len = int(packed.window) + 1
        hdr = np.zeros(HDR_LEN)
        hdr[H_OC] = float(packed.outputs_current)
        hdr[H_UD] = float(packed.uses_damper)
        hdr[H_DELAY] = n_delay
        hdr[H_CMDLEN] = cmd_len
        hdr[H_HISTLEN] = hist_len
        hdr[H_WINDOW] = packed.window
        hdr[H_GR] = gr
        hdr[H_GF] = gf
        hdr[H_CMDOFF] = RS_RING
        hdr[H_HISTOFF] = RS_RING + cmd_len
        self._hdr = hdr
        self._p = np.zeros(laws.P_MAX)
        self._p[:packed.params.size] = packed.params
        # The vector the simulator and the controllers' inverse model use (f0 per the damper's offset reading).
        self._pd = self.damper.plant_array()
        self._rs_len = RS_RING + cmd_len + hist_len
        self.time_varying = self.observer.kind == "time_varying"
        self._fp, _ = health_arrays(self.design, self.sensors, self.sample_time,
                                    time_varying=self.time_varying)
        self._meas = np.zeros(3)
        self._source = specialised_step(packed.kind, self.time_varying)
        self.backend = self._choose_backend(backend)
        self.reset()

    def _choose_backend(self, backend: str) -> str:
        self._fn = self._source
        self._load_window = load_window
        if backend == "python":
            return "python"
        try:
            from ..engine.jit import compiled
        except ImportError:
            if backend == "numba":
                raise ParameterError("`backend` 'numba' needs numba, which does not import; "
                                     "use backend='python'") from None
            return "python"
        fn = compiled(self._source)
        if self.preview_points:
            self._load_window = compiled(load_window)
        if backend == "auto":
            # A law that numba cannot compile (e.g. a user's law outside the package) runs as Python.
            try:
                self.reset()
                fn(*self._args)
            except Exception:  # noqa: BLE001 - numba's typing errors have no common base
                return "python"
        self._fn = fn
        return "numba"

    def reset(self) -> None:
        """Back to the initial state: zero estimate, empty rings, P0 (time-varying)."""
        self._op = self.design.packed()
        self._os = np.zeros(OS_LEN)
        self._cs = np.zeros(laws.S_MAX + 2 * self.preview_points)
        self._rs = np.zeros(self._rs_len)
        self._fs = np.zeros(health.FS_LEN)
        self._cov = self.design.initial_covariance() if self.time_varying else None
        self._cq = self.design.packed_noise() if self.time_varying else None
        if self.time_varying:
            self._args = (self._hdr, self._op, self._os, self._p, self._cs, self._pd, self._rs,
                          self._meas, self._fp, self._fs, self._cov, self._cq)
        else:
            self._args = (self._hdr, self._op, self._os, self._p, self._cs, self._pd, self._rs,
                          self._meas, self._fp, self._fs)

    def set_estimate(self, xi) -> None:
        """Set the observer's estimate (7 values in ``STATE_NAMES`` order)."""
        self._os[:NX] = np.asarray(xi, dtype=float)

    def set_preview(self, heights, fresh=None) -> None:
        """Give the law the preview window for the next :meth:`step`.

        Parameters
        ----------
        heights : array, (preview_points,)
            Road heights [m] the wheel meets now and at each of the next samples
            (the preview channel, :mod:`mrsuspension.control.preview`); a
            non-finite value is held from the point before it and flagged.
        fresh : array, optional
            1 where a height is a fresh scan, 0 where the caller held it (default: all fresh).

        The window stays until the next call; before the first, the law runs without preview.
        """
        if self.preview_points == 0:
            raise ParameterError("this runtime has no preview window; build it with `preview_points` > 0")
        h = np.asarray(heights, dtype=float)
        f = np.ones(self.preview_points) if fresh is None else np.asarray(fresh, dtype=float)
        if h.shape != (self.preview_points,) or f.shape != (self.preview_points,):
            raise ParameterError(f"`heights` and `fresh` must have {self.preview_points} points "
                                 f"(got {h.shape} and {f.shape})")
        self._load_window(self._cs, PREVIEW_AT, self.preview_points, h, f)

    def step(self, measurements) -> float:
        """One sample: [body acc. m/s^2, wheel acc. m/s^2, deflection m] -> current [A]."""
        m = self._meas
        m[0] = measurements[0]
        m[1] = measurements[1]
        m[2] = measurements[2]
        return self._fn(*self._args)

    @property
    def mode(self) -> int:
        """The mode after the last step: 0 normal, 1 fallback."""
        return int(self._fs[S_MODE])

    def status(self) -> dict:
        """Mode (``"normal"``/``"fallback"``), the faults flagged at the last
        sample (``faults``: ``"<channel>_stuck"``/``"<channel>_missing"``) and
        the counters by name (:data:`mrsuspension.estimation.health.STATUS_FIELDS`),
        as ``mrs_status`` reports them in C."""
        return status_dict(self._fs)

    @property
    def estimate(self) -> np.ndarray:
        """Copy of the observer's prior estimate for the next sample (7,)."""
        return self._os[:NX].copy()

    @property
    def covariance(self) -> np.ndarray:
        """(7, 7) prior covariance: the running one (time-varying) or the steady one."""
        if self.time_varying:
            return self._cov[C_P:C_P + NX * NX].reshape(NX, NX).copy()
        return self.design.P_prior.copy()

    def layout(self) -> RuntimeLayout:
        """The initial arrays (for :mod:`mrsuspension.export`)."""
        fresh = Runtime.__new__(Runtime)
        fresh.__dict__.update(self.__dict__)
        Runtime.reset(fresh)
        return RuntimeLayout(hdr=self._hdr.copy(), op=fresh._op, os=fresh._os, p=self._p.copy(),
                             cs=fresh._cs, pd=self._pd.copy(), rs=fresh._rs, fp=self._fp.copy(), fs=fresh._fs,
                             cov=fresh._cov, cq=fresh._cq)

    @property
    def source_function(self):
        """The Python function the step runs (and the C export translates)."""
        return self._source

    def run(self, measurements: np.ndarray, *, modes: bool = False):
        """Step through rows of measurements (n, 3); returns the currents (n,) [A]
        (and, with ``modes``, the mode of each sample (n,): 0 normal, 1 fallback)."""
        meas = np.asarray(measurements, dtype=float)
        if meas.ndim != 2 or meas.shape[1] != 3:
            raise ParameterError(f"`measurements` must have shape (n, 3) (got {meas.shape})")
        out = np.empty(meas.shape[0])
        if not modes:
            for i in range(meas.shape[0]):
                out[i] = self.step(meas[i])
            return out
        mode = np.empty(meas.shape[0], dtype=np.int8)
        for i in range(meas.shape[0]):
            out[i] = self.step(meas[i])
            mode[i] = self._fs[S_MODE]
        return out, mode
