"""The compiled batched stepper: numba, parallel over the scenarios of a batch.

:func:`step_chunk_numba` has exactly the signature and the effect of
:func:`.engine.step_chunk_numpy`: it advances plant steps ``k0 .. k1 - 1`` of
every scenario and mutates the :class:`.engine.EngineState` and the record
arrays in place. The driver (:func:`.engine.run`) is shared, so validation,
packing, road chunks and the result are the same for both engines.

One definition of the physics
-----------------------------
The kernel contains no model arithmetic of its own. It calls the shared
elementwise functions -- :func:`.physics.rk4_step` (Eq. 3-4 by RK4 with the
Sigmoid damper of Eq. 1-2 at every stage), :func:`.physics.command_from_law`
(the inverse damper model), :func:`mrsuspension.actuator.lag_step`,
:func:`mrsuspension.control.laws.apply_law` (every controller),
:func:`mrsuspension.dynamics.plant_outputs` -- registered for compiled callers by
:func:`mrsuspension.engine.jit.jitable` (``numba.extending.register_jitable``):
numba compiles them from their own source. What the kernel adds
(:mod:`._kernel_body`) is only the bookkeeping that
:func:`.engine.step_chunk_numpy` does with arrays: ring-buffer indices, the
zero-order hold, the running metrics, the divergence check and the records,
written in the same operation order so that both engines round alike
(``tests/test_kernel.py`` checks the agreement).

Loop order and lanes
--------------------
Scenarios are independent, so inside a chunk the loop is scenario-outer
(over groups of :data:`LANES` = 8 consecutive scenarios) and time-inner, each group's running values in registers for the whole chunk.
A group advances its eight scenarios in lock-step through the *same* shared
functions compiled for :class:`~mrsuspension.engine.lanes.LanesType` (an LLVM
``<8 x double>``; see :mod:`mrsuspension.engine.lanes`), each lane rounding
exactly as the scalar code. Per-scenario work (the road draws, the law at
each controller sample, ring buffers, records) runs lane by lane on scalars.

Roads, variants, scheduling
---------------------------
The filtered-noise roads (Eq. 22, the ISO-scaled road, ISO 8608 by the
filtered method) are stepped inside the kernel: their exact recurrence
``z_{j+1} = phi z_j + sigma e_j`` at half plant steps, ``e_j`` draw j of the
counter-based normal stream of the road's seed (:mod:`mrsuspension.counter_rng`),
so a road sample depends on (seed, j) only, not on chunks, threads or the
batch. Other roads (bump, harmonic, IFFT, records) are fed by the driver
once per chunk.

The kernel is compiled per *variant* (:func:`_variant_kernel`): the law
dispatcher holds the built-in laws and the registered laws the variant
serves (the package's own ``mpc``, the laws a user registered with
:func:`mrsuspension.control.register_law`). Every batch
without a user law runs on one variant (fed and in-kernel roads, both
readings, the flags of the physics per scenario as lanes, ``mpc``, and the
sensors and observer, run where the batch has them), so a first run
compiles the quarter car once (before, the ``mpc`` law and the sensed
batches each had a variant of their own: three compiles); a batch with a
user's law compiles the built-in laws with its own, and the sensing code
only when it is sensed (:func:`_batch_variant`). The feature
constants (``_HAS_FED``, ``_HAS_OU``, ``_HAS_FORCE``, ``_HAS_SENSING``)
remain for tests and special builds. Each variant
is the text of :mod:`._kernel_body` plus its constants, written to a module
file of its own (:func:`mrsuspension.engine.jit.generated_module`) whose name
holds a hash of that text, of every source file the kernel uses
(:func:`kernel_source_files`, and a user law's own files) and of the numba
version. Numba's own disk cache (``cache=True``) stamps the compiled code with
that file, so an edit of any source file of the kernel makes a new module and
a recompile; nothing of numba is patched.

The kernel is a ``nogil`` function of a range of lane groups; blocks of
groups are handed to worker threads as they become free
(:func:`mrsuspension.engine.threads.run_groups`: dynamic scheduling), so a
thread that loses its core to another process does not hold up the chunk.
A ``prange`` loop would do the same, but its parallel wrapper recompiles the
whole kernel body once more (about a third of the first compile).

Nothing is allocated and nothing runs in Python per step: Python runs once
per chunk (``engine.CHUNK_STEPS`` plant steps with fed roads, else
``engine.LONG_CHUNK_STEPS``) to call the kernel; the kernel allocates two
small scratch arrays per group and chunk. Compiled code uses
``fastmath=False`` and numpy's error model (a float division by zero gives
inf or nan, as in numpy, instead of raising). :func:`warmup` measures the
compile (or cache-load) time.
"""
from __future__ import annotations

import os
import time
from collections import namedtuple
from dataclasses import dataclass

import numba
import numpy as np

from .. import counter_rng
from ..actuator import lag_step
from ..control import laws
from ..control.registry import USER_KIND_BASE, law_spec
from ..engine import jit
from ..engine.jit import compiled
from ..engine.lanes import LANES, LanesType
from ..engine.threads import run_groups
from ..errors import ParameterError
from ..control.predict import predict_tabled, road_ahead
from ..control.preview import write_window
from ..estimation.health import fallback_command
from ..estimation.observer import sensor_lowpass_step
from ..estimation.sample import record_sample, sensed_estimate
from . import physics, running

__all__ = ["step_chunk_numba", "compiled", "warmup", "KernelWarmup", "kernel_source_files",
           "LANES", "LanesType", "KernelGrid", "KernelBatch", "KernelState", "KernelRoads",
           "KernelMetrics", "KernelRecord", "KernelSensing"]

# ---------------------------------------------------------------------------
# The kernel's arguments
# ---------------------------------------------------------------------------
#: Step range and time grid of one kernel call.
KernelGrid = namedtuple("KernelGrid", "k0 k1 n_steps h sub record_every metrics_start_step")
#: The packed batch (:class:`.scenario.Batch`), C-contiguous.
KernelBatch = namedtuple("KernelBatch", "kind params window outputs_current uses_damper ideal force_reading "
                                        "delay_steps gain_rise gain_fall pv pd limits profile")
#: The engine state (:class:`.engine.EngineState`), mutated in place.
KernelState = namedtuple("KernelState", "x cs cmd_buf hist_buf force_buf io alive diverged_at acc ou_z")
#: The driver's road chunk ``Z`` and the in-kernel filtered-noise roads.
KernelRoads = namedtuple("KernelRoads", "Z zcol road_ou ou_phi ou_sigma ou_base pw_h pw_good pw_look pw_lat pw_ts")
#: Constants of the running metrics (:class:`.engine.MetricPlan`).
KernelMetrics = namedtuple("KernelMetrics", "wk static_load settle_start rel_band settling")
#: The records (empty arrays and ``do_record`` False for metrics only).
KernelRecord = namedtuple("KernelRecord", "do_record rec_x rec")
#: The sensors and observer of a sensed batch (:class:`mrsuspension.sensing.closed_loop.SensingHook`'s
#: arrays; ``act`` the fault activity of the chunk's controller samples from ``j0[0]`` on).
KernelSensing = namedtuple("KernelSensing", "op os fp fs sp ss gain nbase act j0 kinds cols values held meas "
                                            "meas_rec est_rec mode_rec")

# The shared functions the kernel calls, registered for compiled callers.
_SHARED = (laws.apply_law, physics.command_from_law, physics.desired_force, physics.delayed_force_magnitude,
           physics.stage_force, physics.rk4_step, physics.plant_outputs, lag_step, counter_rng.standard_normal,
           counter_rng.ou_increment, counter_rng.ou_plant_step,
           running.wk_step, running.settling_step, running.contact_step, write_window, sensed_estimate,
           sensor_lowpass_step, fallback_command, record_sample, predict_tabled, road_ahead)
for _f in _SHARED:
    jit.jitable(_f)

_BODY_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_kernel_body.py")
_ENGINE_FILES = tuple(os.path.join(os.path.dirname(os.path.abspath(jit.__file__)), f)
                      for f in ("__init__.py", "jit.py", "lanes.py"))
_BASE_FILES = tuple(sorted(set(jit.source_files(*_SHARED)) | {_BODY_FILE, os.path.abspath(__file__)}
                           | set(_ENGINE_FILES) | {os.path.abspath(running.__file__), os.path.abspath(physics.__file__)}))


def kernel_source_files() -> tuple[str, ...]:
    """Source files every kernel variant is compiled from (the kernel body, the
    lanes, every shared function's module and the modules those import from);
    a variant with user laws adds their files."""
    return _BASE_FILES


_NO_RECORD = {}


# ---------------------------------------------------------------------------
# Variants: one compiled kernel per (features present, user laws present)
# ---------------------------------------------------------------------------
_VARIANTS: dict = {}


def _variant_source(has_fed: bool, has_ou: bool, has_force: bool, user_kinds: tuple[int, ...],
                    has_sensing: bool = False) -> str:
    with open(_BODY_FILE, encoding="utf-8") as fh:
        text = fh.read()
    lines = ["", "", "# ---- variant constants (generated by mrsuspension.simulate.kernel) ----",
             f"_HAS_FED = {bool(has_fed)}", f"_HAS_OU = {bool(has_ou)}", f"_HAS_FORCE = {bool(has_force)}",
             f"_HAS_SENSING = {bool(has_sensing)}"]
    from ..control.mpc import KIND_MPC
    if KIND_MPC in user_kinds:   # mpc lanes join the predictor laws' lane-group prediction
        lines += ["_HAS_MPC = True", f"_KIND_MPC = {int(KIND_MPC)}"]
    # The kernel runs mpc's steps itself (also outside a prediction group), so the
    # variant's law dispatcher has only the other registered laws.
    dispatched = tuple(k for k in user_kinds if k != KIND_MPC)
    return text + "\n".join(lines) + "\n" + jit.law_dispatcher_source(dispatched)


def _variant_kernel(has_fed: bool, has_ou: bool, has_force: bool, user_kinds: tuple[int, ...],
                    has_sensing: bool = False):
    """The compiled chunk kernel specialised on the batch's features.

    The features are constants of the variant's generated module (LLVM drops
    the code of an absent one), and its law dispatcher calls the user laws
    present. Each variant is a module file of its own (see the module
    docstring), hence its own disk-cache entry.
    """
    laws_key = tuple((k, law_spec(k).func) for k in user_kinds)
    key = (bool(has_fed), bool(has_ou), bool(has_force), laws_key, bool(has_sensing))
    if key in _VARIANTS:
        return _VARIANTS[key]
    inject, files = {}, set(kernel_source_files())
    for k in user_kinds:
        func = law_spec(k).func
        inject[f"_user_law_{k}"] = func
        files |= set(jit.source_files(func))
    from ..control import mpc
    if mpc.KIND_MPC in user_kinds:
        inject |= {"_mpc_window_start": jit.jitable(mpc.mpc_window_start),
                   "_mpc_decision": jit.jitable(mpc.mpc_decision)}
    tag = ("f" if has_fed else "") + ("o" if has_ou else "") + ("r" if has_force else "") \
        + ("u" if user_kinds else "") + ("s" if has_sensing else "")
    module = jit.generated_module(f"qcar_{tag or 'x'}",
                                  _variant_source(has_fed, has_ou, has_force, user_kinds, has_sensing),
                                  tuple(sorted(files)), inject)
    _VARIANTS[key] = module._chunk_kernel
    return module._chunk_kernel


def _rows(a: np.ndarray) -> np.ndarray:
    """(L, n) engine layout -> (n, L) C-contiguous, one scenario per row."""
    return np.ascontiguousarray(a.T)


def _batch_variant(user_kinds: tuple[int, ...], sensed: bool):
    """The compiled variant a batch runs on. Without a user-registered law it
    is the one shared variant: the built-in laws, the package's own registered
    law (``mpc``) and the sensing code (run only for a sensed batch), one
    compile whichever of them a batch uses. With a user's law, the built-in
    laws plus the batch's registered laws, with the sensing code only for a
    sensed batch (as small a compile as the user's law allows)."""
    from ..control.mpc import KIND_MPC
    if set(user_kinds) <= {KIND_MPC}:
        return _variant_kernel(True, True, True, (KIND_MPC,), True)
    return _variant_kernel(True, True, True, tuple(user_kinds), sensed)


def _check_kinds(kind: np.ndarray) -> tuple[int, ...]:
    """The user law kinds of the batch; refuses what the kernel cannot run."""
    user = []
    for k in np.unique(kind):
        spec = law_spec(int(k))
        if int(k) == laws.KIND_PYTHON or not spec.compiled:
            raise ParameterError(f"law {spec.name!r} is plain Python and runs on the numpy engine only; "
                                 "pass engine='numpy' (CLI: --engine numpy)")
        if int(k) >= USER_KIND_BASE:
            user.append(int(k))
    return tuple(user)


def step_chunk_numba(k0, k1, n_steps, Z, grid, metrics_start_step, b, st, rec_x, rec, sensing=None) -> None:
    """Compiled drop-in for :func:`.engine.step_chunk_numpy` (same arguments, same effect).

    Advances plant steps ``k0 .. k1-1`` (recording step ``n_steps`` without
    stepping) for every scenario of the batch ``b``, in parallel over lane
    groups scheduled dynamically (blocks of groups to whichever thread is
    free), mutating ``st`` and the record arrays ``rec_x``, ``rec`` (None for
    metrics only) in place. The filtered-noise roads (``st.road.road_ou``) are
    stepped inside the kernel; ``Z`` holds the driver-fed roads only.
    ``sensing`` (a :class:`mrsuspension.sensing.closed_loop.SensingHook`, as
    the numpy reference takes it) puts the sensors and the observer in the loop
    (the same variant: its sensing code runs only for a sensed batch).

    Notes
    -----
    ``st.force_buf`` is only filled for scenarios with the force reading
    (the numpy reference fills it for all and multiplies it by 0 where it
    is not used); every output is unaffected.
    """
    user_kinds = _check_kinds(b.kind)
    do_record = rec is not None
    if not do_record:
        shape = (b.n,)
        if shape not in _NO_RECORD:
            _NO_RECORD[shape] = (np.zeros((0, 4, b.n)), np.zeros((0, 7, b.n)))
        rec_x, rec = _NO_RECORD[shape]
    # One variant serves every batch of built-in laws (each variant costs a
    # compile): fed and in-kernel roads, both readings, per-scenario flags.
    kern = _batch_variant(user_kinds, sensing is not None)
    cs = _rows(st.cs)
    st.x = np.ascontiguousarray(st.x, dtype=np.float64)
    se = _no_sensing(b.n) if sensing is None else _sensing_args(sensing, k0, k1, grid, b)
    _call_kernel(kern, k0, k1, n_steps, Z, grid, metrics_start_step, b, st, cs, do_record, rec_x, rec, se)
    st.cs[...] = cs.T
    _check_law_outputs(st.hist_buf, k0, k1, grid.dt)


def _check_law_outputs(hist_buf: np.ndarray, k0: int, k1: int, dt: float) -> None:
    """ParameterError when a law output of the chunk is non-finite (as the numpy
    engine raises at the sample itself; here the chunk's time span is named)."""
    bad = ~np.isfinite(hist_buf)
    if bad.any():
        i = int(np.flatnonzero(bad.any(axis=0))[0])
        raise ParameterError(f"the controller of scenario {i} returned a non-finite output "
                             f"between t = {k0 * dt:g} s and {k1 * dt:g} s")


#: The engine runs every filtered-noise road inside this stepper.
step_chunk_numba.steps_filtered_roads = True

_NO_SENSING = {}


def _no_sensing(n: int) -> KernelSensing:
    """Empty sensing arrays of the right types (an unsensed batch: the kernel never reads them)."""
    if n not in _NO_SENSING:
        f2 = np.zeros((0, 0))
        _NO_SENSING[n] = KernelSensing(f2, f2, f2, f2, f2, f2, f2, np.zeros(0, np.uint64),
                                       np.zeros((0, 0, 0), np.int8), np.zeros(1, np.int64), np.zeros(0, np.int64),
                                       f2, f2, np.zeros((0, 0, 0)), f2, np.zeros((0, 0, 0)), np.zeros((0, 0, 0)),
                                       np.zeros((0, 0), np.int8))
    return _NO_SENSING[n]


def _sensing_args(hook, k0: int, k1: int, grid, b) -> KernelSensing:
    """The hook's arrays and the fault activity of the controller samples of steps ``k0 .. k1 - 1``."""
    hook.prepare(b, grid)
    sub = int(grid.substeps)
    j0 = k0 // sub
    j1 = (k1 - 1) // sub + 1
    return KernelSensing(hook.op, hook.os, hook.fp, hook.fs, hook.sp, hook.ss, hook.gain, hook.nbase,
                         hook.activity(j0, j1), np.array([j0], np.int64), hook.kinds, hook.cols, hook.values,
                         hook.held, hook.meas, hook.meas_rec, hook.est_rec, hook.mode_rec)


def _c(a, dtype=np.float64):
    return np.ascontiguousarray(a, dtype=dtype)


def _call_kernel(kern, k0, k1, n_steps, Z, grid, metrics_start_step, b, st, cs, do_record, rec_x, rec, se):
    plan = st.road
    mp = st.metric
    i64 = np.int64
    args = (KernelGrid(int(k0), int(k1), int(n_steps), float(grid.dt), int(grid.substeps),
                          int(grid.record_every), int(metrics_start_step)),
            KernelBatch(_c(b.kind, i64), _rows(b.params), _c(b.window, i64), _c(b.outputs_current),
                        _c(b.uses_damper), _c(b.ideal), _c(b.force_reading), _c(b.delay_steps, i64),
                        _c(b.gain_rise), _c(b.gain_fall), _rows(b.pv), _rows(b.pd), _c(b.limits), _c(b.profile)),
            KernelState(st.x, cs, st.cmd_buf, st.hist_buf, st.force_buf, st.io, st.alive, st.diverged_at,
                        st.acc, st.ou_z),
            KernelRoads(_c(Z), plan.zcol, plan.road_ou, plan.ou_phi, plan.ou_sigma, plan.ou_base,
                        _c(st.preview.heights), _c(st.preview.good), _c(st.preview.look, i64),
                        _c(st.preview.lat, i64), _c(st.preview.ts, i64)),
            KernelMetrics(mp.wk, mp.static_load, mp.settle_start, float(mp.rel_band), bool(mp.settling)),
            KernelRecord(bool(do_record), rec_x, rec), se)
    run_groups(kern, -(-b.n // LANES), args)


# ---------------------------------------------------------------------------
# Warm-up: compile (or load from the disk cache) and report the time
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class KernelWarmup:
    """What the first call of the kernel cost in this process.

    Attributes
    ----------
    seconds : float
        Wall time [s] of the first call: the JIT compile, or loading the
        compiled code from the disk cache.
    cache_hit : bool
        True when the code came from the disk cache.
    already_loaded : bool
        True when the kernel had already been compiled or loaded in this
        process before :func:`warmup` (``seconds`` is then a plain call).
    threading_layer : str
        "threads": lane-group blocks run on Python worker threads with the
        GIL released (:mod:`mrsuspension.engine.threads`).
    n_threads : int
        Threads a chunk runs on (:func:`numba.get_num_threads`).
    cache_dir : str or None
        Where the cache files are.
    success, status, message
        ``status`` is "cached", "compiled" or "loaded".
    """

    seconds: float
    cache_hit: bool
    already_loaded: bool
    threading_layer: str
    n_threads: int
    cache_dir: str | None
    success: bool
    status: str
    message: str


def warmup(controller: str = "dd_smc") -> KernelWarmup:
    """Compile or load the kernel variant of ``controller`` once, on a tiny batch, and time it.

    Parameters
    ----------
    controller : str
        A registered controller name (default ``"dd_smc"``: the variant of
        every built-in law; ``"mpc"``, or a user law registered with
        :func:`mrsuspension.control.register_law`, the variant that adds it).

    Returns
    -------
    KernelWarmup
        With ``seconds`` the first-call time and ``cache_hit`` telling a
        disk-cache load from a JIT compile.
    """
    from ..control import make_controller
    from .engine import run
    from .scenario import Scenario

    from ..roads import Eq22Road
    from .scenario import make_grid, pack_batch
    sc = [Scenario(controller=make_controller(controller), road=Eq22Road())]
    kern = _batch_variant(_check_kinds(pack_batch(sc, make_grid(2e-3, 1e-4, 1e-3, 1)).kind), False)
    already = bool(kern.signatures)
    t0 = time.perf_counter()
    run(sc, t_end=2e-3, dt=1e-4, control_dt=1e-3, record=False, stepper=step_chunk_numba,
        engine_name="numba")
    seconds = time.perf_counter() - t0
    stats = kern.stats
    hits = sum(stats.cache_hits.values())
    misses = sum(stats.cache_misses.values())
    cache_hit = hits > 0 and not already
    layer = "threads"
    try:
        cache_dir = kern._cache._cache_path
    except AttributeError:  # pragma: no cover
        cache_dir = None
    status = "loaded" if already else ("cached" if cache_hit else "compiled")
    message = {"loaded": "kernel already in memory; plain call",
               "cached": f"loaded from the disk cache in {seconds:.2f} s",
               "compiled": f"JIT-compiled in {seconds:.2f} s ({misses} cache miss(es)); "
                           "later processes load it from the disk cache"}[status]
    return KernelWarmup(seconds=seconds, cache_hit=cache_hit, already_loaded=already,
                        threading_layer=layer, n_threads=numba.get_num_threads(),
                        cache_dir=cache_dir, success=True, status=status, message=message)
