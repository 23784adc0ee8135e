"""Action distribution and saturation of the greedy policy (design decision 7)."""

import numpy as np

from elsa_hitl.learn.validate import ValidationSettings, validate
from elsa_hitl.learn.validate.actions import action_distribution
from tests.learn.synthetic import interior_set, model_with, random_S, random_set

NO_CV = ValidationSettings(cv_folds=2)


def test_saturation_detected_on_hand_built_S():
    """S_aa = I and a linear term pushing tau_lim up by 10 (normalised): tau_lim always at its
    upper bound, the other two parameters free at zero inside an interior box."""
    rng = np.random.default_rng(2)
    data = interior_set(rng)
    S = np.zeros((10, 10))
    S[7:, 7:] = np.eye(3)
    S[9, 0] = S[0, 9] = -10.0
    m = validate(model_with(S, c_shift=10.0), data, NO_CV, cv=False).metrics
    assert m["saturation_tau_lim_upper"] == 1.0 and m["saturation_tau_lim_lower"] == 0.0
    assert m["saturation_d_plant"] == 0.0 and m["saturation_theta_trig"] == 0.0
    assert m["saturated_at_least_one"] == 1.0 and m["saturation_budget"] == 1.0
    assert m["action_sd_d_plant"] == 0.0


def test_current_states_carry_their_transitions_action():
    rng = np.random.default_rng(19)
    data = random_set(rng)
    acts = action_distribution(model_with(random_S(rng)), data, 1e-6)
    sizes = [len(s) for s in data.states]
    assert acts.states.shape == (sum(sizes), 6) and acts.greedy.shape == (sum(sizes), 3)
    # transition t's current block k = t: its states, each with a_t (normalised)
    start = 0
    for t, (k, _) in enumerate(data.pairs):
        first = sum(sizes[:k])
        rows = slice(start, start + sizes[k])
        assert np.array_equal(acts.current[rows], np.arange(first, first + sizes[k]))
        expected = data.actions[t] / acts.action_scale
        assert np.allclose(acts.data_actions[rows], expected, rtol=1e-15)
        start += sizes[k]
    m = acts.metrics()
    for i, name in enumerate(("d_plant", "theta_trig", "tau_lim")):
        dist = np.abs(acts.greedy_current[:, i] - acts.data_actions[:, i]).mean()
        assert np.isclose(m[f"distance_from_data_{name}"], dist * acts.action_scale[i])
        assert m[f"distance_to_bound_{name}"] >= 0.0  # greedy actions stay in their boxes
