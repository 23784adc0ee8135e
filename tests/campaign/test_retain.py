"""The retain decision rule (Section 8.4), the retained configuration and Table 7.1/8.2."""

import numpy as np
import pytest

from elsa_hitl.campaign.axes import AXIS_NAMES
from elsa_hitl.campaign.retain import (
    RETAINED_ROWS,
    DecisionRule,
    decide,
    decisions_table,
    in_order,
    most_impactful,
    retained_comparison,
    retained_config,
    table_7_1,
)
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import fit_normalisers
from tests.learn.synthetic import random_set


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


def test_retained_config_applies_every_adopted_value():
    data = random_set(np.random.default_rng(2))
    cfg = OPIConfig()
    decisions = [
        {"axis": "R_a_per_dim_scale", "decision": "adopt", "value": "1,1,5"},
        {"axis": "gamma", "decision": "keep baseline", "value": None},
        {"axis": "lambda_reg", "decision": "adopt", "value": "1e-05"},
    ]
    out = retained_config(cfg, decisions)
    assert out == cfg.replace(R_a_per_dim_scale=(1.0, 1.0, 5.0), lambda_reg=1e-5)
    preset = [{"axis": "feature_weights", "decision": "adopt", "value": "inverse_variance"}]
    with pytest.raises(ValueError, match="needs the training data"):
        retained_config(cfg, preset)
    fw = retained_config(cfg, preset, data, fit_normalisers(data, cfg)).feature_weights
    assert sum(fw) == pytest.approx(6.0) and fw != cfg.feature_weights


def test_most_impactful_and_the_tables():
    base = {"saturated_at_least_one": 0.7}
    axis_metrics = {
        "R_a_per_dim_scale": {"1,1,5": {"saturated_at_least_one": 0.31}},
        "gamma": {"0.8": {"saturated_at_least_one": 0.6}, "0.95": {"other": 1.0}},
        "alpha": {"0": {}},
    }
    impact = most_impactful(base, axis_metrics)
    assert impact["R_a_per_dim_scale"][0] == "1,1,5"
    assert impact["R_a_per_dim_scale"][1] == pytest.approx(-39.0)
    assert impact["gamma"][0] == "0.8" and "alpha" not in impact
    t71 = table_7_1(OPIConfig(), {"gamma": ["0.8", "1e-05"]})
    assert list(t71["axis"]) == list(AXIS_NAMES)
    row = t71.set_index("axis").loc["gamma"]
    # numeric order, not the metric files' text order (where 1e-05 sorts after 0.8)
    assert row["tested (this run)"] == "1e-05; 0.8" and row["tested (thesis)"] == "0.80; 0.85; 0.95"
    assert in_order(["0.0001", "10", "1e-05", "1"]) == ["1e-05", "0.0001", "1", "10"]
    assert in_order(["1,5,5", "1,1,5"]) == ["1,5,5", "1,1,5"]  # not numbers: as given
    assert t71.set_index("axis").loc["alpha", "tested (this run)"] == "-"
    t82 = decisions_table(
        [
            {"axis": "gamma", "decision": "keep baseline", "value": None},
            {"axis": "R_a_per_dim_scale", "decision": "adopt", "value": "1,5,5"},
        ]
    )
    assert t82["thesis (real data)"].tolist()[0] == "keep 0.9"
    assert t82["value"].tolist() == ["- (baseline kept)", "1,5,5"]  # no NaN cell
    cmp = retained_comparison(dict.fromkeys(RETAINED_ROWS, 1.0), dict.fromkeys(RETAINED_ROWS, 2.0))
    assert cmp.loc["saturated_at_least_one", "thesis baseline"] == pytest.approx(0.697)
    assert (cmp["retained"] == 2.0).all()
