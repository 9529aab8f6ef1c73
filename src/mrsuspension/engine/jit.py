"""Compiling the shared elementwise functions with numba's public API.

The physics, the laws and the actuator are plain Python functions written
elementwise (:mod:`mrsuspension.simulate.physics`, :mod:`mrsuspension.control.laws`
...): numpy runs them on batch rows, numba compiles them for scalars and for
the kernel's lanes. This module is the one place that connects the two:

* :func:`jitable` registers a function and, recursively, the functions of
  this package (or of the function's own module, for a user's law) it calls
  with :func:`numba.extending.register_jitable`: compiled code that calls
  them compiles them from their source; Python calls them unchanged.
* :class:`mrsuspension._layout.Layout` (a dict of parameter offsets) gets a
  numba type whose ``L["key"]`` is the constant offset.
* :func:`compiled` is ``numba.njit`` of a shared function after
  :func:`jitable`, through a generated module (below), so that it is cached
  on disk like the kernels.
* :func:`generated_module` writes the source of a kernel variant into a cache
  directory under a name that holds a hash of that source, of every source
  file the kernel uses (:func:`source_files`) and of the numba version, and
  imports it. Numba's own per-file disk cache (``cache=True``) then stamps the
  compiled code with that file, so an edit of any file the kernel uses makes
  a new file, hence a recompile; nothing of numba is patched.
"""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import operator
import os
import sys
import tempfile
import types as pytypes

import numba
from numba import types as nbtypes
from numba.extending import lower_builtin, models, register_jitable, register_model, type_callable, typeof_impl

from .._layout import Layout, ring_value
from ..mathfn import pow2, register_numba, tanh, tanh_arithmetic

__all__ = ["jitable", "compiled", "source_files", "generated_module", "kernel_source_dir", "NJIT",
           "law_dispatcher_source"]

_PACKAGE = __name__.split(".")[0]

#: Options of every compiled function: IEEE arithmetic as numpy does it
#: (no contraction, no reassociation) and numpy's float error model.
NJIT = dict(fastmath=False, error_model="numpy")


# ---------------------------------------------------------------------------
# Layouts: L["key"] is a compile-time constant
# ---------------------------------------------------------------------------
class LayoutType(nbtypes.Dummy):
    """Numba type of one :class:`Layout` (its items are part of the type)."""

    def __init__(self, items: tuple):
        self.items = items
        super().__init__(name=f"Layout{items}")


register_model(LayoutType)(models.OpaqueModel)


@typeof_impl.register(Layout)
def _typeof_layout(val, c):
    return LayoutType(tuple(sorted(val.items())))


@type_callable(operator.getitem)
def _type_layout_getitem(context):
    def typer(obj, key):
        if isinstance(obj, LayoutType) and isinstance(key, nbtypes.StringLiteral):
            return nbtypes.intp
        return None
    return typer


@lower_builtin(operator.getitem, LayoutType, nbtypes.StringLiteral)
def _lower_layout_getitem(context, builder, sig, args):
    # The offset is a constant of the layout's type (typing and lowering
    # registered directly: no function compiled per key).
    return context.get_constant(nbtypes.intp, dict(sig.args[0].items)[sig.args[1].literal_value])


# ---------------------------------------------------------------------------
# Shared functions: registered for compiled callers, compiled from their source
# ---------------------------------------------------------------------------
_REGISTERED: dict = {}   # function -> frozenset of the source files it (transitively) uses


def _is_own(value, func) -> bool:
    return isinstance(value, pytypes.FunctionType) and (
        value.__module__.split(".")[0] == _PACKAGE or value.__module__ == func.__module__)


def _callees(func):
    """Plain functions ``func`` refers to by a global name or as ``module.name``."""
    scope = func.__globals__
    names = func.__code__.co_names
    out = []
    for name in names:
        value = scope.get(name)
        if _is_own(value, func):
            out.append(value)
        elif isinstance(value, pytypes.ModuleType) and value.__name__.split(".")[0] == _PACKAGE:
            for attr in names:
                sub = getattr(value, attr, None)
                if isinstance(sub, pytypes.FunctionType) and sub.__module__.split(".")[0] == _PACKAGE:
                    out.append(sub)
        elif isinstance(value, dict) and not isinstance(value, Layout) and value and all(
                isinstance(k, str) for k in value):
            raise TypeError(f"{func.__module__}.{func.__qualname__} reads the dict {name!r}; compiled code "
                            "reads parameter offsets from a mrsuspension._layout.Layout (a dict subclass)")
    return out


def _module_files(func) -> set[str]:
    """The function's file and the files of the package modules its module imports
    from (constants such as ``PRED_LAYOUT`` come from there)."""
    files = {os.path.abspath(inspect.getfile(func))}
    for value in list(func.__globals__.values()):
        mod = None
        if isinstance(value, pytypes.ModuleType):
            mod = value
        elif isinstance(value, (pytypes.FunctionType, type)):
            mod = sys.modules.get(getattr(value, "__module__", "") or "")
        if mod is not None and mod.__name__.split(".")[0] == _PACKAGE and getattr(mod, "__file__", None):
            files.add(os.path.abspath(mod.__file__))
    return files


def jitable(func):
    """Register ``func`` and the package functions it calls for compiled callers.

    Parameters
    ----------
    func : function
        A plain Python function written elementwise (arithmetic, ``np.tanh``,
        ``np.minimum`` ..., indexing, :class:`~mrsuspension._layout.Layout` offsets).

    Returns
    -------
    function
        ``func`` itself: Python calls are unchanged; a numba-compiled caller
        compiles it (per argument types) from its source.
    """
    if not isinstance(func, pytypes.FunctionType):
        raise TypeError(f"`func` must be a plain Python function (got {type(func).__name__})")
    if func in _REGISTERED:
        return func
    _REGISTERED[func] = frozenset()   # recursion guard
    files = set(_module_files(func))
    for callee in _callees(func):
        jitable(callee)
        files |= _REGISTERED[callee]
    if not numba.extending.is_jitted(func):
        register_jitable(**NJIT)(func)
    _REGISTERED[func] = frozenset(files)
    return func


def source_files(*funcs) -> tuple[str, ...]:
    """Every source file the compiled forms of ``funcs`` depend on (sorted)."""
    out: set[str] = set()
    for f in funcs:
        jitable(f)
        out |= _REGISTERED[f]
    return tuple(sorted(out))


_COMPILED: dict = {}


@numba.extending.overload(ring_value, jit_options=NJIT)
def _ring_value(ring, r):
    # One scenario's 1-D ring: ring[r] (a lane group's scratch: engine.lanes).
    if isinstance(ring, nbtypes.Array) and ring.ndim == 1:
        return lambda ring, r: ring[r]
    return None


# ring_value has its own implementations above: jitable() must not register it again.
_REGISTERED[ring_value] = frozenset({os.path.abspath(inspect.getfile(ring_value))})


@numba.extending.overload(tanh, jit_options=NJIT)
def _tanh(x):
    # The package's tanh in compiled code (a scalar here, a lane group's vector in
    # engine.lanes): its arithmetic form, the operations numpy performs on rows.
    return lambda x: tanh_arithmetic(x)


# tanh dispatches in Python (CasADi and traced symbols take their own tanh); compiled
# callers get the overload above, which compiles tanh_arithmetic from its source.
_REGISTERED[tanh] = frozenset({os.path.abspath(inspect.getfile(tanh))})


# pow2's scalar form is registered by mathfn itself (its numpy ufunc needs it too);
# the lanes' form is engine.lanes'.
register_numba()
_REGISTERED[pow2] = frozenset({os.path.abspath(inspect.getfile(pow2))})


def compiled(func):
    """``numba.njit`` of a shared elementwise function (its callees :func:`jitable`).

    Parameters
    ----------
    func : function
        A plain Python function of :mod:`mrsuspension` (or of a user's module)
        written elementwise.

    Returns
    -------
    numba dispatcher
        Compiled lazily on the first call of each argument types
        (``fastmath=False``) and kept in numba's disk cache: the dispatcher is
        a wrapper in a generated module (:func:`generated_module`) whose name
        holds a hash of every source file ``func`` uses, so a later process
        loads the compiled code and an edit of any of those files compiles
        again. A function whose source is not in a file (typed at a prompt),
        a closure, or one with defaults or ``*args`` compiles in memory only.
    """
    if not isinstance(func, pytypes.FunctionType):
        raise TypeError(f"`func` must be a plain Python function (got {type(func).__name__})")
    if func not in _COMPILED:
        for callee in _callees(func):
            jitable(callee)
        _COMPILED[func] = _disk_cached(func) or numba.njit(**NJIT)(func)
    return _COMPILED[func]


def _disk_cached(func):
    """The cached wrapper of :func:`compiled`, or None where it does not apply."""
    params = list(inspect.signature(func).parameters.values())
    plain = all(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty for p in params)
    depends = source_files(func)
    if not plain or func.__closure__ or not func.__name__.isidentifier() or not all(
            os.path.isfile(f) for f in depends):
        return None
    names = ", ".join(p.name for p in params)
    text = "\n".join([
        f'"""{func.__module__}.{func.__qualname__} with numba\'s disk cache (generated by '
        'mrsuspension.engine.jit.compiled)."""',
        "import numba",
        "from mrsuspension.engine.jit import NJIT",
        "",
        "_target = None  # set on import: the function compiled here",
        "", "",
        "@numba.njit(cache=True, **NJIT)",
        f"def {func.__name__}({names}):  # pragma: no cover - compiled",
        f"    return _target({names})", ""])
    return getattr(generated_module(f"fn_{func.__name__}", text, depends, {"_target": func}), func.__name__)


# ---------------------------------------------------------------------------
# Generated kernel modules, stamped by numba's own per-file cache
# ---------------------------------------------------------------------------
def kernel_source_dir() -> str:
    """Directory of the generated kernel modules: ``$MRSUSPENSION_KERNEL_DIR``, else
    ``mrsuspension_kernels`` in ``$NUMBA_CACHE_DIR``, else in the user's cache
    directory (``$XDG_CACHE_HOME`` or ``~/.cache``), else in the temp directory."""
    env = os.environ.get("MRSUSPENSION_KERNEL_DIR")
    if env:
        return env
    base = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("XDG_CACHE_HOME") or os.path.join(
        os.path.expanduser("~"), ".cache")
    return os.path.join(base, "mrsuspension_kernels")


_MODULES: dict = {}


def _write_once(path: str, text: str) -> None:
    """Write ``text`` to ``path`` unless the file holds it already (never rewrite it:
    numba's cache stamp includes the file's modification time)."""
    try:
        with open(path, encoding="utf-8") as fh:
            if fh.read() == text:
                return
    except OSError:
        pass
    folder = os.path.dirname(path)
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def generated_module(name: str, source: str, depends: tuple[str, ...] = (), inject: dict | None = None):
    """Import the module ``source`` from a file of its own in :func:`kernel_source_dir`.

    Parameters
    ----------
    name : str
        Stem of the file and module name (an identifier).
    source : str
        The module's text.
    depends : tuple of str
        Source files the module's compiled code uses; their contents (not their
        paths) join the hash in the file name, so an edit of any makes a new
        module (and, with ``cache=True``, a recompile), and the same files in
        another folder find the same module.
    inject : dict, optional
        Globals set on the module after import and before any compile (the
        user-law functions a variant calls, which need not be importable by name).

    Returns
    -------
    module
    """
    h = hashlib.sha256(f"numba {numba.__version__} python {sys.version_info[:2]}".encode())
    h.update(source.encode())
    # The files' contents, not their paths: a user's law module copied to another folder
    # (or the package installed elsewhere) finds its compiled variant again.
    contents = []
    for path in set(depends):
        with open(path, "rb") as fh:
            contents.append(hashlib.sha256(fh.read()).hexdigest())
    for digest in sorted(contents):
        h.update(digest.encode())
    for key, value in sorted((inject or {}).items()):
        h.update(f"{key}={getattr(value, '__module__', '')}.{getattr(value, '__qualname__', repr(value))}".encode())
    digest = h.hexdigest()[:16]
    file_name = f"_mrsuspension_kernel_{name}_{digest}"
    key = (file_name, tuple(sorted((k, id(v)) for k, v in (inject or {}).items())))
    if key in _MODULES:
        return _MODULES[key]
    path = os.path.join(kernel_source_dir(), file_name + ".py")
    _write_once(path, source)
    # One module object per distinct injected globals (the same file may serve several).
    mod_name = file_name if not any(k[0] == file_name for k in _MODULES) else f"{file_name}_{len(_MODULES)}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    for k, value in (inject or {}).items():
        setattr(module, k, value)
    sys.modules[mod_name] = module
    spec.loader.exec_module(module)
    for k, value in (inject or {}).items():
        setattr(module, k, value)
    _MODULES[key] = module
    return module


def law_dispatcher_source(user_kinds: tuple[int, ...]) -> str:
    """Source of a kernel variant's ``_apply_law``: the registered laws of kinds
    ``user_kinds`` (module globals ``_user_law_<kind>``, set by
    :func:`generated_module`'s ``inject``), then the built-in dispatcher
    ``_builtin_law``. Empty for no user kinds (the variant keeps the built-in
    dispatcher). The generated module needs ``numba`` and ``NJIT`` imported."""
    if not user_kinds:
        return ""
    lines = ["", "", "@numba.njit(**NJIT)", "def _apply_law(kind, p, cs, x, zr, u_old):  # pragma: no cover",
             '    """The built-in laws and the registered laws of this variant."""']
    for k in user_kinds:
        lines.append(f"    if kind == {int(k)}:\n        return 1.0 * _user_law_{int(k)}(p, cs, x, zr, u_old)")
    lines.append("    return _builtin_law(kind, p, cs, x, zr, u_old)")
    return "\n".join(lines) + "\n"


jitable(tanh_arithmetic)
