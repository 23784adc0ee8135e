"""Why the thesis OPI does not tune: the curvature collapse of S_aa, measured (issue 14).

The thesis's Q-function sees the gait state s = f - f_ref and the action a, not the parameters
p the block was walked with. The objective, though, is a function of where the parameters
are: the reward of transition k is the outcome of p_{k+1} = p_k + a_k. Under the random
protocol p_k is spread over the box and s identifies it only weakly, so given s the reward
depends on a through an unobserved p_k, and its curvature in a is diluted; the Bellman
bootstrap then evaluates Q at the greedy action of every next state, which sits on the box's
bounds, and the fit flattens S_aa onto the SDP floor (Eq. 5.14). The experiments here take
the mechanism apart on the default participant's data, one change at a time:

* the thesis baseline (gamma = 0.9);
* gamma = 0: the immediate cost alone, no bootstrap;
* lambda_h = 0: the gait term alone (the only ablation with a positive definite S_aa);
* the parameters added to the state (mu = [1; s; p; a]);
* the post-decision Q-function (mu = [1; p + a], no action cost, the trust region): the
  project's default (`learn.config.DEFAULT_OPI`).

For each: the smallest eigenvalue of S_aa and its direction, the same for the first policy
evaluation solved without the SDP constraint (does the fit itself want a Q concave in a?), the
share of states whose greedy
step puts d_plant on a bound, and (for the simulated default participant) the share of blocks
whose one-step recommendation improves the true J (`one_step`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.evaluation.one_step import score_default_participant
from elsa_hitl.learn.config import DEFAULT_OPI, OPIConfig
from elsa_hitl.learn.opi import OPIModel, cost_model, gram, mu_layout, theta_to_matrix, train
from elsa_hitl.learn.opi.improvement import all_greedy, state_boxes
from elsa_hitl.learn.transitions import TransitionSet

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Variant:
    """One change of the thesis baseline."""

    label: str
    changes: dict[str, Any]


VARIANTS: tuple[Variant, ...] = (
    Variant("thesis baseline", {}),
    Variant("gamma = 0 (immediate cost only)", {"gamma": 0.0}),
    Variant("lambda_h = 0 (gait term only)", {"lambda_h": 0.0}),
    Variant("parameters in the state", {"state": "features+parameters"}),
    Variant(
        "post-decision Q (the default)",
        {
            "state": DEFAULT_OPI.state,
            "R_a_per_dim_scale": DEFAULT_OPI.R_a_per_dim_scale,
            "step_limit": DEFAULT_OPI.step_limit,
        },
    ),
)
"""The mechanism experiments, in the order the chapter reads them."""


def curvature(S: FloatArray, config: OPIConfig) -> tuple[float, FloatArray]:
    """(lambda_min, unit eigenvector signed so its largest entry is positive) of S_aa."""
    _, _, aa = mu_layout(config)
    Saa = S[aa, aa]
    w, v = np.linalg.eigh((Saa + Saa.T) / 2.0)
    vec = v[:, 0] * np.sign(v[np.argmax(np.abs(v[:, 0])), 0])
    return float(w[0]), np.asarray(vec, dtype=float)


def unconstrained_first_curvature(model: OPIModel, data: TransitionSet) -> float:
    """lambda_min of S_aa of the first policy evaluation (the zero policy) solved as plain
    least squares, without the SDP constraint S_aa >= sdp_eps I: negative when the data ask
    for a Q that is concave in the action, which the constraint then clips onto its floor."""
    cfg, norm = model.config, model.normalisers
    costs = cost_model(data, norm, cfg)
    zero = [np.zeros((len(s), cfg.n_actions)) for s in data.states]
    g = gram(data, norm, costs, zero, cfg)
    theta = np.asarray(-np.linalg.lstsq(g.G, g.lin, rcond=None)[0], dtype=float)
    return curvature(theta_to_matrix(theta, cfg.n_mu), cfg)[0]


def bound_share(model: OPIModel, data: TransitionSet, tol: float = 1e-6) -> FloatArray:
    """Per parameter, the share of all states whose greedy step lands on a bound of its box
    (Eq. 5.4 and the trust region), shape (3,)."""
    cfg, norm = model.config, model.normalisers
    _, _, lo, hi = state_boxes(data, norm, cfg)
    a = np.vstack(all_greedy(model.S, data, norm, cfg))
    at = (np.abs(a - lo) <= tol) | (np.abs(a - hi) <= tol)
    return np.asarray(at.mean(axis=0), dtype=float)


def mechanism_table(
    data: TransitionSet, base: OPIConfig, floor_factor: float = 10.0
) -> tuple[pd.DataFrame, dict[str, OPIModel]]:
    """One row per `VARIANTS` entry trained on `data` (module docstring): lambda_min of S_aa,
    its ratio to sdp_eps, floored (ratio <= floor_factor), the eigenvector, the shares of
    states with each parameter's greedy step on a bound, and the truth's one-step share
    (NaN when the data are not the simulated default participant's). Also the models."""
    rows, models = [], {}
    for v in VARIANTS:
        cfg = base.replace(**v.changes)
        model = train(data, cfg)
        models[v.label] = model
        lam, vec = curvature(model.S, cfg)
        row: dict[str, Any] = {
            "variant": v.label,
            "lambda_min": lam,
            "floor_ratio": lam / cfg.sdp_eps,
            "floored": bool(lam <= floor_factor * cfg.sdp_eps),
            "stop_rule": model.history.stop_rule,
            "lambda_min_unconstrained_first": unconstrained_first_curvature(model, data),
        }
        share = bound_share(model, data)
        for i, name in enumerate(TUNED_PARAMETERS):
            row[f"eigenvector_{name}"] = float(vec[i])
            row[f"on_bound_{name}"] = float(share[i])
        rows.append(row)
    _, summary = score_default_participant(models, data, base)
    table = pd.DataFrame(rows)
    table["one_step_share"] = [summary.get(f"{v.label}_one_step_share", np.nan) for v in VARIANTS]
    return table, models


def curvature_trajectory(models: dict[str, OPIModel]) -> pd.DataFrame:
    """lambda_min of S_aa at every policy-iteration step of each model: variant, iteration
    (1-based), lambda_min, ||dS||_F."""
    rows = []
    for label, model in models.items():
        for i, (S, d) in enumerate(zip(model.history.S, model.history.delta, strict=True)):
            rows.append(
                {
                    "variant": label,
                    "iteration": i + 1,
                    "lambda_min": curvature(S, model.config)[0],
                    "delta": d,
                }
            )
    return pd.DataFrame(rows)
