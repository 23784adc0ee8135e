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


def test_metrics_identical_on_rerun():
    rng = np.random.default_rng(6)
    data = random_set(rng, n_blocks=10)
    model = train(data, OPIConfig(n_iterations=5))
    settings = ValidationSettings(cv_folds=3, seed=3)
    a = validate(model, data, settings).metrics
    b = validate(model, data, settings).metrics
    assert a == b
    assert a["cv_overfit_ratio"] == pytest.approx(a["cv_val_rmse"] / a["cv_train_rmse"])


def test_metric_keys_and_arrays():
    data = random_set(np.random.default_rng(22), n_blocks=10)
    model = train(data, OPIConfig(n_iterations=4))
    settings = ValidationSettings(cv_folds=3, seed=3)
    without = validate(model, data, settings, cv=False)
    assert set(without.metrics) == KEYS and without.cv is None
    with_cv = validate(model, data, settings)
    assert set(with_cv.metrics) == KEYS | CV_KEYS and len(with_cv.cv or []) == 3
    assert with_cv.metrics["cv_folds"] == 3
    assert {k: with_cv.metrics[k] for k in KEYS} == without.metrics
    n_states = sum(len(s) for s in data.states)
    n_cur = sum(len(data.states[k]) for k in data.pairs[:, 0])
    assert without.actions.shape == (n_states, 3) and without.data_actions.shape == (n_cur, 3)
    assert without.residuals.shape == (data.n_pseudo,)
    assert np.all(np.diff(without.sensitivity) >= 0)
    assert without.metrics["n_states"] == n_states
    assert without.metrics["iterations"] == len(model.history.delta)
    assert without.metrics["best_iteration"] == model.history.best + 1
