"""Ablation grid, inverse-variance preset (Appendix F) and the retain decision rule."""

import numpy as np
import pytest

from elsa_hitl.ablation import (
    TABLE_7_1,
    DecisionRule,
    decide,
    feature_contributions,
    inverse_variance_weights,
    variants,
)
from elsa_hitl.opi import fit_normalisers
from elsa_hitl.opi_config import OPIConfig

from .test_opi import random_set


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


def test_grid_yields_exactly_table_7_1():
    data = random_set(np.random.default_rng(1))
    cfg = OPIConfig()
    vs = variants(cfg, TABLE_7_1, data, fit_normalisers(data, cfg))
    assert len(vs) == 23 and vs[0].name == "baseline"  # 22 variants plus the baseline
    counts = {a: sum(v.axis == a for v in vs) for a in TABLE_7_1}
    assert counts == {
        "feature_weights": 1,
        "R_a_per_dim_scale": 3,
        "gamma": 3,
        "lambda_reg": 7,
        "lambda_h": 4,
        "alpha": 4,
    }
    for v in vs[1:]:  # one factor at a time
        changed = [k for k, val in v.config.to_dict().items() if val != cfg.to_dict()[k]]
        assert changed == [v.axis], (v.name, changed)
    assert [v.config.gamma for v in vs if v.axis == "gamma"] == [0.8, 0.85, 0.95]
    assert [v.config.R_a_per_dim_scale for v in vs if v.axis == "R_a_per_dim_scale"] == [
        (1, 1, 5),
        (1, 3, 5),
        (1, 5, 5),
    ]


def test_decision_rule_on_hand_made_metrics():
    base = {
        "saturated_at_least_one": 0.70,
        "sensitivity_p95": 14.0,
        "relative_rmse": 0.185,
        "cv_overfit_ratio": 1.83,
    }
    metrics = {
        # R_a: x5 on tau_lim cuts saturation with everything else within tolerance -> adopt it;
        # (1,5,5) cuts it more but degrades generalisation
        "R_a_per_dim_scale": {
            "1,1,5": {**base, "saturated_at_least_one": 0.40, "sensitivity_p95": 12.0},
            "1,3,5": {**base, "saturated_at_least_one": 0.50},
            "1,5,5": {**base, "saturated_at_least_one": 0.30, "cv_overfit_ratio": 2.50},
        },
        # gamma: nothing moves by 5 % -> keep
        "gamma": {0.8: {**base, "sensitivity_p95": 13.9}, 0.95: {**base, "relative_rmse": 0.20}},
        # lambda_h: better saturation but worse sensitivity -> keep
        "lambda_h": {1.0: {**base, "saturated_at_least_one": 0.2, "sensitivity_p95": 30.0}},
    }
    rows = {r["axis"]: r for r in decide(base, metrics, DecisionRule())}
    assert (
        rows["R_a_per_dim_scale"]["decision"] == "adopt"
        and rows["R_a_per_dim_scale"]["value"] == "1,1,5"
    )
    assert rows["gamma"]["decision"] == "keep baseline"
    assert "no principal diagnostic improves" in rows["gamma"]["justification"]
    assert (
        rows["lambda_h"]["decision"] == "keep baseline"
        and "worse sensitivity_p95" in rows["lambda_h"]["justification"]
    )
    assert (
        "degrades cv_overfit_ratio"
        in decide(base, {"R": {"x": metrics["R_a_per_dim_scale"]["1,5,5"]}}, DecisionRule())[0][
            "justification"
        ]
    )
