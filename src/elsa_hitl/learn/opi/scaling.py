"""Normalised states and actions (Section 6.4; design decision 2).

s_tilde = (s - state_offset) / state_scale per feature and a_tilde = a / action_scale, with
action_scale half the physical range of each parameter (0.25, 4 deg, 25 N m, Table 5.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.learn.config import OPIConfig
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
