"""Offline validation diagnostics (Section 6.5)."""

import numpy as np
import pytest

from elsa_hitl.device import ParameterBounds
from elsa_hitl.learn import validate as V
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import History, Normalisers, OPIModel, train
from elsa_hitl.learn.validate import (
    ImprovementError,
    ValidationSettings,
    cross_validate,
    fold_assignment,
    validate,
)
from tests.learn.test_opi import random_S, random_set

NO_CV = ValidationSettings(cv_folds=2)


def model_with(S, data=None, bounds=None, scale=None):
    cfg = OPIConfig() if bounds is None else OPIConfig(bounds=bounds)
    norm = Normalisers(np.zeros(6), np.ones(6) if scale is None else scale, cfg.bounds.half_range)
    return OPIModel(
        S=S,
        normalisers=norm,
        c_shift=10.0,
        config=cfg,
        history=History([1.0], ["CLARABEL"], [S], "converged", 0),
    )


def interior_set(rng, n_blocks=6):
    data = random_set(rng, n_blocks=n_blocks)
    lo, hi = np.array([0.1, 4.0, 20.0]), np.array([0.4, 10.0, 50.0])
    return type(data)(
        data.states,
        lo + (hi - lo) * rng.random((n_blocks, 3)),
        data.comfort_z,
        data.assistance_z,
        data.pairs,
        data.participant,
        data.block,
    )


@pytest.mark.parametrize("seed", range(5))
def test_improvement_holds_by_construction(seed):
    rng = np.random.default_rng(seed)
    data = random_set(rng)
    out = validate(model_with(random_S(rng)), data, NO_CV, cv=False)
    assert out.metrics["improvement_violations"] == 0
    assert out.metrics["mean_predicted_gain"] >= 0


def test_improvement_failure_is_loud(monkeypatch):
    rng = np.random.default_rng(1)
    data = random_set(rng)
    S = random_S(rng)

    def wrong(S_, s, lo, hi, cfg):
        return hi  # always the upper bound: not the minimiser of this Q

    monkeypatch.setattr(V, "greedy_actions", wrong)
    with pytest.raises(ImprovementError, match="algorithmic inconsistency"):
        validate(model_with(S), data, NO_CV, cv=False)


def test_saturation_detected_on_hand_built_S():
    """S_aa = I and a linear term pushing tau_lim up by 10 (normalised): tau_lim always at its
    upper bound, the other two parameters free at zero inside an interior box."""
    rng = np.random.default_rng(2)
    data = interior_set(rng)
    S = np.zeros((10, 10))
    S[7:, 7:] = np.eye(3)
    S[9, 0] = S[0, 9] = -10.0
    m = validate(model_with(S), data, NO_CV, cv=False).metrics
    assert m["saturation_tau_lim_upper"] == 1.0 and m["saturation_tau_lim_lower"] == 0.0
    assert m["saturation_d_plant"] == 0.0 and m["saturation_theta_trig"] == 0.0
    assert m["saturated_at_least_one"] == 1.0 and m["saturation_budget"] == 1.0
    assert m["action_sd_d_plant"] == 0.0


def test_sensitivity_zero_for_constant_policy():
    rng = np.random.default_rng(3)
    data = interior_set(rng)
    S = random_S(rng)
    S[7:, 1:7] = S[1:7, 7:] = 0.0  # no state-action coupling: the policy ignores the state
    m = validate(model_with(S), data, NO_CV, cv=False).metrics
    assert m["sensitivity_max"] == 0.0


def test_sensitivity_equals_gain_of_linear_unconstrained_policy():
    rng = np.random.default_rng(4)
    data = random_set(rng)
    wide = ParameterBounds((-1e6, 1e6), (-1e6, 1e6), (-1e6, 1e6))
    K = 0.05 * rng.normal(size=(3, 6))
    S = np.zeros((10, 10))
    S[7:, 7:] = np.eye(3)
    S[7:, 1:7] = K  # a* = -K s in normalised units, never at the bounds
    S[1:7, 7:] = K.T
    scale = np.array([3, 0.2, 40, 0.3, 20, 5.0])
    settings = ValidationSettings(cv_folds=2, seed=9)
    out = validate(model_with(S, bounds=wide, scale=scale), data, settings, cv=False)
    s_all = np.vstack(data.states)
    delta = np.random.default_rng(9).normal(0.0, 1.0, s_all.shape) * (0.02 * s_all.std(axis=0))
    d = delta / scale
    expected = np.sort(np.linalg.norm(d @ K.T, axis=1) / np.linalg.norm(d, axis=1))
    assert np.allclose(out.sensitivity, expected, rtol=1e-8)


def test_folds_group_by_real_transition():
    rng = np.random.default_rng(5)
    data = random_set(rng, n_blocks=12)
    folds = fold_assignment(len(data.pairs), 4, seed=1)
    assert sorted(np.bincount(folds).tolist()) == [2, 3, 3, 3]
    cv = cross_validate(data, OPIConfig(n_iterations=4), ValidationSettings(cv_folds=4, seed=1))
    seen = []
    for f in cv:
        assert not set(f["train_transitions"]) & set(f["val_transitions"])
        assert sorted(f["train_transitions"] + f["val_transitions"]) == list(range(len(data.pairs)))
        seen += f["val_transitions"]
        assert f["overfit_ratio"] == pytest.approx(f["val_rmse"] / f["train_rmse"])
    assert sorted(seen) == list(range(len(data.pairs)))  # each transition validated exactly once


def test_metrics_identical_on_rerun():
    rng = np.random.default_rng(6)
    data = random_set(rng, n_blocks=10)
    model = train(data, OPIConfig(n_iterations=5))
    settings = ValidationSettings(cv_folds=3, seed=3)
    a = validate(model, data, settings).metrics
    b = validate(model, data, settings).metrics
    assert a == b
    assert a["cv_overfit_ratio"] == pytest.approx(a["cv_val_rmse"] / a["cv_train_rmse"])
