"""The quadratic Q-function Q(s, a) = mu^T S mu, mu = [1; s; a] (Eqs. 5.11-5.12, 6.1).

S is symmetric (n_mu, n_mu), n_mu = 10 with the bias (9 without). Its unique entries
theta = vech(S) (55 with the bias) make Q linear in theta: Q = x . theta with
x = w * vech(mu mu^T), w = 1 on the diagonal and 2 off it (the svec weights). Policy
evaluation fits theta; everything else reads S.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.config import OPIConfig

FloatArray = NDArray[np.float64]


def mu_layout(config: OPIConfig) -> tuple[int | None, slice, slice]:
    """Indices in mu of the bias (None without), the state part and the action part
    (`OPIConfig.state`: 6 features in the thesis; parameters or nothing in its variants)."""
    off = 1 if config.use_bias else 0
    n = config.n_state
    return (
        (0 if config.use_bias else None),
        slice(off, off + n),
        slice(off + n, off + n + config.n_actions),
    )


def build_mu(s: FloatArray, a: FloatArray, config: OPIConfig) -> FloatArray:
    """mu = [1; s; a] per row (Eq. 6.1): s (m, n_state), a (m, 3) normalised -> (m, n_mu)
    (s and a are the state and action parts of `scaling.q_mu`; the thesis's s and a)."""
    parts = [np.ones((s.shape[0], 1))] if config.use_bias else []
    return np.hstack([*parts, s, a])


def q_value(S: FloatArray, mu: FloatArray) -> FloatArray:
    """Q = mu^T S mu per row (Eq. 5.12): S (n_mu, n_mu), mu (m, n_mu) -> (m,)."""
    return np.asarray(np.einsum("ni,ij,nj->n", mu, S, mu), dtype=float)


@functools.lru_cache(maxsize=8)
def _triu(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    return np.triu_indices(n)


@functools.lru_cache(maxsize=8)
def _svec_weights(n: int) -> FloatArray:
    r, c = _triu(n)
    return np.where(r == c, 1.0, 2.0)


def svec_weights(n: int) -> FloatArray:
    """1 on the diagonal, 2 off it: <S, M> = sum_(a<=b) w_ab S_ab M_ab for symmetric S, M."""
    return _svec_weights(n).copy()


def features_of(mu: FloatArray) -> FloatArray:
    """x = w * vech(mu mu^T) for rows of mu (m, n) -> (m, n(n+1)/2), so Q = x . theta."""
    n = mu.shape[1]
    r, c = _triu(n)
    return np.asarray(mu[:, r] * mu[:, c] * _svec_weights(n), dtype=float)


def theta_to_matrix(theta: FloatArray, n: int) -> FloatArray:
    """Symmetric S (n, n) from its upper-triangular entries theta."""
    r, c = _triu(n)
    S = np.zeros((n, n))
    S[r, c] = theta
    S[c, r] = theta
    return S


def matrix_to_theta(S: FloatArray) -> FloatArray:
    """Upper-triangular entries of a symmetric matrix."""
    r, c = _triu(S.shape[0])
    return np.asarray(S[r, c], dtype=float)


def lift_matrix(n: int) -> FloatArray:
    """M (n^2, n(n+1)/2) with vec(S) = M theta (row-major vec of the symmetric S)."""
    r, c = _triu(n)
    M = np.zeros((n * n, r.size))
    for m, (a, b) in enumerate(zip(r, c, strict=True)):
        M[a * n + b, m] = 1.0
        M[b * n + a, m] = 1.0
    return M
