"""Policy improvement check (Eq. 6.5)."""

import numpy as np
import pytest

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import train
from elsa_hitl.learn.validate import ImprovementError, ValidationSettings, validate
from elsa_hitl.learn.validate import actions as actions_module
from elsa_hitl.learn.validate.actions import action_distribution
from elsa_hitl.learn.validate.improvement import policy_improvement
from tests.learn.synthetic import model_with, random_S, random_set

NO_CV = ValidationSettings(cv_folds=2)


@pytest.mark.parametrize("seed", range(5))
def test_improvement_holds_by_construction(seed):
    rng = np.random.default_rng(seed)
    data = random_set(rng)
    out = validate(model_with(random_S(rng), c_shift=10.0), data, NO_CV, cv=False)
    assert out.metrics["improvement_violations"] == 0
    assert out.metrics["mean_predicted_gain"] >= 0


def test_improvement_failure_is_loud(monkeypatch):
    rng = np.random.default_rng(1)
    data = random_set(rng)
    S = random_S(rng)

    def wrong(S_, s, params, lo, hi, norm, cfg):
        return hi  # always the upper bound: not the minimiser of this Q

    monkeypatch.setattr(actions_module, "greedy_updates", wrong)
    with pytest.raises(ImprovementError, match="algorithmic inconsistency"):
        validate(model_with(S, c_shift=10.0), data, NO_CV, cv=False)


def test_gain_is_q_of_data_minus_q_of_policy():
    rng = np.random.default_rng(18)
    data = random_set(rng)
    model = model_with(random_S(rng))
    acts = action_distribution(model, data, 1e-6)
    imp = policy_improvement(model, acts)
    n_cur = sum(len(data.states[k]) for k in data.pairs[:, 0])
    assert imp.q_policy.shape == imp.q_data.shape == (n_cur,)
    assert np.all(imp.q_policy <= imp.q_data + 1e-9 * (1 + np.abs(imp.q_data)))
    # the first current state by hand: block 0's first state with block 0's action
    s = data.states[0][0]  # unit scales, zero offsets
    a = model.normalisers.actions(data.actions[0])
    mu = np.concatenate([[1.0], s, a])
    assert imp.q_data[0] == pytest.approx(mu @ model.S @ mu, rel=1e-12)
    gain = imp.metrics()["mean_predicted_gain"]
    assert gain == pytest.approx(np.mean(imp.q_data - imp.q_policy), rel=1e-12)


def test_with_a_trust_region_only_data_actions_inside_it_are_compared():
    """The greedy step minimises Q over the box and the trust region: a data action outside
    the region is no candidate, so Eq. 6.5 is checked on the others and holds there."""
    rng = np.random.default_rng(21)
    data = random_set(rng, n_blocks=8)
    model = train(
        data, OPIConfig(state="post_decision", R_a_per_dim_scale=(0, 0, 0), step_limit=1.0)
    )
    acts = action_distribution(model, data, 1e-6)
    cur = acts.current
    inside = np.all(
        (acts.data_actions >= acts.lo[cur] - 1e-9) & (acts.data_actions <= acts.hi[cur] + 1e-9),
        axis=1,
    )
    assert 0 < inside.sum() < inside.size  # both kinds occur in this set
    imp = policy_improvement(model, acts)
    assert imp.q_data.shape == (int(inside.sum()),) and imp.violations == 0
