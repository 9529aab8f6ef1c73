"""The one table of controllers and laws: used by the engines, the CLI
(``--controller``, ``--param``, ``--controller-file``), the study files of
sweeps and the tuner.

Two tables:

* **laws** (kind -> :class:`LawSpec`): the elementwise step functions the
  engines run. The built-in kinds are those of :mod:`.laws`; a user's law is
  added with :func:`register_law` and gets a kind >= 100.
* **controllers** (name -> builder): the parameter dataclasses whose
  :meth:`~.base.Controller.pack` picks a law kind and fills its parameter
  vector. :func:`register_controller` adds one.

A new compiled law is then one function and one dataclass in the user's own
module::

    import numpy as np
    from dataclasses import dataclass
    from mrsuspension.control import Controller, PackedLaw, register_law, register_controller

    def my_skyhook_law(p, cs, x, zr, u_old):      # elementwise, arithmetic only
        return p[0] * x[2]                         # desired force [N]

    MY_KIND = register_law("my_skyhook", my_skyhook_law)

    @register_controller("my_skyhook")
    @dataclass(frozen=True)
    class MySkyhook(Controller):
        sky_damping: float = 2500.0
        def pack(self, plant, damper, control_dt, actuator=None):
            return PackedLaw(MY_KIND, np.array([self.sky_damping]))

The numpy engine calls the function as written; the compiled kernel compiles
it with numba from its source (only arithmetic, ``np.minimum``/``np.maximum``/
``np.tanh``/``np.abs``/``np.sign``, indexing and integer loops). A law that
needs a tanh may call :func:`mrsuspension.mathfn.tanh`, the damper's: vector
code on the kernel's lanes and the same bits on both engines, where
``np.tanh`` is libm's lane by lane on the kernel and numpy's own on numpy (an
ulp apart for about a quarter of the arguments).
"""
from __future__ import annotations

import dataclasses
import json
import tomllib
import types
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..errors import ParameterError
from . import laws

__all__ = ["LawSpec", "register_law", "law_spec", "law_specs", "register_controller",
           "make_controller", "controller_names", "closed_loop_names", "controller_class", "parse_param",
           "load_controller_file", "read_controller_file", "load_law_module", "apply", "USER_KIND_BASE"]

#: First kind number handed to a user's law.
USER_KIND_BASE = 100
#: User kinds lie in [USER_KIND_BASE, USER_KIND_BASE + USER_KIND_SPAN): :func:`register_law`.
USER_KIND_SPAN = 2 ** 20


def _name_kind(name: str) -> int:
    """The kind a law registered as ``name`` gets: fixed by the name (CRC-32), so that
    the same law has the same kind in every process, whatever the order of the
    registrations, and a compiled kernel variant of it is found on disk again (the
    variant's source names its laws' kinds); the next free kind on a clash."""
    kind = USER_KIND_BASE + zlib.crc32(name.encode()) % USER_KIND_SPAN
    while kind in _LAWS:
        kind = USER_KIND_BASE + (kind - USER_KIND_BASE + 1) % USER_KIND_SPAN
    return kind


@dataclass(frozen=True)
class LawSpec:
    """One registered law.

    Attributes
    ----------
    kind : int
        The selector the engines dispatch on.
    name : str
        Registry name.
    func : callable or None
        ``law(p, cs, x, zr, u_old) -> y``; None for the kinds whose output the
        engine supplies (open loop, plain Python).
    outputs_current : bool
        True when the law returns a coil current [A], False for a force [N].
    scalar : bool
        The law loops over integers or branches: the numpy engine runs it
        scenario by scenario on scalars instead of on batch rows.
    compiled : bool
        The kernel can run it (False: numpy engine only).
    """

    kind: int
    name: str
    func: Callable | None
    outputs_current: bool
    scalar: bool = False
    compiled: bool = True


_LAWS: dict[int, LawSpec] = {
    laws.KIND_NONE: LawSpec(laws.KIND_NONE, "none", laws.none_law, False),
    laws.KIND_FIXED_CURRENT: LawSpec(laws.KIND_FIXED_CURRENT, "fixed_current", laws.fixed_current_law, True),
    laws.KIND_SMC: LawSpec(laws.KIND_SMC, "sliding_mode", laws.smc_law, False),
    laws.KIND_LINEAR: LawSpec(laws.KIND_LINEAR, "linear", laws.linear_law, False),
    laws.KIND_ONOFF_SKYHOOK: LawSpec(laws.KIND_ONOFF_SKYHOOK, "onoff_skyhook", laws.onoff_skyhook_law, True),
    laws.KIND_ADD: LawSpec(laws.KIND_ADD, "add", laws.add_law, True),
    laws.KIND_PREDICTIVE: LawSpec(laws.KIND_PREDICTIVE, "predictive", laws.predictive_law, True, scalar=True),
    laws.KIND_SH_ADD: LawSpec(laws.KIND_SH_ADD, "sh_add", laws.sh_add_law, True),
    laws.KIND_OPEN_LOOP: LawSpec(laws.KIND_OPEN_LOOP, "open_loop", None, True),
    laws.KIND_PYTHON: LawSpec(laws.KIND_PYTHON, "python", None, False, compiled=False),
}


def register_law(name: str, func: Callable, *, outputs_current: bool = False,
                 scalar: bool = False) -> int:
    """Add a user's elementwise law; returns its kind (>= 100, fixed by ``name``).

    Parameters
    ----------
    name : str
        Registry name (unique).
    func : function
        ``law(p, cs, x, zr, u_old) -> y`` written elementwise (see the module
        docstring); ``p`` is the parameter vector the controller packs
        (<= ``laws.P_MAX``), ``cs`` its state (<= ``laws.S_MAX``, zero at t = 0).
    outputs_current : bool
        True if ``y`` is a current [A], False (default) for a desired force [N].
    scalar : bool
        True if the law loops or branches on values (numpy engine then runs it
        per scenario).

    Registering the same name with the same function again returns the same kind.
    """
    if not isinstance(func, types.FunctionType):
        raise ParameterError(f"`func` of law {name!r} must be a plain Python function "
                             f"(got {type(func).__name__})")
    if not isinstance(name, str) or not name.isidentifier():
        raise ParameterError(f"law `name` must be an identifier (got {name!r})")
    for spec in _LAWS.values():
        if spec.name == name:
            if spec.func is func:
                return spec.kind
            if spec.kind < USER_KIND_BASE:
                raise ParameterError(f"law name {name!r} is built in; choose another name")
            kind = spec.kind  # re-registration (e.g. a reloaded module) replaces the function
            break
    else:
        kind = _name_kind(name)
    _LAWS[kind] = LawSpec(kind, name, func, bool(outputs_current), bool(scalar))
    return kind


_LOADED_FILES: dict = {}


def load_law_module(spec: str):
    """Import a user's module of laws and controllers, so that the
    :func:`register_law` / :func:`register_controller` calls it makes on import
    take effect (the CLI's ``--law-module``); returns the module.

    Parameters
    ----------
    spec : str
        A path to a ``.py`` file, or the dotted name of an importable module
        (``mylab.laws``). A file is imported once per process, under the name
        ``mrsuspension_law_module_<stem>``.

    Raises
    ------
    ParameterError
        Naming ``spec`` when it is neither an existing ``.py`` file nor an
        importable module, or when importing it raises (its error's message
        is given).

    Notes
    -----
    The module is the user's own code, run as an ``import`` runs it.
    """
    import importlib
    import importlib.util
    import sys

    if not isinstance(spec, str) or not spec.strip():
        raise ParameterError(f"`--law-module` must be a .py file or a module name (got {spec!r})")
    path = Path(spec)
    is_file = spec.endswith(".py") or "/" in spec or "\\" in spec
    try:
        if is_file:
            if path.suffix != ".py" or not path.is_file():
                raise ParameterError(f"`--law-module` {spec!r} is not an existing .py file (give a path to one, or "
                                     "the dotted name of an importable module)")
            key = str(path.resolve())
            if key in _LOADED_FILES:
                return _LOADED_FILES[key]
            name = f"mrsuspension_law_module_{path.stem}"
            mod_spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(mod_spec)
            sys.modules[name] = module
            try:
                mod_spec.loader.exec_module(module)
            except BaseException:
                sys.modules.pop(name, None)
                raise
            _LOADED_FILES[key] = module
            return module
        return importlib.import_module(spec)
    except ParameterError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's module: its error, in one line
        raise ParameterError(f"`--law-module` {spec!r} failed to import: {type(exc).__name__}: {exc}") from None


def law_spec(kind: int) -> LawSpec:
    """The registered law of ``kind``; unknown kinds are refused."""
    try:
        return _LAWS[int(kind)]
    except (KeyError, TypeError, ValueError):
        raise ParameterError(f"unknown law kind {kind!r}: register the law with "
                             "mrsuspension.control.register_law before packing it") from None


def law_specs() -> dict[int, LawSpec]:
    """A copy of the law table (kind -> spec)."""
    return dict(_LAWS)


def apply(kind: int, p, cs, x, zr, u_old):
    """Run the law of ``kind`` (numpy engine): built-ins through
    :func:`.laws.apply_law`, user laws by their function."""
    if kind < USER_KIND_BASE:
        return laws.apply_law(kind, p, cs, x, zr, u_old)
    return _LAWS[kind].func(p, cs, x, zr, u_old)


# ---------------------------------------------------------------------------
# Controllers
# ---------------------------------------------------------------------------
_CONTROLLERS: dict[str, Callable[..., Any]] = {}
_CLASSES: dict[str, type] = {}


def register_controller(name: str, builder: Callable[..., Any] | None = None, *, cls: type | None = None):
    """Add a controller by name: ``register_controller("x", Cls)`` or as a
    class decorator ``@register_controller("x")``. ``cls`` names the
    dataclass whose fields are the parameters when ``builder`` is a function."""
    def add(b):
        if not isinstance(name, str) or not name:
            raise ParameterError(f"controller `name` must be a non-empty string (got {name!r})")
        _CONTROLLERS[name] = b
        _CLASSES[name] = cls or b
        return b
    return add if builder is None else add(builder)


def controller_names() -> tuple[str, ...]:
    """Every registered controller name, in registration order."""
    return tuple(_CONTROLLERS)


#: Registered controllers that are not closed-loop laws running with their defaults: a
#: replayed current sequence and a Python callable (both need more than parameters).
NOT_CLOSED_LOOP = ("open_loop", "python")


def closed_loop_names() -> tuple[str, ...]:
    """The registered controllers that run as closed-loop laws with their defaults (every
    name of :func:`controller_names` but :data:`NOT_CLOSED_LOOP`), in registration order."""
    return tuple(n for n in _CONTROLLERS if n not in NOT_CLOSED_LOOP)


def controller_class(name: str) -> type:
    """The dataclass of controller ``name`` (its fields are the parameters)."""
    _check_name(name)
    return _CLASSES[name]


def _check_name(name: str) -> None:
    if name not in _CONTROLLERS:
        raise ParameterError(f"unknown `controller` {name!r}; choose one of {', '.join(_CONTROLLERS)}")


def _parameter_names(name: str) -> list[str]:
    cls = _CLASSES[name]
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls) if f.init and f.name != "variant"]
    return []


def make_controller(name: str, **params):
    """Build a registered controller by name with keyword parameters.

    Unknown parameter names are refused with the list of valid ones.
    """
    _check_name(name)
    valid = _parameter_names(name)
    unknown = sorted(set(params) - set(valid))
    if unknown and (valid or dataclasses.is_dataclass(_CLASSES[name])):
        raise ParameterError(f"controller {name!r} has no parameter {unknown[0]!r}; "
                             f"its parameters: {', '.join(valid) or '(none)'}")
    try:
        return _CONTROLLERS[name](**params)
    except TypeError as exc:
        raise ParameterError(f"controller {name!r}: {exc}") from None


def parse_param(text: str) -> tuple[str, Any]:
    """``NAME=VALUE`` from the CLI's ``--param``: VALUE as JSON (numbers,
    lists, true/false, null), else as a string."""
    name, sep, value = str(text).partition("=")
    name = name.strip()
    if not sep or not name or not value.strip():
        raise ParameterError(f"`--param` must look like NAME=VALUE, e.g. sky_damping=3000 (got {text!r})")
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        parsed = value.strip()
    if isinstance(parsed, list):
        parsed = tuple(parsed)
    return name, parsed


def load_controller_file(path) -> tuple[str, dict]:
    """(name, params) from a controller TOML file::

        controller = "pred_lqr"
        [params]
        q_deflection = 300.0

    Unknown top-level keys and parameter names are refused by name. Optional
    top-level ``delay_ms`` and ``layout`` state what ``mrsuspension export``
    builds the law for (the simulator takes them from its own options;
    :func:`read_controller_file` returns them too).
    """
    name, params, _ = read_controller_file(path)
    return name, params


def read_controller_file(path) -> tuple[str, dict, dict]:
    """(name, params, settings) of a controller file, read and checked once:
    :func:`load_controller_file`'s two and the validated top-level ``delay_ms``
    [ms] and ``layout`` it gives (:func:`controller_file_settings`)."""
    path = Path(path)
    try:
        from .._files import read_text
        data = tomllib.loads(read_text(path, "controller file"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML ({exc})") from None
    extra = sorted(set(data) - {"controller", "params", "source", "delay_ms", "layout"})
    if extra:
        raise ParameterError(f"{path}: unknown key {extra[0]!r}; a controller file has "
                             "`controller`, `[params]`, an optional `[source]` and, for `export`, "
                             "optional `delay_ms` and `layout`")
    name = data.get("controller")
    if not isinstance(name, str):
        raise ParameterError(f"{path}: `controller` must name a controller, e.g. controller = \"pred_lqr\"")
    _check_name(name)
    params = data.get("params", {})
    if not isinstance(params, dict):
        raise ParameterError(f"{path}: `[params]` must be a table of NAME = VALUE")
    params = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
    valid = _parameter_names(name)
    for k in params:
        if valid and k not in valid:
            raise ParameterError(f"{path}: controller {name!r} has no parameter {k!r}; "
                                 f"its parameters: {', '.join(valid)}")
    # a `layout = "replce"` is refused wherever the file is read
    return name, params, controller_file_settings(path, data)


#: The top-level keys of a controller file that say what ``export`` builds the law for.
CONTROLLER_FILE_SETTINGS = ("delay_ms", "layout")


def controller_file_settings(path, data: dict) -> dict:
    """The validated top-level ``delay_ms`` [ms] and ``layout`` (those it gives) of the
    controller file ``path`` whose parsed TOML is ``data``."""
    out = {}
    if "delay_ms" in data:
        from .._validate import plausible
        try:      # the file's own name for it ("28" or true are not read as numbers)
            out["delay_ms"] = plausible("delay_ms", data["delay_ms"], "delay_ms")
        except ParameterError as exc:
            raise ParameterError(f"controller file {path}: {exc}") from None
    if "layout" in data:
        if data["layout"] not in ("parallel", "replace"):
            raise ParameterError(f"controller file {path}: `layout` must be 'parallel' or 'replace' "
                                 f"(got {data['layout']!r})")
        out["layout"] = data["layout"]
    return out
