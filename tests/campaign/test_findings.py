"""The per-axis findings (Sections 8.2-8.3, Appendices D-G): each test confirms the thesis's
claim on the thesis's own numbers and rejects contrary metrics."""

import pytest

from elsa_hitl.campaign.axes import AXES, get_axis


@pytest.mark.parametrize("axis", AXES, ids=[a.name for a in AXES])
def test_findings_hold_on_the_thesis_own_numbers(axis):
    """Each finding test, applied to the thesis's transcribed numbers, confirms the claim the
    thesis makes from them (the tests encode the claims faithfully)."""
    verdicts = axis.judge(axis.thesis_baseline, *axis.thesis_metrics())
    assert verdicts
    for claim, evidence in verdicts:
        assert evidence is not None and evidence[1], (claim, evidence)


def test_findings_reject_contrary_metrics():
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
    gamma = get_axis("gamma").judge(
        0.9, base, [(0.8, {**base, "S11": 40.0}), (0.95, {**base, "S11": 20.0})]
    )
    assert gamma[0][1] is not None and not gamma[0][1][1]
    # a 5 % change of the sensitivity at lambda_reg = 1e-3: not inactive
    reg = get_axis("lambda_reg").judge(
        0.0, base, [(1e-3, {**base, "sensitivity_p95": 10.5}), (10.0, base)]
    )
    assert not reg[0][1][1] and "sensitivity_p95" in reg[0][1][0]
    # curvature kept at lambda_h = 1
    lh = get_axis("lambda_h").judge(0.5, base, [(1.0, {**base, "S_aa_tau_lim": 0.5})])
    assert not lh[0][1][1]
    # overfit rising toward comfort
    al = get_axis("alpha").judge(
        0.5,
        base,
        [(0.0, {**base, "cv_overfit_ratio": 1.5}), (1.0, {**base, "cv_overfit_ratio": 2.0})],
    )
    assert not al[0][1][1]
    # a missing variant is "not tested", not a verdict
    assert get_axis("R_a_per_dim_scale").judge("1,1,1", base, [])[0][1] is None


def test_the_bias_absorption_verdict_tests_the_magnitude_not_only_the_correlation():
    """This run's S[1,1] rises with the horizon (r > 0.99 over four points) but only x1.23
    from 0.8 to 0.95, where 1/(1 - gamma) and the thesis's S[1,1] quadruple: not "yes"."""
    gamma = get_axis("gamma")
    ours = [(0.8, {"S11": 11.17}), (0.85, {"S11": 11.8}), (0.95, {"S11": 13.78})]
    text, holds = gamma.judge(0.9, {"S11": 12.4}, ours)[0][1]
    assert holds is False and "x1.23" in text and "x4.00" in text
    proportional = [(g, {"S11": 3.0 / (1 - g)}) for g in (0.8, 0.85, 0.95)]
    assert gamma.judge(0.9, {"S11": 30.0}, proportional)[0][1][1] is True


def test_a_saturation_gain_cannot_be_seen_at_the_ceiling():
    """F.1 under 100 % -> 100 % saturation is "not testable here", not "yes"; a real gain with
    a worse sensitivity holds; no gain does not."""
    weights = get_axis("feature_weights")
    base = {"saturated_at_least_one": 1.0, "sensitivity_p95": 2.0}

    found = weights.judge(
        "uniform",
        base,
        [("inverse_variance", {"saturated_at_least_one": 1.0, "sensitivity_p95": 3.0})],
    )
    ceiling = next(ev for c, ev in found if c.startswith("inverse-variance"))
    assert ceiling[1] is None and "ceiling" in ceiling[0]
    found = weights.judge(
        "uniform",
        {"saturated_at_least_one": 0.7, "sensitivity_p95": 2.0},
        [("inverse_variance", {"saturated_at_least_one": 0.68, "sensitivity_p95": 3.0})],
    )
    assert next(ev for c, ev in found if c.startswith("inverse-variance"))[1] is True
    found = weights.judge(
        "uniform",
        {"saturated_at_least_one": 0.7, "sensitivity_p95": 2.0},
        [("inverse_variance", {"saturated_at_least_one": 0.7, "sensitivity_p95": 3.0})],
    )
    assert next(ev for c, ev in found if c.startswith("inverse-variance"))[1] is False
