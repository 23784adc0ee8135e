"""The immediate cost U_ij of every pseudo-transition, block-structured (Eqs. 5.6-5.10).

With the reward on the next block (design decision 1), the pair i -> j of real transition t
(block k -> block k+1, action a_k) has the reward (Eqs. 5.6-5.8)

    r_ij = (1 - lambda_h) (-sum_f w_f s_jf^2 - a_k^T R a_k) + lambda_h r^human_{k+1},

a sum of a part shared by the block pair, g_t = (1 - lambda_h)(-a_k^T R a_k) + lambda_h
r^human, and a part of the state alone, h_j = (1 - lambda_h)(-sum_f w_f s_jf^2). Storing g per
transition and h per state gives every U_ij = c_shift - g_t - h_i^current - h_j^next
(Eq. 5.9) without materialising the n_k n_{k+1} pairs. With `reward_on = "current"` the state
part sits on the current state i instead.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi.scaling import Normalisers
from elsa_hitl.learn.reward import (
    action_penalty,
    cost_shift,
    human_reward,
    hybrid_reward,
    pair_cost,
    state_penalty,
)
from elsa_hitl.learn.transitions import TransitionSet

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CostModel:
    """U_ij = c_shift - g_t - h_i^current - h_j^next (Eqs. 5.6-5.10), block-structured."""

    c_shift: float
    """The shift of Eq. 5.10 (reward units)."""
    g: FloatArray
    """Per real transition: the block-level part of the reward, shape (T,)."""
    h_current: list[FloatArray]
    """Per block: per-state reward part when the state is the current one."""
    h_next: list[FloatArray]
    """Per block: per-state reward part when the state is the next one."""

    def pair_costs(self, t: int, k: int, j: int) -> FloatArray:
        """U_ij (Eq. 5.9) of real transition t from block k to block j, shape (n_k, n_j)."""
        return pair_cost(self.c_shift, float(self.g[t]), self.h_current[k], self.h_next[j])

    def rho(self, t: int, k: int) -> FloatArray:
        """The current-state half of -U_ij: rho_i = h_i^current - (c_shift - g_t), (n_k,)."""
        return np.asarray(self.h_current[k] - (self.c_shift - self.g[t]), dtype=float)

    def q(self, j: int) -> FloatArray:
        """The next-state half of U_ij: q_j = -h_j^next, so -U_ij = rho_i - q_j, (n_j,)."""
        return np.asarray(-self.h_next[j], dtype=float)


def cost_model(
    data: TransitionSet, norm: Normalisers, config: OPIConfig, c_shift: float | None = None
) -> CostModel:
    """Rewards of Eqs. 5.6-5.8 split into block and state parts, and the cost shift (5.10).

    c_shift: a shift fitted elsewhere (validation folds use the training folds' own);
    by default the shift of Eq. 5.10 on `data`: max r_ij + cost_shift_margin."""
    lam = config.lambda_h
    r_action = -action_penalty(norm.actions(data.actions), config.action_cost)  # (T,) Eq. 5.7
    outcome = data.pairs[:, 1] if config.reward_on == "next" else data.pairs[:, 0]
    r_human = human_reward(*imputed_ratings(data, outcome, lam), config.alpha)  # Eq. 5.8
    g = hybrid_reward(r_action, r_human, lam)  # Eq. 5.6, block part
    w = config.feature_weights
    # Eq. 5.6, state part (no human term); per block: one matrix product over all blocks would
    # round differently in the last bit (BLAS blocking), and the SDP amplifies that
    pen = [hybrid_reward(-state_penalty(norm.states(s), w), 0.0, lam) for s in data.states]
    zero = [np.zeros(len(s)) for s in data.states]
    h_cur, h_nxt = (zero, pen) if config.reward_on == "next" else (pen, zero)
    best_cur = np.array([h_cur[k].max() for k in data.pairs[:, 0]])
    best_nxt = np.array([h_nxt[j].max() for j in data.pairs[:, 1]])
    best = float(np.max(g + best_cur + best_nxt))  # max_ij r_ij over the pseudo-transitions
    shift = cost_shift(best, config.cost_shift_margin) if c_shift is None else float(c_shift)
    return CostModel(shift, g, h_cur, h_nxt)


def imputed_ratings(
    data: TransitionSet, outcome: NDArray[np.int64], lambda_h: float
) -> tuple[FloatArray, FloatArray]:
    """z-scored comfort and assistance of each transition's outcome block, shapes (T,), with
    a missing rating (empty = not rated, allowed by the raw data contract) set to 0, the mean
    of that participant's rated blocks (design decision 9).

    The human term's expectation over the rated blocks is then used where the rating is
    unknown: the pair keeps its gait term at its (1 - lambda_h) weight, instead of being
    dropped or having lambda_h set to 0 for it (which would weight its gait term up by
    1 / (1 - lambda_h)). A warning names the transitions affected; with no rated block at all
    the human term vanishes and OPI trains on the gait term alone."""
    cz, az = data.comfort_z[outcome], data.assistance_z[outcome]
    missing = np.isnan(cz) | np.isnan(az)
    if lambda_h > 0 and missing.any():
        if np.isnan(data.comfort_z).all() and np.isnan(data.assistance_z).all():
            warnings.warn(
                "no block is rated: the human term is 0 and OPI trains on the gait term alone",
                stacklevel=3,
            )
        else:
            warnings.warn(
                f"real transitions {np.flatnonzero(missing).tolist()} lead to a block with a "
                "missing rating: its z-score is taken as 0, the participant's mean",
                stacklevel=3,
            )
    return np.nan_to_num(cz, nan=0.0), np.nan_to_num(az, nan=0.0)


def mean_pair_cost(costs: CostModel, data: TransitionSet) -> float:
    """E[U] over all pseudo-transitions of `data` (the pair-weighted mean of Eq. 5.9)."""
    total = pairs = 0.0
    for t, (k, j) in enumerate(data.pairs):
        u = costs.pair_costs(t, k, j)
        total += float(u.sum())
        pairs += u.size
    return total / pairs
