"""Sections of ``reproduce`` that run beside the others, in a process of their own.

On two cores most sections of ``reproduce`` keep both busy (the kernel runs
a batch on every core, the bound solves its starts side by side), but some
run on one core only: the kernel's first compile, the LMI criteria, the
serial parts of the estimated-state and preview sections. :class:`Background` runs such
work in one spawned worker process while the main process goes on, so the
one-core phases of both overlap. A background task is an importable
function with picklable arguments; its result comes back with its own wall
time (the time it computed, not the time the main process waited).

The worker dies with the main process (:func:`mrsuspension._process.die_with_parent`).
If it fails or cannot start, :meth:`Background.result` raises and the caller
computes the section itself.
"""
from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

__all__ = ["Background"]


def _init(parent_pid: int, env: dict) -> None:
    os.environ.update(env)      # before any task imports the libraries that read it
    from .._process import die_with_parent
    die_with_parent(parent_pid)


def _timed(fn, args, kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


class Background:
    """One spawned worker process running tasks in the order they are submitted.

    ``env``: environment variables set in the worker before its first task
    (``reproduce`` compiles the kernel in one with ``NUMBA_OPT=1``).

    Examples
    --------
    >>> bg = Background()                       # doctest: +SKIP
    >>> job = bg.submit(sum, [1, 2, 3])         # doctest: +SKIP
    >>> bg.result(job)                          # doctest: +SKIP
    (6, 1.2e-06)
    """

    def __init__(self, env: dict | None = None):
        self._pool: ProcessPoolExecutor | None = None
        self._env = dict(env or {})

    def submit(self, fn, *args, **kwargs) -> Future:
        """Queue ``fn(*args, **kwargs)`` in the worker; returns its future.

        A worker that died (killed, out of memory, failed to start) fails the
        future instead of raising here, so that :meth:`result` raises and the
        caller computes the task itself, as for a task that failed."""
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_init, initargs=(os.getpid(), self._env))
        try:
            return self._pool.submit(_timed, fn, args, kwargs)
        except (BrokenProcessPool, RuntimeError) as exc:   # RuntimeError: the pool was shut down
            failed: Future = Future()
            failed.set_exception(exc)
            return failed

    @staticmethod
    def result(job: Future):
        """``(result, seconds)`` of a submitted task (waits for it; raises its error)."""
        return job.result()

    def close(self) -> None:
        """Stop the worker (queued tasks are cancelled)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
