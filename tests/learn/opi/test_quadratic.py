"""mu layout, theta <-> S, and Q = mu^T S mu = x . theta (Eqs. 5.11-5.12, 6.1)."""

import numpy as np

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import (
    build_mu,
    features_of,
    matrix_to_theta,
    mu_layout,
    q_value,
    svec_weights,
    theta_to_matrix,
)
from elsa_hitl.learn.opi.quadratic import lift_matrix
from tests.learn.synthetic import random_S


def test_mu_is_one_state_action_in_that_order():
    cfg = OPIConfig()
    s = np.arange(12.0).reshape(2, 6)
    a = -np.arange(6.0).reshape(2, 3)
    mu = build_mu(s, a, cfg)
    bias, ss, aa = mu_layout(cfg)
    assert mu.shape == (2, 10) and bias == 0 and np.all(mu[:, 0] == 1.0)
    assert np.array_equal(mu[:, ss], s) and np.array_equal(mu[:, aa], a)
    no_bias = OPIConfig(use_bias=False)
    assert mu_layout(no_bias) == (None, slice(0, 6), slice(6, 9))
    assert np.array_equal(build_mu(s, a, no_bias), np.hstack([s, a]))


def test_q_value_is_the_quadratic_form_and_linear_in_theta():
    rng = np.random.default_rng(0)
    S = random_S(rng)
    mu = rng.normal(size=(5, 10))
    by_hand = np.array([m @ S @ m for m in mu])
    assert np.allclose(q_value(S, mu), by_hand, rtol=1e-13)
    # Q = x . theta with x = w * vech(mu mu^T): the form the Bellman fit is linear in
    assert np.allclose(features_of(mu) @ matrix_to_theta(S), by_hand, rtol=1e-12)


def test_q_value_known_answer():
    # S = [[2, 1], [1, 3]], mu = (1, 2): 2*1 + 2*1*1*2 + 3*4 = 2 + 4 + 12 = 18
    assert q_value(np.array([[2.0, 1.0], [1.0, 3.0]]), np.array([[1.0, 2.0]]))[0] == 18.0


def test_theta_matrix_round_trip_and_svec_weights():
    S = random_S(np.random.default_rng(1))
    theta = matrix_to_theta(S)
    assert theta.shape == (55,)
    assert np.array_equal(theta_to_matrix(theta, 10), S)
    w = svec_weights(3)  # vech order (0,0) (0,1) (0,2) (1,1) (1,2) (2,2)
    assert w.tolist() == [1.0, 2.0, 2.0, 1.0, 2.0, 1.0]
    w[:] = 0.0  # a copy: the cached weights are not changed
    assert svec_weights(3)[0] == 1.0


def test_lift_matrix_gives_row_major_vec_of_S():
    S = random_S(np.random.default_rng(2))
    assert np.array_equal(lift_matrix(10) @ matrix_to_theta(S), S.ravel())
