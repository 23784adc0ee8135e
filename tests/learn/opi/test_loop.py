"""Policy iteration: the stop rule (Appendix B.2) and a known optimal Q (Section 6.4)."""

import numpy as np
import pytest

from elsa_hitl.device import ParameterBounds
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import Normalisers, stop_rule, train
from elsa_hitl.learn.transitions import TransitionSet
from tests.learn.synthetic import random_set

CFG = OPIConfig(
    tol=1e-4,
    cycle_max_period=3,
    cycle_repeats=2,
    cycle_rtol=0.02,
    stagnation_window=4,
    stagnation_atol=1e-6,
    stagnation_patience=5,
)


@pytest.mark.parametrize(
    "deltas, rule",
    [
        ([1.0, 0.5, 5e-5], "converged"),
        ([1.0, 0.5, 0.25], None),  # still decreasing
        # period 2 (0.3, 0.1) repeated: 6 values = span 4 + one period
        ([0.3, 0.1, 0.3, 0.1, 0.3, 0.1], "limit_cycle"),
        ([0.3, 0.1, 0.3, 0.1, 0.3, 0.15], None),  # 0.15 vs 0.1: beyond 2 %
        ([0.6, 0.5, 0.5, 0.5 + 1e-7, 0.5], "plateau"),  # ptp of the last 4 < 1e-6
        ([0.1, 0.2, 0.3, 0.25, 0.35, 0.28], "no_progress"),  # 5 iterations since 0.1
        ([0.1, 0.2, 0.3, 0.25, 0.35], None),  # only 4
    ],
)
def test_stop_rule_known_histories(deltas, rule):
    assert stop_rule(deltas, CFG) == rule


def test_monotone_history_is_not_a_limit_cycle():
    # lagged differences 0.002 are within 2 % of the levels, but a steady approach is progress
    steady = [1.0, 0.999, 0.998, 0.997, 0.996, 0.995]
    assert stop_rule(steady, CFG) is None
    assert stop_rule([0.995, 0.996, *steady[2:]], CFG) == "limit_cycle"  # not monotone


def test_training_keeps_the_iterate_with_the_smallest_step():
    data = random_set(np.random.default_rng(15), n_blocks=8)
    model = train(data, OPIConfig(n_iterations=6))
    h = model.history
    assert len(h.delta) == len(h.S) == len(h.solver) <= 6
    assert h.best == int(np.argmin(h.delta)) and model.S is h.S[h.best]
    assert h.delta[0] == pytest.approx(np.linalg.norm(h.S[0]))  # S(0) = 0
    steps = [np.linalg.norm(b - a) for a, b in zip(h.S, h.S[1:], strict=False)]
    assert np.allclose(h.delta[1:], steps)
    assert model.meta == {"n_pairs": data.n_pseudo, "n_transitions": len(data.pairs)}


def test_recovers_known_lq_q_function():
    """Data from a linear system with quadratic cost: OPI recovers the optimal Q exactly.

    One state per block and one block pair per transition, s' = A s + B a; cost
    U = c + |s|^2 + a^T a (lambda_h = 0, reward on the current block); box never active.
    Q*(s, a) = s^T s + a^T a + gamma (A s + B a)^T P (A s + B a) + c / (1 - gamma), P from
    the discounted Riccati equation (all in normalised coordinates).
    """
    rng = np.random.default_rng(11)
    gamma = 0.9
    A = rng.normal(size=(6, 6))
    A *= 0.7 / np.max(np.abs(np.linalg.eigvals(A)))
    B = 0.3 * rng.normal(size=(6, 3))
    T = 300
    wide = ParameterBounds((-1e3, 1e3), (-1e3, 1e3), (-1e3, 1e3))  # half range 1000
    s = 0.2 * rng.normal(size=(T, 6))  # small enough that the greedy action stays inside the box
    a_n = rng.uniform(-0.5, 0.5, size=(T, 3))
    s_next = s @ A.T + a_n @ B.T
    states, params = [], []
    for t in range(T):
        states += [s[t : t + 1], s_next[t : t + 1]]
        params += [np.zeros(3), 1000.0 * a_n[t]]
    data = TransitionSet(
        states=states,
        params=np.array(params),
        comfort_z=np.zeros(2 * T),
        assistance_z=np.zeros(2 * T),
        pairs=np.array([(2 * t, 2 * t + 1) for t in range(T)]),
        participant=np.array(["LQ"] * 2 * T),
        block=np.arange(2 * T),
    )
    cfg = OPIConfig(
        gamma=gamma, lambda_h=0.0, reward_on="current", bounds=wide, n_iterations=40, tol=1e-7
    )
    norm = Normalisers(np.zeros(6), np.ones(6), wide.half_range)  # identity state scaling
    model = train(data, cfg, normalisers=norm)
    P = np.eye(6)
    for _ in range(2000):
        K = np.linalg.solve(np.eye(3) + gamma * B.T @ P @ B, gamma * B.T @ P @ A)
        P = np.eye(6) + gamma * A.T @ P @ (A - B @ K)
    c = model.c_shift
    S_true = np.zeros((10, 10))
    M = np.hstack([A, B])
    S_true[1:, 1:] = np.diag([1.0] * 9) + gamma * M.T @ P @ M
    S_true[0, 0] = c / (1 - gamma)
    assert model.history.stop_rule == "converged"
    assert np.allclose(model.S, S_true, atol=1e-4 * np.abs(S_true).max())
    # and its greedy policy is the LQR gain
    acts = model.policy(s[:20], np.zeros((20, 3))) / 1000.0
    K = np.linalg.solve(np.eye(3) + gamma * B.T @ P @ B, gamma * B.T @ P @ A)
    assert np.allclose(acts, -s[:20] @ K.T, atol=1e-4)
