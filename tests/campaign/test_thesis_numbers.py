"""The transcription of the thesis's reported numbers (Chapter 8, Appendices C-G)."""

import math

import pytest

from elsa_hitl.campaign.ablation import TABLE_7_1
from elsa_hitl.campaign.thesis_numbers import (
    AXIS_VALUES,
    BASELINE,
    BASELINE_VALUES,
    flat_metrics,
    thesis_value,
    value_key,
)

SHARES = (
    "saturated_at_least_one",
    "saturation_d_plant",
    "saturation_theta_trig",
    "saturation_tau_lim",
    "relative_rmse",
)


@pytest.mark.parametrize(
    "axis, raw, key",
    [
        ("gamma", "0.80", "0.8"),
        ("gamma", 0.95, "0.95"),
        ("lambda_reg", "1e-2", "0.01"),
        ("lambda_reg", "1e-5", "1e-05"),
        ("lambda_reg", 10.0, "10"),
        ("lambda_h", "0", "0"),
        ("R_a_per_dim_scale", "1, 1, 5", "1,1,5"),
        ("feature_weights", "inverse_variance", "inverse_variance"),
    ],
)
def test_value_key_spellings(axis, raw, key):
    assert value_key(axis, raw) == key


def test_every_table_7_1_value_is_transcribed():
    for axis, values in TABLE_7_1.items():
        assert {value_key(axis, v) for v in values} == set(AXIS_VALUES[axis]), axis


def test_transcribed_shares_are_consistent():
    for source in [BASELINE, *(m for by in AXIS_VALUES.values() for m in by.values())]:
        for k in SHARES:
            if k in source:
                assert 0.0 <= source[k] <= 1.0, (k, source[k])
        # a state with one saturated parameter counts in ">= 1 dim"
        dims = [source[k] for k in SHARES[1:4] if k in source]
        if "saturated_at_least_one" in source and dims:
            assert source["saturated_at_least_one"] >= max(dims) - 1e-12
    # the baseline's budget is the sum of its per-parameter rates (Figure 8.9)
    per = BASELINE["saturation_d_plant"] + BASELINE["saturation_theta_trig"]
    assert BASELINE["saturation_budget"] == pytest.approx(per + BASELINE["saturation_tau_lim"])
    # Bellman RMSE / relative RMSE = mean immediate cost 6.4 (Section 8.1.1)
    assert BASELINE["bellman_rmse"] / BASELINE["relative_rmse"] == pytest.approx(6.4, rel=0.01)


def test_thesis_value_reads_baseline_and_variants():
    assert thesis_value("gamma", "0.90", "S11") == BASELINE["S11"]
    assert thesis_value("gamma", 0.95, "S11") == 80.65
    assert thesis_value("lambda_reg", 0.0, "cv_overfit_ratio") == BASELINE["cv_overfit_ratio"]
    assert math.isnan(thesis_value("gamma", 0.7, "S11"))  # a value the thesis did not test
    assert math.isnan(thesis_value("R_a_per_dim_scale", "1,3,5", "sensitivity_p95"))
    assert set(BASELINE_VALUES) == set(TABLE_7_1)


def test_flat_metrics_expands_the_action_diagonal():
    flat = flat_metrics({"S_aa_diagonal": [0.1, 0.2, 0.3], "S11": 1.0})
    assert (flat["S_aa_d_plant"], flat["S_aa_theta_trig"], flat["S_aa_tau_lim"]) == (0.1, 0.2, 0.3)
    assert flat["S11"] == 1.0
