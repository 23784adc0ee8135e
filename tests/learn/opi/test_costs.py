"""The block-structured cost model rebuilds U_ij = c - r_ij of every pair (Eqs. 5.6-5.10)."""

import warnings

import numpy as np
import pytest

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import cost_model, fit_normalisers, mean_pair_cost, train
from elsa_hitl.learn.reward import human_reward, hybrid_reward, prosthesis_reward
from tests.learn.synthetic import random_set


def direct_costs(data, norm, cfg, c_shift):
    """U_ij pair by pair from the reward functions, as the thesis writes them."""
    a = norm.actions(data.actions)
    hum = human_reward(data.comfort_z, data.assistance_z, cfg.alpha)
    out = []
    for t, (k, j) in enumerate(data.pairs):
        judged = j if cfg.reward_on == "next" else k
        s = norm.states(data.states[judged])
        r = hybrid_reward(
            prosthesis_reward(s, np.tile(a[t], (len(s), 1)), cfg.feature_weights, cfg.action_cost),
            hum[judged],
            cfg.lambda_h,
        )
        n_k, n_j = len(data.states[k]), len(data.states[j])
        r_ij = np.broadcast_to(r[None, :] if judged == j else r[:, None], (n_k, n_j))
        out.append(c_shift - r_ij)
    return out


@pytest.mark.parametrize("reward_on", ["next", "current"])
@pytest.mark.parametrize("lambda_h", [0.0, 0.3, 1.0])
def test_cost_model_equals_pairwise_reward(reward_on, lambda_h):
    data = random_set(np.random.default_rng(8))
    cfg = OPIConfig(
        reward_on=reward_on,
        lambda_h=lambda_h,
        R_a_per_dim_scale=(1.0, 2.0, 0.5),
        feature_weights=(1, 2, 3, 1, 1, 0.5),
    )
    norm = fit_normalisers(data, cfg)
    costs = cost_model(data, norm, cfg)
    direct = direct_costs(data, norm, cfg, costs.c_shift)
    for t, (k, j) in enumerate(data.pairs):
        assert np.allclose(costs.pair_costs(t, k, j), direct[t], rtol=1e-12, atol=1e-12)
    # Eq. 5.10: the shift is the largest reward plus the margin, so min U = margin
    smallest = min(float(u.min()) for u in direct)
    assert smallest == pytest.approx(cfg.cost_shift_margin, abs=1e-12)
    flat = np.concatenate([u.ravel() for u in direct])
    assert mean_pair_cost(costs, data) == pytest.approx(flat.mean(), rel=1e-12)


def with_ratings(data, comfort_z, assistance_z):
    return type(data)(
        data.states, data.params, comfort_z, assistance_z, data.pairs, data.participant, data.block
    )


def test_given_shift_is_used():
    data = random_set(np.random.default_rng(9))
    cfg = OPIConfig()
    assert cost_model(data, fit_normalisers(data, cfg), cfg, c_shift=7.5).c_shift == 7.5


def test_an_unrated_outcome_block_takes_the_mean_rating_with_a_warning():
    data = random_set(np.random.default_rng(9))
    cfg = OPIConfig()
    norm = fit_normalisers(data, cfg)
    cz = data.comfort_z.copy()
    cz[2] = np.nan  # block 2 is the outcome of transition 1
    with pytest.warns(UserWarning, match=r"real transitions \[1\] lead to a block with a missing"):
        costs = cost_model(with_ratings(data, cz, data.assistance_z), norm, cfg)
    # transition 1 gets the human term of a comfort z-score of 0; the others are unchanged
    cz0 = cz.copy()
    cz0[2] = 0.0
    expected = cost_model(with_ratings(data, cz0, data.assistance_z), norm, cfg, costs.c_shift)
    np.testing.assert_array_equal(costs.g, expected.g)
    full = cost_model(data, norm, cfg, costs.c_shift)
    assert np.flatnonzero(costs.g != full.g).tolist() == [1]
    # without the human term the ratings are not needed, and nothing is said
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        no_h = cost_model(with_ratings(data, cz, data.assistance_z), norm, cfg.replace(lambda_h=0))
    assert np.isfinite(no_h.g).all()


def test_all_unrated_data_train_on_the_gait_term_alone():
    data = random_set(np.random.default_rng(9))
    nan = np.full(len(data.states), np.nan)
    unrated = with_ratings(data, nan, nan)
    cfg = OPIConfig(n_iterations=3)
    with pytest.warns(UserWarning, match="no block is rated"):
        model = train(unrated, cfg)
    assert np.isfinite(model.S).all()
    # the same costs as with ratings that are all exactly average
    zero = with_ratings(data, np.zeros_like(nan), np.zeros_like(nan))
    norm = fit_normalisers(data, cfg)
    with pytest.warns(UserWarning):
        costs = cost_model(unrated, norm, cfg)
    np.testing.assert_array_equal(costs.g, cost_model(zero, norm, cfg).g)


def test_rho_and_q_split_minus_u():
    data = random_set(np.random.default_rng(10))
    cfg = OPIConfig()
    costs = cost_model(data, fit_normalisers(data, cfg), cfg)
    for t, (k, j) in enumerate(data.pairs):
        minus_u = costs.rho(t, k)[:, None] - costs.q(j)[None, :]
        assert np.allclose(minus_u, -costs.pair_costs(t, k, j), rtol=1e-13, atol=1e-13)
