"""The bootstrap ensemble and the training data's coverage."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.distance import mahalanobis

from elsa_hitl.clinic import Coverage, Ensemble, fit_ensemble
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
