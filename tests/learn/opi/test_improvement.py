"""Policy improvement: the exact box-constrained QP (Eqs. 5.4, 5.15)."""

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from elsa_hitl.device import ParameterBounds
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import action_box, all_greedy, fit_normalisers, greedy_actions, mu_layout
from tests.learn.synthetic import model_with, random_S, random_set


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


def test_interior_minimiser_is_the_unconstrained_one():
    # S_aa = 2 I, linear term S_as s + S_a1 = (1, -1, 0.5): a* = -(1, -1, 0.5) / 2
    S = np.zeros((10, 10))
    S[7:, 7:] = 2 * np.eye(3)
    S[7:, 0] = S[0, 7:] = [1.0, -1.0, 0.5]
    a = greedy_actions(S, np.zeros((1, 6)), -np.ones((1, 3)), np.ones((1, 3)), OPIConfig())
    assert np.allclose(a, [[-0.5, 0.5, -0.25]])
    # a box that excludes it clips coordinate-wise here (S_aa diagonal): (-0.5, 0.2, -0.1)
    lo, hi = np.array([[-1.0, -1.0, -0.1]]), np.array([[1.0, 0.2, 1.0]])
    assert np.allclose(
        greedy_actions(S, np.zeros((1, 6)), lo, hi, OPIConfig()), [[-0.5, 0.2, -0.1]]
    )


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 10_000),
    st.lists(st.floats(-50, 50), min_size=6, max_size=6),
    st.tuples(st.floats(0.0, 0.5), st.floats(3.0, 11.0), st.floats(10.0, 60.0)),
)
def test_policy_never_leaves_table_5_2_bounds(seed, state, params):
    model = model_with(random_S(np.random.default_rng(seed), eps=1e-6) * 50)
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


def test_all_greedy_uses_each_blocks_own_box():
    rng = np.random.default_rng(14)
    data = random_set(rng)
    cfg = OPIConfig()
    norm = fit_normalisers(data, cfg)
    S = random_S(rng)
    acts = all_greedy(S, data, norm, cfg)
    assert [len(a) for a in acts] == [len(s) for s in data.states]
    for b, a in enumerate(acts):
        lo, hi = action_box(np.tile(data.params[b], (len(a), 1)), norm, cfg)
        own = greedy_actions(S, norm.states(data.states[b]), lo, hi, cfg)
        assert np.allclose(a, own, rtol=1e-12, atol=1e-12)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000))
def test_box_qp_solution_meets_the_kkt_conditions(seed):
    """The compiled face enumeration returns a point of the box where the gradient of
    q(a) = a^T S_aa a + 2 a^T l vanishes on free coordinates, points up at a lower bound and
    down at an upper one (the KKT conditions of a box-constrained convex QP, which identify
    its minimiser), also when the interior minimiser lies far outside."""
    rng = np.random.default_rng(seed)
    S = random_S(rng, eps=rng.uniform(1e-4, 1)) * rng.uniform(0.1, 10)
    m = 40
    s = rng.normal(size=(m, 6)) * rng.uniform(0.1, 20)
    lo = -rng.uniform(0.01, 2, size=(m, 3))
    hi = rng.uniform(0.01, 2, size=(m, 3))
    a = greedy_actions(S, s, lo, hi, OPIConfig())
    Saa, lin = S[7:, 7:], s @ S[7:, 1:7].T + S[7:, 0]
    grad = 2 * (a @ Saa + lin)
    scale = 1e-8 * (1 + np.abs(grad).max())
    assert np.all((a >= lo) & (a <= hi))
    at_lo, at_hi = np.isclose(a, lo, rtol=0, atol=1e-12), np.isclose(a, hi, rtol=0, atol=1e-12)
    free = ~(at_lo | at_hi)
    assert np.all(np.abs(grad[free]) <= scale)
    assert np.all(grad[at_lo & ~at_hi] >= -scale)
    assert np.all(grad[at_hi & ~at_lo] <= scale)


def test_face_maps_are_the_negative_inverses_of_the_free_blocks():
    from elsa_hitl.learn.opi.box_qp_kernel import face_maps
    from elsa_hitl.learn.opi.improvement import _FACES

    rng = np.random.default_rng(3)
    Saa = random_S(rng, eps=0.1)[7:, 7:]
    maps = np.empty((27, 3, 3))
    face_maps(np.ascontiguousarray(Saa), _FACES, maps)
    for face, M in zip(_FACES, maps, strict=True):
        free = np.flatnonzero(face == 0)
        want = np.zeros((3, 3))
        if free.size:
            want[np.ix_(free, free)] = -np.linalg.inv(Saa[np.ix_(free, free)])
        assert np.allclose(M, want, rtol=1e-12, atol=1e-14)


def test_greedy_actions_without_states_or_features_and_with_bad_shapes():
    rng = np.random.default_rng(5)
    S = random_S(rng)
    cfg = OPIConfig()
    assert greedy_actions(S, np.empty((0, 6)), np.empty((0, 3)), np.empty((0, 3)), cfg).shape == (
        0,
        3,
    )
    with pytest.raises(ValueError, match="do not fit 2 states of 6 features"):
        greedy_actions(S, np.zeros((2, 5)), -np.ones((2, 3)), np.ones((2, 3)), cfg)
    # a configuration whose state part is empty: the minimiser depends on S_a1 only
    cfg0 = OPIConfig(state="post_decision", R_a_per_dim_scale=(0.0, 0.0, 0.0))
    _, ss, aa = mu_layout(cfg0)
    assert ss.stop == ss.start
    S0 = np.zeros((4, 4))
    S0[aa, aa] = 2 * np.eye(3)
    S0[aa, 0] = S0[0, aa] = [1.0, -1.0, 0.5]
    a = greedy_actions(S0, np.empty((1, 0)), -np.ones((1, 3)), np.ones((1, 3)), cfg0)
    assert np.allclose(a, [[-0.5, 0.5, -0.25]])


def test_a_singular_action_block_is_refused_and_nan_is_not_clipped_away():
    cfg = OPIConfig()
    S = np.zeros((10, 10))
    S[7:, 7:] = np.diag([1.0, 0.0, 1.0])  # S_aa singular: the face freeing a_2 has no solution
    with pytest.raises(np.linalg.LinAlgError, match="singular principal block"):
        greedy_actions(S, np.zeros((1, 6)), -np.ones((1, 3)), np.ones((1, 3)), cfg)
    S = random_S(np.random.default_rng(2))
    s = np.zeros((2, 6))
    s[1, 0] = np.nan
    a = greedy_actions(S, s, -np.ones((2, 3)), np.ones((2, 3)), cfg)
    assert np.all(np.isfinite(a[0])) and np.all(np.isnan(a[1]))
