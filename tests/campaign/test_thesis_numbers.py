"""The transcription of the thesis's reported numbers (Chapter 8, Appendices C-G)."""

import math

import pytest

from elsa_hitl.campaign.axes import AXES, AXIS_NAMES, get_axis
from elsa_hitl.campaign.thesis_numbers import BASELINE, TABLE_8_2, flat_metrics

SHARES = (
    "saturated_at_least_one",
    "saturation_d_plant",
    "saturation_theta_trig",
    "saturation_tau_lim",
    "relative_rmse",
)


def test_every_table_7_1_value_is_transcribed():
    for axis in AXES:
        assert {axis.key(v) for v in axis.thesis_values} == set(axis.reported), axis.name
    assert set(TABLE_8_2) == set(AXIS_NAMES)  # Table 8.2 decides every axis


def test_transcribed_shares_are_consistent():
    for source in [BASELINE, *(m for a in AXES for m in a.reported.values())]:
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
    gamma, lambda_reg = get_axis("gamma"), get_axis("lambda_reg")
    assert gamma.thesis_value("0.90", "S11") == BASELINE["S11"]
    assert gamma.thesis_value(0.95, "S11") == 80.65
    assert lambda_reg.thesis_value(0.0, "cv_overfit_ratio") == BASELINE["cv_overfit_ratio"]
    assert math.isnan(gamma.thesis_value(0.7, "S11"))  # a value the thesis did not test
    assert math.isnan(get_axis("R_a_per_dim_scale").thesis_value("1,3,5", "sensitivity_p95"))
    assert all(a.thesis_baseline for a in AXES)


def test_flat_metrics_expands_the_action_diagonal():
    flat = flat_metrics({"S_aa_diagonal": [0.1, 0.2, 0.3], "S11": 1.0})
    assert (flat["S_aa_d_plant"], flat["S_aa_theta_trig"], flat["S_aa_tau_lim"]) == (0.1, 0.2, 0.3)
    assert flat["S11"] == 1.0
