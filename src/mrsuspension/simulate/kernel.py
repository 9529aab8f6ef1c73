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
:func:`mrsuspension.dynamics.plant_outputs` -- compiled by :func:`compiled` from their
Python source: each function is rebuilt from its code object with its global
helpers replaced by their compiled forms, recursively, and handed to
``numba.njit``. What the kernel adds is only the bookkeeping that
:func:`.engine.step_chunk_numpy` does with arrays: ring-buffer indices, the
zero-order hold, the running metrics, the divergence check and the records,
written in the same operation order so that both engines round alike
(``tests/test_kernel.py`` checks the agreement).

Loop order and lanes
--------------------
Scenarios are independent, so inside a chunk the loop is scenario-outer
(``prange`` over groups of :data:`LANES` = 8 consecutive scenarios) and
time-inner, each group's running values in registers for the whole chunk.
One RK4 step with the Sigmoid damper is a chain of four dependent ``tanh``
evaluations, so a scenario alone is latency-bound. A group therefore
advances its eight scenarios in lock-step through the *same* shared
functions, compiled a second time for the :class:`LanesType` numba type: an
LLVM ``<8 x double>`` vector on which every operator is one vector
instruction and ``np.tanh``/``np.sign``/``np.abs``/``np.maximum`` act lane by
lane with the scalar rules. Each lane rounds exactly as the scalar code
does; the plant step, the lag, the road recurrence, the running metrics and
the divergence test run as vector code, and the CPU overlaps the eight
independent tanh chains. Per-scenario work (the road draws, the law at each
controller sample, ring buffers, records) runs lane by lane on scalars.

Roads, variants, scheduling
---------------------------
The filtered-noise roads (Eq. 22, the ISO-scaled road, ISO 8608 by the
filtered method) are stepped inside the kernel: their exact recurrence
``z_{j+1} = phi z_j + sigma e_j`` at half plant steps, ``e_j`` draw j of the
counter-based normal stream of the road's seed (:mod:`mrsuspension.counter_rng`,
the same functions the road streams use), so a road sample depends on
(seed, j) only, not on chunks, threads or the batch. Other roads (bump,
harmonic, IFFT, records) are fed by the driver once per chunk.

The kernel is compiled per *variant* (:func:`_variant_kernel`): the batch's
features (roads fed or not, force reading present or not) are global
constants of a rebuilt copy of the kernel, so the code of an absent feature
is not compiled in, and the law dispatcher holds the built-in laws plus the
user laws registered with :func:`mrsuspension.control.register_law` that the
batch uses, each compiled from its source. In the Monte Carlo variant
(filtered-noise roads only, the MR damper, the real actuator and the current
reading in every scenario) the flags of the shared physics are the
compile-time constants ZERO / ONE of :class:`_ConstType`, so their
arithmetic in ``stage_force`` (``force_reading * ...``, ``ideal * ...``,
``uses_damper * ...``) compiles to nothing. Each variant is one compile (the
first time) and one disk-cache entry; two built-in variants exist (that
Monte Carlo case, and everything else).

Lane groups are handed to the threads one at a time (``parallel_chunksize(1)``:
dynamic scheduling), so a thread that loses its core to another process
does not hold up the chunk; no Python thread runs beside the kernel.

Nothing is allocated and nothing runs in Python per step: Python runs once
per chunk (``engine.CHUNK_STEPS`` plant steps with fed roads, else
``engine.LONG_CHUNK_STEPS``) to call the kernel; the kernel allocates two
small scratch arrays per group and chunk. Compiled code uses
``fastmath=False`` and numpy's error model (a float division by zero gives
inf or nan, as in numpy, instead of raising).

Compile cache
-------------
Every variant is compiled with ``cache=True``. Numba only re-checks the
source file of the cached function itself, so a change to ``physics.py`` or
``laws.py`` would silently reuse a stale kernel; :func:`_install_cache_locator`
therefore stamps each variant's cache entry with the numba version and a
hash of every source file it is compiled from (:func:`kernel_source_files`,
and a user law's own file). :func:`warmup` measures the compile (or
cache-load) time. The numba versions the kernel is tested with are
:data:`NUMBA_TESTED`; others are refused at import with a clear message.
"""
from __future__ import annotations

import collections
import hashlib
import math
import operator
import os
import time
import types as pytypes
from dataclasses import dataclass

import numba
import numpy as np
from llvmlite import ir as llvmir

#: numba versions this kernel is tested with: it builds numba types and
#: intrinsics for its lanes and puts a cache locator in front of numba's
#: (whose class names changed in 0.61), so other versions are refused with a
#: clear message instead of failing deep inside a compile. Keep in step with
#: the ``numba`` requirement of pyproject.toml.
NUMBA_TESTED = ((0, 59), (0, 68))


def _check_numba_version(version: str) -> None:
    try:
        found = tuple(int(part) for part in version.split(".")[:2])
    except ValueError:
        found = (0, 0)
    lo, hi = NUMBA_TESTED
    if not lo <= found <= hi:
        raise ImportError(f"the compiled kernel is tested with numba {lo[0]}.{lo[1]} to {hi[0]}.{hi[1]}.x "
                          f"(found {version}); install one (pip install 'numba>={lo[0]}.{lo[1]},"
                          f"<{hi[0]}.{hi[1] + 1}') or use engine='numpy'")


_check_numba_version(numba.__version__)

from numba import prange  # noqa: E402
from numba.core import cgutils  # noqa: E402
from numba.core import types as nbtypes  # noqa: E402
from numba.extending import intrinsic, models, overload, register_model  # noqa: E402

from .. import counter_rng  # noqa: E402
from ..actuator import lag_step  # noqa: E402
from ..control import laws  # noqa: E402
from ..control.registry import USER_KIND_BASE, law_spec  # noqa: E402
from ..errors import ParameterError  # noqa: E402
from . import physics, running  # noqa: E402

__all__ = ["step_chunk_numba", "compiled", "warmup", "KernelWarmup", "kernel_source_files",
           "LANES", "LanesType"]

_PACKAGE = __name__.split(".")[0]


# ---------------------------------------------------------------------------
# Compiling the shared elementwise functions from their Python source
# ---------------------------------------------------------------------------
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
    calls from this package (or from its own module: a user's law and its
    helpers) is replaced by that helper's compiled form (recursively) and every integer-valued layout dict by a named-tuple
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
        # Helpers of this package and, for a user's law, of the law's own module.
        if isinstance(value, pytypes.FunctionType) and (
                value.__module__.split(".")[0] == _PACKAGE or value.__module__ == func.__module__):
            scope[name] = compiled(value)
        elif _is_int_dict(value):
            scope[name] = _layout_constant(name, value)
    clone = pytypes.FunctionType(func.__code__, scope, func.__name__, func.__defaults__, func.__closure__)
    clone.__qualname__ = func.__qualname__
    clone.__module__ = func.__module__
    clone.__doc__ = func.__doc__
    dispatcher = numba.njit(fastmath=False, error_model="numpy")(clone)
    _COMPILED[func] = dispatcher
    return dispatcher


_apply_law = compiled(laws.apply_law)
_KIND_OPEN_LOOP = laws.KIND_OPEN_LOOP
_command_from_law = compiled(physics.command_from_law)
_desired_force = compiled(physics.desired_force)
_delayed_force_magnitude = compiled(physics.delayed_force_magnitude)
_stage_force = compiled(physics.stage_force)
_rk4_step = compiled(physics.rk4_step)
_plant_outputs = compiled(physics.plant_outputs)
_lag_step = compiled(lag_step)
_standard_normal = compiled(counter_rng.standard_normal)
_wk_step = compiled(running.wk_step)
_settling_step = compiled(running.settling_step)
_contact_step = compiled(running.contact_step)


_BASE_FILES = tuple(sorted({os.path.abspath(__file__)}
                           | {os.path.abspath(f.__code__.co_filename) for f in _COMPILED}))


def kernel_source_files() -> tuple[str, ...]:
    """Source files every kernel variant is compiled from (this module and every
    shared function's); a variant with user laws adds their files."""
    return _BASE_FILES


# ---------------------------------------------------------------------------
# Disk cache keyed on every source file of the kernel
# ---------------------------------------------------------------------------
def _sources_stamp(extra: tuple[str, ...] = ()) -> str:
    h = hashlib.sha256(numba.__version__.encode())
    for path in kernel_source_files() + tuple(extra):
        h.update(path.encode())
        with open(path, "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()


def _install_cache_locator() -> bool:
    """Put locators in front of numba's that stamp this module's cache entries
    with the hash of all :func:`kernel_source_files` (numba itself hashes only
    this file and, for a variant with user laws, their files). Raises
    ImportError when numba's caching internals have moved (a stale kernel
    would otherwise load after an edit of a shared file)."""
    from numba.core import caching

    def find(name):  # numba < 0.61 spelled these with a leading underscore
        return getattr(caching, name, None) or getattr(caching, "_" + name, None)

    impl = find("CacheImpl")
    bases = tuple(find(n) for n in ("UserProvidedCacheLocator", "InTreeCacheLocator",
                                    "UserWideCacheLocator"))
    if impl is None or None in bases or not isinstance(getattr(impl, "_locator_classes", None), list):
        # A stale kernel could load after an edit of a shared file: refuse.
        raise ImportError(f"numba {numba.__version__} moved the cache internals the kernel's "
                          "source stamp relies on; install a tested numba "
                          f"({NUMBA_TESTED[0][0]}.{NUMBA_TESTED[0][1]} to "
                          f"{NUMBA_TESTED[1][0]}.{NUMBA_TESTED[1][1]}.x) or use engine='numpy'")
    if any(getattr(c, "_mrsuspension_kernel", False) for c in impl._locator_classes):
        return True

    def make(base):
        def from_function(cls, py_func, py_file):
            if getattr(py_func, "__module__", None) != __name__:
                return None
            loc = base.from_function.__func__(cls, py_func, py_file)
            if loc is not None:
                loc._mrsuspension_extra = _VARIANT_FILES.get(py_func.__qualname__, ())
            return loc

        def get_source_stamp(self):
            return ("mrsuspension-kernel", _sources_stamp(getattr(self, "_mrsuspension_extra", ())))

        return type(f"Kernel{base.__name__}", (base,), {
            "from_function": classmethod(from_function), "get_source_stamp": get_source_stamp,
            "_mrsuspension_kernel": True})

    impl._locator_classes = [make(b) for b in bases] + list(impl._locator_classes)
    return True


_CACHE_LOCATOR_INSTALLED = _install_cache_locator()


# ---------------------------------------------------------------------------
# Lanes: G scenarios advanced in lock-step through the same shared functions
# ---------------------------------------------------------------------------
#: Scenarios per lane group. One RK4 step is a chain of four dependent tanh
#: evaluations, so a scenario alone is latency-bound; a group's G scenarios
#: share every instruction of the plant step as one LLVM ``<G x double>``
#: vector (G = 8: one AVX-512 register, two AVX2 ones), and their G
#: independent tanh chains overlap. A batch is padded to whole groups (the
#: pad lanes repeat the last scenario and write nothing).
LANES = 8


class LanesType(nbtypes.Type):
    """Numba type of G float64 lanes: one value per scenario of a lane group.

    The shared elementwise functions (``rk4_step``, ``stage_force``, ``rhs``,
    ``outputs``, ``lag_step``, the running metrics) compile unchanged for it.
    Its data model is the LLVM vector ``<G x double>``: ``+ - * /`` are one
    IEEE vector instruction each (``fastmath`` off, so no contraction into
    FMA), a comparison gives 1.0 / 0.0 lanes (as a bool does in float
    arithmetic), ``np.maximum``/``np.minimum``/``np.sign``/``np.abs`` are
    vector selects with numba's scalar NaN rules, and ``np.tanh`` calls the
    scalar libm tanh lane by lane. Each lane therefore rounds exactly as the
    scalar code (and the numpy reference with libm's tanh) does.
    """

    def __init__(self, g: int):
        self.g = g
        super().__init__(name=f"Lanes{g}")


_LANES_TYPES: dict = {}


def _lanes_type(g: int) -> LanesType:
    if g not in _LANES_TYPES:
        _LANES_TYPES[g] = LanesType(g)
    return _LANES_TYPES[g]


@register_model(LanesType)
class _LanesModel(models.PrimitiveModel):
    """G lanes as one LLVM vector <G x double>: every lane-wise operation is
    one vector instruction (the tanh: G scalar calls)."""

    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, _vec_type(fe_type.g))


_NUMERIC = (nbtypes.Float, nbtypes.Integer, nbtypes.Boolean)


def _vec_type(g):
    """The LLVM type of G lanes."""
    return llvmir.VectorType(llvmir.DoubleType(), g)


def _vec_const(g, value):
    """The constant ``value`` in each of G lanes."""
    return llvmir.Constant(_vec_type(g), [value] * g)


def _i32(i):
    return llvmir.Constant(llvmir.IntType(32), i)


def _vec_from(builder, values):
    """Lanes holding the float64 LLVM ``values``, one per lane."""
    vec = llvmir.Constant(_vec_type(len(values)), llvmir.Undefined)
    for i, v in enumerate(values):
        vec = builder.insert_element(vec, v, _i32(i))
    return vec


def _splat(context, builder, value, from_type, g):
    """A scalar (cast to float64) in every lane."""
    return _vec_from(builder, [context.cast(builder, value, from_type, nbtypes.float64)] * g)


@intrinsic
def _make(typingctx, values):
    """Lanes from a tuple of G numbers."""
    if not isinstance(values, nbtypes.BaseTuple) or not all(isinstance(t, _NUMERIC) for t in values):
        return None
    lt = _lanes_type(len(values))

    def codegen(context, builder, signature, args):
        return _vec_from(builder, [context.cast(builder, builder.extract_value(args[0], i), t, nbtypes.float64)
                                   for i, t in enumerate(signature.args[0])])

    return lt(values), codegen


@intrinsic
def _lane(typingctx, value, index):
    """Lane ``index`` (a literal) of a Lanes value, as float64."""
    if not isinstance(value, LanesType) or not isinstance(index, nbtypes.IntegerLiteral):
        return None
    i = index.literal_value

    def codegen(context, builder, signature, args):
        return builder.extract_element(args[0], _i32(i))

    return nbtypes.float64(value, index), codegen


def _operands(context, builder, sig, args, g):
    """Both operands as <g x double> (a scalar operand splat)."""
    out = []
    for t, a in zip(sig.args, args):
        out.append(a if isinstance(t, LanesType) else _splat(context, builder, a, t, g))
    return out


def _vector_float(builder, mask, g):
    """A <g x i1> mask as 1.0 / 0.0 lanes."""
    return builder.uitofp(mask, _vec_type(g))


def _extremum(builder, a, b, op):
    # numpy's np.maximum / np.minimum: a NaN operand wins (numba's scalar code).
    a_nan = builder.fcmp_unordered("uno", a, a)
    any_nan = builder.fcmp_unordered("uno", a, b)
    nan_result = builder.select(a_nan, a, b)
    pick_a = builder.fcmp_ordered(op, a, b)
    return builder.select(any_nan, nan_result, builder.select(pick_a, a, b))


_BINARY = {
    operator.add: lambda b, x, y: b.fadd(x, y),
    operator.sub: lambda b, x, y: b.fsub(x, y),
    operator.mul: lambda b, x, y: b.fmul(x, y),
    operator.truediv: lambda b, x, y: b.fdiv(x, y),
    np.maximum: lambda b, x, y: _extremum(b, x, y, ">="),
    np.minimum: lambda b, x, y: _extremum(b, x, y, "<="),
}
_COMPARE = {operator.gt: ">", operator.ge: ">=", operator.lt: "<", operator.le: "<="}


def _lanes_signature(x, y):
    lx, ly = isinstance(x, LanesType), isinstance(y, LanesType)
    if lx and ly and x.g == y.g:
        return x
    if lx and isinstance(y, _NUMERIC):
        return x
    if ly and isinstance(x, _NUMERIC):
        return y
    return None


def _overload_binary(op) -> None:
    emit = _BINARY.get(op)
    cmp = _COMPARE.get(op)

    @intrinsic
    def _vec_op(typingctx, x, y):
        lt = _lanes_signature(x, y)
        if lt is None:
            return None

        def codegen(context, builder, sig, args):
            a, b = _operands(context, builder, sig, args, lt.g)
            if cmp is not None:
                return _vector_float(builder, builder.fcmp_ordered(cmp, a, b), lt.g)
            return emit(builder, a, b)

        return lt(x, y), codegen

    @overload(op)
    def impl(x, y):
        if _lanes_signature(x, y) is None:
            return None
        return lambda x, y: _vec_op(x, y)


for _op in list(_BINARY) + list(_COMPARE):
    _overload_binary(_op)


def _vec_unary(emit):
    @intrinsic
    def _op(typingctx, x):
        if not isinstance(x, LanesType):
            return None

        def codegen(context, builder, sig, args):
            return emit(context, builder, args[0], x.g)

        return x(x), codegen

    return _op


def _emit_neg(context, builder, a, g):
    return builder.fneg(a)


def _emit_abs(context, builder, a, g):
    vty = _vec_type(g)
    fabs = cgutils.get_or_insert_function(builder.module, llvmir.FunctionType(vty, [vty]), f"llvm.fabs.v{g}f64")
    return builder.call(fabs, [a])


def _emit_sign(context, builder, a, g):
    # numpy's sign: 1 for x > 0, -1 for x < 0, x itself (0 or NaN) otherwise, as +0.0 for -0.0.
    zero, one, mone = _vec_const(g, 0.0), _vec_const(g, 1.0), _vec_const(g, -1.0)
    nan = builder.fcmp_unordered("uno", a, a)
    res = builder.select(builder.fcmp_ordered(">", a, zero), one,
                         builder.select(builder.fcmp_ordered("<", a, zero), mone, zero))
    return builder.select(nan, a, res)


def _emit_tanh(context, builder, a, g):
    # Lane by lane through numba's scalar tanh (libm), as the scalar code.
    impl = context.get_function(math.tanh, nbtypes.float64(nbtypes.float64))
    out = a
    for i in range(g):
        out = builder.insert_element(out, impl(builder, [builder.extract_element(a, _i32(i))]), _i32(i))
    return out


def _overload_unary(fn, emit) -> None:
    op = _vec_unary(emit)

    @overload(fn)
    def impl(x):
        if not isinstance(x, LanesType):
            return None
        return lambda x: op(x)


_overload_unary(operator.neg, _emit_neg)
_overload_unary(np.tanh, _emit_tanh)
_overload_unary(np.sign, _emit_sign)
_overload_unary(np.abs, _emit_abs)


@intrinsic
def _select(typingctx, m, x, y):
    """Lane i of x where lane i of m > 0, else lane i of y (one vector select)."""
    if not (isinstance(m, LanesType) and isinstance(x, LanesType) and isinstance(y, LanesType)):
        return None

    def codegen(context, builder, sig, args):
        return builder.select(builder.fcmp_ordered(">", args[0], _vec_const(m.g, 0.0)), args[1], args[2])

    return x(m, x, y), codegen


@intrinsic
def _any_positive(typingctx, v):
    """True when some lane of v is > 0."""
    if not isinstance(v, LanesType):
        return None

    def codegen(context, builder, sig, args):
        g = v.g
        mask = builder.fcmp_ordered(">", args[0], _vec_const(g, 0.0))
        bits = builder.bitcast(mask, llvmir.IntType(g))
        return builder.icmp_unsigned("!=", bits, llvmir.Constant(llvmir.IntType(g), 0))

    return nbtypes.boolean(v), codegen


@intrinsic
def _vconstant(typingctx, value, g):
    """``value`` (a number) in every one of the ``g`` (a literal) lanes."""
    if not isinstance(value, _NUMERIC) or not isinstance(g, nbtypes.IntegerLiteral):
        return None
    lt = _lanes_type(g.literal_value)

    def codegen(context, builder, sig, args):
        return _splat(context, builder, args[0], sig.args[0], lt.g)

    return lt(value, g), codegen


class _ConstType(nbtypes.Type):
    """Numba type of an exact 0 or 1 known at compile time (a flag that is the
    same for the whole batch): ``ZERO * x`` is ZERO, ``ONE * x`` is x,
    ``x + ZERO`` is x, ``c - ZERO`` is c, so the shared physics' flag
    arithmetic (``force_reading * ...``, ``ideal * ...``, ``uses_damper * ...``)
    leaves no instruction behind. Exact for finite operands, which the kernel's
    are (a non-finite state stops the scenario)."""

    def __init__(self, value: int):
        self.value = value
        super().__init__(name=f"Const{value}")


_ZERO_T, _ONE_T = _ConstType(0), _ConstType(1)


@register_model(_ConstType)
class _ConstModel(models.StructModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, [])


def _const_intrinsic(ty):
    @intrinsic
    def make(typingctx):
        def codegen(context, builder, signature, args):
            return cgutils.create_struct_proxy(ty)(context, builder)._getvalue()
        return ty(), codegen
    return make


_zero = _const_intrinsic(_ZERO_T)
_one = _const_intrinsic(_ONE_T)
_OPERAND = (LanesType, nbtypes.Float, nbtypes.Integer, nbtypes.Boolean, _ConstType)


def _is(t, v):
    return isinstance(t, _ConstType) and t.value == v


@overload(operator.mul)
def _const_mul(x, y):
    if not (isinstance(x, _OPERAND) and isinstance(y, _OPERAND)):
        return None
    if _is(x, 0) or _is(y, 1):
        return lambda x, y: x
    if _is(y, 0) or _is(x, 1):
        return lambda x, y: y
    return None


@overload(operator.add)
def _const_add(x, y):
    if not (isinstance(x, _OPERAND) and isinstance(y, _OPERAND)):
        return None
    if _is(y, 0):
        return lambda x, y: x
    if _is(x, 0):
        return lambda x, y: y
    return None


@overload(operator.sub)
def _const_sub(x, y):
    if isinstance(x, _OPERAND) and _is(y, 0):
        return lambda x, y: x
    return None


def _lane_helpers(g: int) -> dict:
    """Gather/scatter helpers between Lanes and the engine's arrays, generated for ``g``."""
    L = range(g)

    def tup(fmt):
        return ", ".join(fmt.format(i=i) for i in L) + ","

    src = f'''
def lanes_indices(base, n):
    last = n - 1
    return ({tup("min(base + {i}, last)")})

def gather(a, idx):
    return _make(({tup("a[idx[{i}]]")}))

def gather_index(a, idx):
    return ({tup("a[idx[{i}]]")})

def gather_row(a, r, idx):
    return _make(({tup("a[r, idx[{i}]]")}))

def gather_col(a, c, idx):
    return _make(({tup("a[idx[{i}], c]")}))

def from_scratch(a, r):
    return _make(({tup("a[r, {i}]")}))

def to_scratch(v, a, r):
{chr(10).join(f"    a[r, {i}] = _lane(v, {i})" for i in L)}

'''
    scope = {"_make": _make, "_lane": _lane}
    exec(src, scope)  # noqa: S102 - generated here
    names = ("lanes_indices", "gather", "gather_index", "gather_row", "gather_col", "from_scratch", "to_scratch")
    return {name: numba.njit(inline="always", error_model="numpy")(scope[name]) for name in names}


_H = _lane_helpers(LANES)
_lanes_indices = _H["lanes_indices"]
_gather = _H["gather"]
_gather_index = _H["gather_index"]
_gather_row = _H["gather_row"]
_gather_col = _H["gather_col"]
_from_scratch = _H["from_scratch"]
_to_scratch = _H["to_scratch"]


@numba.njit(inline="always")
def _constant(v):  # pragma: no cover - compiled
    """``v`` in every lane."""
    return _vconstant(v, LANES)


@numba.njit(inline="always")
def _zero_flags(a, idx):  # pragma: no cover - compiled
    """A flag that is 0 for the whole batch, as the compile-time ZERO."""
    return _zero()


@numba.njit(inline="always")
def _one_flags(a, idx):  # pragma: no cover - compiled
    """A flag that is 1 for the whole batch, as the compile-time ONE."""
    return _one()


# The general variant gathers the flags as lanes (rebound per variant).
_ud_lanes = _gather
_flag_lanes = _gather


@numba.njit(inline="always")
def _state_to_scratch(x0, x1, x2, x3, xa):  # pragma: no cover - compiled
    """Rows 0..3 of ``xa`` = the lanes of the four state components."""
    _to_scratch(x0, xa, 0)
    _to_scratch(x1, xa, 1)
    _to_scratch(x2, xa, 2)
    _to_scratch(x3, xa, 3)


@numba.njit(inline="always")
def _settling_gather(acc, row, idx):  # pragma: no cover - compiled
    """The 5 settling-state lanes stored from ``row`` on (see simulate.running)."""
    return (_gather_row(acc, row, idx), _gather_row(acc, row + 1, idx), _gather_row(acc, row + 2, idx),
            _gather_row(acc, row + 3, idx), _gather_row(acc, row + 4, idx))


@numba.njit(inline="always")
def _store_lanes(v, arr, row, base, n, scratch):  # pragma: no cover - compiled
    """arr[row, base + lane] = lane of v, for the lanes inside the batch."""
    _to_scratch(v, scratch, 0)
    for lane in range(LANES):
        if base + lane < n:
            arr[row, base + lane] = scratch[0, lane]


# ---------------------------------------------------------------------------
# The kernel
# ---------------------------------------------------------------------------
def _group_chunk(grp, k0, k1, n_steps, Z, h, sub, record_every, metrics_start_step,
                 kind, params, window, outputs_current, uses_damper, ideal, force_reading,
                 delay_steps, gain_rise, gain_fall, pv, pd, limits,
                 x, cs, cmd_buf, hist_buf, force_buf, io, alive, diverged_at, acc, profile,
                 do_record, rec_x, rec, zcol, road_ou, ou_phi, ou_sigma, ou_base,
                 ou_z, wkc, static_load, settle_start,
                 rel_band):  # pragma: no cover - compiled per variant by _variant_kernel
    """Steps k0 .. k1-1 of lane group ``grp`` (see :func:`_chunk_kernel`).

    ``_HAS_FED``, ``_HAS_OU``, ``_HAS_FORCE`` and ``_apply_law`` are globals
    of the variant (:func:`_variant_kernel`): constants at compile time, so
    the code of an absent feature is not compiled in."""
    n = kind.shape[0]
    G = LANES
    cmd_len = cmd_buf.shape[0]
    hist_len = hist_buf.shape[0]
    force_len = force_buf.shape[0]
    base = grp * G
    idx = _lanes_indices(base, n)
    xa = np.empty((4, G))   # scratch: state lanes
    sa = np.empty((8, G))   # scratch: other lanes
    x0 = _gather_row(x, 0, idx)
    x1 = _gather_row(x, 1, idx)
    x2 = _gather_row(x, 2, idx)
    x3 = _gather_row(x, 3, idx)
    applied = _gather_row(io, 0, idx)
    command = _gather_row(io, 1, idx)
    desired = _gather_row(io, 2, idx)
    live = _gather(alive, idx)
    a0 = _gather_row(acc, 0, idx)
    a1 = _gather_row(acc, 1, idx)
    a2 = _gather_row(acc, 2, idx)
    a3 = _gather_row(acc, 3, idx)
    a4 = _gather_row(acc, 4, idx)
    a5 = _gather_row(acc, 5, idx)
    a6 = _gather_row(acc, 6, idx)
    a7 = _gather_row(acc, 7, idx)
    gr = _gather(gain_rise, idx)
    gf = _gather(gain_fall, idx)
    # Flags of the shared physics: lanes, or (in the Monte Carlo variant) the
    # typed constants ONE / ZERO, whose products and sums resolve at compile time.
    ud = _ud_lanes(uses_damper, idx)
    idl = _flag_lanes(ideal, idx)
    fr = _flag_lanes(force_reading, idx)
    pvl = (_gather_col(pv, 0, idx), _gather_col(pv, 1, idx), _gather_col(pv, 2, idx),
           _gather_col(pv, 3, idx), _gather_col(pv, 4, idx), _gather_col(pv, 5, idx),
           _gather_col(pv, 6, idx), _gather_col(pv, 7, idx), _gather_col(pv, 8, idx),
           _gather_col(pv, 9, idx), _gather_col(pv, 10, idx), _gather_col(pv, 11, idx))
    pdl = (_gather_col(pd, 0, idx), _gather_col(pd, 1, idx), _gather_col(pd, 2, idx),
           _gather_col(pd, 3, idx), _gather_col(pd, 4, idx), _gather_col(pd, 5, idx),
           _gather_col(pd, 6, idx), _gather_col(pd, 7, idx))
    any_force = False
    if _HAS_FORCE:
        for lane in range(G):
            if force_reading[min(base + lane, n - 1)] > 0:
                any_force = True
    zidx = _gather_index(zcol, idx)
    ou = _gather(road_ou, idx)
    phil = _gather(ou_phi, idx)
    sigl = _gather(ou_sigma, idx)
    zou = _gather(ou_z, idx)
    a8 = _gather_row(acc, 8, idx)
    a9 = _gather_row(acc, 9, idx)
    a10 = _gather_row(acc, 10, idx)
    wz = (_gather_row(acc, 11, idx), _gather_row(acc, 12, idx), _gather_row(acc, 13, idx),
          _gather_row(acc, 14, idx), _gather_row(acc, 15, idx), _gather_row(acc, 16, idx),
          _gather_row(acc, 17, idx), _gather_row(acc, 18, idx))
    st0 = _settling_gather(acc, 19, idx)
    st1 = _settling_gather(acc, 24, idx)
    st2 = _settling_gather(acc, 29, idx)
    st3 = _settling_gather(acc, 34, idx)
    static_l = _gather(static_load, idx)
    ct = (_gather_row(acc, 39, idx), _gather_row(acc, 40, idx), _gather_row(acc, 41, idx),
          _gather_row(acc, 42, idx), _gather_row(acc, 43, idx), _gather_row(acc, 44, idx),
          _gather_row(acc, 45, idx), _gather_row(acc, 46, idx), _gather_row(acc, 47, idx),
          _gather_row(acc, 48, idx))
    sstart = _gather(settle_start, idx)
    f_del = _flag_lanes(force_reading, idx) * 0.0
    target_lo = _constant(0.0)
    target_hi = _constant(0.0)
    switch = _constant(0.0)
    k_interval = 0
    for k in range(k0, k1):
        local = 2 * (k - k0)
        # Road at t_k, t_k + h/2, t_k + h: fed by the driver (Z) and/or the
        # filtered-noise recurrence z_{j+1} = phi z_j + sigma e_j stepped here,
        # e_j drawn from the counter-based stream of the scenario's seed.
        if _HAS_OU:
            for lane in range(G):
                i = min(base + lane, n - 1)
                sa[6, lane] = ou_sigma[i] * _standard_normal(ou_base[i], np.uint64(2 * k))
                sa[7, lane] = ou_sigma[i] * _standard_normal(ou_base[i], np.uint64(2 * k + 1))
            zou_m = phil * zou + _from_scratch(sa, 6)
            zou_1 = phil * zou_m + _from_scratch(sa, 7)
            if _HAS_FED:
                zr0 = _select(ou, zou, _gather_row(Z, local, zidx))
                zrm = _select(ou, zou_m, _gather_row(Z, local + 1, zidx))
                zr1 = _select(ou, zou_1, _gather_row(Z, local + 2, zidx))
            else:
                zr0 = zou
                zrm = zou_m
                zr1 = zou_1
            zou = zou_1
        else:
            zr0 = _gather_row(Z, local, zidx)
            zrm = _gather_row(Z, local + 1, zidx)
            zr1 = _gather_row(Z, local + 2, zidx)
        xs = (x0, x1, x2, x3)
        j = k // sub
        if k % sub == 0:
            _state_to_scratch(x0, x1, x2, x3, xa)
            _to_scratch(command, sa, 0)
            _to_scratch(desired, sa, 1)
            _to_scratch(zr0, sa, 2)
            for lane in range(G):
                i = base + lane
                if i < n:
                    xl = (xa[0, lane], xa[1, lane], xa[2, lane], xa[3, lane])
                    win = window[i]
                    back = j - win
                    u_old = 0.0
                    if win > 0 and back >= 0:
                        u_old = hist_buf[back % hist_len, i]
                    if kind[i] == _KIND_OPEN_LOOP:
                        y = profile[j, i]
                    else:
                        y = _apply_law(kind[i], params[i], cs[i], xl, sa[2, lane], u_old)
                    hist_buf[j % hist_len, i] = y
                    oc = outputs_current[i]
                    c_new = _command_from_law(y, xl, pd[i, 8:], oc, ideal[i])
                    cmd_buf[j % cmd_len, i] = c_new
                    sa[0, lane] = c_new
                    sa[1, lane] = _desired_force(y, xl, pd[i, 8:], oc)
            command = _from_scratch(sa, 0)
            desired = _from_scratch(sa, 1)
        # Current reading: the command is late by the delay d; force reading: the
        # force is. The command read at step k is cmd[jd], jd = (k - d) // sub (as
        # the numpy reference). Within controller interval j (k = j sub + t) that is
        # cmd[j - q - 1] for t < r and cmd[j - q] for t >= r, d = q sub + r: both
        # are looked up once per interval (and at the chunk's start).
        if k % sub == 0 or k == k0:
            for lane in range(G):
                i = min(base + lane, n - 1)
                d = delay_steps[j, i]
                if force_reading[i] > 0:
                    d = 0
                q = d // sub
                j_lo = j - q - 1
                j_hi = j - q
                sa[2, lane] = cmd_buf[j_lo % cmd_len, i] if j_lo >= 0 else 0.0
                sa[3, lane] = cmd_buf[j_hi % cmd_len, i] if j_hi >= 0 else 0.0
                sa[4, lane] = d - q * sub
            target_lo = _from_scratch(sa, 2)
            target_hi = _from_scratch(sa, 3)
            switch = _from_scratch(sa, 4)
            k_interval = j * sub
        target = _select(_constant(float(k - k_interval)) >= switch, target_hi, target_lo)
        applied = _lag_step(applied, target, gr, gf)
        if _HAS_FORCE and any_force:
            # The force history only matters for the force reading (stage_force
            # multiplies it by force_reading = 0 otherwise, and it is finite).
            _to_scratch(applied, sa, 3)
            _state_to_scratch(x0, x1, x2, x3, xa)
            for lane in range(G):
                i = base + lane
                fd = 0.0
                if i < n and force_reading[i] > 0:
                    xl = (xa[0, lane], xa[1, lane], xa[2, lane], xa[3, lane])
                    force_buf[k % force_len, i] = _delayed_force_magnitude(sa[3, lane], xl, pd[i])
                    kf = k - delay_steps[j, i]
                    if kf >= 0:
                        fd = force_buf[kf % force_len, i]
                    else:
                        fd = _delayed_force_magnitude(0.0, xl, pd[i])
                sa[4, lane] = fd
            f_del = _from_scratch(sa, 4)
        stepping = k < n_steps
        if stepping:
            n0, n1, n2, n3, f1 = _rk4_step(xs, h, applied, f_del, zr0, zrm, zr1, pvl, pdl, ud, idl, fr)
        else:
            n0, n1, n2, n3 = x0, x1, x2, x3
            f1 = _stage_force(applied, f_del, x1, x3, pdl, ud, idl, fr)
        acc_b, defl, tdefl, load, lift, f_stop = _plant_outputs(xs, f1, zr0, (zrm - zr0) / (0.5 * h), pvl)
        aw, wz = _wk_step(acc_b, wz, wkc)
        k_f = float(k)
        ms = live * (_constant(k_f) >= sstart)
        st0 = _settling_step(st0[0], st0[1], st0[2], st0[3], st0[4], acc_b, k_f, ms, rel_band)
        st1 = _settling_step(st1[0], st1[1], st1[2], st1[3], st1[4], defl, k_f, ms, rel_band)
        st2 = _settling_step(st2[0], st2[1], st2[2], st2[3], st2[4], tdefl, k_f, ms, rel_band)
        st3 = _settling_step(st3[0], st3[1], st3[2], st3[3], st3[4], load, k_f, ms, rel_band)
        if k >= metrics_start_step:
            a0 = a0 + live * acc_b * acc_b
            a1 = a1 + live * defl * defl
            a2 = a2 + live * tdefl * tdefl
            a3 = a3 + live * load * load
            a4 = np.maximum(a4, live * np.abs(acc_b))
            a5 = np.maximum(a5, live * np.abs(defl))
            a6 = np.maximum(a6, live * np.abs(tdefl))
            a7 = a7 + live
            a8 = a8 + live * aw * aw
            a9 = np.maximum(a9, live * np.abs(load))
            a10 = a10 + live * (load >= static_l)
            ct = _contact_step(ct[0], ct[1], ct[2], ct[3], ct[4], ct[5], ct[6], ct[7], ct[8], ct[9],
                               lift, load, f_stop, k_f * h, h, live)
        if do_record and k % record_every == 0:
            r = k // record_every
            _state_to_scratch(x0, x1, x2, x3, xa)
            _to_scratch(acc_b, sa, 0)
            _to_scratch(load, sa, 1)
            _to_scratch(zr0, sa, 2)
            _to_scratch(desired, sa, 3)
            _to_scratch(command, sa, 4)
            _to_scratch(applied, sa, 5)
            _to_scratch(f1, sa, 6)
            for lane in range(G):
                i = base + lane
                if i < n:
                    for c in range(4):
                        rec_x[r, c, i] = xa[c, lane]
                    for c in range(7):
                        rec[r, c, i] = sa[c, lane]
        if stepping:
            # |x| within the limits, lane by lane (NaN and inf fail the comparison).
            ok = ((np.abs(n0) <= limits[0]) * (np.abs(n1) <= limits[1])
                  * (np.abs(n2) <= limits[2]) * (np.abs(n3) <= limits[3]))
            newly = live * (1.0 - ok)
            if _any_positive(newly):
                _to_scratch(newly, sa, 5)
                for lane in range(G):
                    if sa[5, lane] > 0 and base + lane < n:
                        diverged_at[base + lane] = (k + 1) * h
            live = live * ok
            x0 = _select(live, n0, x0)
            x1 = _select(live, n1, x1)
            x2 = _select(live, n2, x2)
            x3 = _select(live, n3, x3)
    _state_to_scratch(x0, x1, x2, x3, xa)
    for lane in range(G):
        i = base + lane
        if i < n:
            for c in range(4):
                x[c, i] = xa[c, lane]
    _store_lanes(applied, io, 0, base, n, sa)
    _store_lanes(command, io, 1, base, n, sa)
    _store_lanes(desired, io, 2, base, n, sa)
    _to_scratch(live, sa, 0)
    for lane in range(G):
        if base + lane < n:
            alive[base + lane] = sa[0, lane]
    _store_lanes(a0, acc, 0, base, n, sa)
    _store_lanes(a1, acc, 1, base, n, sa)
    _store_lanes(a2, acc, 2, base, n, sa)
    _store_lanes(a3, acc, 3, base, n, sa)
    _store_lanes(a4, acc, 4, base, n, sa)
    _store_lanes(a5, acc, 5, base, n, sa)
    _store_lanes(a6, acc, 6, base, n, sa)
    _store_lanes(a7, acc, 7, base, n, sa)
    _store_lanes(a8, acc, 8, base, n, sa)
    _store_lanes(a9, acc, 9, base, n, sa)
    _store_lanes(a10, acc, 10, base, n, sa)
    for c in range(8):
        _store_lanes(wz[c], acc, 11 + c, base, n, sa)
    for c in range(5):
        _store_lanes(st0[c], acc, 19 + c, base, n, sa)
        _store_lanes(st1[c], acc, 24 + c, base, n, sa)
        _store_lanes(st2[c], acc, 29 + c, base, n, sa)
        _store_lanes(st3[c], acc, 34 + c, base, n, sa)
    for c in range(10):
        _store_lanes(ct[c], acc, 39 + c, base, n, sa)
    _to_scratch(zou, sa, 0)
    for lane in range(G):
        if base + lane < n:
            ou_z[base + lane] = sa[0, lane]


def _chunk_kernel(k0, k1, n_steps, Z, h, sub, record_every, metrics_start_step,
                  kind, params, window, outputs_current, uses_damper, ideal, force_reading,
                  delay_steps, gain_rise, gain_fall, pv, pd, limits,
                  x, cs, cmd_buf, hist_buf, force_buf, io, alive, diverged_at, acc, profile,
                  do_record, rec_x, rec, zcol, road_ou, ou_phi, ou_sigma, ou_base,
                  ou_z, wkc, static_load, settle_start,
                  rel_band):  # pragma: no cover - compiled per variant by _variant_kernel
    """Steps k0 .. k1-1 of every scenario; one iteration of
    :func:`.engine.step_chunk_numpy` per step, in the same operation order.

    Batch on the last axis of ``Z``, ``x``, ``cmd_buf``, ``hist_buf``,
    ``force_buf``, ``io``, ``acc``, ``delay_steps`` and the records (the
    engine's layout); on the first axis of ``params``, ``cs``, ``pv``, ``pd``.

    ``prange`` runs over groups of :data:`LANES` consecutive scenarios; a
    group advances through the whole chunk (time inner) with its running
    values in registers. The plant step (lag, RK4, outputs, metrics) runs on
    Lanes; the per-scenario work (the law at each controller sample, ring
    buffers, divergence, records) lane by lane through a small scratch array.
    A group's lanes past the batch's end repeat its last scenario and write
    nothing.
    """
    n = kind.shape[0]
    for grp in prange((n + LANES - 1) // LANES):
        # int64 explicitly: parfor lowering types the index as uint64, which
        # would compile _group_chunk a second time.
        _group_chunk(np.int64(grp), k0, k1, n_steps, Z, h, sub, record_every, metrics_start_step,
                     kind, params, window, outputs_current, uses_damper, ideal, force_reading,
                     delay_steps, gain_rise, gain_fall, pv, pd, limits,
                     x, cs, cmd_buf, hist_buf, force_buf, io, alive, diverged_at, acc, profile,
                     do_record, rec_x, rec, zcol, road_ou, ou_phi, ou_sigma, ou_base, ou_z,
                     wkc, static_load, settle_start, rel_band)


_NO_RECORD = {}


# ---------------------------------------------------------------------------
# Variants: one compiled kernel per (features present, user laws present)
# ---------------------------------------------------------------------------
_VARIANTS: dict = {}
#: Per variant qualname: source files of the user laws it compiles in (they
#: join the disk-cache stamp of that variant only).
_VARIANT_FILES: dict[str, tuple[str, ...]] = {}


def _clone(func, scope: dict, qualname: str):
    clone = pytypes.FunctionType(func.__code__, scope, func.__name__, func.__defaults__, func.__closure__)
    clone.__qualname__ = qualname
    clone.__module__ = func.__module__
    clone.__doc__ = func.__doc__
    return clone


def _law_dispatcher(user_kinds: tuple[int, ...]):
    """The law dispatcher of a variant: the built-ins of :func:`.laws.apply_law`
    and the registered user laws of ``user_kinds``, each compiled from its source."""
    if not user_kinds:
        return _apply_law, ()
    scope = {"_builtin": _apply_law}
    lines = ["def apply_law(kind, p, cs, x, zr, u_old):"]
    files = set()
    for k in user_kinds:
        spec = law_spec(k)
        before = set(_COMPILED)
        scope[f"_u{k}"] = compiled(spec.func)
        files.update(os.path.abspath(f.__code__.co_filename) for f in set(_COMPILED) - before)
        files.add(os.path.abspath(spec.func.__code__.co_filename))
        lines.append(f"    if kind == {k}:\n        return 1.0 * _u{k}(p, cs, x, zr, u_old)")
    lines.append("    return _builtin(kind, p, cs, x, zr, u_old)")
    exec("\n".join(lines) + "\n", scope)  # noqa: S102 - generated here from the law table
    return numba.njit(fastmath=False, error_model="numpy")(scope["apply_law"]), tuple(sorted(files))


def _variant_kernel(has_fed: bool, has_ou: bool, has_force: bool, user_kinds: tuple[int, ...],
                    constant_flags: bool = False):
    """The compiled chunk kernel specialised on the batch's features.

    ``_group_chunk`` and ``_chunk_kernel`` are rebuilt from their code objects
    with the features as global constants (LLVM drops the code of an absent
    one) and the law dispatcher of the user laws present. Each variant has its
    own qualified name, hence its own disk-cache entry, stamped with the
    shared sources and its user laws' source files.
    """
    laws_key = tuple((k, law_spec(k).name, law_spec(k).func.__module__, law_spec(k).func.__qualname__,
                      id(law_spec(k).func)) for k in user_kinds)
    key = (bool(has_fed), bool(has_ou), bool(has_force), bool(constant_flags), laws_key)
    if key in _VARIANTS:
        return _VARIANTS[key]
    stable = repr((key[:4], [lk[:4] for lk in laws_key]))
    tag = ("f" if has_fed else "") + ("o" if has_ou else "") + ("r" if has_force else "") \
        + ("c" if constant_flags else "")
    tag = f"{tag or 'x'}_{hashlib.sha256(stable.encode()).hexdigest()[:12]}"
    apply, files = _law_dispatcher(user_kinds)
    gscope = dict(_group_chunk.__globals__)
    gscope.update(_HAS_FED=bool(has_fed), _HAS_OU=bool(has_ou), _HAS_FORCE=bool(has_force),
                  _apply_law=apply)
    if constant_flags:
        # Every scenario has the damper, the real actuator, the current reading.
        gscope.update(_ud_lanes=_one_flags, _flag_lanes=_zero_flags)
    group = numba.njit(fastmath=False, error_model="numpy", nogil=True)(
        _clone(_group_chunk, gscope, f"_group_chunk_{tag}"))
    cscope = dict(_chunk_kernel.__globals__)
    cscope["_group_chunk"] = group
    qualname = f"_chunk_kernel_{tag}"
    _VARIANT_FILES[qualname] = files
    kern = numba.njit(parallel=True, cache=True, fastmath=False, error_model="numpy", nogil=True)(
        _clone(_chunk_kernel, cscope, qualname))
    _VARIANTS[key] = kern
    return kern


def _rows(a: np.ndarray) -> np.ndarray:
    """(L, n) engine layout -> (n, L) C-contiguous, one scenario per row."""
    return np.ascontiguousarray(a.T)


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


def step_chunk_numba(k0, k1, n_steps, Z, grid, metrics_start_step, b, st, rec_x, rec) -> None:
    """Compiled drop-in for :func:`.engine.step_chunk_numpy` (same arguments, same effect).

    Advances plant steps ``k0 .. k1-1`` (recording step ``n_steps`` without
    stepping) for every scenario of the batch ``b``, in parallel over lane
    groups scheduled dynamically (one group at a time to whichever thread is
    free), mutating ``st`` and the record arrays ``rec_x``, ``rec`` (None for
    metrics only) in place. The filtered-noise roads (``st.road.road_ou``) are
    stepped inside the kernel; ``Z`` holds the driver-fed roads only.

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
    plan = st.road
    if (plan.n_fed == 0 and not np.any(b.force_reading > 0) and np.all(b.uses_damper == 1.0)
            and not np.any(b.ideal > 0)):
        # The Monte Carlo case: filtered-noise roads only, the damper, the real
        # actuator and the current reading in every scenario.
        kern = _variant_kernel(False, True, False, user_kinds, constant_flags=True)
    else:
        # Everything else shares one general variant (each variant costs a compile).
        kern = _variant_kernel(True, True, True, user_kinds)
    cs = _rows(st.cs)
    st.x = np.ascontiguousarray(st.x, dtype=np.float64)
    # Never more threads than lane groups: waking an idle worker for a lone group
    # costs a scheduler tick (4 ms) on a loaded machine, as much as the chunk's work.
    threads = numba.get_num_threads()
    use = max(1, min(threads, -(-b.n // LANES)))
    if use != threads:
        numba.set_num_threads(use)
    try:
        with numba.parallel_chunksize(1):
            _call_kernel(kern, k0, k1, n_steps, Z, grid, metrics_start_step, b, st, cs, do_record,
                         rec_x, rec)
    finally:
        if use != threads:
            numba.set_num_threads(threads)
    st.cs[...] = cs.T


#: The engine runs every filtered-noise road inside this stepper.
step_chunk_numba.steps_filtered_roads = True


def _call_kernel(kern, k0, k1, n_steps, Z, grid, metrics_start_step, b, st, cs, do_record, rec_x, rec):
    plan = st.road
    kern(int(k0), int(k1), int(n_steps), np.ascontiguousarray(Z, dtype=np.float64),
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
         st.diverged_at, st.acc, np.ascontiguousarray(b.profile, dtype=np.float64),
         do_record, rec_x, rec, plan.zcol, plan.road_ou, plan.ou_phi, plan.ou_sigma, plan.ou_base,
         st.ou_z, st.metric.wk, st.metric.static_load, st.metric.settle_start, float(st.metric.rel_band))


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
    from .engine import run
    from .scenario import Scenario

    from ..roads import Eq22Road
    sc = [Scenario(controller=make_controller("dd_smc"), road=Eq22Road())]
    kern = _variant_kernel(False, True, False, (), constant_flags=True)
    already = bool(kern.signatures)
    t0 = time.perf_counter()
    run(sc, t_end=2e-3, dt=1e-4, control_dt=1e-3, record=False, stepper=step_chunk_numba,
        engine_name="numba")
    seconds = time.perf_counter() - t0
    stats = kern.stats
    hits = sum(stats.cache_hits.values())
    misses = sum(stats.cache_misses.values())
    cache_hit = hits > 0 and not already
    try:
        layer = numba.threading_layer()
    except ValueError:  # pragma: no cover - no parallel region ran
        layer = "unknown"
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
