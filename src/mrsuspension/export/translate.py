"""A small translator from the package's elementwise Python functions to C99.

The laws (:mod:`mrsuspension.control.laws`), the damper model
(:mod:`mrsuspension.damper`), the actuator lag, the observer
(:mod:`mrsuspension.estimation.observer`) and the runtime step
(:mod:`mrsuspension.runtime.runtime`) are written in a restricted subset of
Python so that one source runs on numpy rows and on numba scalars. This module
reads that source (``inspect.getsource`` + ``ast``) and writes C with the same
operations in the same order, so the C export follows the code that runs and
is never written by hand beside it.

The subset
----------
* scalar arithmetic ``+ - * / // % **`` (integer exponents 2-4), unary minus,
  single comparisons (giving 1.0 / 0.0, as numpy booleans multiply);
* ``np.tanh``, ``np.exp``, ``np.abs``/``abs`` (``fabs``), ``np.sign``,
  the package's :func:`mrsuspension.mathfn.tanh` (its arithmetic form, translated),
  ``np.minimum``/``np.maximum``/``min``/``max``, ``float``, ``int``;
* indexing of array arguments (``p[off + 1]``), writes ``cs[0] = ...``;
* tuples as small local arrays, functions returning tuples (an out-array
  argument in C), tuple unpacking;
* ``for i in range(...)`` loops, ``if`` statements, ``a if c else b``;
* module-level numbers, integer dicts and tuples (``laws.SMC_LAYOUT["phi"]``)
  folded to literals at translation time; an ``if`` whose test folds (such as
  ``kind == KIND_SMC`` with a constant ``kind``) keeps only its branch;
* slices ``p[a:b]`` of arrays (a pointer into the array);
* calls to other Python functions (the package's or a user's registered law),
  translated recursively (each signature of array/scalar/constant arguments once).

Anything else raises :class:`TranslationError` naming the function and line.
The only C library functions emitted are ``tanh``, ``exp``, ``fabs`` and ``ldexp``
(in ``mrs_pow2``, exact).
"""
from __future__ import annotations

import ast
import builtins
import inspect
import math
import re
import textwrap
import types
from dataclasses import dataclass, field

import numpy as np

from ..errors import MrSuspensionError
from ..mathfn import pow2, tanh, tanh_arithmetic

__all__ = ["TranslationError", "Translator", "C_HELPERS", "LIBM_ALLOWED"]

#: The C library functions the generated code may call.
LIBM_ALLOWED = ("tanh", "exp", "fabs", "ldexp")

_PACKAGE = __name__.split(".")[0]

C_HELPERS = """\
static inline double mrs_min(double a, double b) { return a < b ? a : b; }
static inline double mrs_max(double a, double b) { return a > b ? a : b; }
static inline double mrs_sign(double a) { return a > 0.0 ? 1.0 : (a < 0.0 ? -1.0 : a); }
/* 2^k for integer-valued k in [0, 1023), exact; 1.0 for NaN (mrsuspension.mathfn.pow2). */
static inline double mrs_pow2(double k) { return k == k ? ldexp(1.0, (int)k) : 1.0; }
static inline double mrs_floor(double a) {
    double t = (double)(long long)a;
    return t > a ? t - 1.0 : t;
}
/* Python's float %: a - b floor(a / b) (exact for the integer-valued counters used here). */
static inline double mrs_fmod(double a, double b) { return a - b * mrs_floor(a / b); }
static inline int mrs_imod(int a, int b) { int r = a % b; return (r != 0 && ((r < 0) != (b < 0))) ? r + b : r; }
static inline int mrs_ifloordiv(int a, int b) { int q = a / b; return (q * b != a && ((a < 0) != (b < 0))) ? q - 1 : q; }
"""

_C_KEYWORDS = {"auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
               "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
               "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch",
               "typedef", "union", "unsigned", "void", "volatile", "while", "main"}


class TranslationError(MrSuspensionError, ValueError):
    """A function uses Python outside the translatable subset."""


# ---------------------------------------------------------------- values
@dataclass
class Num:
    """A C scalar expression."""
    code: str
    is_int: bool = False


@dataclass
class Arr:
    """A C array (pointer or local array) expression."""
    code: str
    length: int | None = None


@dataclass
class Py:
    """A value known at translation time."""
    value: object


def _literal(v) -> Num:
    if isinstance(v, (bool, np.bool_)):
        return Num("1.0" if v else "0.0")
    if isinstance(v, (int, np.integer)):
        iv = int(v)
        return Num(str(iv) if iv >= 0 else f"({iv})", is_int=True)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if not math.isfinite(f):
            raise TranslationError(f"non-finite constant {f!r} cannot be written as a C literal")
        s = repr(f)
        if "." not in s and "e" not in s:
            s += ".0"
        return Num(s if f >= 0 and not s.startswith("-") else f"({s})")
    raise TranslationError(f"constant {v!r} of type {type(v).__name__} is not a number")


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating, bool, np.bool_))


@dataclass
class CFunction:
    name: str
    params: list
    ret: object          # None (void), "double", or int (tuple length)
    body: list = field(default_factory=list)
    source: str = ""

    def signature(self) -> str:
        ps = list(self.params)
        if isinstance(self.ret, int):
            ps.append("double *mrs_ret")
        rt = "double" if self.ret == "double" else "void"
        return f"static {rt} {self.name}({', '.join(ps) or 'void'})"


_NP_CALLS = {
    "tanh": ("tanh", 1), "exp": ("exp", 1), "abs": ("fabs", 1), "absolute": ("fabs", 1),
    "fabs": ("fabs", 1), "sign": ("mrs_sign", 1), "minimum": ("mrs_min", 2), "maximum": ("mrs_max", 2),
}
_BUILTIN_CALLS = {"abs": ("fabs", 1), "min": ("mrs_min", 2), "max": ("mrs_max", 2)}
#: Package functions that dispatch on their argument's type in Python: C translates
#: the arithmetic form they run on numbers (the form numba compiles).
_ARITHMETIC_FORM = {tanh: tanh_arithmetic}
#: Package functions with a C helper of their own (:data:`C_HELPERS`).
_PACKAGE_CALLS = {pow2: ("mrs_pow2", 1)}


class Translator:
    """Translate elementwise functions (and what they call) to C.

    Use :meth:`entry` for each top-level function, then :meth:`source` for the
    C text of every function reached, callees first.
    """

    def __init__(self, prefix: str = "mrs_"):
        self.prefix = prefix
        self._done: dict = {}
        self._order: list[CFunction] = []
        self._names: set = set()

    # -- public ------------------------------------------------------------
    def entry(self, func, kinds: list) -> CFunction:
        """Translate ``func`` with arguments of ``kinds`` ("array", "scalar" or
        ``("const", value)``); returns its C function."""
        sig = []
        for k in kinds:
            if k == "array":
                sig.append(("a", None))
            elif k == "scalar":
                sig.append(("s", None))
            elif isinstance(k, tuple) and k[0] == "const":
                sig.append(("c", k[1]))
            else:
                raise ValueError(f"unknown argument kind {k!r}")
        return self._function(func, tuple(sig))

    def source(self) -> str:
        parts = []
        for f in self._order:
            parts.append(f"/* {f.source} */\n{f.signature()}\n{{\n" + "\n".join(f.body) + "\n}\n")
        return "\n".join(parts)

    # -- functions ---------------------------------------------------------
    def _unique(self, base: str) -> str:
        name = f"{self.prefix}{base}"
        k = 2
        while name in self._names:
            name = f"{self.prefix}{base}_{k}"
            k += 1
        self._names.add(name)
        return name

    def _function(self, func, sig: tuple) -> CFunction:
        if not isinstance(func, types.FunctionType):
            raise TranslationError(f"{func!r} is not a plain Python function")
        key = (func.__code__, id(func.__globals__), sig)
        if key in self._done:
            return self._done[key]
        try:
            src = textwrap.dedent(inspect.getsource(func))
        except (OSError, TypeError) as exc:
            raise TranslationError(f"no source for {func.__qualname__}: {exc}") from None
        tree = ast.parse(src)
        fdef = tree.body[0]
        if not isinstance(fdef, ast.FunctionDef):
            raise TranslationError(f"{func.__qualname__} is not a def")
        args = fdef.args
        if args.vararg or args.kwarg or args.kwonlyargs or args.defaults:
            raise TranslationError(f"{func.__qualname__}: only plain positional parameters are translatable")
        names = [a.arg for a in args.args]
        if len(names) != len(sig):
            raise TranslationError(f"{func.__qualname__} takes {len(names)} arguments, got {len(sig)}")
        ctx = _Context(self, func, fdef)
        params = []
        for name, (kind, value) in zip(names, sig):
            cname = ctx.cname(name)
            if kind == "a":
                ctx.env[name] = Arr(cname)
                params.append(f"double *{cname}")
            elif kind == "s":
                ctx.env[name] = Num(cname)
                params.append(f"double {cname}")
            else:
                ctx.env[name] = Py(value)
        cf = CFunction(self._unique(func.__name__), params, None,
                       source=f"{func.__module__}.{func.__qualname__}")
        self._done[key] = cf       # recursion guard (recursive laws are not translatable anyway)
        ctx.cf = cf
        body = ctx.block(fdef.body, 1)
        decl = ctx.declarations()
        # Python locals written but never read (e.g. an unpacked value a caller ignores)
        # would warn in C (-Wunused-but-set-variable); mark them used.
        text = "\n".join(body)
        unused = [n for n in ctx.scalars
                  if not re.search(rf"\b{re.escape(n)}\b(?!\s*=[^=])", text)]
        pnames = [pr.split()[-1].lstrip("*") for pr in params]
        unused += [n for n in pnames if not re.search(rf"\b{re.escape(n)}\b", text)]
        cf.body = decl + [f"    (void){n};" for n in unused] + body
        self._order.append(cf)
        return cf

    def call(self, func, values: list, node, ctx) -> tuple[CFunction, list[str]]:
        """Translate a call's callee for its argument values; returns (function, C args)."""
        # Parameters used in if/for tests of the callee are specialised on constant values.
        try:
            fdef = ast.parse(textwrap.dedent(inspect.getsource(func))).body[0]
        except (OSError, TypeError, SyntaxError) as exc:
            raise TranslationError(f"no source for {getattr(func, '__qualname__', func)}: {exc}") from None
        tested = _names_in_tests(fdef)
        pnames = [a.arg for a in fdef.args.args]
        sig, cargs = [], []
        for pname, v in zip(pnames, values):
            if isinstance(v, Py) and (pname in tested or not _is_number(v.value)):
                if isinstance(v.value, (dict, tuple, list)) and not _hashable(v.value):
                    raise TranslationError(ctx.where(node, "a dict/tuple argument must hold numbers"))
                sig.append(("c", _freeze(v.value)))
            elif isinstance(v, Arr):
                sig.append(("a", None))
                cargs.append(v.code)
            else:
                n = v if isinstance(v, Num) else _literal(v.value)
                sig.append(("s", None))
                cargs.append(n.code)
        if len(pnames) != len(values):
            raise TranslationError(ctx.where(node, f"{func.__name__} takes {len(pnames)} arguments"))
        cf = self._function(func, tuple(sig))
        return cf, cargs


def _translatable_module(fn) -> bool:
    """Functions of this package and of users' modules are translated; numpy's
    and the standard library's are not (they are handled as calls, or refused)."""
    mod = (fn.__module__ or "").split(".")[0]
    return mod not in ("numpy", "builtins", "math", "scipy") and mod not in _STDLIB


_STDLIB = {"functools", "itertools", "operator", "typing", "collections", "abc", "inspect"}


def _hashable(v) -> bool:
    try:
        hash(_freeze(v))
        return True
    except TypeError:
        return False


def _freeze(v):
    if isinstance(v, dict):
        return tuple(sorted(v.items()))
    if isinstance(v, list):
        return tuple(v)
    return v


def _names_in_tests(fdef) -> set:
    out = set()
    for node in ast.walk(fdef):
        tests = []
        if isinstance(node, (ast.If, ast.IfExp, ast.While)):
            tests.append(node.test)
        if isinstance(node, ast.For):
            tests.append(node.iter)
        for t in tests:
            out |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
    return out


def _assign_counts(fdef) -> dict:
    counts: dict = {}
    for node in ast.walk(fdef):
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AugAssign):
            targets = [node.target]
        elif isinstance(node, ast.For):
            targets = [node.target]
        for t in targets:
            for n in ast.walk(t):
                if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
                    counts[n.id] = counts.get(n.id, 0) + (2 if isinstance(node, (ast.AugAssign, ast.For)) else 1)
    return counts


class _Context:
    """Translation state of one function body."""

    def __init__(self, tr: Translator, func, fdef):
        self.tr = tr
        self.func = func
        self.fdef = fdef
        self.env: dict = {}
        self.scalars: dict = {}     # C name -> declared
        self.arrays: dict = {}      # C name -> length
        self.counts = _assign_counts(fdef)
        self.tmp = 0
        self.cf = None
        self.pre: list[str] = []    # statements the current statement needs first
        self.ind = "    "
        self.nesting = 0            # inside a loop or a run-time if
        self.rets: set = set()

    def where(self, node, msg: str) -> str:
        line = self.func.__code__.co_firstlineno + getattr(node, "lineno", 1) - 1
        return f"{self.func.__module__}.{self.func.__qualname__} (line {line}): {msg}"

    def cname(self, name: str) -> str:
        return name + "_" if name in _C_KEYWORDS or name.startswith("mrs_") else name

    def temp(self, length: int | None = None) -> str:
        self.tmp += 1
        name = f"mrs_t{self.tmp}"
        if length is None:
            self.scalars[name] = True
        else:
            self.arrays[name] = length
        return name

    def declarations(self) -> list[str]:
        out = []
        if self.scalars:
            out.append("    double " + ", ".join(self.scalars) + ";")
        for n, length in self.arrays.items():
            out.append(f"    double {n}[{length}];")
        return out

    def lookup(self, name: str, node):
        if name in self.env:
            return self.env[name]
        g = self.func.__globals__
        if name in g:
            return Py(g[name])
        if hasattr(builtins, name):
            return Py(getattr(builtins, name))
        raise TranslationError(self.where(node, f"unknown name {name!r}"))

    # -- statements ------------------------------------------------------------
    def block(self, stmts, depth: int) -> list[str]:
        out: list[str] = []
        for st in stmts:
            saved_pre, saved_ind = self.pre, self.ind
            self.pre, self.ind = [], "    " * depth
            lines, returns = self.stmt(st, depth)
            out.extend(self.pre)
            out.extend(lines)
            self.pre, self.ind = saved_pre, saved_ind
            if returns:
                break
        return out

    def stmt(self, st, depth: int) -> tuple[list[str], bool]:
        ind = self.ind
        if isinstance(st, ast.Expr):
            if isinstance(st.value, ast.Constant):
                return [], False            # docstring
            if isinstance(st.value, ast.Call):
                v = self.expr(st.value)
                if isinstance(v, Num):
                    return [f"{ind}{v.code};"], False
                return [], False
            raise TranslationError(self.where(st, "expression statement is not a call"))
        if isinstance(st, ast.Pass):
            return [], False
        if isinstance(st, ast.Return):
            return self.ret(st, ind), True
        if isinstance(st, ast.Assign):
            if len(st.targets) != 1:
                raise TranslationError(self.where(st, "chained assignment"))
            return self.assign(st.targets[0], st.value, ind, st), False
        if isinstance(st, ast.AugAssign):
            binop = ast.copy_location(ast.BinOp(left=_load(st.target), op=st.op, right=st.value), st)
            return self.assign(st.target, binop, ind, st, aug=True), False
        if isinstance(st, ast.If):
            test = self.expr(st.test)
            if isinstance(test, Py):
                branch = st.body if test.value else st.orelse
                return self.block(branch, depth), _always_returns(branch)
            t = self.num(test, st.test)
            self.nesting += 1
            lines = [f"{ind}if (({t.code}) != 0) {{"] + self.block(st.body, depth + 1)
            if st.orelse:
                lines += [f"{ind}}} else {{"] + self.block(st.orelse, depth + 1)
            self.nesting -= 1
            lines.append(f"{ind}}}")
            return lines, _always_returns(st.body) and _always_returns(st.orelse)
        if isinstance(st, ast.For):
            return self.loop(st, depth), False
        raise TranslationError(self.where(st, f"{type(st).__name__} statements are not translatable"))

    def loop(self, st, depth: int) -> list[str]:
        ind = self.ind
        if st.orelse or not isinstance(st.target, ast.Name):
            raise TranslationError(self.where(st, "only `for NAME in range(...)` loops"))
        it = st.iter
        if not (isinstance(it, ast.Call) and isinstance(it.func, ast.Name) and it.func.id == "range"
                and 1 <= len(it.args) <= 2 and not it.keywords):
            raise TranslationError(self.where(st, "only `for NAME in range(...)` loops"))
        bounds = [self.num(self.expr(a), a) for a in it.args]
        lo, hi = (Num("0", True), bounds[0]) if len(bounds) == 1 else bounds
        var = self.cname(st.target.id)
        saved = self.env.get(st.target.id)
        self.env[st.target.id] = Num(var, is_int=True)
        self.nesting += 1
        body = self.block(st.body, depth + 1)
        self.nesting -= 1
        if saved is None:
            self.env.pop(st.target.id)
        else:
            self.env[st.target.id] = saved
        return [f"{ind}for (int {var} = {lo.code}; {var} < {hi.code}; ++{var}) {{"] + body + [f"{ind}}}"]

    def _set_ret(self, kind, node) -> None:
        if self.rets and kind not in self.rets:
            raise TranslationError(self.where(node, f"mixed return kinds ({self.rets} and {kind!r})"))
        self.rets.add(kind)
        self.cf.ret = kind

    def ret(self, st, ind: str) -> list[str]:
        v = st.value
        if v is None:
            self._set_ret(None, st)
            return [f"{ind}return;"]
        if isinstance(v, ast.Tuple):
            vals = [self.num(self.expr(e), e) for e in v.elts]
            self._set_ret(len(vals), st)
            lines, tmps = [], []
            for val in vals:
                t = self.temp()
                lines.append(f"{ind}{t} = {val.code};")
                tmps.append(t)
            lines += [f"{ind}mrs_ret[{i}] = {t};" for i, t in enumerate(tmps)]
            return lines + [f"{ind}return;"]
        val = self.expr(v)
        if isinstance(val, Arr):
            if val.length is None:
                raise TranslationError(self.where(st, "returning an array of unknown length"))
            self._set_ret(val.length, st)
            return [f"{ind}mrs_ret[{i}] = {val.code}[{i}];" for i in range(val.length)] + [f"{ind}return;"]
        self._set_ret("double", st)
        return [f"{ind}return {self.num(val, v).code};"]

    def assign(self, target, value, ind, node, aug: bool = False) -> list[str]:
        if isinstance(target, ast.Subscript):
            base = self.expr(target.value)
            if not isinstance(base, Arr):
                raise TranslationError(self.where(node, "assignment into a non-array"))
            idx = self.index(target.slice)
            val = self.num(self.expr(value), value)
            return [f"{ind}{base.code}[{idx}] = {val.code};"]
        if isinstance(target, ast.Tuple):
            if not all(isinstance(e, ast.Name) for e in target.elts):
                raise TranslationError(self.where(node, "only names in tuple targets"))
            n = len(target.elts)
            lines = []
            if isinstance(value, ast.Tuple):
                if len(value.elts) != n:
                    raise TranslationError(self.where(node, "tuple lengths differ"))
                src = []
                for e in value.elts:
                    t = self.temp()
                    lines.append(f"{ind}{t} = {self.num(self.expr(e), e).code};")
                    src.append(t)
            else:
                arr = self.expr(value)
                if not isinstance(arr, Arr) or arr.length != n:
                    raise TranslationError(self.where(node, f"unpacking into {n} names needs a tuple of {n}"))
                src = [f"{arr.code}[{i}]" for i in range(n)]
            for e, s in zip(target.elts, src):
                lines.append(f"{ind}{self.declare_scalar(e.id, node)} = {s};")
            return lines
        if not isinstance(target, ast.Name):
            raise TranslationError(self.where(node, "unsupported assignment target"))
        name = target.id
        if isinstance(value, ast.Tuple):
            vals = [self.num(self.expr(e), e) for e in value.elts]
            t = self.temp(len(vals))
            lines = [f"{ind}{t}[{i}] = {v.code};" for i, v in enumerate(vals)]
            self.bind_array(name, Arr(t, len(vals)), node)
            return lines
        val = self.expr(value)
        if isinstance(val, Py) and self.counts.get(name, 0) == 1 and not aug:
            self.env[name] = val
            return []
        if isinstance(val, Arr):
            self.bind_array(name, val, node)
            return []
        num = self.num(val, value)
        return [f"{ind}{self.declare_scalar(name, node)} = {num.code};"]

    def bind_array(self, name: str, arr: Arr, node) -> None:
        if self.nesting and name in self.env:
            raise TranslationError(self.where(node, f"tuple {name!r} rebound inside a loop or a run-time if"))
        cur = self.env.get(name)
        if isinstance(cur, Num):
            raise TranslationError(self.where(node, f"{name!r} changes from a number to a tuple"))
        self.env[name] = arr

    def declare_scalar(self, name: str, node) -> str:
        cur = self.env.get(name)
        if isinstance(cur, Num) and not cur.is_int:
            return cur.code
        if cur is not None:
            raise TranslationError(self.where(node, f"{name!r} changes kind"))
        c = self.cname(name)
        self.scalars[c] = True
        self.env[name] = Num(c)
        return c

    # -- expressions -------------------------------------------------------------
    def index(self, node) -> str:
        v = self.expr(node)
        if isinstance(v, Py):
            if not isinstance(v.value, (int, np.integer)) or isinstance(v.value, bool):
                raise TranslationError(self.where(node, f"index {v.value!r} is not an integer"))
            return str(int(v.value))
        if isinstance(v, Num):
            return v.code if v.is_int else f"(int)({v.code})"
        raise TranslationError(self.where(node, "array used as an index"))

    def num(self, v, node) -> Num:
        if isinstance(v, Num):
            return v
        if isinstance(v, Py):
            if _is_number(v.value):
                return _literal(v.value)
            raise TranslationError(self.where(node, f"{v.value!r} is not a number"))
        raise TranslationError(self.where(node, "an array where a number is expected"))

    def expr(self, node):
        if isinstance(node, ast.Constant):
            return Py(node.value)
        if isinstance(node, ast.Name):
            return self.lookup(node.id, node)
        if isinstance(node, ast.Attribute):
            base = self.expr(node.value)
            if isinstance(base, Py):
                try:
                    return Py(getattr(base.value, node.attr))
                except AttributeError:
                    raise TranslationError(self.where(node, f"no attribute {node.attr!r}")) from None
            raise TranslationError(self.where(node, "attributes of run-time values"))
        if isinstance(node, ast.Subscript):
            base = self.expr(node.value)
            if isinstance(base, Py):
                key = self.expr(node.slice)
                if not isinstance(key, Py):
                    raise TranslationError(self.where(node, "run-time index into a constant"))
                try:
                    return Py(base.value[key.value])
                except (KeyError, IndexError, TypeError):
                    raise TranslationError(self.where(node, f"bad constant index {key.value!r}")) from None
            if isinstance(base, Arr):
                if isinstance(node.slice, ast.Slice):
                    sl = node.slice
                    if sl.step is not None or sl.lower is None:
                        raise TranslationError(self.where(node, "only slices a[lo:hi] of arrays"))
                    lo = self.index(sl.lower)
                    length = None
                    if sl.upper is not None:
                        lo_v, hi_v = self.expr(sl.lower), self.expr(sl.upper)
                        if isinstance(lo_v, Py) and isinstance(hi_v, Py):
                            length = int(hi_v.value) - int(lo_v.value)
                    return Arr(f"({base.code} + {lo})", length)
                return Num(f"{base.code}[{self.index(node.slice)}]")
            raise TranslationError(self.where(node, "indexing a scalar"))
        if isinstance(node, ast.BinOp):
            return self.binop(node)
        if isinstance(node, ast.UnaryOp):
            v = self.expr(node.operand)
            if isinstance(node.op, ast.USub):
                if isinstance(v, Py) and _is_number(v.value):
                    return Py(-v.value)
                n = self.num(v, node)
                return Num(f"(-{n.code})", n.is_int)
            if isinstance(node.op, ast.UAdd):
                return v
            raise TranslationError(self.where(node, f"unary {type(node.op).__name__}"))
        if isinstance(node, ast.Compare):
            if len(node.ops) != 1:
                raise TranslationError(self.where(node, "chained comparison"))
            a, b = self.expr(node.left), self.expr(node.comparators[0])
            op = {ast.Gt: ">", ast.GtE: ">=", ast.Lt: "<", ast.LtE: "<=", ast.Eq: "==", ast.NotEq: "!="}.get(
                type(node.ops[0]))
            if op is None:
                raise TranslationError(self.where(node, f"comparison {type(node.ops[0]).__name__}"))
            if isinstance(a, Py) and isinstance(b, Py):
                return Py(bool(eval(f"x {op} y", {}, {"x": a.value, "y": b.value})))  # noqa: S307 - two constants
            na, nb = self.num(a, node), self.num(b, node)
            return Num(f"(({na.code} {op} {nb.code}) ? 1.0 : 0.0)")
        if isinstance(node, ast.IfExp):
            t = self.expr(node.test)
            if isinstance(t, Py):
                return self.expr(node.body if t.value else node.orelse)
            a, b = self.num(self.expr(node.body), node), self.num(self.expr(node.orelse), node)
            return Num(f"(({self.num(t, node).code}) != 0 ? {a.code} : {b.code})")
        if isinstance(node, ast.Call):
            return self.call_expr(node)
        if isinstance(node, ast.Tuple):
            vals = [self.expr(e) for e in node.elts]
            if all(isinstance(v, Py) for v in vals):
                return Py(tuple(v.value for v in vals))
            nums = [self.num(v, node) for v in vals]
            t = self.temp(len(nums))
            self.pre.extend(f"{self.ind}{t}[{i}] = {n.code};" for i, n in enumerate(nums))
            return Arr(t, len(nums))
        raise TranslationError(self.where(node, f"{type(node).__name__} expressions are not translatable"))

    def binop(self, node):
        a, b = self.expr(node.left), self.expr(node.right)
        op = type(node.op)
        if isinstance(a, Py) and isinstance(b, Py) and _is_number(a.value) and _is_number(b.value):
            pyop = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.FloorDiv: "//",
                    ast.Mod: "%", ast.Pow: "**"}.get(op)
            if pyop is None:
                raise TranslationError(self.where(node, f"operator {op.__name__}"))
            return Py(eval(f"x {pyop} y", {}, {"x": a.value, "y": b.value}))  # noqa: S307 - two constants
        if op is ast.Pow:
            if not (isinstance(b, Py) and isinstance(b.value, int) and 2 <= b.value <= 4):
                raise TranslationError(self.where(node, "only the integer powers 2-4 are translatable"))
            t = self.temp()
            self.pre.append(f"{self.ind}{t} = {self.num(a, node).code};")
            return Num("(" + " * ".join([t] * b.value) + ")")
        na, nb = self.num(a, node), self.num(b, node)
        both_int = na.is_int and nb.is_int
        if op in (ast.Add, ast.Sub, ast.Mult):
            sym = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*"}[op]
            return Num(f"({na.code} {sym} {nb.code})", both_int)
        if op is ast.Div:
            if both_int:
                return Num(f"((double)({na.code}) / (double)({nb.code}))")
            return Num(f"({na.code} / {nb.code})")
        if op is ast.FloorDiv:
            if both_int:
                return Num(f"mrs_ifloordiv({na.code}, {nb.code})", True)
            return Num(f"mrs_floor({na.code} / {nb.code})")
        if op is ast.Mod:
            if both_int:
                return Num(f"mrs_imod({na.code}, {nb.code})", True)
            return Num(f"mrs_fmod({na.code}, {nb.code})")
        raise TranslationError(self.where(node, f"operator {op.__name__}"))

    def call_expr(self, node):
        fv = self.expr(node.func)
        if not isinstance(fv, Py):
            raise TranslationError(self.where(node, "calling a run-time value"))
        fn = fv.value
        if node.keywords:
            raise TranslationError(self.where(node, "keyword arguments"))
        args = [self.expr(a) for a in node.args]
        if isinstance(fn, types.FunctionType):
            fn = _ARITHMETIC_FORM.get(fn, fn)
        if isinstance(fn, types.FunctionType) and fn in _PACKAGE_CALLS:
            cname, nargs = _PACKAGE_CALLS[fn]
        elif isinstance(fn, types.FunctionType) and _translatable_module(fn):
            cf, cargs = self.tr.call(fn, args, node, self)
            if isinstance(cf.ret, int):
                t = self.temp(cf.ret)
                self.pre.append(f"{self.ind}{cf.name}({', '.join(cargs + [t])});")
                return Arr(t, cf.ret)
            return Num(f"{cf.name}({', '.join(cargs)})")
        elif getattr(fn, "__module__", None) == "numpy" or isinstance(fn, np.ufunc):
            entry = _NP_CALLS.get(getattr(fn, "__name__", ""))
            if entry is None:
                raise TranslationError(self.where(node, f"numpy function {getattr(fn, '__name__', fn)!r} "
                                                        f"is outside the subset"))
            cname, nargs = entry
        elif fn is float or fn is int:
            if len(args) != 1:
                raise TranslationError(self.where(node, f"{fn.__name__}() takes one argument"))
            if isinstance(args[0], Py):
                return Py(fn(args[0].value))
            n = self.num(args[0], node)
            return Num(f"(double)({n.code})") if fn is float else Num(f"(int)({n.code})", True)
        elif fn in (abs, min, max):
            cname, nargs = _BUILTIN_CALLS[fn.__name__]
        else:
            raise TranslationError(self.where(node, f"call of {getattr(fn, '__name__', fn)!r} is outside the subset"))
        if len(args) != nargs:
            raise TranslationError(self.where(node, f"{cname} takes {nargs} argument(s)"))
        nums = [self.num(a, node) for a in args]
        return Num(f"{cname}({', '.join(n.code for n in nums)})")


def _load(target):
    node = ast.Name(id=target.id, ctx=ast.Load()) if isinstance(target, ast.Name) else \
        ast.Subscript(value=target.value, slice=target.slice, ctx=ast.Load())
    return ast.copy_location(node, target)


def _always_returns(stmts) -> bool:
    for st in stmts:
        if isinstance(st, ast.Return):
            return True
        if isinstance(st, ast.If) and st.orelse and _always_returns(st.body) and _always_returns(st.orelse):
            return True
    return False
