"""The batched fixed-step engine: the driver, and the numpy reference stepper.

The driver (:func:`run`) owns everything that is not per-step: validation,
packing, road chunks, allocation and the result. It hands each chunk of
steps to a *stepper*: :func:`step_chunk_numpy` here (readable, vectorised
over the batch) or the compiled kernel of :mod:`.kernel`, which has the same
signature. The per-step physics and the laws are shared elementwise
functions (:mod:`.physics`, :mod:`mrsuspension.control.laws`). The numpy
stepper's law step (:func:`law_outputs`), actuator step (:func:`actuator_step`)
and running metrics (:func:`.running.accumulate_corner`) also serve each corner
of the vehicles' numpy stepper (:func:`mrsuspension.vehicle.engine.step_chunk_numpy`),
and both drivers run the chunk loop of :mod:`mrsuspension.engine.driver`.

Per controller sample (every ``substeps`` plant steps, zero-order hold):
law -> inverse damper model -> current ring buffer. Per plant step: delayed
current (ring buffer read, no interpolant) -> asymmetric lag -> RK4 with the
damper force at every stage -> divergence check -> running metrics.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..actuator import lag_step
from ..control import laws, registry
from ..control.preview import PREVIEW_AT
from ..control.registry import law_spec
from ..engine.driver import check_record_memory, chunk_bounds, drive
from ..errors import ParameterError
from ..mathfn import use_compiled_ufunc
from ..roads import ou_parameters
from . import physics, running
from .result import PLANT_METRICS, SUMMARY_KEYS, SimulationResult, status_messages
from .scenario import Batch, Scenario, StepGrid, make_grid, pack_batch

__all__ = ["run", "step_chunk_numpy", "EngineState", "CHUNK_STEPS", "law_groups", "law_outputs", "actuator_step",
           "divergence_step"]

#: Plant steps per road chunk: bounds the memory of generated road samples.
CHUNK_STEPS = 4000
#: Plant steps times fed scenarios per chunk: a wide batch of fed roads takes
#: shorter chunks, so that its road samples (two per plant step) and their
#: temporaries stay a few MB (the 360 sine roads of the frequency benchmark:
#: 1111-step chunks, 21-28 MiB of peak memory above the process's instead of 67).
FED_CHUNK_BUDGET = 400_000
#: Plant steps per kernel call when no road is fed from Python (the call
#: returns only for the progress callback).
LONG_CHUNK_STEPS = 50000

N_REC = 7   # recorded channels besides the state

# Rows of the running accumulators (EngineState.acc): see simulate.running.
N_ACC = running.N_ACC

#: Band of the running adjustment times, as a fraction of the peak
#: (metrics.settling's default; summary.scenario_metrics uses it).
SETTLING_REL_BAND = 0.05


@dataclass
class EngineState:
    """Everything the steppers carry between chunks (batch on the last axis)."""

    x: np.ndarray          # (4, n)
    cs: np.ndarray         # (S_MAX + 2 preview width, n) controller states
    cmd_buf: np.ndarray    # (cmd_len, n) commands per controller sample
    hist_buf: np.ndarray   # (hist_len, n) law outputs per controller sample
    force_buf: np.ndarray  # (force_len, n) |F| per plant step (force reading)
    io: np.ndarray         # (4, n): applied, command, desired, spare
    alive: np.ndarray      # (n,) 1.0 / 0.0
    diverged_at: np.ndarray  # (n,)
    acc: np.ndarray        # (N_ACC, n)
    py_memory: list        # per scenario: the dict a plain-Python law keeps its state in
    road: "RoadPlan"       # which roads the driver feeds, which the stepper steps itself
    preview: "PreviewPlan"  # the preview sources' scans (the law's preview window)
    ou_z: np.ndarray       # (n,) road height of the stepper's own roads at the next step
    metric: "MetricPlan"   # constants of the running metrics


@dataclass(frozen=True)
class RoadPlan:
    """Roads the driver feeds (``Z`` columns) and roads the stepper generates.

    A stepper with ``steps_filtered_roads`` (the compiled kernel) steps every
    filtered-noise road itself with its exact recurrence and counter-based
    draws (:meth:`mrsuspension.roads.Eq22Road.ou_parameters`); the driver
    feeds the others. The numpy reference is fed every road from its stream,
    which gives the same samples.
    """

    zcol: np.ndarray       # (n,) int64 column of Z (0 for the stepper's own roads)
    road_ou: np.ndarray    # (n,) 1.0 where the stepper steps the road
    ou_phi: np.ndarray     # (n,)
    ou_sigma: np.ndarray   # (n,)
    ou_base: np.ndarray    # (n,) uint64 stream bases
    fed: tuple             # indices of the fed scenarios
    n_fed: int
    n_ou: int


def _road_plan(scenarios, dt_half: float, in_stepper: bool) -> tuple[RoadPlan, np.ndarray]:
    n = len(scenarios)
    zcol = np.zeros(n, dtype=np.int64)
    road_ou = np.zeros(n)
    phi, sigma, z0 = np.zeros(n), np.zeros(n), np.zeros(n)
    base = np.zeros(n, dtype=np.uint64)
    fed = []
    for i, sc in enumerate(scenarios):
        ou = ou_parameters(sc.road, dt_half) if in_stepper else None
        if ou is None:
            zcol[i] = len(fed)
            fed.append(i)
        else:
            road_ou[i], phi[i], sigma[i], z0[i], base[i] = 1.0, ou.phi, ou.sigma, ou.z0, ou.base
    plan = RoadPlan(zcol=zcol, road_ou=road_ou, ou_phi=phi, ou_sigma=sigma, ou_base=base,
                    fed=tuple(fed), n_fed=len(fed), n_ou=n - len(fed))
    return plan, z0


@dataclass(frozen=True)
class PreviewPlan:
    """The scans of every scenario's preview source (scenario on the first axis).

    ``look[i]`` < 0: scenario i has no preview. Otherwise the stepper writes
    the window of each controller sample into the law's state before calling
    it (:func:`mrsuspension.control.preview.write_window`, offset
    :data:`mrsuspension.control.preview.PREVIEW_AT`).
    """

    heights: np.ndarray    # (n, J) held scan heights [m]
    good: np.ndarray       # (n, J) 1.0 where the scan arrived intact
    look: np.ndarray       # (n,) int64 look-ahead in controller samples (-1: no preview)
    lat: np.ndarray        # (n,) int64 latency in controller samples
    ts: np.ndarray         # (n,) int64 scan period in controller samples
    width: int             # largest window (points), 0 when no scenario has a preview

    @property
    def state_rows(self) -> int:
        """Rows of the law state the batch needs (the window and its flags after S_MAX)."""
        return laws.S_MAX + 2 * self.width


def _preview_plan(scenarios, grid: StepGrid) -> PreviewPlan:
    """Scan every previewed road once, on the controller grid: the whole record, and the
    road a look-ahead past its end for the last scans (:func:`~mrsuspension.preview_sensor.read_ahead`)."""
    from ..preview_sensor import preview_track, read_ahead, road_seed, stack_tracks
    n = len(scenarios)
    tracks = {}
    for i, sc in enumerate(scenarios):
        if sc.preview is None:
            continue
        stride = 2 * grid.substeps
        stream = sc.road.stream(0.5 * grid.dt)
        half = stream.next(2 * grid.n_steps + 1)
        if not np.all(np.isfinite(half)):
            raise ParameterError(f"road of scenario {i} produced non-finite heights")
        n_look = sc.preview.samples(grid.control_dt)[0]
        record = half[::stride]
        road = np.concatenate([half, read_ahead(stream, stride * n_look)])[::stride]
        tracks[(i,)] = preview_track(road, grid.control_dt, sc.preview, road_seed(sc.road), n_samples=record.size)
    return PreviewPlan(*stack_tracks(tracks, (n,)))


def _no_preview(n: int) -> PreviewPlan:
    return PreviewPlan(np.zeros((n, 1)), np.zeros((n, 1)), np.full(n, -1, dtype=np.int64),
                       np.zeros(n, dtype=np.int64), np.ones(n, dtype=np.int64), 0)


@dataclass(frozen=True)
class MetricPlan:
    """Constants of the running metrics of a batch."""

    wk: np.ndarray            # (24,) Wk sos at the plant rate, flattened (zeros when fs <= 200 Hz)
    has_wk: bool
    static_load: np.ndarray   # (n,) static tyre load [N] (lift-off: tyre load >= it)
    settle_start: np.ndarray  # (n,) float: first plant step of the excitation (settling times)
    start_s: np.ndarray       # (n,) excitation start [s]
    rel_band: float
    settling: bool = True     # track the settling states (running.tracks_settling)


def _metric_plan(scenarios, dt: float) -> MetricPlan:
    wk, has_wk = running.weighting_sections(1.0 / dt)
    start = np.array([float(getattr(sc.road, "start", 0.0)) for sc in scenarios])
    return MetricPlan(wk=wk, has_wk=has_wk,
                      static_load=np.array([sc.plant_vehicle.static_tire_load for sc in scenarios]),
                      settle_start=running.excitation_step(start, dt), start_s=start, rel_band=SETTLING_REL_BAND,
                      settling=running.tracks_settling(sc.road for sc in scenarios))


def _new_state(b: Batch, road: RoadPlan | None = None, ou_z: np.ndarray | None = None,
               metric: MetricPlan | None = None, preview: PreviewPlan | None = None) -> EngineState:
    n = b.n
    if preview is None:
        preview = _no_preview(n)
    if metric is None:  # tests that call a stepper directly
        metric = MetricPlan(wk=np.zeros(24), has_wk=False, static_load=np.full(n, np.inf),
                            settle_start=np.zeros(n), start_s=np.zeros(n), rel_band=SETTLING_REL_BAND)
    if road is None:  # every road fed (tests that call a stepper directly)
        road = RoadPlan(zcol=np.arange(n, dtype=np.int64), road_ou=np.zeros(n), ou_phi=np.zeros(n),
                        ou_sigma=np.zeros(n), ou_base=np.zeros(n, dtype=np.uint64),
                        fed=tuple(range(n)), n_fed=n, n_ou=0)
    return EngineState(road=road, ou_z=np.zeros(n) if ou_z is None else ou_z, metric=metric,
        preview=preview, x=b.x0.copy(), cs=np.zeros((preview.state_rows, n)), cmd_buf=np.zeros((b.cmd_len, n)),
        hist_buf=np.zeros((b.hist_len, n)), force_buf=np.zeros((b.force_len, n)),
        io=np.zeros((4, n)), alive=np.ones(n), diverged_at=np.full(n, np.nan),
        acc=np.zeros((N_ACC, n)), py_memory=[{} for _ in range(n)])


def _groups(kind: np.ndarray):
    kinds = np.unique(kind)
    if kinds.size == 1:
        return [(int(kinds[0]), slice(None))]
    return [(int(k), np.flatnonzero(kind == k)) for k in kinds]


def step_chunk_numpy(k0: int, k1: int, n_steps: int, Z: np.ndarray, grid: StepGrid,
                     metrics_start_step: int, b: Batch, st: EngineState,
                     rec_x: np.ndarray | None, rec: np.ndarray | None, sensing=None) -> None:
    """Advance plant steps k0 .. k1-1 (recording step k1-1 = n_steps without stepping).

    ``Z`` (2 (k1 - k0) + 1, n) holds the road at half steps from t = k0 dt.
    ``rec_x`` (n_rec, 4, n) and ``rec`` (n_rec, N_REC, n) receive recorded
    samples; both None for metrics only. ``sensing`` (optional, a
    :class:`mrsuspension.sensing.closed_loop.SensingHook`) gives the law the
    observer's estimates instead of the true state and road, and the command
    of its degraded mode (the fallback) in place of the law's.
    """
    n = b.n
    use_compiled_ufunc(n * (k1 - k0))   # the damper's tanh in one pass per call on long chunks
    cols = np.arange(n)
    h = grid.dt
    sub = grid.substeps
    groups = law_groups(b.kind, b.params)
    x = st.x
    for k in range(k0, k1):
        local = 2 * (k - k0)
        zr0 = Z[local]
        if k % sub == 0:
            j = k // sub
            back = j - b.window
            u_old = np.where((b.window > 0) & (back >= 0), st.hist_buf[back % b.hist_len, cols], 0.0)
            xl, zl = (x, zr0) if sensing is None else sensing.estimate(j, st, b, grid)
            if st.preview.width:
                _write_windows(st, j)
            y = law_outputs(groups, st.cs, xl, zl, u_old, j, k * h, profile=lambda j_, c: b.profile[j_, c],
                            python_law=b.python_laws.__getitem__, memory=st.py_memory.__getitem__,
                            imax=b.pd[15], outputs_current=b.outputs_current)
            st.hist_buf[j % b.hist_len] = y
            cmd = physics.command_from_law(y, xl, b.pd[8:], b.outputs_current, b.ideal)
            if sensing is not None:
                cmd = sensing.command(cmd)      # the fallback's in the degraded mode
            st.cmd_buf[j % b.cmd_len] = cmd
            st.io[1] = cmd
            st.io[2] = physics.desired_force(y, xl, b.pd[8:], b.outputs_current)
            delay = b.delay_steps[j if b.delay_steps.shape[0] > 1 else 0]
        else:
            delay = b.delay_steps[k // sub if b.delay_steps.shape[0] > 1 else 0]
        applied, f_del = actuator_step(k, sub, delay, b.force_reading, st.cmd_buf, st.io[0], b.gain_rise,
                                       b.gain_fall, st.force_buf, x, b.pd)
        st.io[0] = applied
        stepping = k < n_steps
        if stepping:
            x0n, x1n, x2n, x3n, f1 = physics.rk4_step(
                x, h, applied, f_del, zr0, Z[local + 1], Z[local + 2], b.pv, b.pd,
                b.uses_damper, b.ideal, b.force_reading)
        else:
            f1 = physics.stage_force(applied, f_del, x[1], x[3], b.pd, b.uses_damper, b.ideal,
                                     b.force_reading)
        # Outputs and running metrics at t_k.
        zrd = (Z[local + 1] - zr0) / (0.5 * h)
        acc_b, defl, tdefl, load, lift, f_stop = physics.plant_outputs(x, f1, zr0, zrd, b.pv)
        if sensing is not None:
            sensing.sense(x, f1, zr0, zrd, b)
        a = st.acc
        live = st.alive
        mp = st.metric
        summing = k >= metrics_start_step
        running.accumulate_corner(a[:running.ACC_COUNT], acc_b, defl, tdefl, load, lift, f_stop, k, h, live,
                                  summing, wk=mp.wk, settling=mp.settling, settle_start=mp.settle_start,
                                  rel_band=mp.rel_band, static_load=mp.static_load)
        if summing:
            a[running.ACC_COUNT] += live
        if rec is not None and k % grid.record_every == 0:
            r = k // grid.record_every
            rec_x[r] = x
            rec[r, 0] = acc_b
            rec[r, 1] = load
            rec[r, 2] = zr0
            rec[r, 3] = st.io[2]
            rec[r, 4] = st.io[1]
            rec[r, 5] = applied
            rec[r, 6] = f1
        if stepping:
            x = divergence_step(np.stack((x0n, x1n, x2n, x3n)), x, b.limits, st.alive, st.diverged_at, (k + 1) * h)
    st.x = x


def divergence_step(new: np.ndarray, x: np.ndarray, limits: np.ndarray, alive: np.ndarray,
                    diverged_at: np.ndarray, t: float) -> np.ndarray:
    """The state after a plant step, for both numpy steppers: ``new`` (nx, n) where a
    scenario is alive, its last state ``x`` where it is not. A scenario whose new state
    is non-finite or beyond ``limits`` (nx,) stops here: ``alive`` 0 and ``diverged_at``
    ``t`` (both (n,), updated in place)."""
    bad = ~np.all(np.isfinite(new) & (np.abs(new) <= limits[:, None]), axis=0)
    newly = bad & (alive > 0)
    if newly.any():
        diverged_at[newly] = t
        alive[newly] = 0.0
    return np.where(alive > 0, new, x)


def actuator_step(k: int, sub: int, delay, force_reading, cmd_buf, applied, gain_rise, gain_fall, force_buf, x,
                  pd, with_force: bool = True):
    """One plant step of every row's actuator (the numpy steppers of both engines):
    the command of controller sample ``(k - delay) // sub`` (current reading; under
    the force reading the command is not late) through the asymmetric lag, and the
    damper force's magnitude ``delay`` steps ago (the force reading's; into the ring
    ``force_buf``). ``cmd_buf`` and ``force_buf`` (ring length, n) are views of the
    engine's rings, ``applied`` (n,) the lag's output before the step, ``x`` the
    corner's 4 states, ``pd`` its damper. Returns (applied, delayed |F|), the latter
    None without ``with_force``."""
    cols = np.arange(applied.shape[0])
    jd = (k - np.where(force_reading > 0, 0, delay)) // sub
    target = np.where(jd >= 0, cmd_buf[jd % cmd_buf.shape[0], cols], 0.0)
    applied = lag_step(applied, target, gain_rise, gain_fall)
    if not with_force:
        return applied, None
    force_buf[k % force_buf.shape[0]] = physics.delayed_force_magnitude(applied, x, pd)
    kf = k - delay
    f_del = np.where(kf >= 0, force_buf[kf % force_buf.shape[0], cols], physics.delayed_force_magnitude(0.0, x, pd))
    return applied, f_del


_WRITE_WINDOW = []


def window_writer():
    """:func:`mrsuspension.control.preview.write_window` compiled (the kernels' source),
    for the numpy steppers (it loops over the window's points)."""
    if not _WRITE_WINDOW:
        from ..control.preview import write_window
        try:
            from ..engine.jit import compiled
            _WRITE_WINDOW.append(compiled(write_window))
        except ImportError:  # pragma: no cover - numba missing
            _WRITE_WINDOW.append(write_window)
    return _WRITE_WINDOW[0]


def _write_windows(st: EngineState, j: int) -> None:
    """The preview window of sample ``j`` into the state of every previewing law."""
    write = window_writer()
    pv = st.preview
    for i in np.flatnonzero(pv.look >= 0):
        col = np.ascontiguousarray(st.cs[:, i])
        write(col, PREVIEW_AT, j, pv.heights[i], pv.good[i], int(pv.look[i]), int(pv.lat[i]), int(pv.ts[i]))
        st.cs[:, i] = col


_SCALAR_LAW = {}


def _scalar_law(kind: int):
    """The step of a scalar law (the predictor loops over integers) for the numpy engine.

    Run in Python it costs ~9 ms per controller sample and scenario; so a
    built-in scalar law runs as the numba compilation of the *same* source
    (:func:`mrsuspension.engine.jit.compiled`, kept in numba's disk cache:
    compiled once, loaded by later processes) when numba imports, else in Python. User laws run as
    written; a law the package itself registers (the ``mpc`` law) is compiled
    like the built-ins.
    """
    if kind not in _SCALAR_LAW:
        step = registry.apply
        func = law_spec(kind).func
        own = kind not in laws.BUILTIN_KINDS and func.__module__.split(".")[0] == __name__.split(".")[0]
        if kind in laws.BUILTIN_KINDS or own:
            try:
                from ..engine.jit import compiled
                if own:
                    law = compiled(func)
                    step = lambda kd, p, cs, x, zr, u_old: law(p, cs, x, zr, u_old)  # noqa: E731
                else:
                    step = compiled(laws.apply_law)
            except ImportError:  # pragma: no cover - numba missing
                pass
        _SCALAR_LAW[kind] = step
    return _SCALAR_LAW[kind]


def law_groups(kind: np.ndarray, params: np.ndarray) -> list:
    """``(kind, rows, params of those rows)`` per law kind of a batch: ``kind`` (n,),
    ``params`` (P, n); ``rows`` a slice when one kind runs every row. Built once per
    chunk for :func:`law_outputs`."""
    return [(kd, idx, params[:, idx]) for kd, idx in _groups(kind)]


def law_outputs(groups, cs, x, zr0, u_old, j: int, t: float, *, profile, python_law, memory, imax,
                outputs_current, where: str = "", out: np.ndarray | None = None) -> np.ndarray:
    """Every row's law output at controller sample ``j`` (time ``t``): the quarter
    car's scenarios, or one corner of every scenario of a vehicle batch.

    Row-wise laws run on the rows of their group; scalar laws (the predictor) and
    plain-Python laws run row by row (a built-in scalar law compiled once per
    process, :func:`_scalar_law`); the open-loop kind reads ``profile(j, rows)``.
    ``groups`` from :func:`law_groups`; ``cs`` (S, n) the laws' states, updated in
    place (a view of the engine's state); ``x`` (4, n) the state each law reads;
    ``python_law(i)`` and ``memory(i)`` row i's plain-Python law and the dict it
    keeps its state in; ``imax`` (n,) the law's damper's largest current (a
    plain-Python current law's output is clipped to [0, imax] like the built-ins');
    ``where`` names the corner in the error of a non-finite output; ``out`` (n,)
    holds on entry the outputs of rows no group covers (the vehicles' modal law).
    """
    n = x.shape[1]
    y = np.empty(n) if out is None else out
    for kd, idx, p in groups:
        cols = np.arange(n) if isinstance(idx, slice) else idx
        if kd == laws.KIND_OPEN_LOOP:
            y[cols] = profile(j, cols)
        elif kd == laws.KIND_PYTHON:
            for i in cols:
                v = float(python_law(i)(t, x[:, i].copy(), float(zr0[i]), memory(i)))
                y[i] = min(max(v, 0.0), imax[i]) if outputs_current[i] else v
        elif law_spec(kd).scalar:
            step = _scalar_law(kd)
            for c, i in enumerate(cols):
                cs_i = np.ascontiguousarray(cs[:, i])
                y[i] = step(kd, np.ascontiguousarray(p[:, c]), cs_i, np.ascontiguousarray(x[:, i]),
                            float(zr0[i]), float(u_old[i]))
                cs[:, i] = cs_i
        elif isinstance(idx, slice):
            y[:] = registry.apply(kd, p, cs, x, zr0, u_old)
        else:
            cs_sub = cs[:, idx]
            y[idx] = registry.apply(kd, p, cs_sub, x[:, idx], zr0[idx], u_old[idx])
            cs[:, idx] = cs_sub
    if not np.all(np.isfinite(y)):
        i = int(np.flatnonzero(~np.isfinite(y))[0])
        raise ParameterError(f"the controller of scenario {i}{where} returned a non-finite output at t = {t:g} s")
    return y


Stepper = Callable[..., None]


class _RoadFeeder:
    """Road samples of every scenario at half plant steps, chunk after chunk.

    Streams of a class with a ``next_batch(streams, n)`` static method (the
    sine roads of the frequency benchmark) are advanced together, in one
    numpy evaluation per chunk; the others one by one."""

    def __init__(self, scenarios, dt: float):
        self._streams = [sc.road.stream(dt) for sc in scenarios]
        self._last = np.array([s.next(1)[0] for s in self._streams])
        groups: dict = {}
        for i, s in enumerate(self._streams):
            groups.setdefault(type(s) if hasattr(type(s), "next_batch") else None, []).append(i)
        self._single = groups.pop(None, [])
        self._batched = [(np.array(cols), cls) for cls, cols in groups.items()]

    def chunk(self, m: int) -> np.ndarray:
        """(m + 1, n) heights: the last sample of the previous chunk, then m new ones
        (one zero column when no road is fed)."""
        if not self._streams:
            return np.zeros((m + 1, 1))
        Z = np.empty((m + 1, self._last.size))
        Z[0] = self._last
        for cols, cls in self._batched:
            Z[1:, cols] = cls.next_batch([self._streams[i] for i in cols], m)
        for i in self._single:
            Z[1:, i] = self._streams[i].next(m)
        bad = ~np.isfinite(Z).all(axis=0)
        if bad.any():
            raise ParameterError(f"road of scenario {int(np.flatnonzero(bad)[0])} produced non-finite heights")
        self._last = Z[-1].copy()
        return Z


def run(scenarios: Scenario | Sequence[Scenario], *, t_end: float = 3.0, dt: float = 1e-4,
        control_dt: float = 1e-3, record_every: int = 1, record: bool = True,
        metrics_start: float = 0.0, stepper: Stepper | None = None,
        engine_name: str = "numpy", progress: Callable[[float], None] | None = None,
        checkpoints: Sequence[int] = (), on_checkpoint: Callable[[int, EngineState], None] | None = None,
        ) -> SimulationResult:
    """Simulate a batch of scenarios on one fixed time grid (see :func:`mrsuspension.simulate.simulate`).

    ``checkpoints`` (plant-step indices) become chunk boundaries as well, and
    ``on_checkpoint(k, state)`` is called when the steps before ``k`` are done
    (``k`` in ``checkpoints``, and at the end, ``k = n_steps + 1``): it may read
    the running accumulators ``state.acc`` (sums from ``metrics_start`` on), so
    the caller can take the metrics of any step range. Splitting a chunk leaves
    every result unchanged.
    """
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    scenarios = tuple(scenarios)
    grid = make_grid(t_end, dt, control_dt, record_every)
    if not np.isfinite(metrics_start) or metrics_start < 0:
        raise ParameterError(f"`metrics_start` must be a non-negative time in s (got {metrics_start!r})")
    if record:    # states, channels and the result's derived copies, before any packing
        check_record_memory(8.0 * grid.n_record * len(scenarios) * (4 + N_REC + 3), len(scenarios), grid.n_record)
    b = pack_batch(scenarios, grid)
    stepper = stepper or step_chunk_numpy
    plan, ou_z = _road_plan(scenarios, 0.5 * grid.dt, bool(getattr(stepper, "steps_filtered_roads", False)))
    st = _new_state(b, plan, ou_z, _metric_plan(scenarios, grid.dt), _preview_plan(scenarios, grid))
    n_rec = grid.n_record
    rec_x = np.zeros((n_rec, 4, b.n)) if record else None
    rec = np.zeros((n_rec, N_REC, b.n)) if record else None
    feeder = _RoadFeeder([scenarios[i] for i in plan.fed], 0.5 * grid.dt)
    metrics_start_step = int(np.ceil(metrics_start / grid.dt - 1e-9))
    total = grid.n_steps + 1
    chunk = max(500, min(CHUNK_STEPS, FED_CHUNK_BUDGET // plan.n_fed)) if plan.n_fed else LONG_CHUNK_STEPS
    # No thread beside the stepper: the fed roads of a chunk are generated
    # before it (the filtered-noise roads, the costly ones, are stepped inside
    # the compiled kernel), so the kernel's threads have the cores to themselves.
    stops = {int(k) for k in checkpoints if 0 < int(k) < total}

    def at_boundary(k1: int) -> None:
        if on_checkpoint is not None and (k1 in stops or k1 == total):
            on_checkpoint(k1, st)

    drive(chunk_bounds(total, chunk, stops), feeder.chunk,
          lambda k0, k1, Z: stepper(k0, k1, grid.n_steps, Z, grid, metrics_start_step, b, st, rec_x, rec),
          progress=progress, at_boundary=at_boundary)
    return _result(scenarios, grid, b, st, rec_x, rec, engine_name, metrics_start_step)


#: The keys ``SimulationResult.running`` starts with (then the settling times and
#: the tyre-contact and travel-stop metrics).
_RUNNING_FIRST = ("tire_load_peak", "body_acc_weighted_rms", "lift_off_fraction")


def _result(scenarios, grid, b, st, rec_x, rec, engine_name, metrics_start_step: int = 0) -> SimulationResult:
    count = np.maximum(st.acc[running.ACC_COUNT], 1.0)
    mp = st.metric
    m = running.corner_metrics(st.acc[:running.ACC_COUNT], count, t_end=grid.n_steps * grid.dt, dt=grid.dt,
                               static_load=mp.static_load, has_wk=mp.has_wk, settling=mp.settling,
                               rel_band=mp.rel_band, settle_start=mp.settle_start, start_s=mp.start_s)
    summary = {k: m.pop(k) for k in SUMMARY_KEYS}
    running_metrics = {k: m.pop(k) for k in _RUNNING_FIRST}
    running_metrics |= {k: v for k, v in m.items() if k not in PLANT_METRICS}
    running_metrics |= {k: m[k] for k in PLANT_METRICS}
    status, message = status_messages(
        st.diverged_at, f"|z_b|, |z_b - z_t| <= {b.limits[0]:g} m, |velocities| <= {b.limits[2]:g} m/s",
        stop_times=(m["compression_stop_time_s"], m["rebound_stop_time_s"], m["stop_force_peak_N"]))
    time = np.arange(grid.n_record) * grid.dt * grid.record_every
    if rec is None:
        series = dict.fromkeys(("states", "body_acceleration", "suspension_deflection", "tire_deflection",
                                "tire_load", "road", "desired_force", "current_command",
                                "current_applied", "damper_force"))
    else:
        xs = np.transpose(rec_x, (2, 0, 1))      # (n, nt, 4)
        ch = np.transpose(rec, (1, 2, 0))        # (N_REC, n, nt)
        series = dict(states=xs, body_acceleration=ch[0], suspension_deflection=xs[:, :, 1].copy(),
                      tire_deflection=xs[:, :, 0] - xs[:, :, 1] - ch[2], tire_load=ch[1], road=ch[2],
                      desired_force=ch[3], current_command=ch[4], current_applied=ch[5],
                      damper_force=ch[6])
    return SimulationResult(time=time, status=tuple(status), message=tuple(message),
                            diverged_at=st.diverged_at.copy(), summary=summary,
                            scenarios=tuple(scenarios), engine=engine_name, running=running_metrics,
                            metrics_start=metrics_start_step * grid.dt, **series)
