"""The compile cache of the kernels (mrsuspension.engine.jit) is invalidated by
an edit of any source file a kernel uses, with numba's own per-file cache.

Sources of the expected behaviour: numba's documentation of ``cache=True``
(the cache is keyed on the file of the cached function and its modification
time), and the hashing of :func:`mrsuspension.engine.jit.generated_module`
(the file name holds a hash of the module text and of every dependency).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import mrsuspension

PACKAGE = Path(mrsuspension.__file__).resolve().parent


def _child(code: str, env: dict) -> dict:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True,
                         text=True, check=False, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _env(tmp_path, pythonpath: str) -> dict:
    env = dict(os.environ, PYTHONPATH=pythonpath, NUMBA_CACHE_DIR=str(tmp_path / "nc"),
               MRSUSPENSION_KERNEL_DIR=str(tmp_path / "kernels"), OPENBLAS_NUM_THREADS="1")
    return env


@pytest.mark.slow
def test_edit_of_a_dependency_recompiles(tmp_path):
    """A tiny generated kernel calling a shared function of another file: a second
    process loads it from numba's disk cache; after an edit of the other file a
    third process compiles it again and runs the edited code."""
    dep = tmp_path / "dep_physics.py"
    dep.write_text("def force(x):\n    return 2.0 * x\n")
    code = f'''
        import json, sys
        sys.path.insert(0, {str(tmp_path)!r})
        import dep_physics
        from mrsuspension.engine import jit
        jit.jitable(dep_physics.force)
        src = "import numba\\nfrom dep_physics import force\\n\\n@numba.njit(cache=True)\\ndef k(x):\\n    return force(x) + 1.0\\n"
        mod = jit.generated_module("cache_probe", src, jit.source_files(dep_physics.force))
        y = mod.k(3.0)
        print(json.dumps({{"y": y, "hits": sum(mod.k.stats.cache_hits.values()),
                          "misses": sum(mod.k.stats.cache_misses.values()), "file": mod.__file__}}))
    '''
    env = _env(tmp_path, os.pathsep.join([str(PACKAGE.parent), os.environ.get("PYTHONPATH", "")]))
    first = _child(code, env)
    second = _child(code, env)
    assert (first["y"], first["misses"], first["hits"]) == (7.0, 1, 0)
    assert (second["y"], second["misses"], second["hits"]) == (7.0, 0, 1)
    assert second["file"] == first["file"]
    dep.write_text("def force(x):\n    return 3.0 * x\n")
    third = _child(code, env)
    assert (third["y"], third["misses"], third["hits"]) == (10.0, 1, 0)
    assert third["file"] != first["file"]


@pytest.mark.slow
def test_kernel_modules_follow_every_source_file(tmp_path):
    """In a temporary copy of the package, an edit of a file the kernels use
    (simulate/physics.py, dynamics.py, control/predict.py, model.py; for the
    vehicle also vehicle/physics.py) changes the generated module of the
    quarter-car and the vehicle kernel (so
    numba's cache of the old one no longer applies); an edit elsewhere (cli)
    does not. Nothing is compiled here."""
    copy = tmp_path / "pkg"
    shutil.copytree(PACKAGE, copy / "mrsuspension", ignore=shutil.ignore_patterns("__pycache__"))
    code = '''
        import json
        from mrsuspension.engine import jit
        from mrsuspension.simulate import kernel
        from mrsuspension.vehicle import kernel as vkernel
        from mrsuspension.vehicle.io import load_vehicle
        q = kernel._variant_kernel(True, True, True, ())
        veh = load_vehicle({toml!r})
        v = vkernel._kernel_for(3, 4, veh.vehicle.partners())
        print(json.dumps([q.py_func.__code__.co_filename, v.py_func.__code__.co_filename]))
    '''.format(toml=str(Path(__file__).resolve().parents[1] / "examples" / "vehicle_full.toml"))
    env = _env(tmp_path, str(copy))
    base = _child(code, env)
    assert all(str(tmp_path / "kernels") in f for f in base)

    def edited(rel: str) -> list:
        path = copy / "mrsuspension" / rel
        original = path.read_text()
        path.write_text(original + "\n# an edit\n")
        try:
            return _child(code, env)
        finally:
            path.write_text(original)

    for rel in ("simulate/physics.py", "dynamics.py", "control/predict.py", "model.py"):
        after = edited(rel)
        assert after[0] != base[0], rel
        assert after[1] != base[1], rel
    assert edited("vehicle/physics.py")[1] != base[1]
    assert edited("cli/simulate.py") == base


def test_compiled_functions_are_cached_on_disk_and_follow_their_sources(tmp_path):
    """``jit.compiled`` (the numpy engine's scalar laws, the sensed loop's batch
    functions, the runtime step): a second process loads the function from numba's
    disk cache; after an edit of the function it calls (same file) a third process
    compiles it again and runs the edited code. A function typed at a prompt (no
    source file) still compiles, in memory."""
    dep = tmp_path / "dep_law.py"
    dep.write_text("def inner(x):\n    return 2.0 * x\n\n\ndef outer(x, y):\n    return inner(x) + y\n")
    code = f'''
        import json, sys
        sys.path.insert(0, {str(tmp_path)!r})
        import dep_law
        from mrsuspension.engine import jit
        f = jit.compiled(dep_law.outer)
        y = f(3.0, 1.0)
        ns = {{}}
        exec("def typed(x):\\n    return x + 0.5\\n", ns)
        print(json.dumps({{"y": y, "hits": sum(f.stats.cache_hits.values()),
                          "misses": sum(f.stats.cache_misses.values()),
                          "typed": jit.compiled(ns["typed"])(1.0)}}))
    '''
    env = _env(tmp_path, os.pathsep.join([str(PACKAGE.parent), os.environ.get("PYTHONPATH", "")]))
    first = _child(code, env)
    second = _child(code, env)
    assert (first["y"], first["misses"], first["hits"], first["typed"]) == (7.0, 1, 0, 1.5)
    assert (second["y"], second["misses"], second["hits"]) == (7.0, 0, 1)
    dep.write_text("def inner(x):\n    return 3.0 * x\n\n\ndef outer(x, y):\n    return inner(x) + y\n")
    third = _child(code, env)
    assert (third["y"], third["misses"], third["hits"]) == (10.0, 1, 0)


def test_a_user_laws_variant_is_found_again_from_another_folder_and_order(tmp_path):
    """A user's law module copied to another folder, its laws registered in the other
    order (and another law registered before them), gets the same kinds and the same
    generated kernel module, so numba's disk cache of the first compile serves it: the
    module name hashes the files' contents, not their paths, and a law's kind is fixed
    by its name. Nothing is compiled here."""
    law = ("def law_a(p, cs, x, zr, u_old):\n    return -p[0] * x[2]\n\n\n"
           "def law_b(p, cs, x, zr, u_old):\n    return -p[0] * (x[2] - x[3])\n")
    code = '''
        import json, sys
        sys.path.insert(0, {folder!r})
        import user_laws
        from mrsuspension.control import register_law
        from mrsuspension.simulate import kernel
        if {other}:
            register_law("another_law", lambda p, cs, x, zr, u_old: 0.0 * x[0])
        names = {order!r}
        kinds = {{n: register_law(n, getattr(user_laws, n)) for n in names}}
        user = tuple(sorted(kinds.values()))
        q = kernel._variant_kernel(True, True, True, user)
        print(json.dumps({{"kinds": kinds, "file": q.py_func.__code__.co_filename}}))
    '''
    runs = []
    for folder, order, other in (("one", ("law_a", "law_b"), False), ("two", ("law_b", "law_a"), True)):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "user_laws.py").write_text(law)
        env = _env(tmp_path, os.pathsep.join([str(PACKAGE.parent), os.environ.get("PYTHONPATH", "")]))
        runs.append(_child(code.format(folder=str(tmp_path / folder), order=order, other=other), env))
    assert runs[0]["kinds"] == runs[1]["kinds"] and min(runs[0]["kinds"].values()) >= 100
    assert runs[0]["file"] == runs[1]["file"] and str(tmp_path / "kernels") in runs[0]["file"]
