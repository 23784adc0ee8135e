"""The bootstrap ensemble and the training data's coverage."""

import pickle
from copy import deepcopy

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull
from scipy.spatial.distance import mahalanobis

from elsa_hitl.clinic import Coverage, Ensemble, fit_ensemble
from elsa_hitl.clinic.ensemble import hull_index, hull_residual
from elsa_hitl.learn.config import DEFAULT_OPI
from elsa_hitl.learn.opi import train
from elsa_hitl.learn.validate.failure import block_dynamics
from tests.learn.synthetic import random_set


@pytest.fixture(scope="module")
def fitted():
    data = random_set(np.random.default_rng(5), n_blocks=10)
    model = train(data, DEFAULT_OPI)
    return data, model, fit_ensemble(model, data, 4, seed=11, model_id="abc", progress=False)


def test_each_member_is_the_model_refitted_on_its_resample(fitted):
    data, model, ens = fitted
    assert len(ens.members) == 4 and ens.resamples.shape == (4, len(data.pairs))
    for member, idx in zip(ens.members, ens.resamples, strict=True):
        np.testing.assert_array_equal(member.S, train(data.subset(idx), model.config).S)
    again = fit_ensemble(model, data, 4, seed=11, model_id="abc", progress=False)
    np.testing.assert_array_equal(again.resamples, ens.resamples)


def test_ensemble_saves_and_loads_to_the_same_updates(fitted, tmp_path):
    data, _, ens = fitted
    ens.save(tmp_path / "e")
    back = Ensemble.load(tmp_path / "e")
    s, p = data.states[2].mean(axis=0), data.params[2]
    np.testing.assert_array_equal(back.updates(s, p), ens.updates(s, p))
    assert back.model_hash == "abc" and back.members[0].config == ens.members[0].config
    first = (tmp_path / "e" / "ensemble.json").read_text()
    ens.save(tmp_path / "f")
    assert (tmp_path / "f" / "ensemble.json").read_text() == first


def test_coverage_distances_have_their_known_answers(fitted):
    data, model, _ = fitted
    cov = Coverage.of(data, model.normalisers.action_scale)
    x = cov.states[7] + 0.1
    inv = np.linalg.inv(np.cov(cov.states, rowvar=False))
    assert cov.mahalanobis(x) == pytest.approx(mahalanobis(x, cov.states.mean(axis=0), inv))
    assert cov.support_distance(cov.block_params[3]) == 0.0
    np.testing.assert_array_equal(cov.dynamics, block_dynamics(data, cov.action_scale))
    a = np.array([0.1, -1.0, 5.0])
    np.testing.assert_allclose(
        cov.predicted_change(a), (a / cov.action_scale) @ cov.dynamics[1:], rtol=1e-12
    )
    np.testing.assert_array_equal(cov.predicted_change(np.zeros(3)), np.zeros(6))


def test_the_hull_test_agrees_with_scipys_hull_in_two_dimensions():
    """inside_hull works in any dimension; in 2-D it must agree with Qhull's facets."""
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(40, 2))
    cov = Coverage(pts, np.zeros((1, 3)), np.zeros((1, 2)), np.zeros((4, 2)), np.ones(3))
    hull = ConvexHull(pts)
    for q in rng.normal(scale=1.5, size=(200, 2)):
        inside = bool(np.all(hull.equations[:, :2] @ q + hull.equations[:, 2] <= 1e-9))
        assert cov.inside_hull(q) == inside


def test_a_coverage_keeps_read_only_copies_of_its_data():
    """The hull index is kept per coverage, so its states cannot change under it: they are
    a read-only copy (an edit raises), and the caller's array stays writable and its own."""
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    cov = Coverage(pts, np.zeros((1, 3)), pts[:1], np.zeros((4, 2)), np.ones(3))
    assert cov.inside_hull(np.array([0.2, 0.2]))
    with pytest.raises(ValueError, match="read-only"):
        cov.states[0, 0] = 5.0
    pts[0, 0] = 5.0  # the caller's array is not the coverage's
    np.testing.assert_array_equal(cov.states[0], [0.0, 0.0])
    assert cov.inside_hull(np.array([0.2, 0.2])) and not cov.inside_hull(np.array([2.0, 0.2]))
    for name in ("block_params", "block_states", "dynamics", "action_scale"):
        assert not getattr(cov, name).flags.writeable
    # a pickled copy (what a worker process hands back) and a deep copy stay read-only and
    # do not carry the original's hull index
    for copy in (pickle.loads(pickle.dumps(cov)), deepcopy(cov)):
        assert "_hull" not in vars(copy) and not copy.states.flags.writeable
        np.testing.assert_array_equal(copy.states, cov.states)
        assert copy.inside_hull(np.array([0.2, 0.2])) and not copy.inside_hull(np.array([2.0, 0.2]))


def _full_residual(states, q):
    """min ||states^T lambda - q||_1 over the simplex, every state a column (no generation)."""
    n, d = states.shape
    a_eq = np.block([[states.T, np.eye(d), -np.eye(d)], [np.ones((1, n)), np.zeros((1, 2 * d))]])
    cost = np.r_[np.zeros(n), np.ones(2 * d)]
    return linprog(cost, A_eq=a_eq, b_eq=np.r_[q, 1.0], bounds=(0, None), method="highs").fun


def _feasible(states, q):
    """The feasibility program inside_hull solved before column generation."""
    n = states.shape[0]
    a_eq = np.vstack([states.T, np.ones((1, n))])
    res = linprog(np.zeros(n), A_eq=a_eq, b_eq=np.r_[q, 1.0], bounds=(0, None), method="highs")
    return res.status == 0


def _hull_queries(states, rng, n):
    """Strict convex mixtures, points 1 % in from a vertex, points 1-25 % beyond the
    supporting hyperplane of a random direction, and wide Gaussian points."""
    c, sd = states.mean(axis=0), states.std(axis=0)
    out = []
    for k in range(n):
        d = rng.normal(size=states.shape[1]) * sd
        proj = states @ d
        kind = k % 4
        if kind == 0:
            idx = rng.choice(len(states), 4, replace=False)
            out.append(rng.dirichlet(np.ones(4)) @ states[idx])
        elif kind == 1:
            out.append(0.99 * states[np.argmax(proj)] + 0.01 * c)
        elif kind == 2:
            t = (proj.max() + rng.uniform(0.01, 0.25) * np.ptp(proj) - c @ d) / (d @ d)
            out.append(c + t * d)
        else:
            out.append(c + rng.normal(size=states.shape[1]) * 1.5 * sd)
    return np.array(out)


def test_column_generation_gives_the_full_programs_residual_and_answer():
    """hull_residual on a subset of columns grown by pricing ends at the full program's
    optimum; inside_hull answers as the feasibility program over every state did, on
    anisotropic 6-D clouds (units as different as the features'), inside and out."""
    rng = np.random.default_rng(7)
    for n in (40, 900):
        states = rng.standard_t(5, size=(n, 6)) * [3, 0.2, 40, 0.3, 20, 5] + [0, 1, 50, 0, 10, 0]
        cov = Coverage(states, np.zeros((1, 3)), states[:1], np.zeros((4, 6)), np.ones(3))
        queries = _hull_queries(states, rng, 40)
        for q in queries:
            full = _full_residual(states, q)
            assert hull_residual(states, q) == pytest.approx(full, rel=1e-7, abs=1e-9)
            assert cov.inside_hull(q) == _feasible(states, q)
        inside = [cov.inside_hull(q) for q in queries]
        assert 0 < sum(inside) < len(queries)  # both answers were exercised


def test_hull_residual_has_its_known_answers():
    """The unit cube's corners: a corner, a face centre and the centre are inside (residual
    0); a point delta beyond a face is delta away in L1, one beyond an edge by (a, b) is
    a + b away; the lower bound never exceeds the residual and is exact along an axis."""
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    for q in ([1, 1, 1], [0.5, 0.5, 1], [0.5, 0.5, 0.5]):
        assert hull_residual(corners, np.array(q, float)) == 0.0
    index = hull_index(corners)
    q = np.array([1.25, 0.5, 0.5])
    assert hull_residual(corners, q) == pytest.approx(0.25, abs=1e-12)
    assert index.lower_bound(q) == pytest.approx(0.25, abs=1e-12)
    q = np.array([1.2, -0.3, 0.5])
    assert hull_residual(corners, q) == pytest.approx(0.5, abs=1e-12)
    rng = np.random.default_rng(8)
    for q in rng.normal(0.5, 1.0, size=(50, 3)):
        assert index.lower_bound(q) <= hull_residual(corners, q) + 1e-12
    assert hull_residual(np.zeros((0, 3)), q) == np.inf


def test_generation_takes_several_rounds_and_still_ends_at_the_optimum(monkeypatch):
    """Started from four columns (two extremes, the two states nearest the query) and two
    more a round, the restricted problems must grow by pricing (several LPs a query) and end
    at the full program's optimum; settle_below stops early with an upper bound at or below
    the threshold; the lower bound never exceeds the residual."""
    import elsa_hitl.clinic.ensemble as ens

    monkeypatch.setattr(ens, "HULL_START", 2)
    calls = []
    real = ens.linprog

    def counted(*args, **kwargs):
        calls.append(kwargs["A_eq"].shape[1])
        return real(*args, **kwargs)

    monkeypatch.setattr(ens, "linprog", counted)
    rng = np.random.default_rng(9)
    # far from the origin (as the features' levels are), so that the dual of the convexity
    # row, y0, carries most of a column's price
    states = rng.normal(size=(400, 6)) * [3, 0.2, 40, 0.3, 20, 5] - [10, 60, -200, 0.5, 80, 30]
    index = hull_index(states)
    small = index._replace(extremes=np.array([0, 1]))  # a poor start: generation must work
    rounds = []
    for q in _hull_queries(states, rng, 24):
        calls.clear()
        exact = _full_residual(states, q)
        calls.clear()
        got = hull_residual(states, q, small)
        rounds.append(len(calls))
        assert got == pytest.approx(exact, rel=1e-7, abs=1e-9)
        assert index.lower_bound(q) <= exact + 1e-9
        early = hull_residual(states, q, small, settle_below=0.5 * exact + 1e-3)
        assert early >= exact - 1e-9
        assert early <= 0.5 * exact + 1e-3 or early == pytest.approx(exact, rel=1e-7, abs=1e-9)
    assert max(rounds) >= 5 and np.mean(rounds) > 3


def test_a_solver_failure_falls_back_to_the_feasibility_program(monkeypatch):
    """A restricted problem HiGHS does not solve: the answer is the feasibility program's
    over every state (inside: 0, outside: inf), as the hull test answered before."""
    import elsa_hitl.clinic.ensemble as ens

    real = ens.linprog

    def failing(c, *args, **kwargs):
        res = real(c, *args, **kwargs)
        if np.any(c):  # the residual program (the feasibility program has a zero cost)
            res.status, res.message = 4, "numerical difficulties (test)"
        return res

    monkeypatch.setattr(ens, "linprog", failing)
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    assert hull_residual(corners, np.array([0.5, 0.5, 0.5])) == 0.0
    assert hull_residual(corners, np.array([1.5, 0.5, 0.5])) == np.inf
    cov = Coverage(corners, np.zeros((1, 3)), corners[:1], np.zeros((4, 3)), np.ones(3))
    assert cov.inside_hull(np.array([0.2, 0.9, 0.4]))
