import numpy as np

from elsa_hitl.device import TABLE_5_2
from elsa_hitl.sim.protocol import ProtocolConfig, random_schedule


def test_schedule_admissible_rounded_and_seeded():
    cfg = ProtocolConfig(n_blocks=200)
    p = random_schedule(cfg, np.random.default_rng(1))
    assert p.shape == (200, 3)
    assert not TABLE_5_2.violations(p).any()
    res = np.array(cfg.resolution)
    assert np.allclose(np.round(p / res) * res, p)
    steps = np.abs(np.diff(p, axis=0))
    assert np.all(steps <= np.array(cfg.max_step) + 1e-9)
    # the walk explores: every parameter visits both halves of its range
    mid = (TABLE_5_2.lower + TABLE_5_2.upper) / 2
    assert np.all((p < mid).any(axis=0)) and np.all((p > mid).any(axis=0))
    again = random_schedule(cfg, np.random.default_rng(1))
    assert np.array_equal(p, again)
    other = random_schedule(cfg, np.random.default_rng(2))
    assert not np.array_equal(p, other)
