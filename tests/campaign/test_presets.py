"""The inverse-variance feature-weight preset of Appendix F and the shares of Figure F.1."""

import numpy as np
import pytest

from elsa_hitl.campaign.presets import feature_contributions, inverse_variance_weights
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import fit_normalisers
from tests.learn.synthetic import random_set


@pytest.mark.parametrize("reward_on", ["next", "current"])
def test_inverse_variance_preset_equalises_contributions(reward_on):
    rng = np.random.default_rng(0)
    data = random_set(rng, n_blocks=9)
    cfg = OPIConfig(reward_on=reward_on)
    norm = fit_normalisers(data, cfg)
    uniform = feature_contributions(data, norm, cfg)
    assert uniform.sum() == pytest.approx(1.0) and np.ptp(uniform) > 0.01  # unequal under W = I
    w = inverse_variance_weights(data, norm, cfg)
    assert sum(w) == pytest.approx(6.0)
    assert np.allclose(feature_contributions(data, norm, cfg, w), 1 / 6, atol=1e-12)
