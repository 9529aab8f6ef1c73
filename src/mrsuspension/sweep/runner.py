"""Run a study: chunks of scenarios, in process or on dask.distributed, stored as they finish.

The plan of a study (:meth:`Study.plan`) cuts the scenarios into chunks of
``chunk_size``; a chunk is one call of the batched engine
(:func:`mrsuspension.simulate.simulate` with ``record=False``) and one dask
task. The chunks depend on the study alone -- not on the number of workers
-- so every executor computes the same batches and gives the same numbers
bit for bit, and a resumed sweep fits the chunks it kept.

Executors
---------
* in process: the chunks one after another in this Python process;
* a dask ``LocalCluster`` of ``workers`` processes (one thread each: the
  numpy engine holds the GIL);
* an existing cluster at ``scheduler`` (``tcp://host:8786``); its workers
  need mrsuspension installed. Results come back to this process, which
  alone writes the store, so the workers need no shared file system.
"""
from __future__ import annotations

import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, TextIO

import numpy as np

from .._files import DirectoryLock
from ..errors import ParameterError, SweepInterruptedError
from ..simulate import kernel_available
from .store import SweepStore, chunk_table
from .study import Plan, Study

__all__ = ["run_sweep", "run_chunk", "resolve_engine", "SweepResult", "Progress", "numba_available"]


def numba_available() -> bool:
    """True when the compiled kernel imports (:func:`mrsuspension.simulate.kernel_available`)."""
    return kernel_available()


def resolve_engine(option: str) -> str:
    """The engine a study option selects: ``"auto"`` is numba when available, else numpy.

    Raises
    ------
    ValueError
        For ``"numba"`` when the compiled kernel cannot be imported.
    """
    if option == "numpy":
        return "numpy"
    if option == "numba":
        if not numba_available():
            raise ParameterError("`study.engine` = \"numba\" but the compiled kernel is not available "
                             "(mrsuspension.simulate.kernel or numba missing); use \"auto\" or \"numpy\"")
        return "numba"
    if option == "auto":
        return "numba" if numba_available() else "numpy"
    raise ParameterError(f"`engine` must be 'auto', 'numba' or 'numpy' (got {option!r})")


def run_chunk(study: Study, chunk: int, rows: dict, engine: str,
              progress: Callable[[float], None] | None = None,
              numba_threads: int | None = None) -> dict:
    """Simulate one chunk; the unit of work of every executor (and one dask task).

    Parameters
    ----------
    study : Study
    chunk : int
        Chunk index (stored with each row).
    rows : dict of ndarray
        The plan columns of the chunk's scenarios (:meth:`Plan.rows`).
    engine : {"numpy", "numba"}
    progress : callable, optional
        Passed to :func:`simulate` (fraction of the chunk done).
    numba_threads : int, optional
        Threads of the numba kernel in this process (so that
        several worker processes on one machine do not oversubscribe its
        cores). The scenarios are independent, so this changes no result.

    Returns
    -------
    dict
        ``columns`` (plan columns, ``chunk``, the kept metrics, ``status``,
        ``diverged_at_s``), ``warnings`` (unique messages) and ``elapsed_s``.
    """
    from ..simulate import simulate

    t0 = time.perf_counter()
    if engine == "numba" and numba_threads is not None:
        import numba
        numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))
    n = len(rows["scenario"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scenarios = [study.build_scenario({k: v[i] for k, v in rows.items()}) for i in range(n)]
        res = simulate(scenarios, t_end=study.t_end, dt=study.dt, control_dt=study.control_dt,
                       metrics_start=study.metrics_start, record=False, engine=engine,
                       progress=progress)
    cols = {k: np.asarray(v) for k, v in rows.items()}
    cols["chunk"] = np.full(n, chunk, dtype=np.int64)
    from ..summary import RUNNING_METRICS

    ok = np.array([s == "ok" for s in res.status])
    for m in study.metrics:
        # a diverged scenario stores null (NaN in Parquet), never its partial sums
        cols[m] = np.where(ok, np.asarray(res.summary[RUNNING_METRICS[m]], dtype=float), np.nan)
    cols["status"] = list(res.status)
    cols["diverged_at_s"] = np.asarray(res.diverged_at, dtype=float)
    return {"chunk": chunk, "columns": cols, "warnings": sorted({str(w.message) for w in caught}),
            "elapsed_s": time.perf_counter() - t0, "engine": res.engine}


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else (f"{m}m{sec:02d}s" if m else f"{sec}s")


class Progress:
    """Scenarios done, rate and ETA, written to ``stream`` (stderr by default).

    On a terminal one line is redrawn; elsewhere (a log file, a pipe) a line is
    written at most every ``interval`` seconds and at the end. The rate counts
    only the scenarios run in this session, not those a resume skipped.
    """

    def __init__(self, total: int, already: int = 0, stream: TextIO | None = None,
                 interval: float = 1.0, clock: Callable[[], float] = time.monotonic):
        self.total = total
        self.already = already
        self.done = 0
        self.partial = 0.0
        self.diverged = 0
        self.stream = stream
        self.interval = interval
        self.clock = clock
        self.start = clock()
        self._last = -math.inf
        self._tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())

    @property
    def rate(self) -> float:
        """Scenarios per second in this session."""
        dt = self.clock() - self.start
        return (self.done + self.partial) / dt if dt > 0 else 0.0

    def line(self) -> str:
        n = self.already + self.done
        left = self.total - n - self.partial
        rate = self.rate
        eta = left / rate if rate > 0 else math.inf
        pct = 100.0 * n / self.total if self.total else 100.0
        return (f"sweep: {n}/{self.total} scenarios ({pct:.1f} %), {rate:.3g} scenarios/s, "
                f"ETA {_duration(eta) if left > 0 else '0s'}, {self.diverged} diverged")

    def advance(self, n: int, diverged: int = 0) -> None:
        self.done += n
        self.partial = 0.0
        self.diverged += diverged
        self._emit(force=self.already + self.done >= self.total)

    def fraction(self, n_in_flight: float) -> None:
        self.partial = n_in_flight
        self._emit()

    def _emit(self, force: bool = False) -> None:
        if self.stream is None:
            return
        now = self.clock()
        if not force and now - self._last < self.interval:
            return
        self._last = now
        if self._tty:
            self.stream.write("\r" + self.line() + ("\n" if force else ""))
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    success : bool
        Every chunk is stored and ``results.parquet`` written.
    status : str
        "complete".
    message : str
    directory, results_path : Path
    n_scenarios, n_chunks : int
    n_run, n_skipped : int
        Scenarios simulated in this session / kept from an earlier one.
    n_diverged : int
        Diverged scenarios in the whole table.
    elapsed_s : float
        Wall time of this session, start-up included [s].
    compute_s : float
        Wall time from the first task submitted to the last chunk stored [s].
    scenarios_per_s : float
        ``n_run / elapsed_s``.
    engine, executor : str
    warnings : tuple of str
        Unique warnings raised while simulating (e.g. a design delay rounded
        to whole controller samples).
    """

    success: bool
    status: str
    message: str
    directory: Path
    results_path: Path
    n_scenarios: int
    n_chunks: int
    n_run: int
    n_skipped: int
    n_diverged: int
    elapsed_s: float
    compute_s: float
    scenarios_per_s: float
    engine: str
    executor: str
    warnings: tuple = field(default=())

    def to_dict(self) -> dict:
        return {"success": self.success, "status": self.status, "message": self.message,
                "directory": str(self.directory), "results": str(self.results_path),
                "n_scenarios": self.n_scenarios, "n_chunks": self.n_chunks, "n_run": self.n_run,
                "n_skipped": self.n_skipped, "n_diverged": self.n_diverged,
                "elapsed_s": self.elapsed_s, "compute_s": self.compute_s,
                "scenarios_per_s": self.scenarios_per_s, "engine": self.engine,
                "executor": self.executor, "warnings": list(self.warnings)}


def run_sweep(study: Study, out: str | Path, *, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False,
              progress: TextIO | None = sys.stderr, interval: float = 1.0) -> SweepResult:
    """Run (or resume) a study into the directory ``out``.

    Parameters
    ----------
    study : Study
        From :func:`mrsuspension.sweep.load_study`.
    out : path
        Sweep directory (created). It must not hold another sweep unless
        ``resume`` is set.
    scheduler : str, optional
        Address of a running dask scheduler, e.g. ``"tcp://host:8786"``.
    workers : int, optional
        Without ``scheduler``: 1 runs in this process; N > 1 starts a dask
        LocalCluster of N worker processes (each numba kernel then gets
        cores / N threads). Default: all cores -- in process with the numba
        engine (its kernel is already parallel over the scenarios of a
        chunk), a LocalCluster of one process per core with the numpy
        engine (which holds the GIL); in process whenever one chunk is left.
    resume : bool
        Continue a sweep in ``out``: finished chunks are kept and skipped.
    progress : text stream, optional
        Where progress lines go (None: silent).

    Returns
    -------
    SweepResult

    Raises
    ------
    ParameterError (a ValueError)
        For a directory that holds another sweep (or a different study on
        resume), a directory another live run (process) is writing into
        (``.mrsuspension.lock``), ``workers`` < 1, or ``workers`` together
        with ``scheduler``.

    Notes
    -----
    A LocalCluster starts its workers by re-importing the calling script, so
    a script that calls this with ``workers`` > 1 needs the usual
    ``if __name__ == "__main__":`` guard (the ``mrsuspension`` command has it).
    """
    t_start = time.perf_counter()
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ParameterError(f"`--workers` must be a positive integer (got {workers!r})")
        if scheduler is not None:
            raise ParameterError("`--workers` sets the size of a local cluster; with `--scheduler` the "
                             "cluster has its own workers -- give one of the two")
    store = SweepStore(Path(out))
    plan = study.plan()
    # Connect before anything is written: an unreachable scheduler fails in
    # seconds and leaves no half-made sweep directory.
    client = _connect(scheduler) if scheduler is not None else None
    # One live run per sweep directory (the CLI holds it already: the lock nests).
    lock = DirectoryLock(store.directory)
    try:
        store.directory.mkdir(parents=True, exist_ok=True)
        if not lock.acquire():
            raise ParameterError(lock.refusal("out"))
    except BaseException:
        if client is not None:
            client.close()
        raise
    try:
        return _run_locked(study, store, plan, client, resume=resume, scheduler=scheduler, workers=workers,
                           progress=progress, interval=interval, t_start=t_start)
    finally:
        lock.release()


def _run_locked(study: Study, store: SweepStore, plan: Plan, client, *, resume: bool, scheduler, workers,
                progress, interval: float, t_start: float) -> SweepResult:
    """:func:`run_sweep` once its directory is locked and its scheduler reached."""
    if resume and store.exists():
        manifest = store.open_for_resume(study, plan)
        engine = manifest["engine"]
        if engine == "numba" and not numba_available():
            raise ParameterError("`--resume`: this sweep ran on the numba engine, which is not "
                             "available now; resume where numba is installed, or use a new --out")
        done = store.completed_chunks(plan, study)
    else:
        engine = resolve_engine(study.engine)
        manifest = store.create(study, plan, engine)
        done = set()
    pending = [i for i in range(len(plan.chunks)) if i not in done]
    n_skipped = sum(plan.chunks[i][1] - plan.chunks[i][0] for i in done)
    prog = Progress(plan.n, already=n_skipped, stream=progress, interval=interval)
    caught: set[str] = set()

    def store_chunk(out_: dict) -> None:
        i = out_["chunk"]
        table = chunk_table(study, out_["columns"])
        store.write_chunk(i, table)
        done.add(i)
        store.update_manifest(manifest, done, "running")
        caught.update(out_["warnings"])
        n_div = sum(s != "ok" for s in out_["columns"]["status"])
        prog.advance(len(out_["columns"]["scenario"]), n_div)

    cpus = os.cpu_count() or 1
    if scheduler is None:
        if workers is not None:
            n_workers = workers
        else:
            n_workers = 1 if engine == "numba" else cpus
        local = n_workers == 1 or len(pending) <= 1
    else:
        local = False
    t_compute = time.perf_counter()
    try:
        if not pending:
            executor = "none (all chunks already done)"
            if client is not None:
                client.close()
        elif local:
            executor = "in-process"
            for i in pending:
                start, stop = plan.chunks[i]
                store_chunk(run_chunk(study, i, plan.rows(start, stop), engine,
                                      progress=lambda f, m=stop - start: prog.fraction(f * m)))
        else:
            executor, t_compute = _run_dask(study, plan, pending, engine, scheduler,
                                            min(n_workers, len(pending)) if scheduler is None else None,
                                            store_chunk, cpus, client)
    except KeyboardInterrupt:
        store.update_manifest(manifest, done, "interrupted")
        n_done = sum(plan.chunks[i][1] - plan.chunks[i][0] for i in done)
        raise SweepInterruptedError(
            f"sweep interrupted: {n_done} of {plan.n} scenarios ({len(done)} of {len(plan.chunks)} "
            f"chunks) are stored in {str(store.directory)!r}; resume with: mrsuspension sweep "
            f"{str(store.directory / 'study.toml')!r} --out {str(store.directory)!r} --resume") from None
    compute_s = time.perf_counter() - t_compute
    store.finalize(plan)
    store.update_manifest(manifest, done, "complete")
    import pyarrow.parquet as pq
    status = pq.read_table(store.results_path, columns=["status"]).column("status").to_pylist()
    n_div = sum(s != "ok" for s in status)
    elapsed = time.perf_counter() - t_start
    n_run = plan.n - n_skipped
    for w in sorted(caught):
        if progress is not None:
            progress.write(f"sweep: warning (from the simulations): {w}\n")
    return SweepResult(
        success=True, status="complete",
        message=f"{plan.n} scenarios in {len(plan.chunks)} chunks stored in {store.results_path}"
                + (f"; {n_div} diverged" if n_div else ""),
        directory=store.directory, results_path=store.results_path, n_scenarios=plan.n,
        n_chunks=len(plan.chunks), n_run=n_run, n_skipped=n_skipped, n_diverged=n_div,
        elapsed_s=elapsed, compute_s=compute_s,
        scenarios_per_s=n_run / elapsed if elapsed > 0 else 0.0, engine=engine,
        executor=executor, warnings=tuple(sorted(caught)))


#: Seconds to wait for a dask scheduler before giving up.
CONNECT_TIMEOUT_S = 5.0


def _import_distributed():
    try:
        import distributed
    except ImportError:  # pragma: no cover - the extra is installed in CI
        raise ParameterError("running on dask needs dask.distributed: pip install 'mrsuspension[distributed]'"
                             "; or pass --workers 1 to run in process") from None
    return distributed


def _connect(scheduler: str, timeout: float = CONNECT_TIMEOUT_S):
    """A client of the scheduler at ``scheduler``, or a ParameterError within ``timeout`` s."""
    distributed = _import_distributed()
    try:
        return distributed.Client(scheduler, timeout=f"{timeout:g}s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        detail = " ".join(str(exc).split()) or type(exc).__name__
        raise ParameterError(f"`--scheduler` {scheduler!r}: no dask scheduler answered within "
                             f"{timeout:g} s ({detail[:200]}); start one (dask scheduler) or drop "
                             "--scheduler to run locally") from None


def _run_dask(study: Study, plan: Plan, pending: list[int], engine: str, scheduler: str | None,
              n_workers: int | None, store_chunk: Callable[[dict], Any],
              cpus: int, client=None) -> tuple[str, float]:
    """Submit one task per pending chunk and store each as it completes."""
    distributed = _import_distributed()
    LocalCluster, as_completed = distributed.LocalCluster, distributed.as_completed
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = distributed.Client(cluster)
        executor = f"dask LocalCluster ({n_workers} worker processes)"
    else:
        client = client if client is not None else _connect(scheduler)
        executor = f"dask cluster at {scheduler}"
    # A local cluster shares this machine's cores among its workers; a remote
    # cluster's workers keep numba's default (NUMBA_NUM_THREADS on each worker).
    threads = max(1, cpus // n_workers) if cluster is not None else None
    futures = []
    try:
        t_compute = time.perf_counter()
        for i in pending:
            start, stop = plan.chunks[i]
            futures.append(client.submit(run_chunk, study, i, plan.rows(start, stop), engine,
                                         numba_threads=threads, pure=False))
        for fut in as_completed(futures):
            store_chunk(fut.result())
            fut.release()
    finally:
        for fut in futures:
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
    return executor, t_compute
