"""Policy improvement check (Eq. 6.5): Q(s, pi(s)) <= Q(s, a_data) on every current state.

The greedy step minimises Q(s, .) over a box that contains the dataset's action, so a
violation is an algorithmic inconsistency and raises `ImprovementError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.learn.opi import OPIModel, q_value
from elsa_hitl.learn.opi.scaling import q_mu
from elsa_hitl.learn.validate.actions import ActionDistribution

FloatArray = NDArray[np.float64]


class ImprovementError(AssertionError):
    """Q(s, pi(s)) > Q(s, a_data) somewhere: the policy does not minimise its own Q."""


@dataclass(frozen=True)
class PolicyImprovement:
    """Q of the policy's and of the dataset's action on every current state."""

    q_policy: FloatArray
    """Q(s, pi(s)), shape (n_cur,)."""
    q_data: FloatArray
    """Q(s, a_data), shape (n_cur,)."""
    violations: int
    """States where Q(s, pi(s)) > Q(s, a_data) + 1e-9 (1 + |Q(s, a_data)|)."""

    def metrics(self) -> dict[str, Any]:
        """The improvement entries of `Validation.metrics`."""
        return {
            "improvement_violations": self.violations,
            "mean_predicted_gain": float(np.mean(self.q_data - self.q_policy)),
        }


def policy_improvement(model: OPIModel, actions: ActionDistribution) -> PolicyImprovement:
    """Eq. 6.5 on every current state of `actions`; raises ImprovementError on a violation."""
    norm, cfg = model.normalisers, model.config
    s_cur, p_cur = actions.states[actions.current], actions.params[actions.current]
    q_pi = q_value(model.S, q_mu(s_cur, p_cur, actions.greedy_current, norm, cfg))
    q_d = q_value(model.S, q_mu(s_cur, p_cur, actions.data_actions, norm, cfg))
    slack = 1e-9 * (1.0 + np.abs(q_d))
    violations = int(np.sum(q_pi > q_d + slack))
    if violations:
        raise ImprovementError(
            f"policy improvement fails on {violations} of {q_d.size} states: "
            "Q(s, pi(s)) > Q(s, a_data) "
            "(an algorithmic inconsistency between the learned Q and the greedy step)"
        )
    return PolicyImprovement(q_pi, q_d, violations)
