"""sim.cycles: batched integrations equal one call per set, bit for bit."""

import numpy as np

from elsa_hitl.healthy import bundled_healthy_curves, stance_shapes
from elsa_hitl.sim.block import _plan_block
from elsa_hitl.sim.cohort import make_cohort
from elsa_hitl.sim.cycles import (
    _integrate,
    integrate_with_scores,
    noise_free_block_scores_many,
    nominal_cycle_truth,
)
from elsa_hitl.sim.ratings import FeltGait, noise_free_scores


def _scores_alone(cfg, p):
    """The noise-free scores through nominal_cycle_truth (its own integration)."""
    tr = nominal_cycle_truth(cfg, p)
    felt = FeltGait(tr["drop_deg"], tr["onset_pct"], tr["energy_j_per_kg"])
    return noise_free_scores(np.atleast_2d(p), felt, cfg.preference, cfg.scale)


def test_batched_noise_free_scores_equal_separate_integrations():
    members = make_cohort(6, 20260101)
    rng = np.random.default_rng(3)
    cfgs = [members[i % 6].config for i in range(9)]  # some participants twice
    ps = [
        np.column_stack([rng.uniform(0, 0.5, k), rng.uniform(3, 11, k), rng.uniform(20, 50, k)])
        for k in (1, 2, 1, 3, 1, 1, 2, 1, 1)
    ]
    many = noise_free_block_scores_many(cfgs, ps)
    assert len(many) == len(cfgs)
    for cfg, p, (comfort, assistance) in zip(cfgs, ps, many, strict=True):
        c1, a1 = _scores_alone(cfg, p)
        assert comfort.shape == (len(p),)
        assert np.array_equal(comfort, c1) and np.array_equal(assistance, a1)
    assert noise_free_block_scores_many([], []) == []


def test_blocks_and_scores_in_one_integration_equal_each_alone():
    members = make_cohort(3, 20260101)
    cfgs = [m.config for m in members]
    shapes = stance_shapes(bundled_healthy_curves())
    plans = [
        _plan_block(cfg, np.random.default_rng(i), np.array([0.2, 7.0, 35.0]), 2, 50)
        for i, cfg in enumerate(cfgs)
    ]
    prev = [np.array([[0.4, 5.0, 25.0]]), np.array([[0.1, 9.0, 45.0]])]
    trajs, scores = integrate_with_scores([p.inputs for p in plans], cfgs, cfgs[:2], prev, shapes)
    alone = _integrate([p.inputs for p in plans], cfgs, shapes)
    for a, b in zip(trajs, alone, strict=True):
        assert np.array_equal(a.theta, b.theta) and np.array_equal(a.tau, b.tau)
        assert np.array_equal(a.t_toe_off, b.t_toe_off)
    for cfg, p, (c, s) in zip(cfgs[:2], prev, scores, strict=True):
        c1, s1 = _scores_alone(cfg, p)
        assert np.array_equal(c, c1) and np.array_equal(s, s1)
