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
:func:`mrsuspension.model.outputs` -- compiled by :func:`compiled` from their
Python source: each function is rebuilt from its code object with its global
helpers replaced by their compiled forms, recursively, and handed to
``numba.njit``. What the kernel adds is only the bookkeeping that
:func:`.engine.step_chunk_numpy` does with arrays: ring-buffer indices, the
zero-order hold, the running metrics, the divergence check and the records,
written in the same operation order so that both engines round alike
(``tests/test_kernel.py`` checks the agreement).

Loop order
----------
Scenarios are independent, so inside a chunk the loop is scenario-outer
(``prange``, one block of scenarios per thread) and time-inner; each
scenario's state stays in registers for the whole chunk. Nothing is
allocated and nothing runs in Python per step: Python runs once per chunk
(``engine.CHUNK_STEPS`` plant steps) to generate the road samples and to
call the kernel.

Compile cache
-------------
The kernel is compiled with ``cache=True``. Numba only re-checks the source
file of the cached function itself, so a change to ``physics.py`` or
``laws.py`` would silently reuse a stale kernel; :func:`_install_cache_locator`
therefore stamps the kernel's cache entry with a hash of every source file the
kernel is compiled from. :func:`warmup` measures the compile (or cache-load)
time.
"""
from __future__ import annotations

import collections
import hashlib
import operator
import os
import time
import types as pytypes
from dataclasses import dataclass

import numba
import numpy as np
from numba import prange
from numba.core import types as nbtypes
from numba.extending import overload

from ..actuator import lag_step
from ..control import laws
from ..model import outputs
from . import physics

__all__ = ["step_chunk_numba", "compiled", "warmup", "KernelWarmup", "kernel_source_files"]

_PACKAGE = __name__.split(".")[0]


# ---------------------------------------------------------------------------
# Compiling the shared elementwise functions from their Python source
# ---------------------------------------------------------------------------
class _Layout(tuple):
    """Marker base of the named tuples that stand in for integer-valued dict constants."""


_LAYOUT_CLASSES: set = set()


def _layout_constant(name: str, mapping: dict):
    """A named-tuple constant with the dict's keys, so ``L["key"]`` compiles.

    Shared laws index parameter layouts such as ``laws.SMC_LAYOUT`` with
    string constants. Numba cannot type a global dict; a named tuple it
    freezes as a constant, and the ``getitem`` overload below resolves the
    string literal to a field at compile time, so the compiled code reads
    ``p[<constant>]`` exactly as the numpy path does.
    """
    cls = collections.namedtuple(f"_{name}", list(mapping))
    _LAYOUT_CLASSES.add(cls)
    return cls(**mapping)


@overload(operator.getitem)
def _layout_getitem(obj, key):
    if (isinstance(obj, nbtypes.BaseNamedTuple) and getattr(obj, "instance_class", None) in _LAYOUT_CLASSES
            and isinstance(key, nbtypes.StringLiteral)):
        index = list(obj.fields).index(key.literal_value)
        return lambda obj, key: obj[index]
    return None


_COMPILED: dict = {}


def _is_int_dict(value) -> bool:
    return (isinstance(value, dict) and value and all(isinstance(k, str) for k in value)
            and all(isinstance(v, int) and not isinstance(v, bool) for v in value.values()))


def compiled(func):
    """The numba-compiled form of a shared elementwise function, from its source.

    The function is rebuilt from its own code object (so its arithmetic is
    not copied anywhere) with a globals mapping in which every helper it
    calls from this package is replaced by that helper's compiled form
    (recursively) and every integer-valued layout dict by a named-tuple
    constant. Numpy names (``np.tanh``, ``np.minimum`` ...) stay and compile
    to numba's scalar implementations.

    Parameters
    ----------
    func : function
        A plain Python function of :mod:`mrsuspension` written elementwise.

    Returns
    -------
    numba.core.registry.CPUDispatcher
        Compiled lazily on the first call (``fastmath=False``).
    """
    if not isinstance(func, pytypes.FunctionType):
        raise TypeError(f"`func` must be a plain Python function (got {type(func).__name__})")
    if func in _COMPILED:
        return _COMPILED[func]
    scope = dict(func.__globals__)
    for name in func.__code__.co_names:
        value = scope.get(name)
        if isinstance(value, pytypes.FunctionType) and value.__module__.split(".")[0] == _PACKAGE:
            scope[name] = compiled(value)
        elif _is_int_dict(value):
            scope[name] = _layout_constant(name, value)
    clone = pytypes.FunctionType(func.__code__, scope, func.__name__, func.__defaults__, func.__closure__)
    clone.__qualname__ = func.__qualname__
    clone.__module__ = func.__module__
    clone.__doc__ = func.__doc__
    dispatcher = numba.njit(fastmath=False)(clone)
    _COMPILED[func] = dispatcher
    return dispatcher


_apply_law = compiled(laws.apply_law)
_command_from_law = compiled(physics.command_from_law)
_delayed_force_magnitude = compiled(physics.delayed_force_magnitude)
_sigmoid_force = compiled(physics.sigmoid_force)
_stage_force = compiled(physics.stage_force)
_rk4_step = compiled(physics.rk4_step)
_outputs = compiled(outputs)
_lag_step = compiled(lag_step)


def kernel_source_files() -> tuple[str, ...]:
    """Source files the kernel is compiled from (this module and every shared function's)."""
    files = {os.path.abspath(__file__)}
    files.update(os.path.abspath(f.__code__.co_filename) for f in _COMPILED)
    return tuple(sorted(files))


# ---------------------------------------------------------------------------
# Disk cache keyed on every source file of the kernel
# ---------------------------------------------------------------------------
def _sources_stamp() -> str:
    h = hashlib.sha256()
    for path in kernel_source_files():
        h.update(path.encode())
        with open(path, "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()


def _install_cache_locator() -> bool:
    """Put locators in front of numba's that stamp this module's cache entries
    with the hash of all :func:`kernel_source_files` (numba itself hashes only
    this file). Returns False when numba's caching internals have moved; the
    cache then works as numba's default (stale after an edit of a shared file
    until this file changes too)."""
    from numba.core import caching

    def find(name):  # numba < 0.61 spelled these with a leading underscore
        return getattr(caching, name, None) or getattr(caching, "_" + name, None)

    impl = find("CacheImpl")
    bases = tuple(find(n) for n in ("UserProvidedCacheLocator", "InTreeCacheLocator",
                                    "UserWideCacheLocator"))
    if impl is None or None in bases or not isinstance(getattr(impl, "_locator_classes", None), list):
        return False  # pragma: no cover - numba internals changed
    if any(getattr(c, "_mrsuspension_kernel", False) for c in impl._locator_classes):
        return True

    def make(base):
        def from_function(cls, py_func, py_file):
            if getattr(py_func, "__module__", None) != __name__:
                return None
            return base.from_function.__func__(cls, py_func, py_file)

        def get_source_stamp(self):
            return ("mrsuspension-kernel", _sources_stamp())

        return type(f"Kernel{base.__name__}", (base,), {
            "from_function": classmethod(from_function), "get_source_stamp": get_source_stamp,
            "_mrsuspension_kernel": True})

    impl._locator_classes = [make(b) for b in bases] + list(impl._locator_classes)
    return True


_CACHE_LOCATOR_INSTALLED = _install_cache_locator()


# ---------------------------------------------------------------------------
# The kernel
# ---------------------------------------------------------------------------
@numba.njit(inline="always", fastmath=False)
def _scenario_step(k, k0, i, n_steps, Z, h, sub, record_every, metrics_start_step, do_record,
                   p, c, pvi, pdi, cfg, limits, delay_steps, cmd_buf, hist_buf, force_buf,
                   diverged_at, rec_x, rec, s):  # pragma: no cover - compiled
    """Plant step ``k`` of scenario ``i``: one iteration of :func:`.engine.step_chunk_numpy`.

    ``s`` carries the scenario's running values (state, actuator, metrics) in
    registers; the new tuple is returned.
    """
    kd, win, oc, ud, idl, fr, gr, gf = cfg
    x0, x1, x2, x3, applied, command, desired, live, a0, a1, a2, a3, a4, a5, a6, a7 = s
    local = 2 * (k - k0)
    zr0 = Z[local, i]
    xs = (x0, x1, x2, x3)
    j = k // sub
    if k % sub == 0:
        hist_len = hist_buf.shape[0]
        back = j - win
        u_old = 0.0
        if win > 0 and back >= 0:
            u_old = hist_buf[back % hist_len, i]
        y = _apply_law(kd, p, c, xs, zr0, u_old)
        hist_buf[j % hist_len, i] = y
        command = _command_from_law(y, xs, pdi, oc, idl)
        cmd_buf[j % cmd_buf.shape[0], i] = command
        # As the numpy reference: the force a current law's command gives.
        desired = oc * _sigmoid_force(y, x1, x3, pdi) + (1.0 - oc) * y
    delay = delay_steps[j, i]
    # Current reading: the command is late by `delay`; force reading: the force is.
    cur_delay = delay
    if fr > 0:
        cur_delay = 0
    jd = (k - cur_delay) // sub
    target = 0.0
    if jd >= 0:
        target = cmd_buf[jd % cmd_buf.shape[0], i]
    applied = _lag_step(applied, target, gr, gf)
    # The force history only matters for the force reading (stage_force
    # multiplies it by force_reading = 0 otherwise, and it is finite).
    f_del = 0.0
    if fr > 0:
        force_len = force_buf.shape[0]
        force_buf[k % force_len, i] = _delayed_force_magnitude(applied, xs, pdi)
        kf = k - delay
        if kf >= 0:
            f_del = force_buf[kf % force_len, i]
        else:
            f_del = _delayed_force_magnitude(0.0, xs, pdi)
    stepping = k < n_steps
    n0 = x0
    n1 = x1
    n2 = x2
    n3 = x3
    if stepping:
        n0, n1, n2, n3, f1 = _rk4_step(xs, h, applied, f_del, zr0, Z[local + 1, i], Z[local + 2, i],
                                       pvi, pdi, ud, idl, fr)
    else:
        f1 = _stage_force(applied, f_del, x1, x3, pdi, ud, idl, fr)
    acc_b, defl, tdefl, load = _outputs(xs, f1, zr0, pvi)
    if k >= metrics_start_step:
        a0 += live * acc_b * acc_b
        a1 += live * defl * defl
        a2 += live * tdefl * tdefl
        a3 += live * load * load
        a4 = np.maximum(a4, live * np.abs(acc_b))
        a5 = np.maximum(a5, live * np.abs(defl))
        a6 = np.maximum(a6, live * np.abs(tdefl))
        a7 += live
    if do_record and k % record_every == 0:
        r = k // record_every
        rec_x[r, 0, i] = x0
        rec_x[r, 1, i] = x1
        rec_x[r, 2, i] = x2
        rec_x[r, 3, i] = x3
        rec[r, 0, i] = acc_b
        rec[r, 1, i] = load
        rec[r, 2, i] = zr0
        rec[r, 3, i] = desired
        rec[r, 4, i] = command
        rec[r, 5, i] = applied
        rec[r, 6, i] = f1
    if stepping:
        ok = (np.isfinite(n0) and np.isfinite(n1) and np.isfinite(n2) and np.isfinite(n3)
              and np.abs(n0) <= limits[0] and np.abs(n1) <= limits[1]
              and np.abs(n2) <= limits[2] and np.abs(n3) <= limits[3])
        if not ok and live > 0:
            diverged_at[i] = (k + 1) * h
            live = 0.0
        if live > 0:
            x0 = n0
            x1 = n1
            x2 = n2
            x3 = n3
    return (x0, x1, x2, x3, applied, command, desired, live, a0, a1, a2, a3, a4, a5, a6, a7)


@numba.njit(inline="always")
def _load(i, x, io, alive, acc):  # pragma: no cover - compiled
    return (x[0, i], x[1, i], x[2, i], x[3, i], io[0, i], io[1, i], io[2, i], alive[i],
            acc[0, i], acc[1, i], acc[2, i], acc[3, i], acc[4, i], acc[5, i], acc[6, i], acc[7, i])


@numba.njit(inline="always")
def _store(i, s, x, io, alive, acc):  # pragma: no cover - compiled
    for r in range(4):
        x[r, i] = s[r]
    for r in range(3):
        io[r, i] = s[4 + r]
    alive[i] = s[7]
    for r in range(8):
        acc[r, i] = s[8 + r]


@numba.njit(parallel=True, cache=True, fastmath=False, nogil=True)
def _chunk_kernel(k0, k1, n_steps, Z, h, sub, record_every, metrics_start_step,
                  kind, params, window, outputs_current, uses_damper, ideal, force_reading,
                  delay_steps, gain_rise, gain_fall, pv, pd, limits,
                  x, cs, cmd_buf, hist_buf, force_buf, io, alive, diverged_at, acc,
                  do_record, rec_x, rec):  # pragma: no cover - compiled
    """Steps k0 .. k1-1 of every scenario; see :func:`.engine.step_chunk_numpy`.

    Batch on the last axis of ``Z``, ``x``, ``cmd_buf``, ``hist_buf``,
    ``force_buf``, ``io``, ``acc``, ``delay_steps`` and the records (the
    engine's layout); on the first axis of ``params``, ``cs``, ``pv``, ``pd``.

    One thread runs a block of scenarios, each for the whole chunk (time
    inner), with its running values in registers.
    """
    n = kind.shape[0]
    for i in prange(n):
        p = params[i]
        c = cs[i]
        pvi = pv[i]
        pdi = pd[i]
        cf = (kind[i], window[i], outputs_current[i], uses_damper[i], ideal[i],
              force_reading[i], gain_rise[i], gain_fall[i])
        s = _load(i, x, io, alive, acc)
        for k in range(k0, k1):
            s = _scenario_step(k, k0, i, n_steps, Z, h, sub, record_every, metrics_start_step,
                               do_record, p, c, pvi, pdi, cf, limits, delay_steps, cmd_buf,
                               hist_buf, force_buf, diverged_at, rec_x, rec, s)
        _store(i, s, x, io, alive, acc)


_NO_RECORD = {}


def _rows(a: np.ndarray) -> np.ndarray:
    """(L, n) engine layout -> (n, L) C-contiguous, one scenario per row."""
    return np.ascontiguousarray(a.T)


def step_chunk_numba(k0, k1, n_steps, Z, grid, metrics_start_step, b, st, rec_x, rec) -> None:
    """Compiled drop-in for :func:`.engine.step_chunk_numpy` (same arguments, same effect).

    Advances plant steps ``k0 .. k1-1`` (recording step ``n_steps`` without
    stepping) for every scenario of the batch ``b``, in parallel over the
    scenarios, mutating ``st`` and the record arrays ``rec_x``, ``rec`` (None
    for metrics only) in place.

    Notes
    -----
    ``st.force_buf`` is only filled for scenarios with the force reading
    (the numpy reference fills it for all and multiplies it by 0 where it
    is not used); every output is unaffected.
    """
    do_record = rec is not None
    if not do_record:
        shape = (b.n,)
        if shape not in _NO_RECORD:
            _NO_RECORD[shape] = (np.zeros((0, 4, b.n)), np.zeros((0, 7, b.n)))
        rec_x, rec = _NO_RECORD[shape]
    cs = _rows(st.cs)
    st.x = np.ascontiguousarray(st.x, dtype=np.float64)
    # Never more threads than scenarios: waking an idle worker for a batch of
    # one costs a scheduler tick (4 ms) on a loaded machine, the whole chunk's work.
    threads = numba.get_num_threads()
    use = max(1, min(threads, b.n))
    if use != threads:
        numba.set_num_threads(use)
    try:
        _call_kernel(k0, k1, n_steps, Z, grid, metrics_start_step, b, st, cs, do_record, rec_x, rec)
    finally:
        if use != threads:
            numba.set_num_threads(threads)
    st.cs[...] = cs.T


def _call_kernel(k0, k1, n_steps, Z, grid, metrics_start_step, b, st, cs, do_record, rec_x, rec):
    _chunk_kernel(int(k0), int(k1), int(n_steps), np.ascontiguousarray(Z, dtype=np.float64),
                  float(grid.dt), int(grid.substeps), int(grid.record_every), int(metrics_start_step),
                  np.ascontiguousarray(b.kind, dtype=np.int64), _rows(b.params),
                  np.ascontiguousarray(b.window, dtype=np.int64),
                  np.ascontiguousarray(b.outputs_current, dtype=np.float64),
                  np.ascontiguousarray(b.uses_damper, dtype=np.float64),
                  np.ascontiguousarray(b.ideal, dtype=np.float64),
                  np.ascontiguousarray(b.force_reading, dtype=np.float64),
                  np.ascontiguousarray(b.delay_steps, dtype=np.int64),
                  np.ascontiguousarray(b.gain_rise, dtype=np.float64),
                  np.ascontiguousarray(b.gain_fall, dtype=np.float64),
                  _rows(b.pv), _rows(b.pd), np.ascontiguousarray(b.limits, dtype=np.float64),
                  st.x, cs, st.cmd_buf, st.hist_buf, st.force_buf, st.io, st.alive,
                  st.diverged_at, st.acc, do_record, rec_x, rec)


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
        Numba's threading layer ("omp", "tbb" or "workqueue").
    n_threads : int
        Threads of the ``prange`` loop.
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


def warmup() -> KernelWarmup:
    """Compile or load the kernel once, on a tiny batch, and time it.

    Returns
    -------
    KernelWarmup
        With ``seconds`` the first-call time and ``cache_hit`` telling a
        disk-cache load from a JIT compile.
    """
    from ..control import make_controller
    from ..roads import Bump
    from .engine import run
    from .scenario import Scenario

    already = bool(_chunk_kernel.signatures)
    t0 = time.perf_counter()
    run([Scenario(controller=make_controller("dd_smc"), road=Bump())], t_end=2e-3, dt=1e-4,
        control_dt=1e-3, record=False, stepper=step_chunk_numba, engine_name="numba")
    seconds = time.perf_counter() - t0
    stats = _chunk_kernel.stats
    hits = sum(stats.cache_hits.values())
    misses = sum(stats.cache_misses.values())
    cache_hit = hits > 0 and not already
    try:
        layer = numba.threading_layer()
    except ValueError:  # pragma: no cover - no parallel region ran
        layer = "unknown"
    try:
        cache_dir = _chunk_kernel._cache._cache_path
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
