"""The zero-phase filter of `events.lowpass_rows` as one compiled loop (numba).

`scipy.signal.sosfiltfilt` with its defaults is: extend the signal at both ends by an odd
reflection of `edge` samples, ``[2 x_0 - x_edge, ..., 2 x_0 - x_1, x, 2 x_{n-1} - x_{n-2},
..., 2 x_{n-1} - x_{n-1-edge}]``, filter it forwards with every section started at
``zi x_ext[0]``, filter the result backwards with ``zi y[-1]``, and keep the middle n
samples. Each second-order section is the direct form II transposed of scipy's `_sosfilt`::

    y       = b0 x + z0
    z0      = (b1 x - a1 y) + z1
    z1      =  b2 x - a2 y

with ``sos[s] = (b0, b1, b2, 1, a1, a2)``. `filtfilt_rows` does exactly these operations in
this order on each row (no fast-math, so no fused multiply-add and no reassociation): the
output equals scipy's to the last bit (tests/gait/test_zero_phase.py). `events` uses it
where numba is loaded already (the simulator loads it: the closed-loop study's workers) and
scipy's `sosfilt` elsewhere, so that a command reading one block (the clinic's) does not pay
numba's start-up (about 0.4 s) for a few milliseconds of filtering; the compiled code is
cached in __pycache__. Four channels of a 33k-sample block: about 0.7 ms against scipy's
3.4 ms here (rows side by side, states in registers).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def filtfilt_rows(sos: FloatArray, zi: FloatArray, x: FloatArray, edge: int) -> FloatArray:
    """Zero-phase filtering of each row of a finite x (k, n), odd extension by `edge`
    samples (n > edge); shape (k, n). sos (n_sections, 6) and their step-response initial
    conditions zi (n_sections, 2) filter every row, or sos (k, n_sections, 6) and zi
    (k, n_sections, 2) give each row its own filter (of the same number of sections)."""
    rows = np.ascontiguousarray(x, dtype=np.float64)
    if rows.ndim != 2 or rows.shape[1] <= edge:
        raise ValueError(f"filtfilt_rows needs (k, n) rows with n > {edge}, got {rows.shape}")
    k = rows.shape[0]
    sos_rows = np.broadcast_to(sos, (k, *np.shape(sos)[-2:]))
    zi_rows = np.broadcast_to(zi, (k, *np.shape(zi)[-2:]))
    if sos_rows.shape[2] != 6 or zi_rows.shape[1:] != (sos_rows.shape[1], 2):
        raise ValueError(f"sos {np.shape(sos)} and zi {np.shape(zi)} do not fit {k} rows")
    out = np.empty(rows.shape)
    _filtfilt(
        np.ascontiguousarray(sos_rows, dtype=np.float64),
        np.ascontiguousarray(zi_rows, dtype=np.float64),
        rows,
        edge,
        out,
    )
    return out


@numba.njit(cache=True, nogil=True)
def _filtfilt(sos: Any, zi: Any, x: Any, edge: int, out: Any) -> None:  # pragma: no cover
    # Section by section over the whole extended signal (a section's state depends only on
    # its own inputs, so this does each sample's operations exactly as sample by sample),
    # four rows side by side with their states in registers: each row's recursion is a
    # chain of dependent multiply-adds, and independent chains keep the CPU busy. A group
    # of fewer than four rows repeats its last row (computed, not written).
    k, n = x.shape
    m = n + 2 * edge
    n_sec = sos.shape[1]
    buf = np.empty((k, m))
    for i in range(k):
        first = x[i, 0]
        last = x[i, n - 1]
        for j in range(edge):
            buf[i, j] = 2.0 * first - x[i, edge - j]
        for j in range(n):
            buf[i, edge + j] = x[i, j]
        for j in range(edge):
            buf[i, edge + n + j] = 2.0 * last - x[i, n - 2 - j]
    for g in range(0, k, 4):
        r0, r1, r2, r3 = g, min(g + 1, k - 1), min(g + 2, k - 1), min(g + 3, k - 1)
        for backwards in (False, True):
            # every section starts in the steady state of the cascade's first input sample:
            # forwards the first extended sample, backwards the last forward output
            at = m - 1 if backwards else 0
            u0, u1, u2, u3 = buf[r0, at], buf[r1, at], buf[r2, at], buf[r3, at]
            for s in range(n_sec):
                a00, a01 = zi[r0, s, 0] * u0, zi[r0, s, 1] * u0
                a10, a11 = zi[r1, s, 0] * u1, zi[r1, s, 1] * u1
                a20, a21 = zi[r2, s, 0] * u2, zi[r2, s, 1] * u2
                a30, a31 = zi[r3, s, 0] * u3, zi[r3, s, 1] * u3
                b00, b01, b02, f01, f02 = (
                    sos[r0, s, 0],
                    sos[r0, s, 1],
                    sos[r0, s, 2],
                    sos[r0, s, 4],
                    sos[r0, s, 5],
                )
                b10, b11, b12, f11, f12 = (
                    sos[r1, s, 0],
                    sos[r1, s, 1],
                    sos[r1, s, 2],
                    sos[r1, s, 4],
                    sos[r1, s, 5],
                )
                b20, b21, b22, f21, f22 = (
                    sos[r2, s, 0],
                    sos[r2, s, 1],
                    sos[r2, s, 2],
                    sos[r2, s, 4],
                    sos[r2, s, 5],
                )
                b30, b31, b32, f31, f32 = (
                    sos[r3, s, 0],
                    sos[r3, s, 1],
                    sos[r3, s, 2],
                    sos[r3, s, 4],
                    sos[r3, s, 5],
                )
                for step in range(m):
                    j = m - 1 - step if backwards else step
                    v0, v1, v2, v3 = buf[r0, j], buf[r1, j], buf[r2, j], buf[r3, j]
                    y0 = b00 * v0 + a00
                    y1 = b10 * v1 + a10
                    y2 = b20 * v2 + a20
                    y3 = b30 * v3 + a30
                    a00 = b01 * v0 - f01 * y0 + a01
                    a10 = b11 * v1 - f11 * y1 + a11
                    a20 = b21 * v2 - f21 * y2 + a21
                    a30 = b31 * v3 - f31 * y3 + a31
                    a01 = b02 * v0 - f02 * y0
                    a11 = b12 * v1 - f12 * y1
                    a21 = b22 * v2 - f22 * y2
                    a31 = b32 * v3 - f32 * y3
                    buf[r3, j] = y3
                    buf[r2, j] = y2
                    buf[r1, j] = y1
                    buf[r0, j] = y0
    for i in range(k):
        for j in range(n):
            out[i, j] = buf[i, edge + j]
