"""What the Q-function sees (OPIConfig.state) and the trust region (OPIConfig.step_limit)."""

import itertools

import numpy as np
import pytest

from elsa_hitl.device import TABLE_5_2
from elsa_hitl.learn.config import DEFAULT_OPI, THESIS_OPI, OPIConfig, config_from_params
from elsa_hitl.learn.opi import (
    action_box,
    fit_normalisers,
    greedy_updates,
    q_value,
    train,
)
from elsa_hitl.learn.opi.scaling import normalised_parameters, q_mu, q_states
from elsa_hitl.learn.transitions import TransitionSet
from tests.learn.synthetic import random_set
from tests.learn.test_config import train_section as train_params

STATES = (
    "features",
    "features+parameters",
    "parameters",
    "post_decision",
    "features+post_decision",
)
MID = (TABLE_5_2.lower + TABLE_5_2.upper) / 2


def config(state, **kw):
    if state.endswith("post_decision"):
        kw.setdefault("R_a_per_dim_scale", (0.0, 0.0, 0.0))
    return OPIConfig(state=state, **kw)


@pytest.mark.parametrize("state", STATES)
def test_mu_has_the_documented_parts(state):
    rng = np.random.default_rng(0)
    data = random_set(rng)
    cfg = config(state)
    norm = fit_normalisers(data, cfg)
    s, p = data.states[2], data.params[2]
    a = rng.uniform(-0.5, 0.5, 3)
    mu = q_mu(s, p, a, norm, cfg)
    assert mu.shape == (len(s), cfg.n_mu)
    assert np.all(mu[:, 0] == 1.0)
    p_t = normalised_parameters(p, norm, cfg)
    parts = {
        "features": [norm.states(s), np.tile(a, (len(s), 1))],
        "features+parameters": [norm.states(s), np.tile(p_t, (len(s), 1)), np.tile(a, (len(s), 1))],
        "parameters": [np.tile(p_t, (len(s), 1)), np.tile(a, (len(s), 1))],
        "post_decision": [np.tile(p_t + a, (len(s), 1))],
        "features+post_decision": [norm.states(s), np.tile(p_t + a, (len(s), 1))],
    }[state]
    np.testing.assert_array_equal(mu[:, 1:], np.hstack(parts))
    assert q_states(s, p, norm, cfg).shape == (len(s), cfg.n_state)


def test_parameters_are_normalised_to_the_box():
    norm = fit_normalisers(random_set(np.random.default_rng(1)), THESIS_OPI)
    got = normalised_parameters(
        np.vstack([TABLE_5_2.lower, MID, TABLE_5_2.upper]), norm, THESIS_OPI
    )
    np.testing.assert_allclose(got, [[-1, -1, -1], [0, 0, 0], [1, 1, 1]])


def brute_force_step(S, p_t, lo, hi, n=41):
    """Minimise Q = mu^T S mu, mu = [1; p_t + a], over a grid of the box [lo, hi]."""
    axes = [np.linspace(lo[i], hi[i], n) for i in range(3)]
    grid = np.array(list(itertools.product(*axes)))
    mu = np.hstack([np.ones((len(grid), 1)), p_t[None, :] + grid])
    return grid[np.argmin(q_value(S, mu))], float(np.min(q_value(S, mu)))


@pytest.mark.parametrize("step_limit", [0.0, 0.3])
def test_post_decision_greedy_step_is_the_box_minimiser(step_limit):
    rng = np.random.default_rng(7)
    cfg = config("post_decision", step_limit=step_limit)
    norm = fit_normalisers(random_set(rng), cfg)
    for _ in range(5):
        B = rng.normal(size=(3, 3))
        S = np.zeros((4, 4))
        S[1:, 1:] = B @ B.T + 0.2 * np.eye(3)
        S[0, 1:] = S[1:, 0] = rng.normal(size=3)
        p = TABLE_5_2.lower + rng.random(3) * (TABLE_5_2.upper - TABLE_5_2.lower)
        lo, hi = action_box(p[None, :], norm, cfg)
        if step_limit:
            assert np.all(lo >= -step_limit - 1e-12) and np.all(hi <= step_limit + 1e-12)
        p_t = normalised_parameters(p, norm, cfg)
        a = greedy_updates(S, np.zeros((1, 0)), p[None, :], lo, hi, norm, cfg)[0]
        assert np.all(a >= lo[0] - 1e-12) and np.all(a <= hi[0] + 1e-12)
        _, best = brute_force_step(S, p_t, lo[0], hi[0])
        mine = float(q_value(S, np.hstack([1.0, p_t + a])[None, :])[0])
        assert mine <= best + 1e-9


def quadratic_preference_set(rng, p_star, n_blocks=40, n_cycles=8):
    """Random protocol blocks whose ratings peak exactly at p_star (a concave quadratic of the
    normalised parameters); gait states constant (no gait term varies)."""
    lo, hi = TABLE_5_2.lower, TABLE_5_2.upper
    params = lo + (hi - lo) * rng.random((n_blocks, 3))
    u = (params - MID) / TABLE_5_2.half_range
    u_star = (np.asarray(p_star) - MID) / TABLE_5_2.half_range
    score = -np.sum((u - u_star) ** 2 * [1.0, 0.5, 2.0], axis=1)
    z = (score - score.mean()) / score.std()
    return TransitionSet(
        states=[np.ones((n_cycles, 6)) for _ in range(n_blocks)],
        params=params,
        comfort_z=z,
        assistance_z=z,
        pairs=np.array([(k, k + 1) for k in range(n_blocks - 1)]),
        participant=np.array(["P"] * n_blocks),
        block=np.arange(n_blocks),
    )


def test_post_decision_opi_recovers_a_quadratic_preferences_optimum():
    """Known answer: ratings are an exact quadratic of the next block's parameters with its
    maximum at p*, inside the box; from any block the default recommends p* itself."""
    rng = np.random.default_rng(11)
    p_star = np.array([0.2, 8.0, 42.0])
    data = quadratic_preference_set(rng, p_star)
    model = train(data, DEFAULT_OPI.replace(lambda_h=1.0, step_limit=0.0))
    for b in (0, 7, 20):
        p = data.params[b]
        nxt = TABLE_5_2.clip_update(p, model.recommend(data.states[b].mean(axis=0), p))
        np.testing.assert_allclose(nxt, p_star, rtol=1e-4, atol=1e-5)
    # with the default's trust region the step points at p*, at most half a half range long
    limited = train(data, DEFAULT_OPI.replace(lambda_h=1.0))
    for b in (0, 7, 20):
        p = data.params[b]
        a = limited.recommend(data.states[b].mean(axis=0), p)
        assert np.all(np.abs(a) <= 0.5 * TABLE_5_2.half_range + 1e-9)
        assert np.linalg.norm((p + a - p_star) / TABLE_5_2.half_range) < np.linalg.norm(
            (p - p_star) / TABLE_5_2.half_range
        )


def test_the_thesis_q_does_not_see_the_parameters():
    """The thesis's state: Q(s, a) is the same function of (s, a) wherever p is, so its
    minimiser over a common box is the same step: it cannot steer p to an optimum that depends
    on p; the post-decision Q can (its minimiser moves with p)."""
    rng = np.random.default_rng(11)
    data = quadratic_preference_set(rng, np.array([0.2, 8.0, 42.0]))
    s = data.states[0][:1]
    p1, p2 = np.array([[0.24, 7.0, 35.0]]), np.array([[0.26, 7.2, 36.0]])
    wide = (-10 * np.ones((1, 3)), 10 * np.ones((1, 3)))
    steps = {}
    for cfg in (THESIS_OPI.replace(lambda_h=1.0), DEFAULT_OPI.replace(lambda_h=1.0)):
        model = train(data, cfg)
        norm = model.normalisers
        steps[cfg.state] = [
            greedy_updates(model.S, q_states(s, p, norm, cfg), p, *wide, norm, cfg)
            for p in (p1, p2)
        ]
    np.testing.assert_allclose(*steps["features"], atol=1e-12)
    shift = (p2 - p1) / TABLE_5_2.half_range  # the post-decision target stays, the step moves
    np.testing.assert_allclose(
        steps["post_decision"][0] - shift, steps["post_decision"][1], atol=1e-9
    )


def test_post_decision_refuses_an_action_cost():
    with pytest.raises(ValueError, match="R_a_per_dim_scale"):
        OPIConfig(state="post_decision")
    assert DEFAULT_OPI.post_decision and not np.any(DEFAULT_OPI.action_cost)


def test_config_from_params_checks_state_and_step_limit():
    train_section = train_params()
    with pytest.raises(ValueError, match=r"train\.state"):
        config_from_params(**{**train_section, "state": "gait"})
    with pytest.raises(ValueError, match=r"train\.step_limit"):
        config_from_params(**{**train_section, "step_limit": 3.0})
    got = config_from_params(**{**train_section, "step_limit": 0.5})
    assert got.step_limit == 0.5


def test_step_limit_bounds_the_thesis_step_too():
    rng = np.random.default_rng(5)
    data = random_set(rng, n_blocks=8)
    model = train(data, THESIS_OPI.replace(step_limit=0.2, n_iterations=5))
    a = model.policy(
        np.vstack(data.states), np.repeat(data.params, [len(s) for s in data.states], 0)
    )
    assert np.all(np.abs(a) <= 0.2 * TABLE_5_2.half_range + 1e-9)
