"""Settings of the offline validation (the `validate` section of params.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ValidationSettings:
    """The `validate` section of params.yaml."""

    cv_folds: int = 5
    """k of the grouped k-fold cross-validation."""
    sensitivity_rel: float = 0.02
    """Perturbation sd as a share of each feature's empirical sd."""
    saturation_tol: float = 1e-6
    """Distance to a bound, normalised units, below which a parameter is saturated."""
    seed: int = 20240601
    """Seed of the sensitivity perturbations, of the fold assignment and of the bootstrap."""
    floor_factor: float = 10.0
    """Failure check 1: S_aa is floored when its smallest eigenvalue (normalised action units)
    is <= floor_factor * sdp_eps (Eq. 5.14); 10 leaves room for the solver's tolerance (the
    floored baseline sits at 1.004 sdp_eps) and is far below any curvature the data carry."""
    support_tol: float = 0.02
    """Failure check 2: a greedy next parameter (or action) leaves the data's range when it is
    more than this share of the admissible range beyond the visited min / max (2 %: 0.01
    N m/(deg/s), 0.16 deg, 1 N m)."""
    support_share: float = 0.1
    """Failure check 2: flagged when more than this share of states has greedy next
    parameters outside the visited range in at least one parameter."""
    bootstrap_resamples: int = 20
    """Failure check 3: B, the number of bootstrap resamples of the real transitions (each is
    one OPI training; >= 2)."""
    bootstrap_width: float = 0.25
    """Failure check 3: flagged when, for some parameter, the median over states of the
    ensemble's 5-95 % action width exceeds this share of the admissible range."""
    oscillation_steps: int = 10
    """Failure check 4: greedy steps iterated on the data's dynamics from every block."""
    oscillation_amplitude: float = 0.25
    """Failure check 4: a step counts as a reversal when it changes the previous step's sign
    with a size above this share of the admissible range."""
    oscillation_share: float = 0.1
    """Failure check 4: flagged when the share of reversing steps exceeds this for some
    parameter."""
    settle_tol: float = 0.02
    """Failure check 4: an iteration has settled when its last step is within this share of
    the admissible range in every parameter (reported, not flagged)."""


def rmse(x: FloatArray) -> float:
    """sqrt(mean(x^2)) of an array of residuals."""
    return float(np.sqrt(np.mean(np.square(x))))
