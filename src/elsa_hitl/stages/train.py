"""Stage `train`: the Table 7.1 baseline by Offline Policy Iteration (data/models/baseline/)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from elsa_hitl.learn.opi import OPIModel, appendix_e_identity, config_from_params, train
from elsa_hitl.learn.transitions import (
    TransitionSet,
    load_transition_set,
)
from elsa_hitl.stages.common import (
    data_root,
)


class TrainResult(NamedTuple):
    """The baseline model, the data it was fitted on, and the small-dataset model (Fig. B.2)."""

    model: OPIModel
    data: TransitionSet
    small: OPIModel
    n_small: int
    identity: dict[str, float]
    """Appendix E: S[1,1] against its stationary prediction (Eqs. E.1-E.3)."""


def run_train(
    gamma: float,
    n_iterations: int,
    tol: float,
    lambda_h: float,
    alpha: float,
    feature_weights: str,
    R_a_per_dim_scale: str,
    sdp_eps: float,
    lambda_reg: float,
    cost_shift_margin: float,
    use_bias: bool,
    reward_on: str,
    state_scaling: str,
    state: str,
    step_limit: float,
    small_dataset_transitions: int,
    root: Path | None = None,
) -> TrainResult:
    """Stage `train`: the baseline of Table 7.1 -> data/models/baseline/, and the same
    configuration on the first `small_dataset_transitions` transitions -> small_dataset/."""
    base = data_root(root)
    config = config_from_params(
        gamma=gamma,
        n_iterations=n_iterations,
        tol=tol,
        lambda_h=lambda_h,
        alpha=alpha,
        feature_weights=feature_weights,
        R_a_per_dim_scale=R_a_per_dim_scale,
        sdp_eps=sdp_eps,
        lambda_reg=lambda_reg,
        cost_shift_margin=cost_shift_margin,
        use_bias=use_bias,
        reward_on=reward_on,
        state_scaling=state_scaling,
        state=state,
        step_limit=step_limit,
    )
    data = load_transition_set(base / "transitions")
    model = train(data, config)
    model.save(base / "models" / "baseline")
    n_small = min(small_dataset_transitions, len(data.pairs))
    small = train(data.subset(np.arange(n_small)), config)
    small.save(base / "models" / "small_dataset")
    return TrainResult(model, data, small, n_small, appendix_e_identity(model, data))
