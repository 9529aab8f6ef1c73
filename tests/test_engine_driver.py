"""The chunk loop both engines' drivers share (mrsuspension.engine.driver)."""
from __future__ import annotations

import pytest

from mrsuspension.engine.driver import chunk_bounds, drive


def test_chunk_bounds_cover_every_step_once_and_cut_at_the_stops():
    # Chunks of at most 4 steps over 0..9, with extra cuts at 3 and 9; stops at 0 and
    # at the end (10) and outside the range add nothing.
    assert chunk_bounds(10, 4, [3, 9, 10, 0, 25]) == [(0, 3), (3, 4), (4, 8), (8, 9), (9, 10)]
    assert chunk_bounds(8, 4) == [(0, 4), (4, 8)]
    assert chunk_bounds(1, 50000) == [(0, 1)]


@pytest.mark.parametrize("prefetch", [False, True])
def test_drive_reads_the_roads_in_order_and_steps_every_chunk(prefetch):
    calls, fed, seen, done = [], [], [], []

    def roads(m):
        fed.append(m)
        return len(fed)          # the chunk's samples: here its number, in reading order

    bounds = chunk_bounds(10, 4, [3])
    drive(bounds, roads, lambda k0, k1, Z: calls.append((k0, k1, Z)), prefetch=prefetch,
          progress=seen.append, at_boundary=done.append)
    assert calls == [(0, 3, 1), (3, 4, 2), (4, 8, 3), (8, 10, 4)]
    assert fed == [6, 2, 8, 4]                       # two road samples per plant step
    assert done == [3, 4, 8, 10] and seen == [0.3, 0.4, 0.8, 1.0]
