"""The feature term of the reward (Eq. 5.7) measured on the training data: per-feature
contributions (Figure F.1) and the inverse-variance feature-weight preset of Appendix F."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import Normalisers
from elsa_hitl.learn.transitions import TransitionSet


def feature_term_states(
    data: TransitionSet, norm: Normalisers, config: OPIConfig
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normalised states entering the feature term of Eq. 5.7 and their pair weights.

    With the reward on the outcome block each next state j of transition k counts n_k times
    (once per pseudo-transition); with reward_on='current' each current state counts n_{k+1}.
    """
    states, weights = [], []
    for k, j in data.pairs:
        own, other = (j, k) if config.reward_on == "next" else (k, j)
        states.append(norm.states(data.states[own]))
        weights.append(np.full(len(data.states[own]), float(len(data.states[other]))))
    return np.vstack(states), np.concatenate(weights)


def feature_contributions(
    data: TransitionSet,
    norm: Normalisers,
    config: OPIConfig,
    weights: tuple[float, ...] | None = None,
) -> NDArray[np.float64]:
    """<w_i x_i^2> / <sum_j w_j x_j^2> over the pseudo-transitions (Figure F.1), shape (6,)."""
    w = np.asarray(config.feature_weights if weights is None else weights, dtype=float)
    x, pw = feature_term_states(data, norm, config)
    per = w * np.average(np.square(x), axis=0, weights=pw)
    return np.asarray(per / per.sum(), dtype=float)


def inverse_variance_weights(
    data: TransitionSet, norm: Normalisers, config: OPIConfig
) -> tuple[float, ...]:
    """The `fw_invvar` preset of Appendix F: w_i proportional to 1 / <x_i^2>, normalised so
    that sum_i w_i = n_features; every feature then contributes 1 / n_features."""
    x, pw = feature_term_states(data, norm, config)
    inv = 1.0 / np.average(np.square(x), axis=0, weights=pw)
    w = config.n_features * inv / inv.sum()
    return tuple(float(v) for v in w)
