"""Offline Policy Iteration core: exact Gram form, box-QP policy, known answers."""

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from elsa_hitl.device import ParameterBounds
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import (
    History,
    Normalisers,
    OPIModel,
    all_greedy,
    cost_model,
    fit_normalisers,
    gram,
    greedy_actions,
    matrix_to_theta,
    residual_rows,
    solve_evaluation,
    theta_to_matrix,
    train,
)
from elsa_hitl.learn.transitions import TransitionSet


def random_set(rng, n_blocks=6, per_block=(3, 9), rated=True):
    states = [
        rng.normal(size=(rng.integers(*per_block), 6)) * [3, 0.2, 40, 0.3, 20, 5]
        for _ in range(n_blocks)
    ]
    lo, hi = np.array([0, 3, 10.0]), np.array([0.5, 11, 60.0])
    params = lo + (hi - lo) * rng.random((n_blocks, 3))
    cz = rng.normal(size=n_blocks) if rated else np.zeros(n_blocks)
    return TransitionSet(
        states=states,
        params=params,
        comfort_z=cz,
        assistance_z=rng.normal(size=n_blocks),
        pairs=np.array([(k, k + 1) for k in range(n_blocks - 1)]),
        participant=np.array(["P"] * n_blocks),
        block=np.arange(n_blocks),
    )


def random_S(rng, n=10, eps=0.1):
    M = rng.normal(size=(n, n))
    S = (M + M.T) / 2
    B = rng.normal(size=(3, 3))
    S[7:, 7:] = B @ B.T + eps * np.eye(3)
    return S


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


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000))
def test_box_qp_policy_equals_cvxpy(seed):
    rng = np.random.default_rng(seed)
    S = random_S(rng, eps=rng.uniform(1e-3, 1))
    s = rng.normal(size=(4, 6))
    lo = -rng.uniform(0, 2, size=(4, 3))
    hi = rng.uniform(0, 2, size=(4, 3))
    got = greedy_actions(S, s, lo, hi, OPIConfig())
    for i in range(4):
        a = cp.Variable(3)
        lin = S[7:, 1:7] @ s[i] + S[7:, 0]
        prob = cp.Problem(
            cp.Minimize(cp.quad_form(a, S[7:, 7:]) + 2 * lin @ a), [a >= lo[i], a <= hi[i]]
        )
        prob.solve(solver="CLARABEL")

        mine = got[i] @ S[7:, 7:] @ got[i] + 2 * lin @ got[i]
        assert mine <= prob.value + 1e-7 * (1 + abs(prob.value))
        assert np.all(got[i] >= lo[i]) and np.all(got[i] <= hi[i])


def _model(S, norm=None):
    norm = norm or Normalisers(np.zeros(6), np.ones(6), ParameterBounds().half_range)
    return OPIModel(
        S=S,
        normalisers=norm,
        c_shift=1.0,
        config=OPIConfig(),
        history=History([1.0], ["CLARABEL"], [S], "converged", 0),
    )


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 10_000),
    st.lists(st.floats(-50, 50), min_size=6, max_size=6),
    st.tuples(st.floats(0.0, 0.5), st.floats(3.0, 11.0), st.floats(10.0, 60.0)),
)
def test_policy_never_leaves_table_5_2_bounds(seed, state, params):
    model = _model(random_S(np.random.default_rng(seed), eps=1e-6) * 50)
    a = model.recommend(np.array(state), np.array(params))
    nxt = np.array(params) + a
    b = ParameterBounds()
    assert np.all(nxt >= b.lower - 1e-9) and np.all(nxt <= b.upper + 1e-9)


def test_bias_shift_leaves_policy_unchanged():
    """Appendix E.2: S[1,1] is a vertical shift of Q; the arg min does not move."""
    rng = np.random.default_rng(7)
    S = random_S(rng)
    s = rng.normal(size=(50, 6))
    lo, hi = -np.ones((50, 3)), np.ones((50, 3))
    shifted = S.copy()
    shifted[0, 0] += 1234.5
    cfg = OPIConfig()
    assert np.array_equal(
        greedy_actions(S, s, lo, hi, cfg), greedy_actions(shifted, s, lo, hi, cfg)
    )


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
    real_solve = cp.Problem.solve

    def failing(self, *args, **kwargs):
        if kwargs.get("solver") == "CLARABEL":
            raise cp.error.SolverError("simulated CLARABEL failure")
        return real_solve(self, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "solve", failing)
    S_scs, name = solve_evaluation(g.G, g.lin, g.n_pairs, cfg)
    assert name.startswith("SCS")  # may report its reduced accuracy; S checked next
    assert np.linalg.norm(S_scs - S_ref) <= 1e-3 * np.linalg.norm(S_ref)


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


def test_trained_model_saves_and_loads_to_the_same_policy(tmp_path):
    rng = np.random.default_rng(4)
    data = random_set(rng, n_blocks=8)
    model = train(data, OPIConfig(n_iterations=6))
    model.save(tmp_path / "m")
    again = OPIModel.load(tmp_path / "m")
    s = rng.normal(size=(30, 6)) * 5
    p = np.tile([0.2, 7.0, 30.0], (30, 1))
    assert np.array_equal(model.policy(s, p), again.policy(s, p))
    assert again.history.delta == model.history.delta and again.config == model.config
    assert np.array_equal(matrix_to_theta(again.S), matrix_to_theta(model.S))
    assert np.array_equal(theta_to_matrix(matrix_to_theta(model.S), 10), model.S)
    assert (tmp_path / "m" / "model.json").read_text() == (
        model.save(tmp_path / "n") or (tmp_path / "n" / "model.json").read_text()
    )


def test_config_from_params_reads_command_line_booleans():
    from elsa_hitl.learn.opi import config_from_params

    assert config_from_params(use_bias="true").use_bias is True
    assert config_from_params(use_bias="false").use_bias is False
    assert config_from_params(R_a_per_dim_scale="1,1,5").R_a_per_dim_scale == (1.0, 1.0, 5.0)
    with pytest.raises(ValueError, match="needs 6 values"):
        config_from_params(feature_weights="1,2")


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
