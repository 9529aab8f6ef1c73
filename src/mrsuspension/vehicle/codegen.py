"""Straight-line code for the compiled kernel, traced from the elementwise physics.

:func:`.physics.vehicle_rk4` loops over corners and body coordinates and passes
small arrays between functions. That is the readable form the numpy reference
runs on batch rows; compiled per scenario it keeps every value in memory and
runs about ten times slower than register code. :func:`rk4_source` therefore
*traces* the same function once per vehicle kind: it runs it with
:class:`Sym` values, whose arithmetic, comparisons, the package's tanh
(:func:`mrsuspension.mathfn.tanh`, emitted as ``_tanh(...)``) and ``np.tanh``/``np.sign``/
``np.abs``/``np.maximum``/``np.minimum`` record one assignment each, and
emits the recorded tape as one straight-line Python function
``rk4(x, h, applied, fd, zr0, zrm, zr1, P, xn, f1, d0, tl)`` for numba
(``tl`` (3 nc,): per corner the tyre load, the linear tyre load and the stops'
force of the first stage, at the step's start: what the running metrics read,
computed once). The loops
unroll, the array traffic disappears, and every floating-point operation is
the one the numpy path performs, in the same order (identical sub-expressions
are computed once; ``x * 1.0``, ``x + 0.0`` and ``0.0 * x`` of the traced
constants are folded, which is exact for finite values).

``P`` is the scenario's flat parameter vector in :func:`param_layout` order.

The kernel's step is the plant with every corner's tyre contact, tyre damping
and travel stops (``contact=True``: those rows of the corners' plant vectors
are read from ``P``); with a linear undamped tyre and no stops its arithmetic
gives the linear step's numbers exactly (the blends multiply by exact 0 and 1).
The tyre and stop forces are emitted as calls of
:func:`mrsuspension.dynamics.tire_force` and
:func:`~mrsuspension.dynamics.stop_force` (``_tire_force(...)``,
``_stop_force(...)``, the corner's plant vector as a tuple), compiled once
from their own source: the same operations as inlined, at about a fifth less
compile time of the full car's kernel. ``contact=False`` traces the linear
corner of Eq. 3 alone (those rows as the constants of a linear undamped tyre
without stops, which fold away: the linear step operation for operation), for
checks. ``force=True`` traces the force reading of Eq. 3 as well (each corner's
flag from ``P``, the delayed force magnitudes from ``fd``); without it the flags
are the constant 0 and ``fd`` is not read, so the current reading's step is the
one it always was. Assignments whose value nothing uses are dropped from the
emitted code.
"""
from __future__ import annotations

import re

import numpy as np

from ..dynamics import PLANT_FIELDS
from . import physics

__all__ = ["Sym", "rk4_source", "param_layout", "pack_params"]


class _Tape:
    def __init__(self):
        self.lines: list[str] = []
        self.memo: dict = {}
        self.count = 0

    def emit(self, key, expr: str) -> "Sym":
        if key in self.memo:
            return self.memo[key]
        name = f"t{self.count}"
        self.count += 1
        self.lines.append(f"    {name} = {expr}")
        s = Sym(name, self)
        self.memo[key] = s
        return s


def _name(v) -> str:
    if isinstance(v, Sym):
        return v.name
    return repr(float(v))


def _is(v, c: float) -> bool:
    return not isinstance(v, Sym) and float(v) == c


class Sym:
    """A traced float: every operation appends one assignment to its tape."""

    __array_priority__ = 1000

    def __init__(self, name: str, tape: _Tape):
        self.name = name
        self.tape = tape

    # -- arithmetic ------------------------------------------------------
    def _bin(self, op: str, a, b):
        if isinstance(a, (bool, np.bool_)):
            a = float(a)
        if isinstance(b, (bool, np.bool_)):
            b = float(b)
        if op == "*":
            if _is(a, 1.0):
                return b
            if _is(b, 1.0):
                return a
            if _is(a, 0.0) or _is(b, 0.0):
                return 0.0
        if op == "+":
            if _is(a, 0.0):
                return b
            if _is(b, 0.0):
                return a
        if op == "-" and _is(b, 0.0):
            return a
        if not isinstance(a, Sym) and not isinstance(b, Sym):
            return {"+": a + b, "-": a - b, "*": a * b, "/": a / b}[op]
        return self.tape.emit((op, _name(a), _name(b)), f"{_name(a)} {op} {_name(b)}")

    def __add__(self, o):
        return self._bin("+", self, o)

    def __radd__(self, o):
        return self._bin("+", o, self)

    def __sub__(self, o):
        return self._bin("-", self, o)

    def __rsub__(self, o):
        return self._bin("-", o, self)

    def __mul__(self, o):
        return self._bin("*", self, o)

    def __rmul__(self, o):
        return self._bin("*", o, self)

    def __truediv__(self, o):
        return self._bin("/", self, o)

    def __rtruediv__(self, o):
        return self._bin("/", o, self)

    def __neg__(self):
        return self.tape.emit(("neg", self.name), f"-{self.name}")

    def mrs_tanh(self):
        # The package's tanh (mrsuspension.mathfn.tanh): one call of it in the emitted code.
        return self.tape.emit(("tanh", self.name), f"_tanh({self.name})")

    # -- comparisons: 1.0 / 0.0 as in float arithmetic on a bool ------------
    def _cmp(self, op: str, o):
        # Written as the comparison itself: on the kernel's lanes it is already 1.0 / 0.0 per
        # lane (mrsuspension.engine.lanes), which is what a bool gives in float arithmetic.
        return self.tape.emit((op, self.name, _name(o)), f"({self.name} {op} {_name(o)}) * 1.0")

    def __ge__(self, o):
        return self._cmp(">=", o)

    def __gt__(self, o):
        return self._cmp(">", o)

    def __le__(self, o):
        return self._cmp("<=", o)

    def __lt__(self, o):
        return self._cmp("<", o)

    def __bool__(self):
        raise TypeError("a traced value has no truth value: the physics must stay branch-free")

    # -- numpy functions -------------------------------------------------
    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        if method != "__call__" or kwargs:
            return NotImplemented
        one = {np.tanh: "np.tanh", np.sign: "np.sign", np.abs: "np.abs", np.negative: None}
        if ufunc in one and len(inputs) == 1:
            if ufunc is np.negative:
                return -inputs[0]
            return self.tape.emit((one[ufunc], _name(inputs[0])), f"{one[ufunc]}({_name(inputs[0])})")
        two = {np.maximum: "np.maximum", np.minimum: "np.minimum"}
        if ufunc in two and len(inputs) == 2:
            a, b = inputs
            return self.tape.emit((two[ufunc], _name(a), _name(b)), f"{two[ufunc]}({_name(a)}, {_name(b)})")
        arith = {np.add: "+", np.subtract: "-", np.multiply: "*", np.true_divide: "/"}
        if ufunc in arith and len(inputs) == 2:
            return self._bin(arith[ufunc], *inputs)
        cmp = {np.greater_equal: ">=", np.greater: ">", np.less_equal: "<=", np.less: "<"}
        if ufunc in cmp and len(inputs) == 2:
            a, b = inputs
            if isinstance(a, Sym):
                return a._cmp(cmp[ufunc], b)
            flip = {">=": "<=", ">": "<", "<=": ">=", "<": ">"}[cmp[ufunc]]
            return b._cmp(flip, a)
        return NotImplemented


#: Rows of a corner's plant vector (``PLANT_FIELDS``) the contact variant reads
#: from ``P``: tyre damping, contact flag, static tyre load and the stops. The
#: tyre stiffness is ``cp``'s; the other rows are not read by the tyre and stop forces.
CONTACT_ROWS = tuple(range(PLANT_FIELDS.index("tire_damping"), len(PLANT_FIELDS)))
#: The linear corner's values of those rows: no tyre damping, linear tyre, no
#: stops (1 m free travel, zero stiffness: ``Vehicle.plant_array`` without stops).
_LINEAR_ROWS = {"tire_damping": 0.0, "unilateral": 0.0, "static_tire_load": 0.0,
                "stop_free_compression": 1.0, "stop_free_rebound": 1.0, "stop_stiffness": 0.0,
                "stop_progression": 0.0}


def param_layout(nb: int, nc: int, contact: bool = True, force: bool = False) -> dict:
    """Offsets of the flat parameter vector: T (nc nb), mass (nb), cp (nc 5), pd (nc 8), ud, ideal (nc),
    with ``contact`` pc (nc len(CONTACT_ROWS)): the plant rows :data:`CONTACT_ROWS` of every corner,
    and with ``force`` fr (nc): the corners' force-reading flags."""
    sizes = (("T", nc * nb), ("mass", nb), ("cp", nc * physics.N_CP), ("pd", nc * 8), ("ud", nc), ("ideal", nc))
    if contact:
        sizes += (("pc", nc * len(CONTACT_ROWS)),)
    if force:
        sizes += (("fr", nc),)
    out, off = {}, 0
    for name, size in sizes:
        out[name] = (off, size)
        off += size
    out["size"] = off
    return out


def pack_params(T, mass, cp, pd, ud, ideal, pc=None, fr=None) -> np.ndarray:
    """(n, size) flat parameter vectors from the batch arrays (scenario first); ``pc``
    (n, nc, len(PLANT_FIELDS)) the corners' plant vectors (None: the linear layout,
    ``contact=False``); ``fr`` (n, nc) the force-reading flags (None: ``force=False``)."""
    n = T.shape[0]
    parts = [T, mass, cp, pd, ud, ideal] + ([] if pc is None else [pc[:, :, list(CONTACT_ROWS)]])
    parts += [] if fr is None else [fr]
    return np.ascontiguousarray(np.concatenate([a.reshape(n, -1) for a in parts], axis=1))


_WORD = re.compile(r"[A-Za-z_]\w*")


def _live_lines(lines: list[str], used: set) -> list[str]:
    """The assignments ``name = expr`` that the names in ``used`` depend on, in order."""
    keep = []
    for line in reversed(lines):
        name, expr = line.strip().split(" = ", 1)
        if name in used:
            keep.append(line)
            used.update(_WORD.findall(expr))
    return keep[::-1]


def _pv_text(pv) -> str:
    return "(" + ", ".join(_name(v) for v in pv) + ",)"


def _call_tire(tape):
    """A stand-in for ``tire_force`` while tracing: one call line, its two results indexed."""
    def tire(x, zr, zrd, pv):
        args = f"(({', '.join(_name(v) for v in x)},), {_name(zr)}, {_name(zrd)}, {_pv_text(pv)})"
        t = tape.emit(("tire", args), f"_tire_force{args}")
        return (tape.emit(("[0]", t.name), f"{t.name}[0]"), tape.emit(("[1]", t.name), f"{t.name}[1]"))
    return tire


def _call_stop(tape):
    """A stand-in for ``stop_force`` while tracing: one call line."""
    def stop(defl, pv):
        args = f"({_name(defl)}, {_pv_text(pv)})"
        return tape.emit(("stop", args), f"_stop_force{args}")
    return stop


def rk4_source(nb: int, nc: int, partner, name: str = "rk4", contact: bool = True, force: bool = False,
               lanes: bool = False) -> str:
    """Source of the straight-line RK4 step of a vehicle with ``nb`` body coordinates,
    ``nc`` corners and anti-roll partners ``partner`` (traced from :func:`.physics.vehicle_rk4`);
    ``contact``: with every corner's tyre contact, tyre damping and stops; ``force``: with
    the force reading (module docstring).

    ``lanes``: every array argument (``h`` apart) is a (rows, G) scratch of a lane group
    (:mod:`mrsuspension.engine.lanes`), read as ``_ld(a, row)`` (the lanes of a row,
    :data:`mrsuspension.engine.lanes.load_row`) and written as ``_st(a, row, value)``
    (:func:`mrsuspension.engine.lanes.scratch_store`), so the step advances G scenarios in
    lock-step, each lane rounding as the scalar step does. Otherwise the arrays are one
    scenario's 1-D arrays, read and written by index."""
    tape = _Tape()
    nx = 2 * (nb + nc)
    lay = param_layout(nb, nc, contact, force)
    head = []

    def load(src, k):
        return f"_ld({src}, {k})" if lanes else f"{src}[{k}]"

    def store(dst, k, v):
        return f"    _st({dst}, {k}, {_name(v)})" if lanes else f"    {dst}[{k}] = {_name(v)}"

    def leaves(prefix, count, src):
        out = np.empty(count, dtype=object)
        for k in range(count):
            nm = f"{prefix}{k}"
            head.append(f"    {nm} = {load(src, k)}")
            out[k] = Sym(nm, tape)
        return out

    x = leaves("x", nx, "x")
    applied = leaves("a", nc, "applied")
    fd = leaves("fd", nc, "fd") if force else [0.0] * nc
    zr0 = leaves("za", nc, "zr0")
    zrm = leaves("zb", nc, "zrm")
    zr1 = leaves("zc", nc, "zr1")
    flat = np.empty(lay["size"], dtype=object)
    for k in range(lay["size"]):
        nm = f"p{k}"
        head.append(f"    {nm} = {load('P', k)}")
        flat[k] = Sym(nm, tape)

    def block(key, shape):
        off, size = lay[key]
        return flat[off:off + size].reshape(shape)

    T = block("T", (nc, nb))
    mass = block("mass", (nb,))
    cp = block("cp", (nc, physics.N_CP))
    pd = block("pd", (nc, 8))
    ud = block("ud", (nc,))
    ideal = block("ideal", (nc,))
    fr = block("fr", (nc,)) if force else [0.0] * nc
    # Each corner's plant vector: the tyre stiffness of cp, the contact rows from P
    # (contact variant) or the linear corner's constants; rows nothing reads are 0.
    pc = np.zeros((nc, len(PLANT_FIELDS)), dtype=object)
    rows = block("pc", (nc, len(CONTACT_ROWS))) if contact else None
    for i in range(nc):
        pc[i, PLANT_FIELDS.index("tire_stiffness")] = cp[i, physics.CP_KT]
        for r, row in enumerate(CONTACT_ROWS):
            pc[i, row] = rows[i, r] if contact else _LINEAR_ROWS[PLANT_FIELDS[row]]
    h = Sym("h", tape)
    w = np.empty((5, nx), dtype=object)
    u, fs, f1, xn = (np.empty(k, dtype=object) for k in (nc, nc, nc, nx))
    real = (physics.tire_force, physics.stop_force)
    if contact:
        physics.tire_force, physics.stop_force = _call_tire(tape), _call_stop(tape)
    # The first stage's tyre and stop forces (the first nc calls of each: corner by
    # corner at the step's start) are outputs too.
    first_tire, first_stop = [], []

    def _first(func, into):
        def call(*args):
            out = func(*args)
            if len(into) < nc:
                into.append(out)
            return out
        return call
    physics.tire_force = _first(physics.tire_force, first_tire)
    physics.stop_force = _first(physics.stop_force, first_stop)
    try:
        physics.vehicle_rk4(x, h, applied, fd, zr0, zrm, zr1, T, mass, cp, pc, pd, ud, ideal, fr,
                            np.asarray(partner, dtype=np.int64), nb, nc, w, u, fs, f1, xn)
    finally:
        physics.tire_force, physics.stop_force = real
    tail = ([store("xn", k, xn[k]) for k in range(nx)]
            + [store("f1", k, f1[k]) for k in range(nc)]
            + [store("d0", k, w[0, k]) for k in range(nx)]
            + [store("tl", 3 * i + r, v) for i in range(nc)
               for r, v in enumerate((*first_tire[i], first_stop[i]))])
    used = set()
    for line in tail:
        used.update(_WORD.findall(line.split(", ", 2)[2] if lanes else line.split(" = ", 1)[1]))
    body = _live_lines(head + tape.lines, used)
    lines = [f"def {name}(x, h, applied, fd, zr0, zrm, zr1, P, xn, f1, d0, tl):",
             f'    """RK4 step traced from physics.vehicle_rk4 (nb={nb}, nc={nc}, partner={list(partner)}, '
             f'contact={contact}, force={force})."""',
             *body, *tail]
    return "\n".join(lines) + "\n"
