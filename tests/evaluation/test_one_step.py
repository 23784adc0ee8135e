"""One-step recommendations scored on the default participant's truth."""

import dataclasses

import numpy as np

from elsa_hitl.evaluation.one_step import (
    one_step_summary,
    recommendations,
    score_default_participant,
)
from elsa_hitl.learn.config import THESIS_OPI
from elsa_hitl.sim.recording import virtual_config
from elsa_hitl.sim.truth import RewardConfig, objective
from tests.learn.synthetic import model_with, random_S, random_set


def vp01_set(rng):
    data = random_set(rng, n_blocks=5)
    return dataclasses.replace(data, participant=np.array(["VP01"] * 5))


def test_recommendations_are_the_clipped_greedy_updates():
    rng = np.random.default_rng(2)
    data = random_set(rng, n_blocks=5)
    model = model_with(random_S(rng))
    rec = recommendations(model, data)
    for b, s in enumerate(data.states):
        a = model.recommend(s.mean(axis=0), data.params[b])
        np.testing.assert_array_equal(rec[b], THESIS_OPI.bounds.clip_update(data.params[b], a))


def test_scores_equal_an_independent_truth_call_and_shares_count_them():
    rng = np.random.default_rng(3)
    data = vp01_set(rng)
    models = {"a": model_with(random_S(rng)), "b": model_with(random_S(rng))}
    table, summary = score_default_participant(models, data, THESIS_OPI)
    reward = RewardConfig()
    np.testing.assert_allclose(table["J"], objective(virtual_config(), reward, data.params))
    for name, model in models.items():
        j = objective(virtual_config(), reward, recommendations(model, data))
        np.testing.assert_allclose(table[f"{name}_J"], j)
        improved = j > table["J"].to_numpy()
        assert summary[f"{name}_one_step_improved"] == improved.sum()
        assert summary[f"{name}_one_step_share"] == improved.mean()
        assert summary[f"{name}_one_step_mean_change"] == np.mean(j - table["J"].to_numpy())
    assert one_step_summary(table, ["a"]) == {
        k: v for k, v in summary.items() if k.startswith("a_")
    }


def test_a_lab_recording_has_no_truth():
    rng = np.random.default_rng(4)
    data = random_set(rng, n_blocks=5)  # participant "P"
    table, summary = score_default_participant({"a": model_with(random_S(rng))}, data, THESIS_OPI)
    assert table.empty and summary == {}
