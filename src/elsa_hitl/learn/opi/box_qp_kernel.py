"""The greedy step's box-constrained QP, compiled: the 27 faces of the box, state by state.

`improvement.greedy_actions` calls `box_qp` once per batch of states. For every state j
(normalised units, Eqs. 5.4 and 5.15) the kernel minimises

    q(a) = a^T S_aa a + 2 a^T l_j,   l_j = S_as s_j + S_a1,   lo_j <= a <= hi_j,

exactly, by enumerating the faces of the box (design decision 5): on face f the fixed
coordinates sit at their bound (a_fix), the free ones solve the restricted stationarity
equations through the face's map M_f = -E_F S_FF^-1 E_F^T, a = a_fix + M_f (l_j + S_aa a_fix);
the all-free face's point, the unconstrained minimiser, is the answer when it lies inside the
box (to 1e-12 (1 + |lo| + |hi|) per coordinate); otherwise, of the candidates inside the box,
the one with the smallest q is the global minimiser of this convex problem (S_aa > 0, Eq.
5.14), the earliest face on a tie; with no candidate inside (an S_aa that is not positive
definite) the all-free face's point is taken; the result is clipped to the box (NaN stays
NaN). The maps are computed by the kernel too (`face_maps`, Gauss-Jordan elimination of each
S_FF); an exactly singular S_FF is reported, and `greedy_actions` raises LinAlgError as
NumPy's inverse did.

Every sum runs over its terms in index order in scalar double precision (numba does not
fuse multiply-adds unless asked to), so the numbers do not depend on a BLAS kernel. The
NumPy formulation this replaces (stacked 3 x 3 products over 27 x 3 x m arrays) cost 4.7x
more for 2,860 states, 5.3x for 11,000, and 0.2 ms of call overhead for a single state (15x;
benchmarks/bench_opi.py part 4); the two agree to a few ulps
(tests/learn/opi/test_improvement.py).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def face_maps(Saa: Any, faces: Any, maps: Any) -> bool:  # pragma: no cover (compiled)
    """Write M_f = -E_F S_FF^-1 E_F^T of every face f into maps (27, 3, 3), zero outside its
    free coordinates F (faces (27, 3): 0 marks a free coordinate). S_FF^-1 by Gauss-Jordan
    elimination with partial pivoting (at most 3 x 3). Returns False, leaving maps
    incomplete, when a pivot is exactly zero (a singular S_FF, where LAPACK's inverse fails
    too)."""
    for f in range(faces.shape[0]):
        free = np.empty(3, dtype=np.int64)
        k = 0
        for i in range(3):
            if faces[f, i] == 0:
                free[k] = i
                k += 1
        aug = np.zeros((k, 2 * k))
        for p in range(k):
            for q in range(k):
                aug[p, q] = Saa[free[p], free[q]]
            aug[p, k + p] = 1.0
        for c in range(k):
            piv = c
            for p in range(c + 1, k):
                if abs(aug[p, c]) > abs(aug[piv, c]):
                    piv = p
            if piv != c:
                for q in range(2 * k):
                    aug[c, q], aug[piv, q] = aug[piv, q], aug[c, q]
            d = aug[c, c]
            if d == 0.0:
                return False
            for q in range(2 * k):
                aug[c, q] = aug[c, q] / d
            for p in range(k):
                if p != c:
                    e = aug[p, c]
                    for q in range(2 * k):
                        aug[p, q] = aug[p, q] - e * aug[c, q]
        for i in range(3):
            for q in range(3):
                maps[f, i, q] = 0.0
        for p in range(k):
            for q in range(k):
                maps[f, free[p], free[q]] = -aug[p, k + q]
    return True


@numba.njit(cache=True, nogil=True)
def box_qp(
    Saa: Any,
    Sas: Any,
    bias: Any,
    s: Any,
    lo: Any,
    hi: Any,
    faces: Any,
    out: Any,
) -> bool:  # pragma: no cover (compiled; tested through greedy_actions)
    """Write the minimiser of q over [lo_j, hi_j] of every state j into out (m, 3); False
    (out untouched) when a principal block S_FF is singular (`face_maps`).

    Saa (3, 3) the action block of S, Sas (3, n) its action-state block, bias (3,) S_a1 (zeros
    without a bias), s (m, n) the states' parts of mu, lo and hi (m, 3) their boxes, faces
    (27, 3) per coordinate 0 free, 1 at the lower, 2 at the upper bound (face 0 all free)."""
    m = s.shape[0]
    n = s.shape[1]
    n_faces = faces.shape[0]
    maps = np.empty((n_faces, 3, 3))
    if not face_maps(Saa, faces, maps):
        return False
    lin = np.empty(3)
    fix = np.empty(3)
    r = np.empty(3)
    a = np.empty(3)
    best_a = np.empty(3)
    for j in range(m):
        for i in range(3):
            acc = 0.0
            for k in range(n):
                acc += Sas[i, k] * s[j, k]
            lin[i] = acc + bias[i]
        found = False
        best = 0.0
        for f in range(n_faces):
            for i in range(3):
                code = faces[f, i]
                fix[i] = lo[j, i] if code == 1 else (hi[j, i] if code == 2 else 0.0)
            for i in range(3):
                r[i] = lin[i] + (Saa[i, 0] * fix[0] + Saa[i, 1] * fix[1] + Saa[i, 2] * fix[2])
            for i in range(3):
                a[i] = fix[i] + (maps[f, i, 0] * r[0] + maps[f, i, 1] * r[1] + maps[f, i, 2] * r[2])
            inside = True
            for i in range(3):
                tol = 1e-12 * (1.0 + abs(lo[j, i]) + abs(hi[j, i]))
                if not (a[i] >= lo[j, i] - tol and a[i] <= hi[j, i] + tol):
                    inside = False
            if f == 0:
                for i in range(3):  # the interior point, also the fallback
                    best_a[i] = a[i]
                if inside:
                    break  # the unconstrained minimiser lies in the box
            if not inside:
                continue
            value = 0.0
            for i in range(3):
                grad = Saa[i, 0] * a[0] + Saa[i, 1] * a[1] + Saa[i, 2] * a[2]
                value += (grad + 2.0 * lin[i]) * a[i]
            if not found or value < best:
                found = True
                best = value
                for i in range(3):
                    best_a[i] = a[i]
        for i in range(3):  # np.clip's order; a NaN stays NaN
            x = best_a[i]
            if x < lo[j, i]:
                x = lo[j, i]
            if x > hi[j, i]:
                x = hi[j, i]
            out[j, i] = x
    return True
