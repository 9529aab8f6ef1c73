"""Lanes: G scenarios advanced in lock-step through the same shared functions.

One RK4 step with the Sigmoid damper is a chain of four dependent ``tanh``
evaluations, so a scenario alone is latency-bound. The quarter-car kernel
therefore advances a group of :data:`LANES` scenarios in lock-step through
the *same* shared elementwise functions, compiled a second time for
:class:`LanesType`: an LLVM ``<G x double>`` vector on which every operator
is one vector instruction and ``np.sign``/``np.abs``/``np.maximum`` act
lane by lane with the scalar rules, so each lane rounds exactly as the scalar
code does. The damper's tanh is the package's (:mod:`mrsuspension.mathfn`),
written in those operations, so it is vector code too; ``np.tanh`` (a user's
law) calls libm lane by lane. Built with numba's public extension API
(:mod:`numba.extending`: types, data models, intrinsics, typing and lowering) and
llvmlite's IR builder.
"""
from __future__ import annotations

import math
import operator

import numpy as np
from llvmlite import ir as llvmir
from numba import types as nbtypes
from numba.extending import intrinsic, lower_builtin, models, overload, register_jitable, register_model, type_callable

from .._layout import ring_value
from ..mathfn import pow2

from .jit import NJIT

__all__ = ["LANES", "LanesType", "load_row", "row_loader", "store_row", "scratch_store"]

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
    vector selects with numba's scalar NaN rules, the package's tanh
    (:func:`mrsuspension.mathfn.tanh`) is that arithmetic, and ``np.tanh``
    calls the scalar libm tanh lane by lane. Each lane therefore rounds exactly
    as the scalar code (and the numpy reference) does.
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
    one vector instruction (``np.tanh``: G scalar calls)."""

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


# Typing and lowering of the operators on lanes, registered directly
# (numba.extending.type_callable + lower_builtin): one template per operator,
# no Python implementation to compile per signature (an @overload would
# compile a wrapper function for each operand-type pair, which dominated the
# kernel's compile time).
_SCALAR_CLASSES = (nbtypes.Float, nbtypes.Integer, nbtypes.Boolean)


def _register_binary(op) -> None:
    emit = _BINARY.get(op)
    cmp = _COMPARE.get(op)

    @type_callable(op)
    def _type(context):
        def typer(x, y):
            return _lanes_signature(x, y)
        return typer

    def _lower(context, builder, sig, args):
        lt = sig.return_type
        a, b = _operands(context, builder, sig, args, lt.g)
        if cmp is not None:
            return _vector_float(builder, builder.fcmp_ordered(cmp, a, b), lt.g)
        return emit(builder, a, b)

    lower_builtin(op, LanesType, LanesType)(_lower)
    for cls in _SCALAR_CLASSES:
        lower_builtin(op, LanesType, cls)(_lower)
        lower_builtin(op, cls, LanesType)(_lower)


for _op in list(_BINARY) + list(_COMPARE):
    _register_binary(_op)


def _register_unary(fn, emit) -> None:
    @type_callable(fn)
    def _type(context):
        def typer(x):
            return x if isinstance(x, LanesType) else None
        return typer

    @lower_builtin(fn, LanesType)
    def _lower(context, builder, sig, args):
        return emit(context, builder, args[0], sig.args[0].g)


def _emit_neg(context, builder, a, g):
    return builder.fneg(a)


def _emit_abs(context, builder, a, g):
    # |x|: clear the sign bit of each lane (what llvm.fabs does; exact for 0, inf, NaN).
    ity = llvmir.VectorType(llvmir.IntType(64), g)
    mask = llvmir.Constant(ity, [0x7FFFFFFFFFFFFFFF] * g)
    return builder.bitcast(builder.and_(builder.bitcast(a, ity), mask), _vec_type(g))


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


_register_unary(operator.neg, _emit_neg)
_register_unary(np.tanh, _emit_tanh)
_register_unary(np.sign, _emit_sign)
_register_unary(np.abs, _emit_abs)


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


# ---------------------------------------------------------------------------
# Gather / scatter between lanes and the engine's arrays (written out for G = 8)
# ---------------------------------------------------------------------------
if LANES != 8:  # pragma: no cover - the helpers below are written out for 8 lanes
    raise ImportError("lanes.py's gather/scatter helpers are written for LANES = 8")

# Plain functions registered for compiled callers (an overload per helper: no
# Python wrapper, and one compile for every row number, as the row is not
# specialised on as a literal).
_inline = register_jitable(**NJIT)


@_inline
def lanes_indices(base, n):  # pragma: no cover - compiled
    """Scenario index of each lane of the group at ``base`` (pad lanes repeat the last)."""
    last = n - 1
    return (min(base + 0, last), min(base + 1, last), min(base + 2, last), min(base + 3, last), min(base + 4, last), min(base + 5, last), min(base + 6, last), min(base + 7, last),)


@_inline
def gather(a, idx):  # pragma: no cover - compiled
    """Lanes of ``a[idx]``."""
    return _make((a[idx[0]], a[idx[1]], a[idx[2]], a[idx[3]], a[idx[4]], a[idx[5]], a[idx[6]], a[idx[7]],))


@_inline
def gather_index(a, idx):  # pragma: no cover - compiled
    """``a[idx]`` as a tuple (integer arrays)."""
    return (a[idx[0]], a[idx[1]], a[idx[2]], a[idx[3]], a[idx[4]], a[idx[5]], a[idx[6]], a[idx[7]],)


@_inline
def gather_row(a, r, idx):  # pragma: no cover - compiled
    """Lanes of ``a[r, idx]``."""
    return _make((a[r, idx[0]], a[r, idx[1]], a[r, idx[2]], a[r, idx[3]], a[r, idx[4]], a[r, idx[5]], a[r, idx[6]], a[r, idx[7]],))


@_inline
def gather_col(a, c, idx):  # pragma: no cover - compiled
    """Lanes of ``a[idx, c]``."""
    return _make((a[idx[0], c], a[idx[1], c], a[idx[2], c], a[idx[3], c], a[idx[4], c], a[idx[5], c], a[idx[6], c], a[idx[7], c],))


def _row_pointer(context, builder, aryty, ary, r, rty, g):
    """``&a[r, 0]`` of a C-contiguous 2-D float64 array as a ``<g x double>*``."""
    arr = context.make_array(aryty)(context, builder, ary)
    stride0 = builder.extract_value(arr.strides, 0)
    offset = builder.mul(context.cast(builder, r, rty, nbtypes.intp), stride0)
    byte = builder.gep(builder.bitcast(arr.data, llvmir.IntType(8).as_pointer()), [offset])
    return builder.bitcast(byte, _vec_type(g).as_pointer())


def _c_rows(a) -> bool:
    return (isinstance(a, nbtypes.Array) and a.ndim == 2 and a.layout == "C"
            and a.dtype == nbtypes.float64)


_ROW_LOADERS: dict = {}


def row_loader(g: int):
    """The intrinsic ``load(a, r)``: row ``r`` of a C-contiguous (rows, >= g) float64
    array as g lanes, by one vector load of its first g entries (the same values as g
    element loads). One intrinsic per width g (:data:`load_row`: G = :data:`LANES`)."""
    if g in _ROW_LOADERS:
        return _ROW_LOADERS[g]

    @intrinsic
    def load(typingctx, a, r):
        if not (_c_rows(a) and isinstance(r, nbtypes.Integer)):
            return None
        lt = _lanes_type(g)

        def codegen(context, builder, sig, args):
            return builder.load(_row_pointer(context, builder, sig.args[0], args[0], args[1], sig.args[1], g),
                                align=8)

        return lt(a, r), codegen

    _ROW_LOADERS[g] = load
    return load


_load_row = row_loader(LANES)


@intrinsic
def _store_row(typingctx, v, a, r):
    """The lanes of ``v`` (of any width g) into the first g entries of row ``r`` of a
    C-contiguous float64 array: one vector store."""
    if not (isinstance(v, LanesType) and _c_rows(a) and isinstance(r, nbtypes.Integer)):
        return None

    def codegen(context, builder, sig, args):
        builder.store(args[0], _row_pointer(context, builder, sig.args[1], args[1], args[2], sig.args[2], v.g),
                      align=8)
        return context.get_dummy_value()

    return nbtypes.none(v, a, r), codegen


@_inline
def from_scratch(a, r):  # pragma: no cover - compiled
    """Lanes of row ``r`` of a (rows, G) scratch array."""
    return _make((a[r, 0], a[r, 1], a[r, 2], a[r, 3], a[r, 4], a[r, 5], a[r, 6], a[r, 7],))


@_inline
def to_scratch(v, a, r):  # pragma: no cover - compiled
    """Row ``r`` of a (rows, G) scratch array = the lanes of ``v``."""
    a[r, 0] = _lane(v, 0)
    a[r, 1] = _lane(v, 1)
    a[r, 2] = _lane(v, 2)
    a[r, 3] = _lane(v, 3)
    a[r, 4] = _lane(v, 4)
    a[r, 5] = _lane(v, 5)
    a[r, 6] = _lane(v, 6)
    a[r, 7] = _lane(v, 7)


#: One vector load / store of a C-contiguous scratch row (the vehicle kernel's RK4 step:
#: its straight-line code's loads and stores then compile about a third faster than as
#: G element loads and inserts; the quarter car's kernel, whose scratches LLVM keeps in
#: registers through the element form, ran 5-10 % slower with them, so it keeps that form).
load_row = _load_row
store_row = _store_row


def scratch_store(a, r, v):
    """Row ``r`` of a (rows, G) C-contiguous scratch array = the lanes of ``v`` (a number:
    in every lane), by one vector store (:data:`store_row`).

    The store of a lane group's straight-line code (:func:`mrsuspension.vehicle.codegen.rk4_source`
    with ``lanes``), whose traced values are lanes or, where the trace folded them, constants.
    """
    if isinstance(v, (int, float)):
        a[r, :] = v
    else:  # pragma: no cover - lanes exist in compiled code only
        raise TypeError("scratch_store: lanes are compiled values")


@overload(scratch_store, jit_options=NJIT)
def _scratch_store(a, r, v):
    if isinstance(v, LanesType):
        return lambda a, r, v: _store_row(v, a, r)
    if isinstance(v, _NUMERIC):
        def fill(a, r, v):
            for lane in range(a.shape[1]):
                a[r, lane] = v
        return fill
    return None


@_inline
def constant(v):  # pragma: no cover - compiled
    """``v`` in every lane."""
    return _vconstant(v, LANES)


select = _select
any_positive = _any_positive


@intrinsic
def _pow2_lanes(typingctx, k):
    """2^k of each lane (integer-valued, 0 <= k < 1023; 1.0 for NaN): the exponent field
    (k + 1023) << 52, exact as numpy's ldexp."""
    if not isinstance(k, LanesType):
        return None

    def codegen(context, builder, sig, args):
        g = k.g
        ity = llvmir.VectorType(llvmir.IntType(64), g)
        ordered = builder.fcmp_ordered("ord", args[0], args[0])
        kk = builder.select(ordered, args[0], _vec_const(g, 0.0))
        bits = builder.shl(builder.add(builder.fptosi(kk, ity), llvmir.Constant(ity, [1023] * g)),
                           llvmir.Constant(ity, [52] * g))
        return builder.bitcast(bits, _vec_type(g))

    return k(k), codegen


@overload(pow2, jit_options=NJIT)
def _pow2_overload(k):
    if isinstance(k, LanesType):
        return lambda k: _pow2_lanes(k)
    return None


@overload(ring_value, jit_options=NJIT)
def _ring_value_lanes(ring, r):
    # A lane group's (rows, G) scratch of rings: the lanes of row r (1-D rings: engine.jit).
    if isinstance(ring, nbtypes.Array) and ring.ndim == 2:
        return lambda ring, r: from_scratch(ring, r)
    return None
