"""Columnar storage of a sweep: one Parquet file per finished chunk, and a manifest.

Layout of a sweep directory::

    DIR/manifest.json        what the sweep is (study digest, plan, engine) and its state
    DIR/study.toml           the study file as given
    DIR/chunks/chunk-000012.parquet   one per finished chunk (rows of that chunk)
    DIR/results.parquet      all rows ordered by scenario, written when every chunk is done

A chunk file is written to a temporary name, flushed to disk and renamed
(``os.replace`` is atomic on POSIX), so a sweep killed at any instant leaves
only whole chunk files; :meth:`SweepStore.completed_chunks` trusts a file only
when it carries the study's digest and columns and its rows are exactly the
scenarios (and axis values) the plan gives that chunk. The chunk
files are the record of what is done; the manifest's list is a convenience
rewritten after each chunk.
"""
from __future__ import annotations

from .._files import write_text as _write_text

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import ParameterError
from .._files import write_atomic
from .._jsonutil import dumps
from .study import METRIC_UNITS, Plan, Study

__all__ = ["SweepStore", "FORMAT", "chunk_table", "read_results"]

#: Format tag of the manifest; bump on incompatible layout changes.
FORMAT = "mrsuspension-sweep/1"
_CHUNK_NAME = "chunk-{:06d}.parquet"


def _json_write(path: Path, obj) -> None:
    write_atomic(path, lambda fh: fh.write(dumps(obj, indent=1).encode("utf-8")))


def chunk_table(study: Study, columns: dict) -> pa.Table:
    """A pyarrow table of one chunk's rows with units in the field metadata.

    ``columns`` holds the plan columns (``scenario``, ``sample``, the axis
    keys), ``chunk``, the kept metrics, ``status`` and ``diverged_at_s``. The
    metrics of a row whose status is not "ok" are written null.
    """
    fields, arrays = [], []

    def add(name: str, values, type_, unit: str = "") -> None:
        meta = {"unit": unit} if unit else None
        fields.append(pa.field(name, type_, metadata=meta))
        arrays.append(pa.array(values, type=type_))

    add("scenario", np.asarray(columns["scenario"], dtype=np.int64), pa.int64())
    add("chunk", np.asarray(columns["chunk"], dtype=np.int64), pa.int64())
    add("sample", np.asarray(columns["sample"], dtype=np.int64), pa.int64())
    for a in study.axes:
        v = columns[a.key]
        if a.kind == "text":
            add(a.key, [str(x) for x in v], pa.string())
        elif a.kind == "bool":
            add(a.key, np.asarray(v, dtype=bool), pa.bool_())
        elif a.kind == "int":
            add(a.key, np.asarray(v, dtype=np.int64), pa.int64())
        else:
            add(a.key, np.asarray(v, dtype=float), pa.float64(), a.unit)
    # A diverged scenario's metrics are null (its partial sums mean nothing), as in JSON.
    diverged = np.array([str(s) != "ok" for s in columns["status"]], dtype=bool)
    for m in study.metrics:
        add(m, pa.array(np.asarray(columns[m], dtype=float), mask=diverged), pa.float64(), METRIC_UNITS[m])
    add("status", [str(s) for s in columns["status"]], pa.string())
    d = np.asarray(columns["diverged_at_s"], dtype=float)
    add("diverged_at_s", pa.array(d, mask=np.isnan(d)), pa.float64(), "s")
    schema = pa.schema(fields, metadata={"mrsuspension.study": study.name,
                                         "mrsuspension.study_sha256": study.digest})
    return pa.Table.from_arrays(arrays, schema=schema)


def _expected_schema(study: Study) -> list:
    """(name, type) of every column :func:`chunk_table` writes for ``study``."""
    cols = {"scenario": [0], "chunk": [0], "sample": [0], "status": ["ok"], "diverged_at_s": [np.nan]}
    for a in study.axes:
        cols[a.key] = [{"text": "", "bool": False, "int": 0}.get(a.kind, 0.0)]
    for m in study.metrics:
        cols[m] = [0.0]
    return [(f.name, f.type) for f in chunk_table(study, cols).schema]


@dataclass
class SweepStore:
    """A sweep directory (see the module docstring)."""

    directory: Path

    def __post_init__(self) -> None:
        self.directory = Path(self.directory)

    # -- paths ---------------------------------------------------------------
    @property
    def manifest_path(self) -> Path:
        return self.directory / "manifest.json"

    @property
    def chunk_dir(self) -> Path:
        return self.directory / "chunks"

    @property
    def results_path(self) -> Path:
        return self.directory / "results.parquet"

    def chunk_path(self, chunk: int) -> Path:
        return self.chunk_dir / _CHUNK_NAME.format(chunk)

    # -- manifest --------------------------------------------------------------
    def exists(self) -> bool:
        return self.manifest_path.is_file()

    def read_manifest(self) -> dict:
        try:
            with open(self.manifest_path, encoding="utf-8") as fh:
                m = json.load(fh)
        except FileNotFoundError:
            raise FileNotFoundError(f"{str(self.directory)!r} holds no sweep (no manifest.json)") from None
        except json.JSONDecodeError as exc:
            raise ParameterError(f"{self.manifest_path} is not valid JSON ({exc})") from None
        except UnicodeDecodeError as exc:
            raise ParameterError(f"{self.manifest_path} is not UTF-8 text ({exc.reason} at byte {exc.start}); "
                                 "it is not a sweep's manifest") from None
        if not isinstance(m, dict):
            raise ParameterError(f"{self.manifest_path} holds a JSON {type(m).__name__}, not a sweep's manifest "
                                 f"(format {FORMAT!r})")
        if m.get("format") != FORMAT:
            raise ParameterError(f"{self.manifest_path} has format {m.get('format')!r}; expected {FORMAT!r}")
        return m

    def create(self, study: Study, plan: Plan, engine: str) -> dict:
        """Start a new sweep in an empty (or new) directory."""
        if self.exists():
            raise ParameterError(f"`--out` {str(self.directory)!r} already holds a sweep; pass --resume to "
                             "continue it, or choose another directory")
        self.chunk_dir.mkdir(parents=True, exist_ok=True)
        _write_text((self.directory / "study.toml"), study.source, encoding="utf-8")
        manifest = {
            "format": FORMAT, "study": study.name, "study_sha256": study.digest,
            "n_scenarios": plan.n, "chunk_size": study.chunk_size, "n_chunks": len(plan.chunks),
            "chunks": [list(c) for c in plan.chunks], "engine": engine,
            "t_end_s": study.t_end, "dt_s": study.dt, "control_dt_s": study.control_dt,
            "axes": [a.key for a in study.axes], "metrics": list(study.metrics),
            "completed": [], "state": "running",
        }
        _json_write(self.manifest_path, manifest)
        return manifest

    def open_for_resume(self, study: Study, plan: Plan) -> dict:
        """Check that the directory holds this very study, and clean partial writes."""
        m = self.read_manifest()
        if m["study_sha256"] != study.digest:
            raise ParameterError(f"`--resume`: {str(self.directory)!r} holds a sweep of a different study "
                             f"({m['study']!r}, sha256 {m['study_sha256'][:12]}...); the study file "
                             "changed since it started -- use a new --out")
        if [tuple(c) for c in m["chunks"]] != list(plan.chunks):
            raise ParameterError(f"`--resume`: the chunk plan of {str(self.directory)!r} differs from the "
                             "study's; use a new --out")
        for tmp in self.chunk_dir.glob("*.tmp"):
            tmp.unlink()
        return m

    def update_manifest(self, manifest: dict, completed: Iterable[int], state: str) -> None:
        manifest["completed"] = sorted(int(c) for c in completed)
        manifest["state"] = state
        _json_write(self.manifest_path, manifest)

    # -- chunks ----------------------------------------------------------------
    def write_chunk(self, chunk: int, table: pa.Table) -> Path:
        """Write one chunk atomically (temporary file, fsync, rename)."""
        return write_atomic(self.chunk_path(chunk), lambda fh: pq.write_table(table, fh))

    def completed_chunks(self, plan: Plan, study: Study) -> set[int]:
        """Chunks whose file holds exactly this study's rows for that chunk.

        A file is trusted only when it carries the study's digest, the
        columns (names and types) the study writes, and the plan's scenarios
        and axis values for that chunk. A file that cannot be read or fails
        any of these (damaged, truncated, or copied from another sweep) is
        removed, and the chunk is run again.
        """
        expected = _expected_schema(study)
        digest = study.digest.encode()
        plan_keys = ["scenario", "sample", *(a.key for a in study.axes)]
        done = set()
        for i, (start, stop) in enumerate(plan.chunks):
            path = self.chunk_path(i)
            if not path.is_file():
                continue
            try:
                table = pq.read_table(path)
                meta = table.schema.metadata or {}
                ok = (meta.get(b"mrsuspension.study_sha256") == digest
                      and [(f.name, f.type) for f in table.schema] == expected
                      and table.num_rows == stop - start
                      and np.array_equal(table.column("chunk").to_numpy(), np.full(stop - start, i)))
                if ok:
                    rows = plan.rows(start, stop)
                    for k in plan_keys:
                        got = table.column(k).to_pylist()
                        want = [x.item() if isinstance(x, np.generic) else x for x in rows[k]]
                        if got != want:
                            ok = False
                            break
            except (pa.ArrowException, OSError, KeyError, ValueError):
                ok = False
            if ok:
                done.add(i)
            else:
                path.unlink()
        return done

    def finalize(self, plan: Plan) -> Path:
        """Concatenate every chunk, ordered by scenario, into ``results.parquet``."""
        table = self.read_chunks(plan)
        if table.num_rows != plan.n:
            raise RuntimeError(f"{str(self.directory)!r}: {table.num_rows} rows for {plan.n} scenarios")
        scen = table.column("scenario").to_numpy()
        if not np.array_equal(scen, np.arange(plan.n)):
            raise RuntimeError(f"{str(self.directory)!r}: rows are not scenarios 0..{plan.n - 1} once each")
        return write_atomic(self.results_path, lambda fh: pq.write_table(table, fh))

    def read_chunks(self, plan: Plan | None = None, digest: str | None = None) -> pa.Table:
        """Every finished chunk, ordered by scenario (a partial sweep reads too).

        ``digest``: only the chunk files of the study with this digest (a damaged
        file or one of another sweep is left out, as a resume would run it again).
        """
        paths = sorted(self.chunk_dir.glob("chunk-*.parquet"))
        tables = []
        for p in paths:
            if digest is None:
                tables.append(pq.read_table(p))
                continue
            try:
                t = pq.read_table(p)
            except (pa.ArrowException, OSError):
                continue
            if (t.schema.metadata or {}).get(b"mrsuspension.study_sha256") == digest.encode():
                tables.append(t)
        if not tables:
            raise FileNotFoundError(f"{str(self.directory)!r} holds no finished chunk yet")
        try:
            table = pa.concat_tables(tables)
        except pa.ArrowInvalid as exc:
            raise ParameterError(f"{str(self.directory)!r}: its chunk files hold different columns "
                                 f"({str(exc).splitlines()[0][:120]}); resume the sweep to recompute them") from None
        order = np.argsort(table.column("scenario").to_numpy(), kind="stable")
        return table.take(pa.array(order)).combine_chunks()


def read_results(directory: str | Path) -> tuple[pa.Table, dict]:
    """The results of a sweep directory and its manifest.

    ``results.parquet`` when the sweep is complete, else the finished chunks
    (the manifest's ``state`` says which).
    """
    store = SweepStore(Path(directory))
    manifest = store.read_manifest()
    if store.results_path.is_file():
        return pq.read_table(store.results_path), manifest
    return store.read_chunks(digest=str(manifest.get("study_sha256", ""))), manifest
