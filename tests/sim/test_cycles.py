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


# --- the compiled window sums of _cycle_truth equal the NumPy expressions they replace ----------


def test_pairwise_sum_is_numpys_sum_to_the_last_bit():
    from elsa_hitl.sim.cycles import _pairwise_sum

    rng = np.random.default_rng(3)
    lengths = [0, 1, 7, 8, 9, 127, 128, 129, 255, 256, 257, 1000, 1399, 4097]
    lengths += rng.integers(1, 5000, 40).tolist()
    for n in lengths:
        a = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6, size=n)  # magnitudes that round
        a[rng.random(n) < 0.3] = 0.0
        assert 0.0 + _pairwise_sum(a, n) == np.sum(a)
        # the same as a row sum of a 2-D array (the form _cycle_truth replaced)
        assert 0.0 + _pairwise_sum(a, n) == a[None, :].sum(axis=1)[0]
    # a naive left-to-right sum differs on such data: the test can tell the orders apart
    a = rng.normal(size=3000) * 10.0 ** rng.uniform(-6, 6, size=3000)
    naive = 0.0
    for x in a:
        naive += x
    assert naive != np.sum(a)


def test_window_sums_equal_the_numpy_expressions():
    from elsa_hitl.sim.cycles import _window_sums

    rng = np.random.default_rng(4)
    n, n_steps, dt = 40, 1400, 0.001
    tau = rng.normal(size=(n, n_steps)) * 30.0
    omega = rng.normal(size=(n, n_steps)) * 200.0
    omega[:, 1000:] = 0.0  # held swing: zero power
    t_trig = rng.uniform(0.2, 0.6, n)
    t_end = t_trig + rng.uniform(0.0, 0.5, n)
    t_trig[0] = np.nan  # no trigger: an empty window
    t_end[1] = t_trig[1]  # an empty window
    out = np.empty((4, n))
    _window_sums(tau, omega, t_trig, t_end, dt, out)
    t = np.arange(n_steps) * dt
    win = (t[None, :] >= t_trig[:, None]) & (t[None, :] < t_end[:, None])
    power = -tau * omega * np.pi / 180.0
    np.testing.assert_array_equal(out[0], np.where(win, power, 0.0).sum(axis=1))
    np.testing.assert_array_equal(out[1], np.where(win, np.maximum(power, 0.0), 0.0).sum(axis=1))
    np.testing.assert_array_equal(out[2], np.where(win, tau, -np.inf).max(axis=1))
    np.testing.assert_array_equal(out[3], np.where(win, -omega, -np.inf).max(axis=1))
    assert out[2, 0] == out[2, 1] == -np.inf
