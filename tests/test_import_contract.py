"""Import contract: the layers of the package docstring hold, with no cycles.

An AST walk over every module of the package (function-level imports
included, ``TYPE_CHECKING`` blocks too) collects its imports of the package.
A module may import from layers below its own only (the numbered list in
``mrsuspension/__init__.py``'s docstring, which this test parses, so the
docstring and the check cannot drift apart), and the module graph has no
cycle. :func:`test_contract_fails_on_a_planted_upward_import` shows the
check failing on a synthetic module that imports upward.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import mrsuspension

ROOT = Path(mrsuspension.__file__).resolve().parent


def layers(doc: str) -> dict[str, int]:
    """Top-level unit -> layer number, from the docstring's numbered list."""
    out = {}
    for line in doc.splitlines():
        m = re.match(r"\s*(\d+)\.\s+(.*)", line)
        if m:
            for name in re.findall(r"``([A-Za-z_][A-Za-z0-9_]*)``", m.group(2)):
                out[name] = int(m.group(1))
    return out


def module_imports(path: Path, root: Path) -> tuple[str, set[str]]:
    """(dotted module name, dotted package modules it imports) for one file."""
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    is_pkg = parts[-1] == "__init__"
    if is_pkg:
        parts = parts[:-1]
    name = ".".join(parts)
    package = parts if is_pkg else parts[:-1]
    top = root.name
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != top:
                continue
            for alias in node.names:   # `from . import kernel` imports a submodule
                sub = f"{mod}.{alias.name}"
                found.add(sub if _exists(root, sub) else mod)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == top}
    found.discard(name)
    return name, found


def _exists(root: Path, dotted: str) -> bool:
    p = root.parent.joinpath(*dotted.split("."))
    return p.with_suffix(".py").exists() or (p / "__init__.py").exists()


def _unit(dotted: str) -> str:
    parts = dotted.split(".")
    return parts[1] if len(parts) > 1 else ""


def violations(root: Path, layer_of: dict[str, int]) -> list[str]:
    """Every upward or same-layer import between top-level units, every unit
    missing from the list, and every import cycle among the modules."""
    graph = {}
    for path in sorted(root.rglob("*.py")):
        name, deps = module_imports(path, root)
        graph[name] = deps
    bad = []
    for mod, deps in sorted(graph.items()):
        u = _unit(mod)
        if u and u not in layer_of:
            bad.append(f"{mod}: unit {u!r} is in no layer")
            continue
        for dep in sorted(deps):
            d = _unit(dep)
            if not u or not d or d == u:
                continue
            if d not in layer_of:
                bad.append(f"{mod} imports {dep}: unit {d!r} is in no layer")
            elif layer_of[d] >= layer_of[u]:
                bad.append(f"{mod} (layer {layer_of[u]}) imports {dep} (layer {layer_of[d]})")
    bad += [f"import cycle: {' -> '.join(c)}" for c in _cycles(graph)]
    return bad


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_layers_of_the_docstring_hold_and_there_are_no_cycles():
    layer_of = layers(mrsuspension.__doc__)
    assert {"errors", "params", "control", "simulate", "vehicle", "cli"} <= set(layer_of)
    assert violations(ROOT, layer_of) == []


def test_contract_fails_on_a_planted_upward_import(tmp_path):
    """A synthetic package with the same layer list: a module of ``params``
    importing ``simulate`` (above it), inside a function, is reported, and so
    is a cycle between two modules of one unit."""
    pkg = tmp_path / "mrsuspension"
    (pkg / "simulate").mkdir(parents=True)
    (pkg / "__init__.py").write_text('"""1. ``params``\n2. ``simulate``\n"""\n')
    (pkg / "params.py").write_text("def f():\n    from .simulate import run\n    return run\n")
    (pkg / "simulate" / "__init__.py").write_text("from .engine import run\n")
    (pkg / "simulate" / "engine.py").write_text("def run():\n    from . import kernel\n")
    (pkg / "simulate" / "kernel.py").write_text("from .engine import run\n")
    layer_of = layers((pkg / "__init__.py").read_text().strip('"\n'))
    assert layer_of == {"params": 1, "simulate": 2}
    bad = violations(pkg, layer_of)
    assert "mrsuspension.params (layer 1) imports mrsuspension.simulate (layer 2)" in bad
    assert "import cycle: mrsuspension.simulate.engine -> mrsuspension.simulate.kernel" in bad
    assert len(bad) == 2, bad
