"""Sensitivity of the greedy policy to a 2 % state perturbation (design decision 7)."""

import numpy as np

from elsa_hitl.device import ParameterBounds
from elsa_hitl.learn.validate import ValidationSettings, validate
from tests.learn.synthetic import interior_set, model_with, random_S, random_set

NO_CV = ValidationSettings(cv_folds=2)


def test_sensitivity_zero_for_constant_policy():
    rng = np.random.default_rng(3)
    data = interior_set(rng)
    S = random_S(rng)
    S[7:, 1:7] = S[1:7, 7:] = 0.0  # no state-action coupling: the policy ignores the state
    m = validate(model_with(S, c_shift=10.0), data, NO_CV, cv=False).metrics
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
    model = model_with(S, bounds=wide, scale=scale, c_shift=10.0)
    out = validate(model, data, settings, cv=False)
    s_all = np.vstack(data.states)
    delta = np.random.default_rng(9).normal(0.0, 1.0, s_all.shape) * (0.02 * s_all.std(axis=0))
    d = delta / scale
    expected = np.sort(np.linalg.norm(d @ K.T, axis=1) / np.linalg.norm(d, axis=1))
    assert np.allclose(out.sensitivity, expected, rtol=1e-8)
