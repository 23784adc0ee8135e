"""Offline validation of a saved OPI model (Section 6.5; decisions 6-7 of design.md).

One function, `validate`, computes every diagnostic for any model and dataset, so the
ablations reuse it unchanged:

* Bellman consistency (Eq. 6.4) over all pseudo-transitions: RMSE, relative RMSE (RMSE /
  mean immediate cost), residual mean and sd, an exact histogram;
* action distribution of the greedy policy over every state (each in its own block's box):
  mean and sd per parameter, mean distance from the dataset's actions, distance to the
  nearest bound; saturation (within `saturation_tol` of a bound, normalised units) per
  parameter and side, the share of states with at least one saturated parameter, and the
  saturation budget (sum over parameters);
* policy improvement (Eq. 6.5): Q(s, pi(s)) <= Q(s, a_data) on every current state, and the
  mean predicted gain; a violation raises `ImprovementError` (an algorithmic inconsistency);
* sensitivity: ||pi(s + delta) - pi(s)|| / ||delta|| in normalised units, delta_i ~ N(0,
  (0.02 sd_i)^2) with sd_i the empirical sd of feature i, seeded;
* k-fold cross-validation grouped by real transition: a fresh OPI fit per fold, with
  normalisers and cost shift from the training folds; train and validation RMSE and the
  overfit ratio validation / training.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import (
    OPIModel,
    action_box,
    all_greedy,
    bellman_residuals,
    build_mu,
    cost_model,
    greedy_actions,
    train,
)
from elsa_hitl.learn.transitions import TransitionSet

FloatArray = NDArray[np.float64]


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


class ImprovementError(AssertionError):
    """Q(s, pi(s)) > Q(s, a_data) somewhere: the policy does not minimise its own Q."""


@dataclass(frozen=True)
class ValidationSettings:
    """The `validate` section of params.yaml."""

    cv_folds: int = 5
    """k of the grouped k-fold cross-validation."""
    sensitivity_rel: float = 0.02
    """Perturbation sd as a share of each feature's empirical sd."""
    saturation_tol: float = 1e-6
    """Distance to a bound, normalised units, below which a parameter is saturated."""
    seed: int = 0
    """Seed of the sensitivity perturbations and of the fold assignment."""


def fold_assignment(n_transitions: int, k: int, seed: int) -> NDArray[np.int64]:
    """Fold of each real transition (shuffled, sizes differ by at most one)."""
    if not 2 <= k <= n_transitions:
        raise ValueError(f"validate.cv_folds must be in [2, {n_transitions}], got {k}")
    order = np.random.default_rng(seed).permutation(n_transitions)
    folds = np.empty(n_transitions, dtype=np.int64)
    folds[order] = np.arange(n_transitions) % k
    return folds


def _rmse(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def bellman_metrics(
    model: OPIModel, data: TransitionSet, c_shift: float | None = None
) -> dict[str, Any]:
    """Residuals of Eq. 6.4 at the model's S, with its normalisers (and a given cost shift)."""
    cfg, norm = model.config, model.normalisers
    costs = cost_model(data, norm, cfg, c_shift=model.c_shift if c_shift is None else c_shift)
    greedy = all_greedy(model.S, data, norm, cfg)
    res = bellman_residuals(model.S, data, norm, costs, greedy, cfg)
    total = pairs = 0.0
    for t, (k, j) in enumerate(data.pairs):
        u = costs.c_shift - costs.g[t] - costs.h_current[k][:, None] - costs.h_next[j][None, :]
        total += float(u.sum())
        pairs += u.size
    mean_cost = total / pairs
    return {
        "residuals": res,
        "rmse": _rmse(res),
        "mean_cost": mean_cost,
        "relative_rmse": _rmse(res) / mean_cost,
    }


def validate(
    model: OPIModel, data: TransitionSet, settings: ValidationSettings, cv: bool = True
) -> Validation:
    """Every diagnostic of Section 6.5 for one model (see the module docstring)."""
    cfg, norm = model.config, model.normalisers
    bell = bellman_metrics(model, data)
    res = bell["residuals"]
    # ---- actions over every state, each in its own block's box
    sizes = [len(s) for s in data.states]
    params = np.repeat(data.params, sizes, axis=0)
    s_all = np.vstack(data.states)
    lo, hi = action_box(params, norm, cfg)
    a = greedy_actions(model.S, norm.states(s_all), lo, hi, cfg)
    sat_lo = np.abs(a - lo) <= settings.saturation_tol
    sat_hi = np.abs(a - hi) <= settings.saturation_tol
    sat = sat_lo | sat_hi
    phys = a * norm.action_scale
    # dataset action of each current state (states of a block that starts a transition)
    a_data = norm.actions(data.actions)
    cur_idx = np.concatenate(
        [np.arange(sum(sizes[:k]), sum(sizes[: k + 1])) for k in data.pairs[:, 0]]
    )
    a_data_states = np.repeat(a_data, [sizes[k] for k in data.pairs[:, 0]], axis=0)
    a_pol_states = a[cur_idx]
    # ---- policy improvement (Eq. 6.5) on every current state
    s_cur = norm.states(s_all[cur_idx])
    mu_pi = build_mu(s_cur, a_pol_states, cfg)
    mu_d = build_mu(s_cur, a_data_states, cfg)
    q_pi = np.einsum("ni,ij,nj->n", mu_pi, model.S, mu_pi)
    q_d = np.einsum("ni,ij,nj->n", mu_d, model.S, mu_d)
    slack = 1e-9 * (1.0 + np.abs(q_d))
    violations = int(np.sum(q_pi > q_d + slack))
    if violations:
        raise ImprovementError(
            f"policy improvement fails on {violations} of {q_d.size} states: "
            "Q(s, pi(s)) > Q(s, a_data) "
            "(an algorithmic inconsistency between the learned Q and the greedy step)"
        )
    # ---- sensitivity to a 2 % perturbation
    rng = np.random.default_rng(settings.seed)
    sd = s_all.std(axis=0)
    delta = rng.normal(0.0, 1.0, s_all.shape) * (settings.sensitivity_rel * sd)
    a_pert = greedy_actions(model.S, norm.states(s_all + delta), lo, hi, cfg)
    ds = np.linalg.norm(delta / norm.state_scale, axis=1)
    sens = np.linalg.norm(a_pert - a, axis=1) / np.where(ds > 0, ds, np.nan)
    sens = sens[np.isfinite(sens)]
    metrics: dict[str, Any] = {
        "bellman_rmse": bell["rmse"],
        "mean_immediate_cost": bell["mean_cost"],
        "relative_rmse": bell["relative_rmse"],
        "residual_mean": float(res.mean()),
        "residual_sd": float(res.std()),
        "n_states": int(s_all.shape[0]),
        "n_pseudo_transitions": int(res.size),
        "improvement_violations": violations,
        "mean_predicted_gain": float(np.mean(q_d - q_pi)),
        "saturated_at_least_one": float(sat.any(axis=1).mean()),
        "saturation_budget": float(sat.mean(axis=0).sum()),
        "sensitivity_median": float(np.median(sens)),
        "sensitivity_p95": float(np.quantile(sens, 0.95)),
        "sensitivity_max": float(sens.max()),
        "S_frobenius": float(np.linalg.norm(model.S)),
        "S11": float(model.S[0, 0]) if cfg.use_bias else 0.0,
        "S_aa_diagonal": np.diag(model.S)[-cfg.n_actions :].tolist(),
        "stop_rule": model.history.stop_rule,
        "iterations": len(model.history.delta),
        "best_iteration": model.history.best + 1,
        "inaccurate_solves": sum("(inaccurate)" in name for name in model.history.solver),
    }
    for i, name in enumerate(TUNED_PARAMETERS):
        metrics[f"saturation_{name}_lower"] = float(sat_lo[:, i].mean())
        metrics[f"saturation_{name}_upper"] = float(sat_hi[:, i].mean())
        metrics[f"saturation_{name}"] = float(sat[:, i].mean())
        metrics[f"action_mean_{name}"] = float(phys[:, i].mean())
        metrics[f"action_sd_{name}"] = float(phys[:, i].std())
        metrics[f"distance_from_data_{name}"] = float(
            np.mean(np.abs(a_pol_states[:, i] - a_data_states[:, i])) * norm.action_scale[i]
        )
        metrics[f"distance_to_bound_{name}"] = float(
            np.mean(np.minimum(a[:, i] - lo[:, i], hi[:, i] - a[:, i]))
        )
    folds = None
    if cv:
        folds = cross_validate(data, cfg, settings)
        metrics["cv_folds"] = settings.cv_folds
        metrics["cv_train_rmse"] = float(np.mean([f["train_rmse"] for f in folds]))
        metrics["cv_val_rmse"] = float(np.mean([f["val_rmse"] for f in folds]))
        metrics["cv_overfit_ratio"] = metrics["cv_val_rmse"] / metrics["cv_train_rmse"]
    return Validation(
        metrics=metrics,
        residuals=res,
        sensitivity=np.sort(sens),
        actions=phys,
        data_actions=a_data_states * norm.action_scale,
        cv=folds,
    )


def cross_validate(
    data: TransitionSet, config: OPIConfig, settings: ValidationSettings
) -> list[dict[str, Any]]:
    """Grouped k-fold CV: pseudo-transitions of one real transition never sit in two folds."""
    folds = fold_assignment(len(data.pairs), settings.cv_folds, settings.seed)
    out = []
    for f in range(settings.cv_folds):
        train_idx = np.flatnonzero(folds != f)
        val_idx = np.flatnonzero(folds == f)
        tr = data.subset(train_idx)
        model = train(tr, config)
        train_rmse = bellman_metrics(model, tr)["rmse"]
        val_rmse = bellman_metrics(model, data.subset(val_idx), c_shift=model.c_shift)["rmse"]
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
