"""The chunk loop of both engines' drivers.

:func:`mrsuspension.simulate.engine.run` (the quarter car) and
:func:`mrsuspension.vehicle.engine.run_vehicles` own what differs between
them (packing, state, the result); both hand the steps of a record to their
stepper through :func:`drive`, chunk after chunk, with the road samples the
driver feeds (the roads the stepper does not generate itself) read in order,
the progress callback after each chunk and, where asked, a callback at given
plant steps. Chunk boundaries never change a result (the steppers carry
their whole state between chunks).
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from typing import Callable, Sequence

from ..errors import ParameterError

__all__ = ["chunk_bounds", "drive", "check_record_memory", "RECORD_MEMORY_FRACTION"]

#: A run whose time series would need more than this fraction of the machine's
#: physical memory is refused before it starts (the arrays are filled as the run
#: goes: such a run would be killed for memory part way, its results lost).
RECORD_MEMORY_FRACTION = 0.5


def physical_memory() -> float:
    """Bytes of physical memory of this machine (inf where the OS does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return float("inf")


def check_record_memory(n_bytes: float, n_scenarios: int, n_samples: int) -> None:
    """Refuse, in one line naming ``record`` and the fix, a run whose recorded series
    (``n_bytes``: ``n_scenarios`` x ``n_samples`` samples of every channel) need more
    than :data:`RECORD_MEMORY_FRACTION` of :func:`physical_memory`."""
    total = physical_memory()
    if n_bytes > RECORD_MEMORY_FRACTION * total:
        raise ParameterError(
            f"`record=True` would keep {n_bytes / 2 ** 30:.3g} GiB of time series ({n_scenarios} scenarios x "
            f"{n_samples} samples), more than {RECORD_MEMORY_FRACTION:.0%} of this machine's memory "
            f"({total / 2 ** 30:.3g} GiB); pass record=False (the running metrics need no "
            "series), a larger `record_every`, or fewer scenarios per batch")


def chunk_bounds(total: int, chunk: int, stops: Sequence[int] = ()) -> list[tuple[int, int]]:
    """Consecutive ``(k0, k1)`` ranges covering plant steps ``0 .. total - 1``: at most
    ``chunk`` steps each, with a boundary also at every step of ``stops`` inside the range."""
    cuts = sorted(set(range(0, total, chunk)) | {int(k) for k in stops if 0 < int(k) < total})
    return list(zip(cuts, cuts[1:] + [total]))


def drive(bounds: Sequence[tuple[int, int]], roads: Callable[[int], object],
          step: Callable[[int, int, object], None], *, prefetch: bool = False,
          progress: Callable[[float], None] | None = None,
          at_boundary: Callable[[int], None] | None = None) -> None:
    """Run ``step(k0, k1, Z)`` over the chunks ``bounds``.

    ``roads(m)`` gives the fed road samples of a chunk of ``m / 2`` plant steps
    (``m`` half steps; each stream is read in order). With ``prefetch`` the next
    chunk's samples are generated on a thread while the stepper runs (a
    compiled stepper releases the GIL); otherwise before each chunk, so that a
    multi-threaded stepper has the cores to itself. ``at_boundary(k1)`` and
    ``progress(k1 / total)`` are called after each chunk.
    """
    total = bounds[-1][1] if bounds else 0
    with ThreadPoolExecutor(max_workers=1) if prefetch else nullcontext() as pool:
        def fetch(c: int):
            m = 2 * (bounds[c][1] - bounds[c][0])
            return pool.submit(roads, m) if pool is not None else None

        pending = fetch(0) if bounds else None
        for c, (k0, k1) in enumerate(bounds):
            if pool is not None:
                Z = pending.result()
                if c + 1 < len(bounds):
                    pending = fetch(c + 1)
            else:
                Z = roads(2 * (k1 - k0))
            step(k0, k1, Z)
            if at_boundary is not None:
                at_boundary(k1)
            if progress is not None:
                progress(min(1.0, k1 / total))
