"""Named integer offsets into a parameter vector, readable by compiled code,
and the one ring accessor the shared functions read a ring buffer through.

A :class:`Layout` is a ``dict`` (``L["gamma"]`` is an offset into ``p``), so
Python code uses it as one. :mod:`mrsuspension.engine.jit` gives it a numba
type whose ``L["key"]`` with a constant key compiles to the constant offset,
so the same law source runs under numpy and numba.
"""
from __future__ import annotations

__all__ = ["Layout", "ring_value"]


def ring_value(ring, r):
    """Entry ``r`` of a ring buffer: ``ring[r]``.

    Compiled callers (:mod:`mrsuspension.engine.jit`) read it the same way from
    a 1-D ring, and read a (rows, G) lane-group scratch as the lanes of its
    row ``r`` (:mod:`mrsuspension.engine.lanes`), so one elementwise function
    that reads a ring runs on one scenario and on a group of lanes.
    """
    return ring[r]


class Layout(dict):
    """Integer offsets by name (a ``dict`` of str -> int); compiled code reads
    ``L["key"]`` with a literal key as a compile-time constant."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        for key, value in self.items():
            if not isinstance(key, str) or not isinstance(value, int) or isinstance(value, bool):
                raise TypeError(f"a Layout maps names to int offsets (got {key!r}: {value!r})")

    def __hash__(self):  # numba keys compiled code on the type, which holds the items
        return hash(tuple(sorted(self.items())))
