"""Reductions of one block-long signal over many windows (one per cycle) in a few NumPy
calls, each equal to the reduction of its own slice.

A block has about 60 cycles and each cycle's events and checks reduce a slice of a
block-long signal (a maximum, the first minimum, ...). A NumPy call on a short slice costs
a few microseconds of dispatch whatever its length, so these replace a loop of such calls
by calls over all windows at once. Only exact reductions are offered (comparisons: no
rounding), so the results are those of the per-slice calls to the last bit; a sum is not
(np.add.reduceat adds sequentially where np.sum adds pairwise).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def window_reduce(op: np.ufunc, x: FloatArray, start: IntArray, stop: IntArray) -> FloatArray:
    """op.reduce(x[start_i:stop_i]) of every window (m,), each non-empty (start < stop <=
    x.size): the even segments of op.reduceat over the bounds (start_0, stop_0, start_1,
    ...). For np.maximum, np.minimum and np.fmax (exact; NaN handled as the ufunc handles
    it) each equals the reduction of its slice; x gets one trailing sample so that a window
    ending at the last sample has a valid bound."""
    if start.size == 0:
        return np.zeros(0)
    bounds = np.column_stack([start, stop]).ravel()
    return np.asarray(op.reduceat(np.append(x, 0.0), bounds)[::2], dtype=float)


def window_argmin(x: FloatArray, start: IntArray, stop: IntArray) -> IntArray:
    """start_i + np.argmin(x[start_i:stop_i]) of every window (m,), each non-empty and
    finite: the first sample of the window equal to its minimum."""
    return _first_equal(x, start, stop, window_reduce(np.minimum, x, start, stop))


def window_argmax(x: FloatArray, start: IntArray, stop: IntArray) -> IntArray:
    """start_i + np.argmax(x[start_i:stop_i]) of every window (m,), each non-empty and
    finite: the first sample of the window equal to its maximum."""
    return _first_equal(x, start, stop, window_reduce(np.maximum, x, start, stop))


def _first_equal(x: FloatArray, start: IntArray, stop: IntArray, value: FloatArray) -> IntArray:
    """The first index in [start_i, stop_i) where x equals value_i (which occurs there)."""
    if start.size == 0:
        return np.zeros(0, dtype=np.int64)
    lengths = stop - start
    offsets = np.cumsum(lengths) - lengths  # where each window begins in the flat samples
    window = np.repeat(np.arange(start.size), lengths)
    index = np.arange(int(lengths.sum())) - offsets[window] + start[window]
    hits = np.flatnonzero(x[index] == value[window])
    return np.asarray(index[hits[np.searchsorted(hits, offsets)]], dtype=np.int64)
