"""Reward (Eqs. 5.6-5.8), human-feedback normalisation (Section 6.3), cost (Eqs. 5.9-5.10).

The reward of a pseudo-transition (i in block k, j in block k+1, Eq. 7.1) is the hybrid
(Eq. 5.6) of the prosthesis reward (Eq. 5.7: a state part and an action part) and the human
reward (Eq. 5.8, z-scored ratings); the cost is U_ij = c_shift - r_ij (Eq. 5.9) with the
shift of Eq. 5.10 keeping every U_ij > 0. `elsa_hitl.learn.opi.costs` splits r_ij into its
block and state parts with these functions, so the all-to-all costs are never materialised.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def zscore(x: ArrayLike) -> FloatArray:
    """Per-participant z-score of ratings (Section 6.3): (x - mean) / sd over the rated
    blocks (population sd); NaN (unrated) stays NaN. A constant rating gives zeros."""
    arr = np.asarray(x, dtype=float)
    ok = np.isfinite(arr)
    if not ok.any():
        return np.full_like(arr, np.nan)
    mu = float(arr[ok].mean())
    sd = float(arr[ok].std())
    return (arr - mu) / sd if sd > 0 else np.where(ok, 0.0, np.nan)


def state_penalty(s_tilde: FloatArray, weights: ArrayLike) -> FloatArray:
    """sum_i w_i s_i^2 for normalised states (n, 6) -> (n,), the first term of Eq. 5.7."""
    return np.asarray(np.square(s_tilde) @ np.asarray(weights, dtype=float), dtype=float)


def action_penalty(a_tilde: FloatArray, R: FloatArray) -> FloatArray:
    """a^T R a for normalised actions (n, 3) -> (n,), the second term of Eq. 5.7."""
    a = np.atleast_2d(a_tilde)
    return np.asarray(np.einsum("ni,ij,nj->n", a, R, a), dtype=float)


def prosthesis_reward(
    s_tilde: FloatArray, a_tilde: FloatArray, weights: ArrayLike, R: FloatArray
) -> FloatArray:
    """r^prosthesis = -sum_i w_i s_i^2 - a^T R a (Eq. 5.7), shapes (n, 6), (n, 3) -> (n,)."""
    return -state_penalty(s_tilde, weights) - action_penalty(a_tilde, R)


def human_reward(comfort_z: ArrayLike, assistance_z: ArrayLike, alpha: float) -> FloatArray:
    """r^human = alpha C + (1 - alpha) A on z-scored ratings (Eq. 5.8)."""
    return alpha * np.asarray(comfort_z, float) + (1.0 - alpha) * np.asarray(assistance_z, float)


def hybrid_reward(r_prosthesis: ArrayLike, r_human: ArrayLike, lambda_h: float) -> FloatArray:
    """r = (1 - lambda_h) r^prosthesis + lambda_h r^human (Eq. 5.6)."""
    return (1.0 - lambda_h) * np.asarray(r_prosthesis, float) + lambda_h * np.asarray(
        r_human, float
    )


def cost_shift(max_reward: float, margin: float) -> float:
    """c_shift = max_j r_j + epsilon (Eq. 5.10); costs U = c_shift - r (Eq. 5.9) are > 0."""
    if margin <= 0:
        raise ValueError(f"cost_shift_margin must be > 0, got {margin}")
    return float(max_reward) + float(margin)


def pair_cost(
    c_shift: float, r_block: float, r_current: FloatArray, r_next: FloatArray
) -> FloatArray:
    """U_ij = c_shift - r_ij (Eq. 5.9) for every pair of one block pair, shape (n_k, n_j).

    r_ij = r_block + r_current_i + r_next_j: the reward split into the part shared by the
    whole block pair (action and human terms) and the state parts of the current (n_k,) and
    next (n_j,) states. Evaluated as ((c_shift - r_block) - r_current_i) - r_next_j."""
    return np.asarray(
        c_shift - r_block - np.asarray(r_current)[:, None] - np.asarray(r_next)[None, :],
        dtype=float,
    )
