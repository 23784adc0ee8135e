"""Policy evaluation: the exact Gram form against the materialised residuals; the SDP solve."""

import cvxpy as cp
import numpy as np
import pytest

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import (
    all_greedy,
    bellman_residuals,
    cost_model,
    fit_normalisers,
    gram,
    gram_root,
    matrix_to_theta,
    residual_rows,
    solve_evaluation,
)
from tests.learn.synthetic import random_S, random_set


@pytest.mark.parametrize("reward_on", ["next", "current"])
@pytest.mark.parametrize("use_bias", [True, False])
def test_gram_equals_materialised_sum_random(reward_on, use_bias):
    rng = np.random.default_rng(3)
    data = random_set(rng)
    cfg = OPIConfig(reward_on=reward_on, use_bias=use_bias, gamma=0.85, lambda_h=0.3)
    norm = fit_normalisers(data, cfg)
    costs = cost_model(data, norm, cfg)
    actions = [rng.uniform(-1, 1, size=(len(s), 3)) for s in data.states]
    g = gram(data, norm, costs, actions, cfg)
    R, o = residual_rows(data, norm, costs, actions, cfg)
    assert g.n_pairs == R.shape[0] == data.n_pseudo
    for _ in range(3):
        theta = rng.normal(size=R.shape[1])
        exact = float(np.sum((R @ theta + o) ** 2))
        assert theta @ g.G @ theta + 2 * g.lin @ theta + g.c == pytest.approx(exact, rel=1e-10)


def test_gram_equals_materialised_sum_default_data(default_transitions):
    data = default_transitions
    cfg = OPIConfig()
    norm = fit_normalisers(data, cfg)
    costs = cost_model(data, norm, cfg)
    actions = all_greedy(random_S(np.random.default_rng(0)), data, norm, cfg)
    g = gram(data, norm, costs, actions, cfg)
    R, o = residual_rows(data, norm, costs, actions, cfg)
    assert R.shape[0] == data.n_pseudo > 100_000
    theta = np.random.default_rng(1).normal(size=R.shape[1])
    assert theta @ g.G @ theta + 2 * g.lin @ theta + g.c == pytest.approx(
        float(np.sum((R @ theta + o) ** 2)), rel=1e-9
    )


def test_residuals_are_the_materialised_rows_at_theta():
    """e_ij = Q(s_i, a_k) - gamma Q(s_j, pi(s_j)) - U_ij, checked three ways on one pair."""
    rng = np.random.default_rng(12)
    data = random_set(rng)
    cfg = OPIConfig(gamma=0.8)
    norm = fit_normalisers(data, cfg)
    costs = cost_model(data, norm, cfg)
    S = random_S(rng)
    actions = all_greedy(S, data, norm, cfg)
    R, o = residual_rows(data, norm, costs, actions, cfg)
    e = bellman_residuals(S, data, norm, costs, actions, cfg)
    assert np.allclose(e, R @ matrix_to_theta(S) + o, rtol=1e-10, atol=1e-10)
    # the first pair (i = 0 of block 0, j = 0 of block 1) by hand
    s_i, s_j = norm.states(data.states[0][0]), norm.states(data.states[1][0])
    mu_i = np.concatenate([[1.0], s_i, norm.actions(data.actions[0])])
    mu_j = np.concatenate([[1.0], s_j, actions[1][0]])
    by_hand = mu_i @ S @ mu_i - 0.8 * mu_j @ S @ mu_j - costs.pair_costs(0, 0, 1)[0, 0]
    assert e[0] == pytest.approx(by_hand, rel=1e-10)


def test_gram_fit_equals_materialised_fit():
    rng = np.random.default_rng(5)
    data = random_set(rng, n_blocks=8, per_block=(10, 14))
    cfg = OPIConfig(lambda_reg=1e-2)
    norm = fit_normalisers(data, cfg)
    costs = cost_model(data, norm, cfg)
    actions = [np.zeros((len(s), 3)) for s in data.states]
    g = gram(data, norm, costs, actions, cfg)
    S_gram, _ = solve_evaluation(g.G, g.lin, g.n_pairs, cfg)
    R, o = residual_rows(data, norm, costs, actions, cfg)
    S = cp.Variable((10, 10), symmetric=True)
    theta = cp.hstack([S[i, j] for i, j in zip(*np.triu_indices(10), strict=True)])
    w = np.where(np.triu_indices(10)[0] == np.triu_indices(10)[1], 1.0, 2.0)
    obj = cp.sum_squares(R @ theta + o) + cfg.lambda_reg * cp.sum(cp.multiply(w, cp.square(theta)))
    prob = cp.Problem(cp.Minimize(obj), [S[7:, 7:] - cfg.sdp_eps * np.eye(3) >> 0])
    prob.solve(solver="CLARABEL")
    th = matrix_to_theta(S_gram)
    f_gram = float(np.sum((R @ th + o) ** 2) + cfg.lambda_reg * np.sum(w * th**2))
    assert f_gram == pytest.approx(prob.value, rel=1e-6)  # same optimum
    # the same minimiser, up to the solver's accuracy along weakly determined directions
    assert np.allclose(S_gram, S.value, atol=2e-3 * np.abs(S.value).max())


def test_gram_root_factorises_a_singular_gram_matrix():
    X = np.random.default_rng(13).normal(size=(3, 6))
    P = X.T @ X  # rank 3 of 6: Cholesky would fail
    Rt = gram_root(P)
    assert np.allclose(Rt.T @ Rt, P, atol=1e-12)


def test_scs_fallback_when_clarabel_fails(monkeypatch):
    rng = np.random.default_rng(2)
    data = random_set(rng, n_blocks=8, per_block=(10, 14))
    cfg = OPIConfig(lambda_reg=1e-2)
    norm = fit_normalisers(data, cfg)
    g = gram(
        data, norm, cost_model(data, norm, cfg), [np.zeros((len(s), 3)) for s in data.states], cfg
    )
    S_ref, name = solve_evaluation(g.G, g.lin, g.n_pairs, cfg)
    assert name == "CLARABEL"
    from elsa_hitl.learn.opi import evaluation

    monkeypatch.setattr(evaluation, "_solve_clarabel", lambda *a: (None, "NumericalError"))
    S_scs, name = solve_evaluation(g.G, g.lin, g.n_pairs, cfg)
    assert name.startswith("SCS")  # may report its reduced accuracy; S checked next
    assert np.linalg.norm(S_scs - S_ref) <= 1e-3 * np.linalg.norm(S_ref)


def test_cached_evaluation_problem_takes_new_data_each_solve():
    """The DPP problem is built once per layout; every solve must use its own G and l."""
    cfg = OPIConfig(lambda_reg=1e-2)
    problems = []
    for seed in (1, 2):
        data = random_set(np.random.default_rng(seed), n_blocks=8, per_block=(10, 14))
        norm = fit_normalisers(data, cfg)
        acts = [np.zeros((len(s), 3)) for s in data.states]
        problems.append(gram(data, norm, cost_model(data, norm, cfg), acts, cfg))
    a, b, a_again = (
        solve_evaluation(g.G, g.lin, g.n_pairs, cfg)[0] for g in [*problems, problems[0]]
    )
    assert not np.allclose(a, b, rtol=1e-3)
    assert np.allclose(a, a_again, rtol=1e-8, atol=1e-10)


def test_direct_clarabel_solves_the_problem_cvxpy_states():
    """The evaluation SDP handed to Clarabel in its own conic form has the optimum of the
    same problem written in cvxpy (independent formulation: sum of squares, PSD constraint)."""
    cfg = OPIConfig()
    n, p = cfg.n_mu, cfg.n_mu * (cfg.n_mu + 1) // 2
    rng = np.random.default_rng(4)
    for _ in range(3):
        X = rng.normal(size=(300, p))
        lin = 30.0 * rng.normal(size=p)
        S_direct, name = solve_evaluation(X.T @ X, lin, 300, cfg)
        assert name == "CLARABEL"
        theta = cp.Variable(p)
        S = cp.reshape(
            cp.hstack([theta[_slot(i, j, n)] for i in range(n) for j in range(n)]),
            (n, n),
            order="C",
        )
        obj = cp.sum_squares(X @ theta) / 300 + 2 * (lin / 300) @ theta
        prob = cp.Problem(
            cp.Minimize(obj), [(S[7:, 7:] + S[7:, 7:].T) / 2 >> cfg.sdp_eps * np.eye(3)]
        )
        prob.solve(solver="SCS", eps_abs=1e-10, eps_rel=1e-10, max_iters=100_000)
        th = matrix_to_theta(S_direct)
        f_direct = float(np.sum((X @ th) ** 2) / 300 + 2 * (lin / 300) @ th)
        assert f_direct == pytest.approx(prob.value, rel=1e-6, abs=1e-8)
        assert np.linalg.eigvalsh(S_direct[7:, 7:]).min() >= cfg.sdp_eps * (1 - 1e-6)


def _slot(i: int, j: int, n: int) -> int:
    """Index of S[i, j] in theta (upper triangle, row by row)."""
    r, c = np.triu_indices(n)
    return int(np.flatnonzero((r == min(i, j)) & (c == max(i, j)))[0])
