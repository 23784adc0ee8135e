"""Normalised states and actions (Section 6.4; design decision 2).

s_tilde = (s - state_offset) / state_scale per feature and a_tilde = a / action_scale, with
action_scale half the physical range of each parameter (0.25, 4 deg, 25 N m, Table 5.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi.quadratic import build_mu
from elsa_hitl.learn.transitions import TransitionSet

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Normalisers:
    """s_tilde = (s - state_offset) / state_scale; a_tilde = a / action_scale."""

    state_offset: FloatArray
    """Per feature (6,), physical units; 0 with the zero-preserving max_abs scaling."""
    state_scale: FloatArray
    """Per feature (6,), physical units; > 0."""
    action_scale: FloatArray
    """Per parameter (3,), physical units: half the admissible range."""

    def states(self, s: ArrayLike) -> FloatArray:
        """Physical states (..., 6) -> normalised."""
        return np.asarray(
            (np.asarray(s, float) - self.state_offset) / self.state_scale, dtype=float
        )

    def actions(self, a: ArrayLike) -> FloatArray:
        """Physical actions or parameters (..., 3) -> normalised."""
        return np.asarray(np.asarray(a, float) / self.action_scale, dtype=float)

    def to_dict(self) -> dict[str, list[float]]:
        """Plain data (for saved models)."""
        return {
            k: getattr(self, k).tolist() for k in ("state_offset", "state_scale", "action_scale")
        }


def fit_normalisers(data: TransitionSet, config: OPIConfig) -> Normalisers:
    """From the current and next states of the training transitions (Section 6.4).

    max_abs: offset 0, scale max|s_i|; minmax: offset the mid-range, scale half the range.
    A feature that never varies keeps scale 1."""
    used = np.unique(data.pairs.ravel())
    allstates = np.vstack([data.states[b] for b in used])
    if config.state_scaling == "max_abs":
        offset = np.zeros(allstates.shape[1])
        scale = np.abs(allstates).max(axis=0)
    else:
        lo, hi = allstates.min(axis=0), allstates.max(axis=0)
        offset, scale = (hi + lo) / 2.0, (hi - lo) / 2.0
    scale = np.where(scale > 0, scale, 1.0)
    return Normalisers(offset, scale, config.bounds.half_range)


def normalised_parameters(params: ArrayLike, norm: Normalisers, config: OPIConfig) -> FloatArray:
    """p_tilde = (p - mid-box) / half range, in [-1, 1] over Table 5.2's box; (..., 3)."""
    mid = (config.bounds.lower + config.bounds.upper) / 2.0
    return norm.actions(np.asarray(params, float) - mid)


def q_states(s: ArrayLike, params: ArrayLike, norm: Normalisers, config: OPIConfig) -> FloatArray:
    """The state part of mu for physical states s (m, 6) of blocks walked at parameters
    params (m, 3) or (3,): shape (m, config.n_state) (OPIConfig.state): the normalised
    features, the normalised parameters, both, or nothing (post-decision)."""
    s_arr = np.atleast_2d(np.asarray(s, float))
    parts = [norm.states(s_arr)] if config.sees_features else []
    if config.sees_parameters:
        p = np.broadcast_to(np.asarray(params, float), (s_arr.shape[0], config.n_actions))
        parts.append(normalised_parameters(p, norm, config))
    if not parts:
        return np.zeros((s_arr.shape[0], 0))
    return np.asarray(np.hstack(parts), dtype=float)


def q_actions(
    a_tilde: ArrayLike, params: ArrayLike, norm: Normalisers, config: OPIConfig
) -> FloatArray:
    """The action part of mu for normalised actions (m, 3) taken at parameters (m, 3) or (3,):
    a_tilde itself, or the post-decision parameters p_tilde + a_tilde (OPIConfig.state)."""
    a = np.asarray(a_tilde, float)
    if not config.post_decision:
        return a
    return np.asarray(a + normalised_parameters(params, norm, config), dtype=float)


def q_mu(
    s: ArrayLike, params: ArrayLike, a_tilde: ArrayLike, norm: Normalisers, config: OPIConfig
) -> FloatArray:
    """mu (m, n_mu) for physical states s (m, 6) of blocks at parameters params ((m, 3) or
    (3,)) with normalised actions a_tilde ((m, 3) or (3,)): [1; state part; action part]."""
    s_q = q_states(s, params, norm, config)
    a = np.broadcast_to(np.asarray(a_tilde, float), (s_q.shape[0], config.n_actions))
    return build_mu(s_q, q_actions(a, params, norm, config), config)


def block_mu(
    data: TransitionSet, b: int, a_tilde: ArrayLike, norm: Normalisers, config: OPIConfig
) -> FloatArray:
    """mu of every state of block b (n_b, n_mu) with normalised action(s) a_tilde."""
    return q_mu(data.states[b], data.params[b], a_tilde, norm, config)
