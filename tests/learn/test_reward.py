"""Known answers, computed by hand, for each equation of the reward (Eqs. 5.6-5.10)."""

import numpy as np
import pytest

from elsa_hitl.learn.reward import (
    action_penalty,
    cost_shift,
    human_reward,
    hybrid_reward,
    pair_cost,
    prosthesis_reward,
    state_penalty,
    zscore,
)


def test_zscore_uses_the_population_sd_and_keeps_unrated():
    # ratings 2, 4, 6 (and one unrated): mean 4, population sd sqrt((4 + 0 + 4) / 3)
    z = zscore([2.0, np.nan, 4.0, 6.0])
    sd = np.sqrt(8.0 / 3.0)
    assert np.isnan(z[1])
    assert z[[0, 2, 3]] == pytest.approx([-2 / sd, 0.0, 2 / sd])
    assert zscore([5.0, 5.0, np.nan]).tolist()[:2] == [0.0, 0.0]  # constant: zeros
    assert np.isnan(zscore([np.nan, np.nan])).all()


def test_state_penalty_eq_5_7_first_term():
    # w = (1, 2, 0, 0, 0, 3), s = (1, -2, 5, 0, 0, 1): 1*1 + 2*4 + 0*25 + 3*1 = 12
    s = np.array([[1.0, -2, 5, 0, 0, 1], [0.0, 0, 0, 0, 0, 0]])
    assert state_penalty(s, [1, 2, 0, 0, 0, 3]).tolist() == [12.0, 0.0]


def test_action_penalty_eq_5_7_second_term():
    # R = [[2, 1, 0], [1, 3, 0], [0, 0, 1]], a = (1, -1, 2):
    # a^T R a = 2*1 + 2*1*(1)(-1) + 3*1 + 1*4 = 2 - 2 + 3 + 4 = 7
    R = np.array([[2.0, 1, 0], [1, 3, 0], [0, 0, 1]])
    assert action_penalty(np.array([[1.0, -1, 2]]), R).tolist() == [7.0]
    assert action_penalty(np.array([1.0, -1, 2]), R).tolist() == [7.0]  # one action, 1-D


def test_prosthesis_reward_eq_5_7():
    # the two examples above together: -(12) - (7) = -19
    R = np.array([[2.0, 1, 0], [1, 3, 0], [0, 0, 1]])
    s = np.array([[1.0, -2, 5, 0, 0, 1]])
    r = prosthesis_reward(s, np.array([[1.0, -1, 2]]), [1, 2, 0, 0, 0, 3], R)
    assert r.tolist() == [-19.0]


def test_human_reward_eq_5_8():
    # alpha = 0.25: 0.25 * 2 + 0.75 * (-1) = 0.5 - 0.75 = -0.25
    assert human_reward([2.0], [-1.0], 0.25).tolist() == [-0.25]
    assert human_reward([2.0], [-1.0], 1.0).tolist() == [2.0]  # comfort only


def test_hybrid_reward_eq_5_6():
    # lambda_h = 0.25: 0.75 * (-19) + 0.25 * (-0.25) = -14.25 - 0.0625 = -14.3125
    assert hybrid_reward([-19.0], [-0.25], 0.25).tolist() == [-14.3125]
    assert hybrid_reward([-19.0], [-0.25], 0.0).tolist() == [-19.0]


def test_cost_shift_eq_5_10_and_pair_cost_eq_5_9():
    # largest reward -0.5, margin 0.001: c = -0.499
    c = cost_shift(-0.5, 1e-3)
    assert c == pytest.approx(-0.499)
    with pytest.raises(ValueError, match="cost_shift_margin must be > 0"):
        cost_shift(1.0, 0.0)
    # c = 10, block part 1, current parts (0, 2), next parts (3, 4, 5):
    # U_ij = 10 - 1 - r_i - r_j -> rows 9 - (3, 4, 5) = (6, 5, 4) and 7 - (3, 4, 5) = (4, 3, 2)
    U = pair_cost(10.0, 1.0, np.array([0.0, 2.0]), np.array([3.0, 4.0, 5.0]))
    assert U.tolist() == [[6.0, 5.0, 4.0], [4.0, 3.0, 2.0]]
