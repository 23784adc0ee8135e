"""The curvature-collapse experiments (evaluation.diagnosis) on small synthetic data."""

import numpy as np
import pytest

from elsa_hitl.evaluation.diagnosis import (
    VARIANTS,
    bound_share,
    curvature,
    curvature_trajectory,
    mechanism_table,
)
from elsa_hitl.learn.config import THESIS_OPI
from tests.learn.opi.test_state_options import quadratic_preference_set


@pytest.fixture(scope="module")
def experiment():
    data = quadratic_preference_set(np.random.default_rng(5), np.array([0.2, 8.0, 42.0]), 20)
    return data, *mechanism_table(data, THESIS_OPI.replace(n_iterations=8))


def test_one_row_and_model_per_variant(experiment):
    data, table, models = experiment
    assert list(table["variant"]) == [v.label for v in VARIANTS] == list(models)
    for row, model in zip(table.itertuples(), models.values(), strict=True):
        lam, vec = curvature(model.S, model.config)
        assert row.lambda_min == lam and row.floored == (lam <= 10 * model.config.sdp_eps)
        assert np.linalg.norm(vec) == pytest.approx(1.0)
        assert np.allclose(bound_share(model, data), [row.on_bound_d_plant, row.on_bound_theta_trig,
                                                      row.on_bound_tau_lim])  # fmt: skip
    assert table["one_step_share"].isna().all()  # participant "P": no truth


def test_without_bootstrap_the_fit_is_the_unconstrained_least_squares(experiment):
    """gamma = 0: every evaluation is the same least-squares problem; when its solution is
    positive definite in the action, the SDP constraint is inactive and both agree."""
    _, table, _ = experiment
    row = table.set_index("variant").loc["gamma = 0 (immediate cost only)"]
    assert row["lambda_min_unconstrained_first"] > 0
    assert row["lambda_min"] == pytest.approx(row["lambda_min_unconstrained_first"], rel=1e-4)


def test_the_post_decision_default_is_not_floored_on_a_quadratic_preference(experiment):
    _, table, _ = experiment
    assert not table.set_index("variant").loc["post-decision Q (the default)", "floored"]


def test_trajectory_has_every_iteration(experiment):
    _, _, models = experiment
    traj = curvature_trajectory(models)
    for label, model in models.items():
        part = traj[traj["variant"] == label]
        assert list(part["iteration"]) == list(range(1, len(model.history.delta) + 1))
        assert part["lambda_min"].iloc[model.history.best] == pytest.approx(
            curvature(model.S, model.config)[0]
        )
