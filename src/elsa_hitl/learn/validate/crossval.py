"""k-fold cross-validation grouped by real transition (design decision 6).

The pseudo-transitions of one real transition never sit in two folds. Each fold gets a fresh
OPI fit on the other folds, with normalisers and cost shift from those training folds; the
validation RMSE uses the training fit's cost shift.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import train
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.learn.validate.bellman import bellman_metrics
from elsa_hitl.learn.validate.settings import ValidationSettings


def fold_assignment(n_transitions: int, k: int, seed: int) -> NDArray[np.int64]:
    """Fold of each real transition (shuffled, sizes differ by at most one)."""
    if not 2 <= k <= n_transitions:
        raise ValueError(f"validate.cv_folds must be in [2, {n_transitions}], got {k}")
    order = np.random.default_rng(seed).permutation(n_transitions)
    folds = np.empty(n_transitions, dtype=np.int64)
    folds[order] = np.arange(n_transitions) % k
    return folds


def cross_validate(
    data: TransitionSet, config: OPIConfig, settings: ValidationSettings
) -> list[dict[str, Any]]:
    """Grouped k-fold CV: per fold its transitions, train and validation RMSE, their ratio."""
    folds = fold_assignment(len(data.pairs), settings.cv_folds, settings.seed)
    out = []
    for f in range(settings.cv_folds):
        train_idx = np.flatnonzero(folds != f)
        val_idx = np.flatnonzero(folds == f)
        tr = data.subset(train_idx)
        model = train(tr, config)
        train_rmse = bellman_metrics(model, tr).rmse
        val_rmse = bellman_metrics(model, data.subset(val_idx), c_shift=model.c_shift).rmse
        out.append(
            {
                "fold": f,
                "train_transitions": train_idx.tolist(),
                "val_transitions": val_idx.tolist(),
                "train_rmse": train_rmse,
                "val_rmse": val_rmse,
                "overfit_ratio": val_rmse / train_rmse,
            }
        )
    return out


@dataclass(frozen=True)
class CrossValidation:
    """The per-fold results and their means."""

    folds: list[dict[str, Any]]
    """As returned by `cross_validate`."""
    train_rmse: float
    """Mean training RMSE over the folds."""
    val_rmse: float
    """Mean validation RMSE over the folds."""

    def metrics(self) -> dict[str, Any]:
        """The cross-validation entries of `Validation.metrics`."""
        return {
            "cv_folds": len(self.folds),
            "cv_train_rmse": self.train_rmse,
            "cv_val_rmse": self.val_rmse,
            "cv_overfit_ratio": self.val_rmse / self.train_rmse,
        }


def grouped_cross_validation(
    data: TransitionSet, config: OPIConfig, settings: ValidationSettings
) -> CrossValidation:
    """`cross_validate` with the fold means."""
    folds = cross_validate(data, config, settings)
    return CrossValidation(
        folds,
        float(np.mean([f["train_rmse"] for f in folds])),
        float(np.mean([f["val_rmse"] for f in folds])),
    )
