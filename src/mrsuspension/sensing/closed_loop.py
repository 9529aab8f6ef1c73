"""Simulation with sensors and the observer in the loop (``--sensing estimated``).

The plant is simulated as always; at every plant step the sensors low-pass the
*true* body and wheel accelerations (the plant's own: Eq. 3 with the force the
plant applies, its tyre contact and damping and its travel stops,
:func:`mrsuspension.dynamics.plant_rhs`) and the deflection; at every controller sample they are sampled with their
bias and a noise sample from a seeded stream, the Kalman observer
(:mod:`.observer`) predicts with its own applied-force estimate (the
commanded current of ``tau`` ago through the lag model, the Sigmoid damper at
the *estimated* stroke and rate) and corrects with the measurements, and the
law, the inverse damper model and the recorded desired force read the
estimated state and road instead of the truth. The sensors see the plant up
to the previous plant step (one plant step, 0.1 ms by default, of conversion
latency).

Both engines run it: the numpy reference
(:func:`mrsuspension.simulate.engine.step_chunk_numpy` with its ``sensing``
hook) and the compiled kernel (:func:`mrsuspension.simulate.kernel.step_chunk_numba`
with the same hook), through one definition of the sensed sample
(:mod:`mrsuspension.estimation.sample`), so they agree to rounding.

Before the observer sees them, the measurements go through the faults of the
sensor file's ``[faults]`` table (:mod:`.faults`, when given) and the
plausibility check, masked update and health check of :mod:`.health` -- the
same functions the runtime runs. In the degraded mode the simulated controller
applies the fallback's command in place of its law's
(:func:`.health.fallback_command`, the function the runtime's step calls), so
fed the measurements the simulation recorded, :class:`mrsuspension.runtime.Runtime`
commands what the simulation commanded, fallback spans included. The recorded
desired force and the law's output history stay the law's. Mode and counters
are reported (:attr:`SensedResult.status`, :attr:`SensedResult.modes`).

The noise of channel c at controller sample j of scenario i is draw
``3 j + c`` of the counter-based normal stream
``counter_rng.stream_base(road seed, SENSOR_NOISE_KEY + (corner << 24) + sensors.seed)``
(:mod:`mrsuspension.counter_rng`; corner 0 for the quarter car, each vehicle
corner its own; the road's own streams use keys 0 and 1):
it depends only on (sensor seed, road seed, sample index, channel), so two
controllers on the same road see the same noise, whatever the engine, the
chunks or the batch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
import numpy as np

from .._validate import run_arguments
from ..actuator import lag_gains
from ..errors import ParameterError
from ..roads import ISO8608_CLASSES
from ..counter_rng import stream_base
from ..estimation import health
from ..estimation import observer as ob
from ..estimation import sample as sm
from ..estimation.health import fallback_command, health_arrays, status_dict
from ..estimation.observer import sensor_lowpass_signals
from ..dynamics import plant_rhs
from .faults import FaultInjector, FaultSchedule
from .kalman import KalmanObserver, design_observer
from .sensors import SensorSet

__all__ = ["SensingHook", "SensedCorner", "SensedResult", "simulate_sensed", "SENSOR_NOISE_KEY", "AUTO_NUMPY_STEPS"]

#: Key offset of the sensor-noise streams (:func:`mrsuspension.counter_rng.stream_base`).
SENSOR_NOISE_KEY = 1 << 32
_ACT_BLOCK = 1000   # controller samples of fault activity computed at a time (numpy engine)


def fallback_all(fp, fs, os, pd, cmd):
    """:func:`mrsuspension.estimation.health.fallback_command` for every scenario, in
    place on ``cmd`` (``pd`` one damper row per scenario)."""
    for i in range(cmd.shape[0]):
        cmd[i] = fallback_command(fp[i], fs[i], os[i], pd[i], cmd[i])


_BATCH_FNS: dict = {}


def _batch_function(fn):
    """``fn`` (a batch loop: :func:`mrsuspension.estimation.sample.estimate_all`,
    :func:`fallback_all`) compiled by :func:`mrsuspension.engine.jit.compiled` (kept in
    numba's disk cache) when numba imports (one call per controller sample), else as
    Python; each compiled or loaded on its first use."""
    if fn not in _BATCH_FNS:
        try:
            from ..engine.jit import compiled
            _BATCH_FNS[fn] = compiled(fn)
        except ImportError:
            _BATCH_FNS[fn] = fn
    return _BATCH_FNS[fn]


def observer_for(scenario, settings: KalmanObserver) -> KalmanObserver:
    """The observer settings with the road class and speed of the scenario's
    road when it has them (ISO 8608 roads); otherwise ``settings`` unchanged."""
    road = scenario.road
    cls = getattr(road, "road_class", None)
    speed = getattr(road, "speed", None)
    if cls in ISO8608_CLASSES and isinstance(speed, (int, float)):
        return settings.with_(road_class=cls, speed=float(speed))
    return settings


@dataclass(frozen=True)
class SensedCorner:
    """One vehicle corner with its own sensors and observer (a row of a
    :class:`SensingHook`): the corner's quarter car the observer is designed
    on, its actuator, the road (class, speed and seed) and the corner's index
    (its noise stream)."""

    design_vehicle: object
    actuator: object
    road: object
    corner: int = 0


class SensingHook:
    """The sensors and the observer of a batch of scenarios, for either engine.

    Holds the per-scenario arrays of :mod:`mrsuspension.estimation.sample`
    (observer, health, sensor parameters and state, noise streams, the fault
    event table); the numpy engine calls :meth:`estimate`, :meth:`command` and
    :meth:`sense`, the compiled kernel reads the arrays (:meth:`prepare`,
    :meth:`activity`).

    Parameters
    ----------
    scenarios : sequence of Scenario or SensedCorner
        One row each (a vehicle batch: one :class:`SensedCorner` per corner).
    sensors : SensorSet
    observer : KalmanObserver
    record : bool
        Keep the measurements and the estimates at every controller sample.
    faults : sequence of (FaultSchedule or None), optional
        One per scenario (None: no faults); default the sensors' ``[faults]``
        table for every scenario.
    """

    def __init__(self, scenarios, sensors: SensorSet, observer: KalmanObserver, record: bool = False,
                 faults=None):
        if getattr(observer, "kind", "steady") != "steady":
            # The sensed sample runs the steady-state gain only (masked per channel set); a
            # time-varying setting would be ignored without a word.
            raise ParameterError(f"`kind` = {observer.kind!r}: the sensed simulation runs the steady-state "
                                 "Kalman gain only; use KalmanObserver(kind='steady') here (the runtime and "
                                 "the C export run the time-varying filter)")
        self.scenarios = tuple(scenarios)
        self.sensors = sensors
        self.observer = observer
        self.record = record
        self.faults = (sensors.faults,) * len(self.scenarios) if faults is None else tuple(faults)
        if len(self.faults) != len(self.scenarios) or not all(
                f is None or isinstance(f, FaultSchedule) for f in self.faults):
            raise ParameterError(f"`faults` must hold one FaultSchedule or None per scenario "
                                 f"({len(self.scenarios)}; got {len(self.faults)})")
        self._ready = False

    def prepare(self, b, grid) -> None:
        """Design the observers and allocate the arrays (once, on the first chunk) of a
        quarter-car batch ``b``."""
        self.prepare_rows(b.uses_damper, np.asarray(b.pd[8:], dtype=float).T, grid)

    def prepare_rows(self, uses_damper, damper_rows, grid) -> None:
        """:meth:`prepare` from the rows' damper flags (n,) and damper parameters (n, 8)."""
        if self._ready:
            return
        n = len(self.scenarios)
        T = grid.control_dt
        self.sensors.check_sample_time(T)
        self.op = np.zeros((n, ob.OP_LEN))
        self.os = np.zeros((n, ob.OS_LEN))
        self.fp = np.zeros((n, health.FP_LEN))
        self.fs = np.zeros((n, health.FS_LEN))
        self.sp = np.zeros((n, sm.SP_LEN))
        self.ss = np.zeros((n, sm.SS_LEN))
        self.designs = []
        bw = np.array([s.bandwidth for s in self.sensors.channels])
        gain = np.where(bw > 0, -np.expm1(-2 * math.pi * bw * grid.dt), 1.0)
        self.gain = np.ascontiguousarray(np.tile(gain, (n, 1)))
        for i, sc in enumerate(self.scenarios):
            d = design_observer(sc.design_vehicle, self.sensors, observer_for(sc, self.observer), T)
            self.designs.append(d)
            self.op[i] = d.packed()
            self.fp[i], self.fs[i] = health_arrays(d, self.sensors, T)
            self.sp[i, sm.SP_DELAY] = int(round(sc.actuator.delay / T))
            self.sp[i, sm.SP_GR], self.sp[i, sm.SP_GF] = lag_gains(sc.actuator.rise_time_constant,
                                                                   sc.actuator.fall_time_constant, T)
        self.sp[:, sm.SP_UD] = uses_damper
        self.sp[:, sm.SP_BIAS:sm.SP_BIAS + 3] = np.array(self.sensors.biases())
        self.sp[:, sm.SP_STD:sm.SP_STD + 3] = np.array(self.sensors.noise_std())
        road_seeds = [int(getattr(sc.road, "seed", 0) or 0) for sc in self.scenarios]
        corners = [int(getattr(sc, "corner", 0)) for sc in self.scenarios]
        self.nbase = np.array([stream_base(rs, SENSOR_NOISE_KEY + (c << 24) + self.sensors.seed)
                               for rs, c in zip(road_seeds, corners)], dtype=np.uint64)
        # One event table for the batch: each schedule's events in their own columns.
        full_scale = [s.range_max for s in self.sensors.channels]
        self.injectors = []
        kinds, cols, values = [], [], []
        for sched in dict.fromkeys(f for f in self.faults if f is not None and f.events):
            rows = np.array([i for i, f in enumerate(self.faults) if f == sched])
            inj = FaultInjector(sched, T, [road_seeds[i] for i in rows], full_scale)
            self.injectors.append((rows, len(kinds), inj))
            kinds += list(inj.kinds)
            cols += list(inj.cols)
            values += list(inj.values)
        n_ev = len(kinds)
        self.kinds = np.array(kinds, dtype=np.int64)
        self.cols = np.array(cols, dtype=float).reshape(n_ev, 3)
        self.values = np.array(values, dtype=float).reshape(n_ev, 3)
        self.held = np.zeros((n, n_ev, 3))
        self.meas = np.zeros((n, 3))
        self._act = (0, np.zeros((0, n, n_ev), dtype=np.int8))
        self._estimate_all = _batch_function(sm.estimate_all)
        self._fallback = None       # compiled on the first sample in the fallback
        self.pd_rows = np.ascontiguousarray(damper_rows, dtype=float)
        n_ctrl = grid.n_control if self.record else 0
        self.meas_rec = np.zeros((n_ctrl, 3, n))
        self.est_rec = np.zeros((n_ctrl, ob.NX, n))
        self.mode_rec = np.zeros((n_ctrl, n), dtype=np.int8)
        self._ready = True

    def activity(self, j0: int, j1: int) -> np.ndarray:
        """(j1 - j0, n, events) int8 fault activity of controller samples ``j0 .. j1 - 1``
        (:meth:`mrsuspension.sensing.faults.FaultInjector.activity`, every schedule in its columns)."""
        out = np.zeros((max(j1 - j0, 0), len(self.scenarios), self.kinds.size), dtype=np.int8)
        for rows, col0, inj in self.injectors:
            a = inj.activity(j0, j1)
            out[:, rows, col0:col0 + a.shape[2]] = a
        return out

    def _record(self, j: int) -> None:
        if j < self.meas_rec.shape[0]:
            self.meas_rec[j] = self.meas.T
            self.est_rec[j] = self.os[:, :ob.NX].T
            self.mode_rec[j] = self.fs[:, health.S_MODE]

    def estimate(self, j: int, st, b, grid):
        """At controller sample ``j`` of a quarter-car batch: predict with the last
        command, measure, correct (:func:`mrsuspension.estimation.sample.estimate_all`);
        returns (state estimate (4, n), road estimate (n,))."""
        self.prepare(b, grid)
        jd = j - 1 - self.sp[:, sm.SP_DELAY].astype(np.int64)
        targets = np.where(jd >= 0, st.cmd_buf[jd % b.cmd_len, np.arange(b.n)], 0.0)
        self.estimate_rows(j, targets)
        return self.os[:, :4].T.copy(), self.os[:, 4].copy()

    def estimate_rows(self, j: int, targets) -> None:
        """:meth:`estimate` on the prepared rows, given each row's command of one delay
        ago ``targets`` (n,); the estimates are in ``os``."""
        a0, act = self._act
        if not a0 <= j < a0 + act.shape[0]:
            self._act = (j, self.activity(j, j + _ACT_BLOCK))
            a0, act = self._act
        self._estimate_all(j, np.ascontiguousarray(targets, dtype=float), self.op, self.os, self.fp, self.fs,
                           self.sp, self.ss, self.pd_rows, self.nbase, act[j - a0], self.kinds, self.cols,
                           self.values, self.held, self.meas)
        if self.record:
            self._record(j)

    def command(self, cmd, rows=None):
        """The commands [A] of this controller sample: the law's ``cmd`` (one per row,
        or one per row of ``rows``), with the fallback's
        (:func:`mrsuspension.estimation.health.fallback_command`) for the rows in the
        fallback mode. Call after :meth:`estimate` of the same sample."""
        sel = slice(None) if rows is None else rows
        if not self.fs[sel, health.S_MODE].any():
            return cmd            # fallback_command returns cmd itself in the normal mode
        if self._fallback is None:
            self._fallback = _batch_function(fallback_all)
        out = np.array(cmd, dtype=float)
        if rows is None:
            self._fallback(self.fp, self.fs, self.os, self.pd_rows, out)
        else:
            self._fallback(self.fp[rows], self.fs[rows], self.os[rows], self.pd_rows[rows], out)
        return out

    def sense_signals(self, acc_b, acc_rel, defl) -> None:
        """After a plant step's outputs: low-pass each row's true body acceleration,
        relative acceleration and deflection (n,) at this step (the vehicles' corners)."""
        f = sensor_lowpass_signals(self.ss[:, sm.SS_FILT], self.ss[:, sm.SS_FILT + 1], self.ss[:, sm.SS_FILT + 2],
                                   self.gain[:, 0], self.gain[:, 1], self.gain[:, 2], acc_b, acc_rel, defl)
        for c in range(3):
            self.ss[:, sm.SS_FILT + c] = f[c]

    def sense(self, x, force, zr, zrd, b) -> None:
        """After a quarter-car plant step's outputs: low-pass the true signals at this
        step (the plant's accelerations with the applied force, its tyre contact and
        damping at road velocity ``zrd`` and its stops, as
        :func:`mrsuspension.estimation.observer.sensor_lowpass_step`)."""
        _, _, acc_b, acc_rel = plant_rhs(x, force, zr, zrd, b.pv)
        self.sense_signals(acc_b, acc_rel, x[1])


@dataclass(frozen=True)
class SensedResult:
    """A simulation with sensing: the plant's result plus, when recorded, the
    measurements (n, n_control, 3), the estimates (n, n_control, 7) and the
    modes (n, n_control; 0 normal, 1 fallback) at the controller samples
    ``control_time`` (n_control,) [s]; ``status`` the fault counters of each
    scenario at the end (:meth:`mrsuspension.runtime.Runtime.status` names)."""

    result: object
    control_time: np.ndarray | None
    measurements: np.ndarray | None
    estimates: np.ndarray | None
    designs: tuple
    status: tuple = ()
    modes: np.ndarray | None = None

    @property
    def success(self) -> bool:
        return self.result.success


#: ``engine="auto"`` runs a sensed batch of built-in row laws on the numpy reference when
#: its :func:`mrsuspension.simulate.numpy_cost` is at most this (plant steps of one
#: scenario; :func:`mrsuspension.simulate.choose_engine`), as
#: :func:`mrsuspension.simulate.simulate` does with its own limit: the
#: sensed numpy step took 1.29 ms for one scenario and the sensed kernel's first call
#: 0.97 s (``python benchmarks/bench_auto_engine.py``, 2026-12-18), the sensed setup
#: (observer design, sensors) about 0.9 s on either engine.
AUTO_NUMPY_STEPS = 500


def simulate_sensed(scenarios, sensors: SensorSet, observer: KalmanObserver | None = None, *,
                    t_end: float = 3.0, dt: float = 1e-4, control_dt: float = 1e-3, record_every: int = 1,
                    record: bool = True, metrics_start: float = 0.0, record_sensing: bool = False,
                    progress=None, faults=None, engine: str = "auto") -> SensedResult:
    """Simulate with the laws reading the observer's estimates.

    Parameters as :func:`mrsuspension.simulate.simulate`, plus the sensors and
    observer settings; ``record_sensing`` keeps measurements and estimates;
    ``faults`` one :class:`~.faults.FaultSchedule` or None per scenario (default:
    the sensors' ``[faults]`` table for every scenario), so faulted and
    unfaulted runs share a batch (and, per road seed, the noise). ``engine``:
    "numba" (the compiled kernel, its sensing code on), "numpy" (the
    reference) or "auto" (the quarter car's rule,
    :func:`mrsuspension.simulate.choose_engine`, with this loop's
    :data:`AUTO_NUMPY_STEPS`: numpy for a plain-Python law, a short batch of a
    user-registered law, and built-in row laws within :data:`AUTO_NUMPY_STEPS` in
    a process that has not loaded the kernel; else numba); both run the same
    sensed sample and agree to rounding.

    Raises
    ------
    ParameterError
        If the sensors' sample time is not the controller sample time, a
        scenario has the ideal actuator, ``engine`` is unknown, the observer
        cannot be designed, it sets ``body_velocity_crossover`` (read by
        the vehicle corners only) or ``kind="time_varying"`` (the sensed
        sample runs the steady-state gain).
    """
    from ..simulate import Scenario, batch_kinds, choose_engine, numpy_cost
    from ..simulate.engine import run, step_chunk_numpy

    scenarios = run_arguments(scenarios, Scenario, record=record, record_every=record_every, progress=progress,
                              record_sensing=record_sensing)
    if not isinstance(sensors, SensorSet):
        raise ParameterError(f"`sensors` must be a SensorSet (got {type(sensors).__name__})")
    if engine not in ("auto", "numpy", "numba"):
        raise ParameterError(f"`engine` must be 'auto', 'numpy' or 'numba' (got {engine!r})")
    sensors.check_sample_time(control_dt)
    if any(getattr(sc, "ideal_actuator", False) for sc in scenarios):
        raise ParameterError("`ideal_actuator` cannot run with sensing: the sensed controller (and its "
                             "fallback) commands a coil current; use the damper (ideal_actuator=False)")
    if isinstance(observer, KalmanObserver) and observer.body_velocity_crossover is not None:
        # The quarter car's laws read the observer's own body velocity (its model is the
        # plant); the complementary filter is the vehicle corners' (run_vehicles).
        raise ParameterError(f"`body_velocity_crossover` = {observer.body_velocity_crossover:g} Hz is for the "
                             "corners of a half or full car (mrsuspension.vehicle.run_vehicles), whose "
                             "quarter-car observer is not the plant; a quarter car's laws read the "
                             "observer's body velocity: leave it None")
    hook = SensingHook(scenarios, sensors, observer or KalmanObserver(), record=record_sensing, faults=faults)
    if engine == "auto":
        from ..control import PythonLaw
        engine = choose_engine(batch_kinds(scenarios, t_end, dt, control_dt),
                               python_law=any(isinstance(sc.controller, PythonLaw) for sc in scenarios),
                               cost=numpy_cost(len(scenarios), t_end / dt),
                               kernel_module="mrsuspension.simulate.kernel",
                               preview=any(sc.preview is not None for sc in scenarios),
                               numpy_steps=AUTO_NUMPY_STEPS)
    if engine == "numba":
        from ..simulate.kernel import step_chunk_numba
        stepper = partial(step_chunk_numba, sensing=hook)
        stepper.steps_filtered_roads = True
    else:
        stepper = partial(step_chunk_numpy, sensing=hook)
    res = run(scenarios, t_end=t_end, dt=dt, control_dt=control_dt, record_every=record_every, record=record,
              metrics_start=metrics_start, stepper=stepper, engine_name=f"{engine}+sensing", progress=progress)
    status = tuple(status_dict(row) for row in hook.fs) if hook._ready else ()
    if record_sensing and hook._ready:
        n_ctrl = hook.meas_rec.shape[0]
        return SensedResult(res, np.arange(n_ctrl) * control_dt, np.transpose(hook.meas_rec, (2, 0, 1)),
                            np.transpose(hook.est_rec, (2, 0, 1)), tuple(hook.designs), status,
                            hook.mode_rec.T.copy())
    return SensedResult(res, None, None, None, tuple(getattr(hook, "designs", ())), status)
