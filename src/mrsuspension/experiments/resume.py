"""Resuming a long job: every finished step is kept on disk, keyed by its inputs.

``mrsuspension reproduce`` runs for minutes. :class:`StepStore` keeps the
result of each finished step in a directory (``OUT/.resume``), under a key
made of the step's label, the job's inputs (as JSON) and a stamp of the code
and the numeric libraries that computed it: every ``.py`` file of the
package and the versions of numpy, scipy, numba and casadi. A rerun with the
same inputs and the same code loads the finished steps instead of computing
them again (an interrupted run resumes where it stopped); any change of an
input, of a source file or of a library version computes afresh. A result
that cannot be stored (not picklable) is recomputed on the next run, with a
note; nothing is ever lost or half-written (files are written to a temporary
name and renamed). Each step keeps one result, the latest: a step computed
with other inputs or code replaces the one kept before.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import pickle
import re
import time
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from .._files import write_atomic

__all__ = ["StepStore", "code_stamp"]

_PACKAGE_DIR = Path(__file__).resolve().parents[1]
_LIBRARIES = ("numpy", "scipy", "numba", "casadi")
_STAMP: str | None = None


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

    def _path(self, label: str) -> Path:
        key = hashlib.sha256("\0".join((label, self._inputs, code_stamp())).encode()).hexdigest()[:20]
        slug = re.sub(r"[^a-z0-9]+", "-", label.lower()).strip("-")[:48]
        return self.directory / f"{slug}-{key}.pkl"

    def run(self, label: str, compute: Callable[[], Any]) -> Any:
        """The result of step ``label``: loaded when an identical step finished
        before, else ``compute()`` (then kept)."""
        if self.directory is None:
            return self._compute(label, compute)
        path = self._path(label)
        if self.reuse and path.is_file():
            try:
                with path.open("rb") as fh:
                    kept = pickle.load(fh)
                out, seconds = kept["result"], float(kept["compute_s"])
            except Exception as exc:  # a damaged file: compute again
                self._say(f"{label}: kept result unreadable ({type(exc).__name__}); computing again")
            else:
                self.loaded.append(label)
                self.compute_s[label] = seconds
                self._say(f"{label}: finished earlier (took {seconds:.1f} s), loaded from {path.parent}")
                return out
        out = self._compute(label, compute)
        try:
            payload = pickle.dumps({"result": out, "compute_s": self.compute_s[label]},
                                   protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:
            self._say(f"{label}: result not kept for resuming ({type(exc).__name__}: {exc})")
            return out
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, lambda fh: fh.write(payload))
        except OSError as exc:
            self._say(f"{label}: result not kept for resuming ({exc})")
            return out
        # One kept result per step: older ones (other inputs or code) are removed.
        slug = path.name[:-25]   # "<slug>-<20 hex digits>.pkl"
        for old in path.parent.glob(slug + "-*.pkl"):
            if old != path and re.fullmatch(re.escape(slug) + r"-[0-9a-f]{20}\.pkl", old.name):
                with contextlib.suppress(OSError):
                    old.unlink()
        return out

    def _compute(self, label: str, compute: Callable[[], Any]) -> Any:
        t0 = time.perf_counter()
        out = compute()
        self.compute_s[label] = time.perf_counter() - t0
        self.computed.append(label)
        return out
