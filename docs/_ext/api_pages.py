"""The API reference pages, written from the package's ``__all__`` lists.

:func:`write_api_pages` writes ``api/<module>.rst`` for each module of
:data:`API_MODULES`: the module docstring, then an autosummary table (with
one generated page per name) of its classes, functions and constants. A
submodule named in ``__all__`` (as in :mod:`mrsuspension.optimal`) gets its
own section. A name added to an ``__all__`` thus appears at the next build,
without editing the documentation sources.
"""
from __future__ import annotations

import importlib
import inspect
import types
from pathlib import Path

#: The modules whose ``__all__`` is the public API, one page each.
API_MODULES = (
    "mrsuspension",
    "mrsuspension.simulate",
    "mrsuspension.vehicle",
    "mrsuspension.control",
    "mrsuspension.design",
    "mrsuspension.lab",
    "mrsuspension.sweep",
    "mrsuspension.optimal",
    "mrsuspension.estimation",
    "mrsuspension.sensing",
    "mrsuspension.runtime",
    "mrsuspension.export",
    "mrsuspension.metrics",
    "mrsuspension.roads",
    "mrsuspension.damper",
    "mrsuspension.mathfn",
)

_SECTIONS = (("class", "Classes"), ("function", "Functions"), ("data", "Constants"))


def get(mod: types.ModuleType, name: str):
    """``mod.name``; a submodule that the package loads lazily is imported."""
    try:
        return getattr(mod, name)
    except AttributeError:
        return importlib.import_module(f"{mod.__name__}.{name}")


def kind(obj) -> str:
    """``"module"``, ``"class"``, ``"function"`` or ``"data"``."""
    if isinstance(obj, types.ModuleType):
        return "module"
    if inspect.isclass(obj):
        return "class"
    if callable(obj):
        return "function"
    return "data"


def public_names() -> dict[str, list[str]]:
    """Module name -> its public names; a submodule in ``__all__`` is a module of its own."""
    out: dict[str, list[str]] = {}
    for name in API_MODULES:
        mod = importlib.import_module(name)
        out.setdefault(name, [])
        for item in mod.__all__:
            obj = get(mod, item)
            if kind(obj) == "module":
                out[obj.__name__] = list(obj.__all__)
            else:
                out[name].append(item)
    return out


def _autosummary(module_name: str, names: list[str], underline: str) -> list[str]:
    mod = importlib.import_module(module_name)
    lines = [f".. currentmodule:: {module_name}", ""]
    for k, title in _SECTIONS:
        chosen = [n for n in names if kind(get(mod, n)) == k]
        if chosen:
            lines += [title, underline * len(title), "", ".. autosummary::", "   :toctree: generated/",
                      "   :nosignatures:", ""]
            lines += [f"   {n}" for n in chosen] + [""]
    return lines


def _write(path: Path, lines: list[str]) -> None:
    text = "\n".join(lines) + "\n"
    if not path.is_file() or path.read_text(encoding="utf-8") != text:  # unchanged pages keep their mtime
        path.write_text(text, encoding="utf-8")


def write_api_pages(folder: Path) -> list[str]:
    """Write ``folder/<module>.rst`` for each of :data:`API_MODULES` and ``folder/index.rst``."""
    folder.mkdir(parents=True, exist_ok=True)
    names = public_names()
    for top in API_MODULES:
        title = f"``{top}``"
        lines = [title, "=" * len(title), "", f".. automodule:: {top}", "   :no-members:", ""]
        lines += _autosummary(top, names[top], "-")
        for sub in (m for m in names if m.rpartition(".")[0] == top and m not in API_MODULES):
            subtitle = f"``{sub}``"
            lines += [subtitle, "-" * len(subtitle), "", f".. automodule:: {sub}", "   :no-members:", ""]
            lines += _autosummary(sub, names[sub], "~")
        _write(folder / f"{top}.rst", lines)
    _write(folder / "index.rst",
           ["API reference", "=============", "",
            "One page per public module; each lists the names of the module's ``__all__``,",
            "and each name has a page of its own.", "",
            ".. toctree::", "   :maxdepth: 1", ""] + [f"   {m}" for m in API_MODULES])
    return list(API_MODULES)
