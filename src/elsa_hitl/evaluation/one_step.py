"""One-step recommendations of trained models on a participant's own blocks, scored on the truth.

For every block b of a recording (parameters p_b, block-mean state s_b of its valid cycles),
a model's recommendation p_b' = clip(p_b + pi(s_b, p_b)) (Eq. 5.5) improves the participant
when J(p_b') > J(p_b) on the noise-free objective (`sim.truth.objective`). This is the check
that found the thesis OPI harming VP01 (issue 14: 7 of 53 blocks); it needs the truth, so it
lives in evaluation and only for simulated participants.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import TransitionSet
from elsa_hitl.sim.recording import virtual_config
from elsa_hitl.sim.truth import RewardConfig, objective

FloatArray = NDArray[np.float64]

DEFAULT_PARTICIPANT = "VP01"
"""The simulated default participant (`sim.recording.virtual_config()`, cohort member 0)."""


def recommendations(model: OPIModel, data: TransitionSet) -> FloatArray:
    """p_b' = clip(p_b + pi(mean s_b, p_b)) for every block with valid cycles, (B, 3);
    NaN rows for blocks without valid cycles."""
    out = np.full((len(data.states), 3), np.nan)
    for b, s in enumerate(data.states):
        if len(s):
            a = model.recommend(s.mean(axis=0), data.params[b])
            out[b] = model.config.bounds.clip_update(data.params[b], a)
    return out


def one_step_table(
    models: Mapping[str, OPIModel], data: TransitionSet, participant: object, reward: RewardConfig
) -> pd.DataFrame:
    """One row per block: its parameters and J, and per model the recommended parameters,
    their J and whether J improved (columns <name>_<parameter>, <name>_J, <name>_improved).

    `participant` is the simulated participant the data were walked by (a `sim` participant
    or cohort member); J in the truth's units (higher is better)."""
    table = pd.DataFrame({"block": data.block})
    for i, name in enumerate(TUNED_PARAMETERS):
        table[name] = data.params[:, i]
    table["J"] = objective(participant, reward, data.params)  # type: ignore[arg-type]
    for label, model in models.items():
        rec = recommendations(model, data)
        ok = np.all(np.isfinite(rec), axis=1)
        j = np.full(len(rec), np.nan)
        j[ok] = objective(participant, reward, rec[ok])  # type: ignore[arg-type]
        for i, name in enumerate(TUNED_PARAMETERS):
            table[f"{label}_{name}"] = rec[:, i]
        table[f"{label}_J"] = j
        table[f"{label}_improved"] = j > table["J"].to_numpy()
    return table


def one_step_summary(table: pd.DataFrame, labels: list[str]) -> dict[str, float]:
    """Per model: blocks improved, blocks scored, share, and the mean change of J."""
    out: dict[str, float] = {}
    for label in labels:
        scored = np.isfinite(table[f"{label}_J"].to_numpy())
        improved = table[f"{label}_improved"].to_numpy() & scored
        out[f"{label}_one_step_improved"] = int(improved.sum())
        out[f"{label}_one_step_blocks"] = int(scored.sum())
        out[f"{label}_one_step_share"] = float(improved.sum() / max(scored.sum(), 1))
        delta = table[f"{label}_J"].to_numpy() - table["J"].to_numpy()
        out[f"{label}_one_step_mean_change"] = float(np.nanmean(delta))
    return out


def score_default_participant(
    models: Mapping[str, OPIModel], data: TransitionSet, config: OPIConfig
) -> tuple[pd.DataFrame, dict[str, float]]:
    """`one_step_table` and `one_step_summary` on the default participant's truth, with the
    reward weights of `config` (no action cost: the truth's J). Empty when the data are not
    the simulated default participant's (a lab's recording has no truth). The truth is the
    documented default participant's: an `acquire` section that changes its body (mass,
    speed) would need the same change here."""
    if set(np.asarray(data.participant).tolist()) != {DEFAULT_PARTICIPANT}:
        return pd.DataFrame(), {}
    reward = RewardConfig(
        lambda_h=config.lambda_h, alpha=config.alpha, weights=config.feature_weights
    )
    table = one_step_table(models, data, virtual_config(), reward)
    return table, one_step_summary(table, list(models))
