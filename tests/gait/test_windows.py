"""Window reductions of one signal equal the per-slice NumPy calls they replace, bit for bit."""

import numpy as np
import pytest

from elsa_hitl.gait.windows import window_argmax, window_argmin, window_reduce


def _windows(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """m windows of [0, n), non-empty, unordered and overlapping, some of length 1 and one
    ending at the last sample."""
    start = rng.integers(0, n - 1, m)
    stop = np.minimum(start + rng.integers(1, 400, m), n)
    start[0], stop[0] = n - 7, n  # ends at the last sample
    start[1], stop[1] = 5, 6  # a single sample
    return start.astype(np.int64), stop.astype(np.int64)


def test_known_answer() -> None:
    x = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0])
    start, stop = np.array([0, 2, 4, 7]), np.array([4, 5, 8, 8])
    np.testing.assert_array_equal(window_reduce(np.maximum, x, start, stop), [4, 5, 9, 6])
    np.testing.assert_array_equal(window_reduce(np.minimum, x, start, stop), [1, 1, 2, 6])
    np.testing.assert_array_equal(window_argmin(x, start, stop), [1, 3, 6, 7])  # first of ties
    np.testing.assert_array_equal(window_argmax(x, start, stop), [2, 4, 5, 7])


@pytest.mark.parametrize("op", [np.maximum, np.minimum, np.fmax])
def test_reduce_equals_each_slice_with_nan(op: np.ufunc) -> None:
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=5000))
    x[rng.integers(0, x.size, 40)] = np.nan  # maximum propagates NaN, fmax skips it
    x[100:140] = np.nan  # windows entirely empty too
    start, stop = _windows(rng, x.size, 300)
    start[2], stop[2] = 105, 130
    got = window_reduce(op, x, start, stop)
    want = [op.reduce(x[a:b]) for a, b in zip(start, stop, strict=True)]
    np.testing.assert_array_equal(got, want)  # NaN where the slice's reduction is NaN
    assert np.isnan(got[2])


def test_arg_extremes_equal_numpy_on_ties_and_signed_zeros() -> None:
    rng = np.random.default_rng(4)
    x = np.round(np.cumsum(rng.normal(size=8000)), 0)  # many exact ties
    x[x == 0.0] = -0.0  # argmin does not tell -0.0 from 0.0
    x[::97] = 0.0
    start, stop = _windows(rng, x.size, 500)
    pairs = list(zip(start.tolist(), stop.tolist(), strict=True))
    np.testing.assert_array_equal(
        window_argmin(x, start, stop), [a + np.argmin(x[a:b]) for a, b in pairs]
    )
    np.testing.assert_array_equal(
        window_argmax(x, start, stop), [a + np.argmax(x[a:b]) for a, b in pairs]
    )


def test_no_windows() -> None:
    x, none = np.arange(5.0), np.zeros(0, dtype=np.int64)
    assert window_reduce(np.maximum, x, none, none).shape == (0,)
    assert window_argmin(x, none, none).shape == (0,)
    assert window_argmax(x, none, none).dtype == np.int64
