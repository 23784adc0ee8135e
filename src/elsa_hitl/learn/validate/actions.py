"""Action distribution and saturation of the greedy policy (Section 6.5; design decision 7).

Every state of every block gets its greedy action in its own block's box (Eq. 5.4); a
parameter is saturated when the action is within `saturation_tol` (normalised units) of a
bound. The dataset's action a_k of each current state (a state of a block that starts a real
transition) is kept beside the policy's, for the distance from the data and for the
policy-improvement check.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.opi.improvement import greedy_updates, state_boxes
from elsa_hitl.learn.transitions import TransitionSet

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class ActionDistribution:
    """Greedy actions over every state, their boxes, saturation and the dataset's actions.

    Actions, boxes and data actions are in normalised units; `action_scale` turns them into
    physical ones."""

    states: FloatArray
    """Every state of every block, physical units, shape (n_states, 6)."""
    params: FloatArray
    """Each state's block parameters, physical units, shape (n_states, 3)."""
    lo: FloatArray
    """Lower bound of each state's box (Eq. 5.4), shape (n_states, 3)."""
    hi: FloatArray
    """Upper bound of each state's box, shape (n_states, 3)."""
    greedy: FloatArray
    """pi(s) for every state, shape (n_states, 3)."""
    current: NDArray[np.intp]
    """Index into `states` of each current state (one per pair member), shape (n_cur,)."""
    data_actions: FloatArray
    """The dataset's action a_k of each current state, shape (n_cur, 3)."""
    saturated_lower: BoolArray
    """|pi(s) - lo| <= saturation_tol, shape (n_states, 3)."""
    saturated_upper: BoolArray
    """|pi(s) - hi| <= saturation_tol, shape (n_states, 3)."""
    action_scale: FloatArray
    """Physical units of one normalised unit per parameter, shape (3,)."""

    @property
    def greedy_current(self) -> FloatArray:
        """pi(s) of each current state, shape (n_cur, 3)."""
        return self.greedy[self.current]

    def metrics(self) -> dict[str, Any]:
        """The action and saturation entries of `Validation.metrics`."""
        a, lo, hi = self.greedy, self.lo, self.hi
        sat_lo, sat_hi = self.saturated_lower, self.saturated_upper
        sat = sat_lo | sat_hi
        phys = a * self.action_scale
        a_pol, a_data = self.greedy_current, self.data_actions
        out: dict[str, Any] = {
            "n_states": int(self.states.shape[0]),
            "saturated_at_least_one": float(sat.any(axis=1).mean()),
            "saturation_budget": float(sat.mean(axis=0).sum()),
        }
        for i, name in enumerate(TUNED_PARAMETERS):
            out[f"saturation_{name}_lower"] = float(sat_lo[:, i].mean())
            out[f"saturation_{name}_upper"] = float(sat_hi[:, i].mean())
            out[f"saturation_{name}"] = float(sat[:, i].mean())
            out[f"action_mean_{name}"] = float(phys[:, i].mean())
            out[f"action_sd_{name}"] = float(phys[:, i].std())
            out[f"distance_from_data_{name}"] = float(
                np.mean(np.abs(a_pol[:, i] - a_data[:, i])) * self.action_scale[i]
            )
            out[f"distance_to_bound_{name}"] = float(
                np.mean(np.minimum(a[:, i] - lo[:, i], hi[:, i] - a[:, i]))
            )
        return out


def action_distribution(
    model: OPIModel, data: TransitionSet, saturation_tol: float
) -> ActionDistribution:
    """The greedy policy on every state of `data`, each in its own block's box."""
    cfg, norm = model.config, model.normalisers
    s_q, params, lo, hi = state_boxes(data, norm, cfg)
    a = greedy_updates(model.S, s_q, params, lo, hi, norm, cfg)
    sizes = [len(s) for s in data.states]
    starts = np.cumsum([0, *sizes])
    current = np.concatenate([np.arange(starts[k], starts[k + 1]) for k in data.pairs[:, 0]])
    data_actions = np.repeat(
        norm.actions(data.actions), [sizes[k] for k in data.pairs[:, 0]], axis=0
    )
    return ActionDistribution(
        states=np.vstack(data.states),
        params=params,
        lo=lo,
        hi=hi,
        greedy=a,
        current=current,
        data_actions=data_actions,
        saturated_lower=np.abs(a - lo) <= saturation_tol,
        saturated_upper=np.abs(a - hi) <= saturation_tol,
        action_scale=norm.action_scale,
    )
