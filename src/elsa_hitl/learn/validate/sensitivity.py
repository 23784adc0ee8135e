"""Sensitivity of the greedy policy to a small state perturbation (design decision 7).

||pi(s + delta) - pi(s)|| / ||delta|| in normalised units, delta_i ~ N(0, (rel sd_i)^2) with
sd_i the empirical sd of feature i over every state, seeded; each state keeps its own box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.opi.improvement import greedy_updates
from elsa_hitl.learn.opi.scaling import q_states
from elsa_hitl.learn.validate.actions import ActionDistribution
from elsa_hitl.learn.validate.settings import ValidationSettings

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Sensitivity:
    """The finite sensitivities of every state, sorted ascending, shape (n,)."""

    values: FloatArray

    def metrics(self) -> dict[str, Any]:
        """The sensitivity entries of `Validation.metrics`."""
        return {
            "sensitivity_median": float(np.median(self.values)),
            "sensitivity_p95": float(np.quantile(self.values, 0.95)),
            "sensitivity_max": float(self.values.max()),
        }


def sensitivity(
    model: OPIModel, actions: ActionDistribution, settings: ValidationSettings
) -> Sensitivity:
    """Perturb every state of `actions` once (seed `settings.seed`) and compare the policies."""
    cfg, norm = model.config, model.normalisers
    s_all = actions.states
    rng = np.random.default_rng(settings.seed)
    sd = s_all.std(axis=0)
    delta = rng.normal(0.0, 1.0, s_all.shape) * (settings.sensitivity_rel * sd)
    s_q = q_states(s_all + delta, actions.params, norm, cfg)
    a_pert = greedy_updates(model.S, s_q, actions.params, actions.lo, actions.hi, norm, cfg)
    ds = np.linalg.norm(delta / norm.state_scale, axis=1)
    sens = np.linalg.norm(a_pert - actions.greedy, axis=1) / np.where(ds > 0, ds, np.nan)
    return Sensitivity(np.sort(sens[np.isfinite(sens)]))
