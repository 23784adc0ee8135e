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
    """Seed of the sensitivity perturbations and of the fold assignment."""


def rmse(x: FloatArray) -> float:
    """sqrt(mean(x^2)) of an array of residuals."""
    return float(np.sqrt(np.mean(np.square(x))))
