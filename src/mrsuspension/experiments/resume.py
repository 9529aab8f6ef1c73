"""Resuming a long job: every finished step is kept on disk, keyed by its inputs.

``mrsuspension reproduce`` runs for minutes. :class:`StepStore` keeps the
result of each finished step in a directory (``OUT/.resume``), under a key
made of the step's label, the job's inputs (as JSON) and a stamp of the code
and the numeric libraries that computed it: every ``.py`` file of the
package and the versions of numpy, scipy, numba and casadi. A rerun with the
same inputs and the same code loads the finished steps instead of computing
them again (an interrupted run resumes where it stopped); any change of an
input, of a source file or of a library version computes afresh.

A kept step is data, never code: one ``.npz`` file (read with
``allow_pickle=False``) holding the result's arrays and a JSON document of
everything else (numbers, strings, lists, dicts, tuples and the package's own
dataclasses, rebuilt field by field without running any code of the file),
with the sha256 of that content and the step's full key. A file that fails to
parse, whose hash does not match or that was kept under another key (a step
of other inputs or code renamed or copied to this name) is ignored and the
step computed again. A result of any other type
is returned but not kept (a note says so). Files are written through
:func:`mrsuspension._files.write_atomic`, so nothing is ever half-written.
Each step keeps one result, the latest: a step computed with other inputs or
code replaces the one kept before.
"""
from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import importlib
import io
import json
import math
import re
import time
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._files import write_atomic

__all__ = ["StepStore", "code_stamp", "encode_result", "decode_result"]

_PACKAGE_DIR = Path(__file__).resolve().parents[1]
_PACKAGE = "mrsuspension"
_LIBRARIES = ("numpy", "scipy", "numba", "casadi")
_STAMP: str | None = None
_SUFFIX = ".npz"
_DOC_KEY = "__document__"


def code_stamp() -> str:
    """sha256 of every source file of the package and the numeric libraries' versions."""
    global _STAMP
    if _STAMP is None:
        h = hashlib.sha256()
        for path in sorted(_PACKAGE_DIR.rglob("*.py")):
            h.update(str(path.relative_to(_PACKAGE_DIR)).encode())
            h.update(path.read_bytes())
        for lib in _LIBRARIES:
            try:
                version = metadata.version(lib)
            except metadata.PackageNotFoundError:
                version = "absent"
            h.update(f"{lib}={version}".encode())
        _STAMP = h.hexdigest()
    return _STAMP


class _NotStorable(TypeError):
    """A result holds a value the data format cannot keep."""


def encode_result(obj) -> tuple[dict, dict[str, np.ndarray]]:
    """(JSON-able document, arrays) of ``obj``; raises TypeError on a type it cannot keep.

    Kept: None, bool, int, float (NaN and inf too), str, list, tuple, dict,
    numpy arrays of numbers, booleans or strings, numpy scalars and dataclasses
    defined in this package.
    """
    arrays: dict[str, np.ndarray] = {}

    def enc(x):
        if x is None or isinstance(x, (bool, str)):
            return x
        if isinstance(x, (int, np.integer)) and not isinstance(x, np.bool_):
            return int(x)
        if isinstance(x, np.bool_):
            return bool(x)
        if isinstance(x, (float, np.floating)):
            v = float(x)
            return v if math.isfinite(v) else {"__float__": repr(v)}
        if isinstance(x, np.ndarray):
            if x.dtype.kind not in "biufcUS":
                raise _NotStorable(f"an array of dtype {x.dtype}")
            key = f"a{len(arrays)}"
            arrays[key] = x
            return {"__array__": key}
        if isinstance(x, list):
            return [enc(v) for v in x]
        if isinstance(x, tuple):
            return {"__tuple__": [enc(v) for v in x]}
        if isinstance(x, dict):
            if all(isinstance(k, str) and not k.startswith("__") for k in x):
                return {k: enc(v) for k, v in x.items()}
            return {"__items__": [[enc(k), enc(v)] for k, v in x.items()]}
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            cls = type(x)
            if not cls.__module__.startswith(_PACKAGE + "."):
                raise _NotStorable(f"a {cls.__module__}.{cls.__qualname__}")
            return {"__dataclass__": f"{cls.__module__}:{cls.__qualname__}",
                    "fields": {f.name: enc(getattr(x, f.name)) for f in dataclasses.fields(x)}}
        raise _NotStorable(f"a {type(x).__module__}.{type(x).__qualname__}")

    return enc(obj), arrays


def _dataclass(path: str):
    """The package's dataclass named ``module:qualname``; anything else is refused."""
    module, _, qualname = path.partition(":")
    if not (module == _PACKAGE or module.startswith(_PACKAGE + ".")) or not re.fullmatch(
            r"[A-Za-z_][A-Za-z0-9_.]*", module + "." + qualname):
        raise ValueError(f"a kept result names a class outside the package ({path!r})")
    cls = importlib.import_module(module)
    for part in qualname.split("."):
        cls = getattr(cls, part)
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise ValueError(f"{path!r} is not a dataclass of the package")
    return cls


def decode_result(doc, arrays) -> Any:
    """The inverse of :func:`encode_result`: no code of the file is run (a
    dataclass is rebuilt by setting its fields, without calling its methods)."""

    def dec(x):
        if isinstance(x, list):
            return [dec(v) for v in x]
        if not isinstance(x, dict):
            return x
        if "__float__" in x:
            return float(x["__float__"])
        if "__array__" in x:
            return np.asarray(arrays[x["__array__"]])
        if "__tuple__" in x:
            return tuple(dec(v) for v in x["__tuple__"])
        if "__items__" in x:
            return {_hashable(dec(k)): dec(v) for k, v in x["__items__"]}
        if "__dataclass__" in x:
            cls = _dataclass(x["__dataclass__"])
            names = {f.name for f in dataclasses.fields(cls)}
            fields = x["fields"]
            if set(fields) != names:
                raise ValueError(f"kept fields of {x['__dataclass__']} differ from the class's")
            obj = object.__new__(cls)
            for k, v in fields.items():
                object.__setattr__(obj, k, dec(v))
            return obj
        return {k: dec(v) for k, v in x.items()}

    return dec(doc)


def _hashable(k):
    return tuple(_hashable(v) for v in k) if isinstance(k, list) else k


def _digest(doc_bytes: bytes, arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256(doc_bytes)
    for key in sorted(arrays):
        a = np.ascontiguousarray(arrays[key])
        h.update(f"{key}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def dump_step(result, compute_s: float, key: str = "") -> bytes:
    """The bytes of one kept step (npz: arrays + JSON document + its sha256); ``key``
    (the step's full key) is kept in the document for :func:`load_step` to check."""
    doc, arrays = encode_result(result)
    body = json.dumps({"result": doc, "compute_s": float(compute_s), "key": str(key)}).encode()   # key order kept
    digest = _digest(body, arrays)
    buf = io.BytesIO()
    np.savez(buf, **arrays, **{_DOC_KEY: np.frombuffer(body, dtype=np.uint8),
                               "__sha256__": np.frombuffer(digest.encode(), dtype=np.uint8)})
    return buf.getvalue()


def load_step(path, key: str | None = None) -> tuple[Any, float]:
    """(result, compute_s) of a kept step; ValueError (or OSError) when the file
    is not one, fails its hash, holds anything but data, or (``key`` given) was
    kept under another key: a step of other inputs, code or label renamed to this one."""
    with np.load(path, allow_pickle=False) as z:
        names = set(z.files)
        if _DOC_KEY not in names or "__sha256__" not in names:
            raise ValueError("not a kept step")
        body = z[_DOC_KEY].tobytes()
        digest = z["__sha256__"].tobytes().decode("ascii")
        arrays = {k: z[k] for k in names - {_DOC_KEY, "__sha256__"}}
    if _digest(body, arrays) != digest:
        raise ValueError("content hash mismatch")
    kept = json.loads(body.decode("utf-8"))
    if key is not None and kept.get("key") != key:
        raise ValueError("kept for another step, other inputs or other code")
    return decode_result(kept["result"], arrays), float(kept["compute_s"])


class StepStore:
    """Finished steps of one job in ``directory`` (None: keep nothing, always compute).

    Parameters
    ----------
    directory : path or None
        Where the steps are kept (created on the first store).
    inputs : dict
        Everything the job's results depend on besides the code (JSON-able;
        e.g. the quick flag and the setup). Part of every step's key.
    say : callable, optional
        Progress messages ("... loaded, finished earlier").
    reuse : bool
        False: compute every step afresh (and keep the new results).
    """

    def __init__(self, directory, inputs: dict, say: Callable[[str], None] | None = None, *,
                 reuse: bool = True):
        self.directory = None if directory is None else Path(directory)
        self.reuse = bool(reuse)
        self._inputs = json.dumps(inputs, sort_keys=True, default=repr)
        self._say = say or (lambda msg: None)
        #: labels of the steps loaded / computed in this run
        self.loaded: list[str] = []
        self.computed: list[str] = []
        #: label -> wall time [s] the step took when it was computed (in this run or before)
        self.compute_s: dict[str, float] = {}

    def _key(self, label: str) -> str:
        return hashlib.sha256("\0".join((label, self._inputs, code_stamp())).encode()).hexdigest()

    def _path(self, label: str) -> Path:
        key = self._key(label)[:20]
        slug = re.sub(r"[^a-z0-9]+", "-", label.lower()).strip("-")[:48]
        return self.directory / f"{slug}-{key}{_SUFFIX}"

    def has(self, label: str) -> bool:
        """True when :meth:`run` would load step ``label`` (an identical step
        finished before and ``reuse`` is on); the file is not checked further."""
        return self.directory is not None and self.reuse and self._path(label).is_file()

    def run(self, label: str, compute: Callable[[], Any], *, timed: bool = False) -> Any:
        """The result of step ``label``: loaded when an identical step finished
        before, else ``compute()`` (then kept). ``timed``: ``compute()`` returns
        ``(result, seconds)``, the step's own compute time (a step computed in
        another process, :mod:`.background`)."""
        if self.directory is None:
            return self._compute(label, compute, timed)
        path = self._path(label)
        if self.reuse and path.is_file():
            try:
                out, seconds = load_step(path, self._key(label))
            except Exception as exc:  # noqa: BLE001 - a damaged or foreign file: compute again
                self._say(f"{label}: kept result {path.name} not used ({type(exc).__name__}: {exc}); "
                          "computing again")
            else:
                self.loaded.append(label)
                self.compute_s[label] = seconds
                self._say(f"{label}: finished earlier (took {seconds:.1f} s), loaded from {path.parent}")
                return out
        out = self._compute(label, compute, timed)
        try:
            payload = dump_step(out, self.compute_s[label], self._key(label))
        except (TypeError, ValueError) as exc:
            self._say(f"{label}: result not kept for resuming ({type(exc).__name__}: {exc})")
            return out
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, lambda fh: fh.write(payload))
        except OSError as exc:
            self._say(f"{label}: result not kept for resuming ({exc})")
            return out
        # One kept result per step: older ones (other inputs or code) are removed.
        slug = path.name[:-(21 + len(_SUFFIX))]   # "<slug>-<20 hex digits>.npz"
        for old in path.parent.glob(slug + "-*"):
            if old != path and re.fullmatch(re.escape(slug) + r"-[0-9a-f]{20}\.(npz|pkl)", old.name):
                with contextlib.suppress(OSError):
                    old.unlink()
        return out

    def _compute(self, label: str, compute: Callable[[], Any], timed: bool = False) -> Any:
        t0 = time.perf_counter()
        out = compute()
        self.compute_s[label] = time.perf_counter() - t0
        if timed:
            out, self.compute_s[label] = out
        self.computed.append(label)
        return out
