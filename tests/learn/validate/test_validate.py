"""`validate` composes the diagnostics into the metrics the stages and the campaign read."""

import numpy as np
import pytest

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import train
from elsa_hitl.learn.validate import ValidationSettings, validate
from tests.learn.synthetic import random_set

PER_PARAMETER = (
    "saturation_{}_lower",
    "saturation_{}_upper",
    "saturation_{}",
    "action_mean_{}",
    "action_sd_{}",
    "distance_from_data_{}",
    "distance_to_bound_{}",
)
KEYS = {
    "bellman_rmse",
    "mean_immediate_cost",
    "relative_rmse",
    "residual_mean",
    "residual_sd",
    "n_states",
    "n_pseudo_transitions",
    "improvement_violations",
    "mean_predicted_gain",
    "saturated_at_least_one",
    "saturation_budget",
    "sensitivity_median",
    "sensitivity_p95",
    "sensitivity_max",
    "S_frobenius",
    "S11",
    "S_aa_diagonal",
    "stop_rule",
    "iterations",
    "best_iteration",
    "inaccurate_solves",
} | {k.format(p) for k in PER_PARAMETER for p in ("d_plant", "theta_trig", "tau_lim")}
CV_KEYS = {"cv_folds", "cv_train_rmse", "cv_val_rmse", "cv_overfit_ratio"}
FAILURE_KEYS = {
    "failure_curvature_lambda_min",
    "failure_curvature_floor_ratio",
    "failure_curvature_condition",
    "failure_curvature_direction",
    "failure_curvature_flagged",
    "failure_support_outside",
    "failure_support_action_outside",
    "failure_support_distance_median",
    "failure_support_distance_p95",
    "failure_support_flagged",
    "failure_oscillation_reversals",
    "failure_oscillation_settled",
    "failure_oscillation_flagged",
    "failure_flags",
    "failure_flagged",
} | {
    f"failure_{k}_{p}"
    for k in ("curvature_vector", "support_outside", "oscillation_reversals")
    for p in ("d_plant", "theta_trig", "tau_lim")
}
BOOTSTRAP_KEYS = {
    "failure_bootstrap_resamples",
    "failure_bootstrap_width",
    "failure_bootstrap_flagged",
} | {f"failure_bootstrap_width_{p}" for p in ("d_plant", "theta_trig", "tau_lim")}


def test_metrics_identical_on_rerun():
    rng = np.random.default_rng(6)
    data = random_set(rng, n_blocks=10)
    model = train(data, OPIConfig(n_iterations=5))
    settings = ValidationSettings(cv_folds=3, seed=3, bootstrap_resamples=2)
    a = validate(model, data, settings).metrics
    b = validate(model, data, settings).metrics
    assert a == b
    assert a["cv_overfit_ratio"] == pytest.approx(a["cv_val_rmse"] / a["cv_train_rmse"])


def test_metric_keys_and_arrays():
    data = random_set(np.random.default_rng(22), n_blocks=10)
    model = train(data, OPIConfig(n_iterations=4))
    settings = ValidationSettings(cv_folds=3, seed=3, bootstrap_resamples=2)
    without = validate(model, data, settings, cv=False, bootstrap=False)
    assert set(without.metrics) == KEYS | FAILURE_KEYS and without.cv is None
    with_cv = validate(model, data, settings)
    assert set(with_cv.metrics) == KEYS | CV_KEYS | FAILURE_KEYS | BOOTSTRAP_KEYS
    assert len(with_cv.cv or []) == 3 and with_cv.metrics["cv_folds"] == 3
    assert with_cv.metrics["failure_bootstrap_resamples"] == 2
    shared = set(without.metrics) - {"failure_flags", "failure_flagged"}
    assert {k: with_cv.metrics[k] for k in shared} == {k: without.metrics[k] for k in shared}
    flagged = with_cv.metrics["failure_flagged"]
    assert with_cv.metrics["failure_flags"] == len(flagged)
    assert flagged == [
        n
        for n in ("curvature", "support", "bootstrap", "oscillation")
        if with_cv.metrics[f"failure_{n}_flagged"]
    ]
    n_states = sum(len(s) for s in data.states)
    n_cur = sum(len(data.states[k]) for k in data.pairs[:, 0])
    assert without.actions.shape == (n_states, 3) and without.data_actions.shape == (n_cur, 3)
    assert without.residuals.shape == (data.n_pseudo,)
    assert np.all(np.diff(without.sensitivity) >= 0)
    assert without.metrics["n_states"] == n_states
    assert without.metrics["iterations"] == len(model.history.delta)
    assert without.metrics["best_iteration"] == model.history.best + 1
