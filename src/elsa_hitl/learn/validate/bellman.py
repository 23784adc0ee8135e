"""Bellman consistency (Eq. 6.4): the residual of every pseudo-transition at the model's S."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.opi import OPIModel, all_greedy, bellman_residuals, cost_model
from elsa_hitl.learn.opi.costs import mean_pair_cost
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.learn.validate.settings import rmse

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BellmanConsistency:
    """Residuals e_ij = Q(s_i, a_k) - gamma Q(s_j, pi(s_j)) - U_ij of the greedy policy."""

    residuals: FloatArray
    """Every pseudo-transition's residual, shape (n_pseudo,), cost units."""
    rmse: float
    """sqrt(mean e_ij^2)."""
    mean_cost: float
    """E[U] over the pseudo-transitions (Eq. 5.9)."""
    relative_rmse: float
    """rmse / mean_cost."""

    def metrics(self) -> dict[str, Any]:
        """The Bellman entries of `Validation.metrics`."""
        res = self.residuals
        return {
            "bellman_rmse": self.rmse,
            "mean_immediate_cost": self.mean_cost,
            "relative_rmse": self.relative_rmse,
            "residual_mean": float(res.mean()),
            "residual_sd": float(res.std()),
            "n_pseudo_transitions": int(res.size),
        }


def bellman_metrics(
    model: OPIModel, data: TransitionSet, c_shift: float | None = None
) -> BellmanConsistency:
    """Residuals of Eq. 6.4 at the model's S, with its normalisers and its cost shift (or a
    given one: validation folds use the training folds' own)."""
    cfg, norm = model.config, model.normalisers
    costs = cost_model(data, norm, cfg, c_shift=model.c_shift if c_shift is None else c_shift)
    greedy = all_greedy(model.S, data, norm, cfg)
    res = bellman_residuals(model.S, data, norm, costs, greedy, cfg)
    mean_cost = mean_pair_cost(costs, data)
    return BellmanConsistency(res, rmse(res), mean_cost, rmse(res) / mean_cost)
