"""Ablation grid, inverse-variance preset (Appendix F) and the retain decision rule."""

import numpy as np
import pytest

from elsa_hitl.campaign.ablation import (
    TABLE_7_1,
    DecisionRule,
    decide,
    feature_contributions,
    inverse_variance_weights,
    variants,
)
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


def test_params_yaml_grid_is_table_7_1():
    """The grid users edit (params.yaml `ablations`) is exactly Table 7.1."""
    import yaml

    from elsa_hitl.campaign.ablation import parse_values
    from elsa_hitl.campaign.thesis_numbers import value_key
    from elsa_hitl.paths import project_root

    grid = yaml.safe_load((project_root() / "params.yaml").read_text())["ablations"]
    assert set(grid) == set(TABLE_7_1)
    for axis, values in grid.items():
        parsed = [value_key(axis, v) for v in parse_values(axis, values)]
        assert parsed == [value_key(axis, v) for v in TABLE_7_1[axis]], axis


@pytest.mark.parametrize("axis", list(TABLE_7_1))
def test_findings_hold_on_the_thesis_own_numbers(axis):
    """Each finding test, applied to the thesis's transcribed numbers, confirms the claim the
    thesis makes from them (the tests encode the claims faithfully)."""
    from elsa_hitl.campaign.ablation import judge_findings, thesis_metrics
    from elsa_hitl.campaign.thesis_numbers import BASELINE_VALUES

    verdicts = judge_findings(axis, BASELINE_VALUES[axis], *thesis_metrics(axis))
    assert verdicts
    for claim, evidence in verdicts:
        assert evidence is not None and evidence[1], (claim, evidence)


def test_findings_reject_contrary_metrics():
    from elsa_hitl.campaign.ablation import judge_findings

    base = {
        "S11": 30.0,
        "cv_overfit_ratio": 1.8,
        "bellman_rmse": 1.0,
        "sensitivity_p95": 10.0,
        "saturated_at_least_one": 0.7,
        "S_aa_d_plant": 0.6,
        "S_aa_theta_trig": 2.9,
        "S_aa_tau_lim": 0.6,
    }
    # S[1,1] falling with the horizon: no bias absorption
    gamma = judge_findings(
        "gamma", 0.9, base, [(0.8, {**base, "S11": 40.0}), (0.95, {**base, "S11": 20.0})]
    )
    assert gamma[0][1] is not None and not gamma[0][1][1]
    # a 5 % change of the sensitivity at lambda_reg = 1e-3: not inactive
    reg = judge_findings(
        "lambda_reg", 0.0, base, [(1e-3, {**base, "sensitivity_p95": 10.5}), (10.0, base)]
    )
    assert not reg[0][1][1] and "sensitivity_p95" in reg[0][1][0]
    # curvature kept at lambda_h = 1
    lh = judge_findings("lambda_h", 0.5, base, [(1.0, {**base, "S_aa_tau_lim": 0.5})])
    assert not lh[0][1][1]
    # overfit rising toward comfort
    al = judge_findings(
        "alpha",
        0.5,
        base,
        [(0.0, {**base, "cv_overfit_ratio": 1.5}), (1.0, {**base, "cv_overfit_ratio": 2.0})],
    )
    assert not al[0][1][1]
    # a missing variant is "not tested", not a verdict
    assert judge_findings("R_a_per_dim_scale", "1,1,1", base, [])[0][1] is None


def test_axis_comparison_puts_thesis_beside_run():
    from types import SimpleNamespace

    from elsa_hitl.campaign.ablation import axis_comparison

    def metrics(sat, s11):
        return SimpleNamespace(
            metrics={"saturated_at_least_one": sat, "S11": s11, "S_aa_diagonal": [0.1, 0.2, 0.3]}
        )

    model = SimpleNamespace(config=OPIConfig())
    run = {
        "baseline": (model, metrics(0.5, 10.0)),
        "variants": [
            ("gamma=0.95", 0.95, model, metrics(0.6, 12.0)),
            ("gamma=0.7", 0.7, model, metrics(0.4, 9.0)),
        ],
    }
    t = axis_comparison("gamma", run)
    assert t.loc["S[1,1] (bias)", ("gamma=0.95", "thesis")] == 80.65
    assert t.loc["S[1,1] (bias)", ("gamma=0.95", "this run")] == 12.0
    assert t.loc["sat. >= 1 dim [%]", ("baseline", "thesis")] == pytest.approx(69.7)
    assert t.loc["sat. >= 1 dim [%]", ("baseline", "this run")] == pytest.approx(50.0)
    assert t.loc["S_aa[tau_lim]", ("baseline", "this run")] == 0.3
    assert t[("gamma=0.7", "thesis")].isna().all()  # not a value the thesis tested


def test_format_axis_table_units():
    import pandas as pd

    from elsa_hitl.campaign.ablation import format_axis_table

    t = pd.DataFrame(
        {"baseline": [69.7123, 13.87123, 1.0, float("nan")]},
        index=[
            "sat. >= 1 dim [%]",
            "sens. p95",
            "evaluation solves at reduced accuracy",
            "S[1,1] (bias)",
        ],
    )
    assert list(format_axis_table(t)["baseline"]) == ["69.7", "13.87", "1", "-"]
