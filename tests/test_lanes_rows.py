"""The vector row load and store of lane-group scratches (mrsuspension.engine.lanes).

The vehicle kernel reads and writes its (rows, lanes) scratches a row at a time with
one vector load or store; these must give exactly the values of element access (the
reference here is plain numpy indexing of the same array), for any row and width,
and leave the other rows and the entries past the width untouched.
"""
from __future__ import annotations

import numba
import numpy as np
import pytest

from mrsuspension.engine.jit import NJIT
from mrsuspension.engine.lanes import row_loader, scratch_store

_load4 = row_loader(4)
_load8 = row_loader(8)


@numba.njit(**NJIT)
def _copy_rows(src, dst, rows_from, rows_to, width):
    # dst[rows_to[q]] = src[rows_from[q]] through lanes of the given width.
    for q in range(rows_from.shape[0]):
        if width == 4:
            scratch_store(dst, rows_to[q], _load4(src, rows_from[q]))
        else:
            scratch_store(dst, rows_to[q], _load8(src, rows_from[q]))


@numba.njit(**NJIT)
def _scaled_row(src, r, dst, r2):
    # Lanes arithmetic between load and store: 2 x + 1 per lane.
    scratch_store(dst, r2, 2.0 * _load4(src, r) + 1.0)


@numba.njit(**NJIT)
def _fill(dst, r, v):
    scratch_store(dst, r, v)


@pytest.mark.parametrize("width", [4, 8])
def test_row_load_and_store_are_element_access(width):
    rng = np.random.default_rng(3)
    src = rng.standard_normal((7, width + 3))
    src[2, 1] = np.nan
    src[5, 0] = -0.0
    dst = np.full((7, width + 3), 9.0)
    rows_from = np.array([6, 0, 2, 5], dtype=np.int64)
    rows_to = np.array([0, 1, 2, 3], dtype=np.int64)
    _copy_rows(src, dst, rows_from, rows_to, width)
    want = np.full((7, width + 3), 9.0)
    want[rows_to, :width] = src[rows_from, :width]
    # Bit for bit (NaN and -0.0 included), nothing written past the width or in other rows.
    assert want.tobytes() == dst.tobytes()


def test_lanes_arithmetic_between_load_and_store_and_a_constant_fill():
    src = np.arange(12.0).reshape(3, 4)
    dst = np.zeros((3, 4))
    _scaled_row(src, 1, dst, 2)
    np.testing.assert_array_equal(dst[2], 2.0 * src[1] + 1.0)
    _fill(dst, 0, 0.5)      # a traced constant: the same number in every lane
    np.testing.assert_array_equal(dst[0], np.full(4, 0.5))
    np.testing.assert_array_equal(dst[1], np.zeros(4))
