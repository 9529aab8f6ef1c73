"""Running a compiled ``nogil`` kernel over lane groups on worker threads.

The kernels advance independent groups of scenarios, so a chunk of steps
is parallel over groups. Instead of a ``prange`` loop (a numba parallel
region, whose gufunc wrapper recompiles and re-optimises the whole kernel
body a second time: about a third of the first compile), the kernel is an
ordinary ``nogil`` function of a group range ``(g0, g1)`` and this module
hands group blocks to Python worker threads. The threads run compiled code
with the GIL released; scheduling is dynamic (a thread that loses its core
to another process does not hold up the chunk), so the split matches what
``prange`` with ``parallel_chunksize(1)`` did.

The number of threads is :func:`numba.get_num_threads` (``NUMBA_NUM_THREADS``,
or what :func:`numba.set_num_threads` set), never more than the groups.
"""
from __future__ import annotations

import itertools
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numba

__all__ = ["run_groups", "kernel_threads"]

_POOL: ThreadPoolExecutor | None = None
_POOL_SIZE = 0
_POOL_PID = 0            # the process the pool's threads belong to (a forked child has none)
_POOL_LOCK = threading.Lock()


def kernel_threads(n_groups: int) -> int:
    """Threads a chunk of ``n_groups`` groups runs on: numba's thread count,
    at most one per group."""
    return max(1, min(int(numba.get_num_threads()), int(n_groups)))


def _pool(workers: int) -> ThreadPoolExecutor:
    global _POOL, _POOL_SIZE, _POOL_PID
    with _POOL_LOCK:
        if _POOL_PID != os.getpid():      # forked: the parent's threads do not exist here
            _POOL, _POOL_SIZE, _POOL_PID = None, 0, os.getpid()
        if _POOL is None or _POOL_SIZE < workers:
            old = _POOL
            _POOL = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="mrsuspension-kernel")
            _POOL_SIZE = workers
            if old is not None:
                old.shutdown(wait=False)
        return _POOL


def _after_fork_in_child() -> None:
    global _POOL_LOCK
    _POOL_LOCK = threading.Lock()   # it may have been held by a parent thread at the fork


os.register_at_fork(after_in_child=_after_fork_in_child)


def run_groups(kernel, n_groups: int, args: tuple, threads: int | None = None) -> None:
    """Call ``kernel(g0, g1, *args)`` over the groups ``0 .. n_groups - 1``.

    Parameters
    ----------
    kernel : numba dispatcher
        A ``nogil`` compiled function advancing groups ``g0 .. g1 - 1``.
    n_groups : int
        Number of groups.
    args : tuple
        The kernel's other arguments (shared by every call; each group writes
        only its own scenarios' entries).
    threads : int, optional
        Threads to use; default :func:`kernel_threads`.

    Notes
    -----
    The calling thread works too. Groups are taken in blocks (about sixteen
    per thread) from a shared counter, so the blocks are spread dynamically and
    the last block to finish is short (a caller that orders its groups costly
    first, as the control benchmark does, leaves the threads little to wait for
    at the end of a chunk). An exception of any call is raised here after every
    thread has stopped.
    """
    n_groups = int(n_groups)
    if n_groups <= 0:
        return
    threads = kernel_threads(n_groups) if threads is None else max(1, min(int(threads), n_groups))
    if threads == 1:
        kernel(0, n_groups, *args)
        return
    block = max(1, n_groups // (16 * threads))
    counter = itertools.count()   # next() of a count is atomic under the GIL
    failed = threading.Event()

    def work():
        while not failed.is_set():
            g0 = next(counter) * block
            if g0 >= n_groups:
                return
            try:
                kernel(g0, min(g0 + block, n_groups), *args)
            except BaseException:
                failed.set()
                raise

    futures = [_pool(threads - 1).submit(work) for _ in range(threads - 1)]
    error = None
    try:
        work()
    except BaseException as exc:  # wait for the others before raising
        error = exc
    for f in futures:
        exc = f.exception()
        if exc is not None and error is None:
            error = exc
    if error is not None:
        raise error
