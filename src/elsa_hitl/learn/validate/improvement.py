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
            "mean_predicted_gain": float(np.mean(self.q_data - self.q_policy))
            if self.q_data.size
            else float("nan"),
        }


def policy_improvement(model: OPIModel, actions: ActionDistribution) -> PolicyImprovement:
    """Eq. 6.5 on every current state of `actions` whose data action lies in the policy's own
    box; raises ImprovementError on a violation.

    The greedy step minimises Q over the box of Eq. 5.4, intersected with the trust region when
    `step_limit` > 0; a data action outside the trust region is not a candidate of that
    minimisation, so Eq. 6.5 does not apply to it (without a trust region every data action is
    admissible, p_{k+1} being a block's parameters, and every state is checked)."""
    norm, cfg = model.normalisers, model.config
    cur = actions.current
    tol = 1e-9
    inside = np.all(
        (actions.data_actions >= actions.lo[cur] - tol)
        & (actions.data_actions <= actions.hi[cur] + tol),
        axis=1,
    )
    cur, data_actions = cur[inside], actions.data_actions[inside]
    s_cur, p_cur = actions.states[cur], actions.params[cur]
    q_pi = q_value(model.S, q_mu(s_cur, p_cur, actions.greedy[cur], norm, cfg))
    q_d = q_value(model.S, q_mu(s_cur, p_cur, data_actions, norm, cfg))
    slack = 1e-9 * (1.0 + np.abs(q_d))
    violations = int(np.sum(q_pi > q_d + slack))
    if violations:
        raise ImprovementError(
            f"policy improvement fails on {violations} of {q_d.size} states: "
            "Q(s, pi(s)) > Q(s, a_data) "
            "(an algorithmic inconsistency between the learned Q and the greedy step)"
        )
    return PolicyImprovement(q_pi, q_d, violations)
