"""Calibrated intervals: the cohort's conformal factors as the clinic applies them."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.clinic import Coverage, SessionBlock, advise, fit_ensemble
from elsa_hitl.clinic.calibration import (
    IntervalCalibration,
    cohort_calibration,
    inflate,
    step_half_width,
    trust_region,
)
from elsa_hitl.clinic.ensemble import predicted_reward
from elsa_hitl.device import TABLE_5_2
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.learn.config import DEFAULT_OPI
from elsa_hitl.learn.opi import train
from tests.learn.synthetic import random_set

HALF = TABLE_5_2.half_range


def calibration(**changes):
    base = IntervalCalibration(
        level=0.9,
        config=DEFAULT_OPI.to_dict(),
        resamples=4,
        parameter_factors=(0.5, 0.0, 2.0),
        parameter_floors=(0.01, 0.5, 1.0),
        objective_factor=1.0,
        objective_floor=0.01,
        queries=100,
        source="a test cohort",
    )
    return dataclasses.replace(base, **changes)


def test_inflate_has_its_known_answer_and_never_crosses_the_centre():
    lo, hi = inflate(np.array([1.0]), np.array([3.0]), 0.5, 1.0)  # hw 1, pad 0.5 (1 + 1)
    assert (lo[0], hi[0]) == (0.0, 4.0)
    lo, hi = inflate(np.array([1.0]), np.array([3.0]), -5.0, 0.0)
    assert lo[0] == hi[0] == 2.0
    lo, hi = inflate(np.array([1.0]), np.array([3.0]), 0.0, 7.0)
    assert (lo[0], hi[0]) == (1.0, 3.0)


def test_calibrated_parameters_are_inflated_then_clipped_to_the_step_region():
    cal = calibration()
    p = np.array([0.25, 10.0, 40.0])
    raw = np.array([[0.20, 9.0, 38.0], [0.30, 11.0, 42.0]])
    out = cal.parameters(raw, p, DEFAULT_OPI)
    lo_r, hi_r = trust_region(p, step_half_width(DEFAULT_OPI), DEFAULT_OPI.bounds)
    for i in range(3):
        lo, hi = inflate(raw[0, i], raw[1, i], cal.parameter_factors[i], cal.parameter_floors[i])
        assert out[0, i] == pytest.approx(max(float(lo), lo_r[0, i]))
        assert out[1, i] == pytest.approx(min(float(hi), hi_r[0, i]))
    # d_plant: hw 0.05 + floor 0.01 -> pad 0.03; theta_trig unchanged (factor 0)
    assert out[:, 0] == pytest.approx([0.17, 0.33])
    np.testing.assert_allclose(out[:, 1], raw[:, 1])
    # tau_lim widened by 2 (2 + 1) = 6 each way, clipped to the trust region
    assert out[1, 2] == pytest.approx(min(48.0, hi_r[0, 2]))
    assert np.all(out[0] >= lo_r[0] - 1e-12) and np.all(out[1] <= hi_r[0] + 1e-12)


def test_a_calibration_applies_only_to_its_configuration_level_and_size():
    cal = calibration()
    assert cal.applies_to(DEFAULT_OPI, 0.9, 4)
    assert not cal.applies_to(DEFAULT_OPI, 0.8, 4)
    assert not cal.applies_to(DEFAULT_OPI, 0.9, 100)
    assert not cal.applies_to(DEFAULT_OPI.replace(gamma=0.5), 0.9, 4)


def test_a_calibration_saves_loads_and_names_a_broken_file(tmp_path):
    cal = calibration(objective_factor=float("inf"))
    cal.save(tmp_path / "calibration.json")
    assert cohort_calibration(tmp_path) == cal
    assert cohort_calibration(tmp_path / "absent") is None
    (tmp_path / "bad.json").write_text(json.dumps({"level": 0.9}))
    with pytest.raises(ValueError, match=r"bad\.json: not an interval calibration"):
        IntervalCalibration.load(tmp_path / "bad.json")


@pytest.fixture(scope="module")
def fitted():
    data = random_set(np.random.default_rng(5), n_blocks=10)
    model = train(data, DEFAULT_OPI)
    ens = fit_ensemble(model, data, 4, seed=11, model_id="abc", progress=False, reward=True)
    return data, model, ens


def test_the_reward_models_predict_the_immediate_reward_of_a_gamma_0_fit(fitted):
    data, model, ens = fitted
    assert len(ens.reward) == 5 and all(m.config.gamma == 0.0 for m in ens.reward)
    np.testing.assert_array_equal(
        ens.reward[0].S, train(data, DEFAULT_OPI.replace(gamma=0.0), ens.reward[0].normalisers).S
    )
    s, p = data.states[3].mean(axis=0), np.asarray(data.params[3], dtype=float)
    nxt = p + model.recommend(s, p)
    stay, point, lo, hi = ens.reward_interval(s, p, nxt, 0.9)
    one = lambda m, to: float(predicted_reward(m, s[None], p[None], to[None])[0])  # noqa: E731
    assert stay == pytest.approx(one(ens.reward[0], p))
    assert point == pytest.approx(one(ens.reward[0], nxt))
    members = [one(m, nxt) for m in ens.reward[1:]]
    assert (lo, hi) == pytest.approx(tuple(np.quantile(members, [0.05, 0.95])))


def test_the_ensemble_keeps_reward_models_and_calibration_through_save(fitted, tmp_path):
    data, _, ens = fitted
    ens = dataclasses.replace(ens, calibration=calibration())
    ens.save(tmp_path / "e")
    back = type(ens).load(tmp_path / "e")
    s, p = data.states[2].mean(axis=0), np.asarray(data.params[2], dtype=float)
    assert back.calibration == ens.calibration
    assert back.reward_interval(s, p, p, 0.9) == ens.reward_interval(s, p, p, 0.9)
    np.testing.assert_array_equal(
        back.parameter_interval(s, p, 0.9), ens.parameter_interval(s, p, 0.9)
    )


def session_of(data, b):
    """A SessionBlock at training block b of a synthetic set (references 0, so f = s)."""
    refs = pd.DataFrame({"feature": list(FEATURES), "value": 0.0, "sd": 1.0, "unit": "-"})
    return SessionBlock(
        folder=Path("synthetic"),
        participant="SYN",
        block=b,
        parameters=np.asarray(data.params[b], dtype=float),
        comfort=5.0,
        assistance=5.0,
        n_cycles=len(data.states[b]),
        n_valid=len(data.states[b]),
        features=data.states[b].mean(axis=0),
        feature_sd=data.states[b].std(axis=0),
        references=refs,
        reference_warnings=(),
    )


def test_advice_applies_the_calibration_and_says_so(fitted):
    data, model, ens = fitted
    cov = Coverage.of(data, model.normalisers.action_scale)
    session = session_of(data, 4)
    raw = advise(session, model, cov, ens)
    assert "calibration" in raw.warnings and raw.calibration is None
    assert "not calibrated" in raw.summary()
    cal = calibration()
    advice = advise(session, model, cov, dataclasses.replace(ens, calibration=cal))
    assert "calibration" not in advice.warnings
    expected = cal.parameters(
        ens.interval(session.state, session.parameters, 0.9), session.parameters, model.config
    )
    np.testing.assert_allclose(advice.interval, expected)
    record = advice.record()
    assert record["interval_calibration"]["source"] == "a test cohort"
    r = record["next_block_reward"]
    lo, hi = cal.objective(*raw.reward[2:])
    assert r["interval"] == pytest.approx([lo, hi]) and r["next"] == pytest.approx(raw.reward[1])
    assert "calibrated on a test cohort" in advice.summary()
