"""Bellman consistency (Eq. 6.4) of a model on a dataset."""

import numpy as np
import pytest

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import cost_model, train
from elsa_hitl.learn.validate import bellman_metrics
from tests.learn.synthetic import random_set


def test_bellman_metrics_summarise_the_residuals():
    data = random_set(np.random.default_rng(20), n_blocks=8)
    model = train(data, OPIConfig(n_iterations=4))
    bell = bellman_metrics(model, data)
    assert bell.residuals.shape == (data.n_pseudo,)
    assert bell.rmse == pytest.approx(np.sqrt(np.mean(bell.residuals**2)), rel=1e-12)
    costs = cost_model(data, model.normalisers, model.config)
    assert costs.c_shift == model.c_shift
    u = np.concatenate([costs.pair_costs(t, k, j).ravel() for t, (k, j) in enumerate(data.pairs)])
    assert bell.mean_cost == pytest.approx(u.mean(), rel=1e-12)
    assert bell.relative_rmse == pytest.approx(bell.rmse / bell.mean_cost)
    m = bell.metrics()
    assert m["residual_mean"] == pytest.approx(bell.residuals.mean())
    assert m["n_pseudo_transitions"] == data.n_pseudo


def test_a_given_cost_shift_moves_every_residual_by_it():
    data = random_set(np.random.default_rng(21), n_blocks=8)
    model = train(data, OPIConfig(n_iterations=4))
    base = bellman_metrics(model, data)
    shifted = bellman_metrics(model, data, c_shift=model.c_shift + 2.0)
    assert np.allclose(shifted.residuals, base.residuals - 2.0, atol=1e-10)
