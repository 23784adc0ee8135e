"""Offline validation of a saved OPI model (Section 6.5; decisions 6-7 of design.md).

One function, `validate`, computes every diagnostic for any model and dataset, so the
ablations reuse it unchanged. One module per diagnostic, each a function returning a small
frozen dataclass whose `metrics()` gives its entries of `Validation.metrics`:

* `bellman`: Bellman consistency (Eq. 6.4) over all pseudo-transitions: RMSE, relative RMSE
  (RMSE / mean immediate cost), residual mean and sd, the residuals for an exact histogram;
* `actions`: the greedy policy over every state (each in its own block's box): mean and sd
  per parameter, mean distance from the dataset's actions, distance to the nearest bound;
  saturation (within `saturation_tol` of a bound, normalised units) per parameter and side,
  the share of states with at least one saturated parameter, and the saturation budget
  (sum over parameters);
* `improvement`: policy improvement (Eq. 6.5), Q(s, pi(s)) <= Q(s, a_data) on every current
  state, and the mean predicted gain; a violation raises `ImprovementError`;
* `sensitivity`: ||pi(s + delta) - pi(s)|| / ||delta|| in normalised units, delta_i ~ N(0,
  (0.02 sd_i)^2) with sd_i the empirical sd of feature i, seeded;
* `crossval`: k-fold cross-validation grouped by real transition, a fresh OPI fit per fold
  with normalisers and cost shift from the training folds; train and validation RMSE and the
  overfit ratio validation / training;
* `failure`: four checks that see a failing policy without ground truth (S_aa's curvature at
  the SDP floor, greedy next parameters off the data's support, bootstrap-ensemble
  disagreement, oscillation of the greedy map on the data's dynamics), each flagged against a
  threshold of `ValidationSettings`: the `failure_...` metrics, `failure_flags` and
  `failure_flagged`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.learn.validate.actions import ActionDistribution, action_distribution
from elsa_hitl.learn.validate.bellman import BellmanConsistency, bellman_metrics
from elsa_hitl.learn.validate.crossval import (
    CrossValidation,
    cross_validate,
    fold_assignment,
    grouped_cross_validation,
)
from elsa_hitl.learn.validate.failure import FailureChecks, failure_checks
from elsa_hitl.learn.validate.improvement import (
    ImprovementError,
    PolicyImprovement,
    policy_improvement,
)
from elsa_hitl.learn.validate.sensitivity import Sensitivity, sensitivity
from elsa_hitl.learn.validate.settings import ValidationSettings

FloatArray = NDArray[np.float64]

__all__ = [
    "ActionDistribution",
    "BellmanConsistency",
    "CrossValidation",
    "FailureChecks",
    "ImprovementError",
    "PolicyImprovement",
    "Sensitivity",
    "Validation",
    "ValidationSettings",
    "action_distribution",
    "bellman_metrics",
    "cross_validate",
    "failure_checks",
    "fold_assignment",
    "grouped_cross_validation",
    "model_metrics",
    "policy_improvement",
    "sensitivity",
    "validate",
]


@dataclass(frozen=True)
class Validation:
    """What `validate` returns: the flat metrics (the keys of metrics/baseline.json) and the
    arrays behind the plots."""

    metrics: dict[str, Any]
    """Scalar diagnostics by name (floats, counts, the stop rule, S_aa's diagonal)."""
    residuals: FloatArray
    """Bellman residual of every pseudo-transition (Eq. 6.4), shape (n_pseudo,)."""
    sensitivity: FloatArray
    """Sorted sensitivities ||delta a|| / ||delta s|| (normalised units), shape (n,)."""
    actions: FloatArray
    """Greedy actions in physical units, shape (n_states, 3)."""
    data_actions: FloatArray
    """The dataset's action of each current state, physical units, shape (n_cur, 3)."""
    cv: list[dict[str, Any]] | None = None
    """Per-fold results of the grouped cross-validation (None without CV)."""
    settings: ValidationSettings | None = None
    """The settings the diagnostics ran with (their thresholds, for reading the verdicts)."""


def model_metrics(model: OPIModel) -> dict[str, Any]:
    """The model's own entries of `Validation.metrics`: size of S, S[1,1], S_aa's diagonal and
    the training loop's stop rule, iterations, best iteration (1-based), inaccurate solves."""
    cfg, history = model.config, model.history
    return {
        "S_frobenius": float(np.linalg.norm(model.S)),
        "S11": float(model.S[0, 0]) if cfg.use_bias else 0.0,
        "S_aa_diagonal": np.diag(model.S)[-cfg.n_actions :].tolist(),
        "stop_rule": history.stop_rule,
        "iterations": len(history.delta),
        "best_iteration": history.best + 1,
        "inaccurate_solves": sum("(inaccurate)" in name for name in history.solver),
    }


def validate(
    model: OPIModel,
    data: TransitionSet,
    settings: ValidationSettings,
    cv: bool = True,
    bootstrap: bool = True,
) -> Validation:
    """Every diagnostic of Section 6.5 for one model, and the failure checks (see the module
    docstring). `cv=False` skips the cross-validation, `bootstrap=False` the bootstrap
    ensemble (failure check 3); each costs trainings (cv_folds, bootstrap_resamples)."""
    bell = bellman_metrics(model, data)
    acts = action_distribution(model, data, settings.saturation_tol)
    improvement = policy_improvement(model, acts)
    sens = sensitivity(model, acts, settings)
    folds = grouped_cross_validation(data, model.config, settings) if cv else None
    failure = failure_checks(model, data, settings, acts, bootstrap=bootstrap)
    metrics = {
        **bell.metrics(),
        **improvement.metrics(),
        **sens.metrics(),
        **model_metrics(model),
        **acts.metrics(),
        **(folds.metrics() if folds else {}),
        **failure.metrics(),
    }
    scale = model.normalisers.action_scale
    return Validation(
        metrics=metrics,
        residuals=bell.residuals,
        sensitivity=sens.values,
        actions=acts.greedy * scale,
        data_actions=acts.data_actions * scale,
        cv=folds.folds if folds else None,
        settings=settings,
    )
