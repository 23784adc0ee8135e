"""Failure checks (learn/validate/failure.py): each check on a hand-built case it must flag and
one it must not, and the landed baseline of the default run when its data are present."""

from pathlib import Path

import numpy as np
import pytest

from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import OPIModel, train
from elsa_hitl.learn.transitions import TransitionSet, load_transition_set
from elsa_hitl.learn.validate import ValidationSettings, failure_checks
from elsa_hitl.learn.validate.actions import action_distribution
from elsa_hitl.learn.validate.failure import (
    block_dynamics,
    bootstrap_ensemble,
    bootstrap_resamples,
    curvature,
    greedy_support,
    oscillation,
)
from tests.conftest import ROOT
from tests.learn.synthetic import interior_set, model_with, random_set

SETTINGS = ValidationSettings()
HALF = np.array([0.25, 4.0, 25.0])  # action_scale: half of each Table 5.2 range
MID = np.array([0.25, 7.0, 35.0])  # the middle of each Table 5.2 range


def saa_model(Saa, linear=(0.0, 0.0, 0.0)):
    """S with the given S_aa block and a constant linear term S_a1 (normalised units)."""
    S = np.zeros((10, 10))
    S[7:, 7:] = Saa
    S[7:, 0] = S[0, 7:] = linear
    return model_with(S, c_shift=10.0)


def linear_world(rng, n_blocks=20, per_block=4):
    """Blocks at random interior parameters whose states are exactly the normalised
    deviation from the middle of the ranges, s_1..3 = (p - MID) / HALF (others 0)."""
    params = np.array([0.1, 4.0, 20.0]) + np.array([0.3, 6.0, 30.0]) * rng.random((n_blocks, 3))
    states = []
    for p in params:
        s = np.zeros((per_block, 6))
        s[:, :3] = (p - MID) / HALF
        states.append(s)
    return TransitionSet(
        states,
        params,
        np.zeros(n_blocks),
        np.zeros(n_blocks),
        np.array([(k, k + 1) for k in range(n_blocks - 1)]),
        np.array(["P"] * n_blocks),
        np.arange(n_blocks),
    )


def feedback_model(gain):
    """S_aa = I and S_as = gain [I_3, 0]: the greedy step (interior) on the linear world is
    a_tilde = -gain (p_tilde - MID_tilde), a contraction for gain < 1 and an overshoot that
    grows until the bounds for gain > 2."""
    S = np.zeros((10, 10))
    S[7:, 7:] = np.eye(3)
    for i in range(3):
        S[7 + i, 1 + i] = S[1 + i, 7 + i] = gain
    return model_with(S, c_shift=10.0)


# --- 1. curvature at the SDP floor ---------------------------------------------------------


def test_floored_direction_is_flagged_and_named():
    v = np.array([0.97, -0.18, -0.13])
    v /= np.linalg.norm(v)
    Saa = 1e-6 * np.outer(v, v) + 0.5 * (np.eye(3) - np.outer(v, v))
    c = curvature(saa_model(Saa), SETTINGS)
    assert c.flagged and c.lambda_min == pytest.approx(1e-6, rel=1e-6)
    assert c.direction == "d_plant" and np.allclose(c.eigenvector, v, atol=1e-9)
    m = c.metrics()
    assert m["failure_curvature_floor_ratio"] == pytest.approx(1.0, rel=1e-6)
    assert m["failure_curvature_condition"] == pytest.approx(5e5, rel=1e-6)


def test_well_conditioned_saa_is_not_flagged():
    c = curvature(saa_model(np.diag([0.2, 0.7, 1.1])), SETTINGS)
    assert not c.flagged and c.lambda_min == pytest.approx(0.2)
    assert c.direction == "d_plant"
    # just above the threshold (10 sdp_eps) passes, just below it flags
    assert not curvature(saa_model(np.diag([1.01e-5, 1, 1])), SETTINGS).flagged
    assert curvature(saa_model(np.diag([0.99e-5, 1, 1])), SETTINGS).flagged


# --- 2. greedy next parameters off the data's support --------------------------------------


def test_greedy_map_leaving_the_visited_range_is_flagged():
    """S_a1 pushes d_plant down hard: every state goes to d_plant = 0, below every block of
    the interior data (d_plant >= 0.1)."""
    data = interior_set(np.random.default_rng(4), n_blocks=8)
    model = saa_model(np.eye(3), linear=(10.0, 0.0, 0.0))
    acts = action_distribution(model, data, SETTINGS.saturation_tol)
    sup = greedy_support(model, data, acts, SETTINGS)
    assert sup.flagged and sup.share_outside == 1.0
    assert np.allclose(sup.next_params[:, 0], 0.0)
    m = sup.metrics()
    assert m["failure_support_outside_d_plant"] == 1.0
    assert m["failure_support_outside_theta_trig"] == 0.0
    assert m["failure_support_distance_median"] > 0.5


def test_greedy_map_inside_the_visited_range_is_not_flagged():
    """No linear term: the greedy step is zero, the next parameters are the block's own."""
    data = interior_set(np.random.default_rng(4), n_blocks=8)
    model = saa_model(np.eye(3))
    acts = action_distribution(model, data, SETTINGS.saturation_tol)
    sup = greedy_support(model, data, acts, SETTINGS)
    assert not sup.flagged and sup.share_outside == 0.0
    assert np.allclose(sup.distance, 0.0)
    assert sup.metrics()["failure_support_action_outside"] == 0.0


# --- 3. bootstrap ensemble disagreement ----------------------------------------------------


def test_bootstrap_resamples_are_seeded_with_replacement():
    a, b = bootstrap_resamples(30, 5, 7), bootstrap_resamples(30, 5, 7)
    assert np.array_equal(a, b) and a.shape == (5, 30)
    assert a.min() >= 0 and a.max() < 30
    assert any(len(np.unique(r)) < 30 for r in a)  # with replacement
    assert not np.array_equal(a, bootstrap_resamples(30, 5, 8))
    with pytest.raises(ValueError, match="bootstrap_resamples"):
        bootstrap_resamples(30, 1, 7)


def signal_set(rng, n_blocks=80, per_block=6):
    """The next block's state is its parameters' deviation from a fixed optimum p* (through
    a fixed 6 x 3 map, small noise), so the cost of an update has one clear minimum."""
    G = rng.normal(size=(6, 3))
    p_star = np.array([0.3, 8.0, 45.0])
    params = np.array([0.0, 3.0, 10.0]) + np.array([0.5, 8.0, 50.0]) * rng.random((n_blocks, 3))
    states = [
        ((p - p_star) / HALF) @ G.T * 10.0 + 0.05 * rng.normal(size=(per_block, 6)) for p in params
    ]
    return TransitionSet(
        states,
        params,
        np.zeros(n_blocks),
        np.zeros(n_blocks),
        np.array([(k, k + 1) for k in range(n_blocks - 1)]),
        np.array(["P"] * n_blocks),
        np.arange(n_blocks),
    )


def test_ensemble_agrees_on_data_with_a_clear_optimum():
    data = signal_set(np.random.default_rng(0))
    config = OPIConfig(lambda_h=0.0, n_iterations=4)
    settings = ValidationSettings(bootstrap_resamples=6, seed=2)
    ens = bootstrap_ensemble(train(data, config), data, settings)
    assert ens.actions.shape == (6, sum(len(s) for s in data.states), 3)
    assert not ens.flagged and ens.median_width.max() < 0.1
    assert ens.metrics()["failure_bootstrap_resamples"] == 6


def test_ensemble_disagrees_on_data_without_signal():
    """Random states and ratings, and no action cost that would pin the answer at zero."""
    data = random_set(np.random.default_rng(1), n_blocks=40, per_block=(4, 7))
    config = OPIConfig(n_iterations=4, R_a_per_dim_scale=(0.0, 0.0, 0.0))
    settings = ValidationSettings(bootstrap_resamples=6, seed=2)
    ens = bootstrap_ensemble(train(data, config), data, settings)
    assert ens.flagged and ens.median_width.max() > settings.bootstrap_width


# --- 4. oscillation of the greedy map on the data's dynamics -------------------------------


def test_block_dynamics_recovers_a_linear_world():
    data = linear_world(np.random.default_rng(3))
    W = block_dynamics(data, HALF)
    X = np.column_stack([np.ones(len(data.params)), data.params / HALF])
    assert np.allclose(X @ W, np.stack([s.mean(axis=0) for s in data.states]), atol=1e-10)


def test_greedy_map_flipping_between_bounds_is_flagged():
    data = linear_world(np.random.default_rng(3))
    osc = oscillation(feedback_model(4.0), data, SETTINGS)
    assert osc.flagged and osc.reversal_share.min() > 0.8
    assert not osc.settled.any()
    late = osc.path[:, -3:, 0]  # d_plant flips between its bounds 0 and 0.5
    assert np.all(np.isin(np.round(late, 12), [0.0, 0.5]))
    assert np.all(late[:, 1] != late[:, 2])
    assert osc.metrics()["failure_oscillation_reversals"] > 0.8


def test_greedy_map_converging_is_not_flagged():
    data = linear_world(np.random.default_rng(3))
    osc = oscillation(feedback_model(0.5), data, SETTINGS)
    assert not osc.flagged and osc.reversal_share.max() == 0.0
    assert osc.settled.all()
    assert np.allclose(osc.path[:, -1], MID, atol=1e-2 * HALF)
    assert osc.path.shape == (len(data.params), SETTINGS.oscillation_steps + 1, 3)


# --- all four, and the landed baseline -----------------------------------------------------


def test_failure_checks_collects_flags_in_order():
    data = linear_world(np.random.default_rng(3))
    S = feedback_model(4.0).S.copy()
    S[7, 7] = 1e-6  # floored d_plant curvature as well
    checks = failure_checks(model_with(S, c_shift=10.0), data, SETTINGS, bootstrap=False)
    assert checks.bootstrap is None
    assert checks.flagged == ["curvature", "support", "oscillation"]
    m = checks.metrics()
    assert m["failure_flags"] == len(m["failure_flagged"]) and "curvature" in m["failure_flagged"]
    assert not any(k.startswith("failure_bootstrap") for k in m)
    good = failure_checks(feedback_model(0.5), data, SETTINGS, bootstrap=False)
    assert good.flagged == [] and good.metrics()["failure_flags"] == 0


LANDED = ROOT / "data"


@pytest.mark.skipif(
    not (LANDED / "models" / "baseline" / "model.json").exists()
    or not (LANDED / "transitions" / "transitions.csv").exists(),
    reason="the default run's baseline model and transitions are not in this checkout's data/",
)
def test_landed_baseline_is_flagged_by_curvature_support_and_oscillation():
    assert_landed_baseline_flagged(LANDED)


def assert_landed_baseline_flagged(base: Path) -> None:
    """The default run's baseline: S_aa floored along d_plant, greedy d_plant below every
    block of the data, d_plant flipping between its bounds on the data's dynamics."""
    model = OPIModel.load(base / "models" / "baseline")
    data = load_transition_set(base / "transitions")
    checks = failure_checks(model, data, SETTINGS, bootstrap=False)
    assert {"curvature", "support", "oscillation"} <= set(checks.flagged)
    assert checks.curvature.direction == "d_plant"
    assert checks.support.outside[:, 0].mean() > 0.5
    assert checks.oscillation.reversal_share[0] > 0.5


def test_failure_table_reads_the_metrics_and_states_each_verdict():
    from elsa_hitl.learn.validate.failure import failure_table

    settings = ValidationSettings()
    metrics = {
        "failure_curvature_lambda_min": 1.004e-6,
        "failure_curvature_floor_ratio": 1.004,
        "failure_curvature_direction": "d_plant",
        "failure_curvature_flagged": True,
        "failure_oscillation_reversals": 0.0,
        "failure_oscillation_settled": 1.0,
        "failure_oscillation_flagged": False,
    }
    table = failure_table(metrics, settings)
    assert list(table["check"]) == ["curvature of S_aa", "oscillation of the greedy map"]
    assert list(table["flagged"]) == ["yes", "no"]
    assert "1 x sdp_eps, along d_plant" in table["this model"].iloc[0]
    assert "100 % of runs settle" in table["this model"].iloc[1]
