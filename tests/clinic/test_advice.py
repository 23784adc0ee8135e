"""The recommendation: bounded, with its interval and the warnings that must fire."""

import dataclasses
import json

import jsonschema
import numpy as np
import pandas as pd
import pytest

from elsa_hitl.clinic import AdviceSettings, Coverage, Ensemble, advise, session_block
from elsa_hitl.clinic.advice import RECORD_SCHEMA
from elsa_hitl.device import TABLE_5_2
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import load_transition_set


@pytest.fixture(scope="module")
def setup(mini_project):
    root, _ = mini_project
    model = OPIModel.load(root / "data/models/default_opi")
    coverage = Coverage.of(load_transition_set(root / "data/transitions"),
                           model.normalisers.action_scale)  # fmt: skip
    ensemble = Ensemble.load(root / "data/clinic")
    # a block of the training data, with the pipeline's references: its mean state is a
    # convex combination of training states, so it lies inside their hull
    refs = pd.read_csv(root / "data/references/references.csv")
    last = int(load_transition_set(root / "data/transitions").block[-1])
    session = session_block(root / "data/raw/VP09", last, references=refs)
    return session, model, coverage, ensemble


def test_recommendation_stays_in_the_box_and_its_interval_is_the_ensembles(setup):
    session, model, coverage, ensemble = setup
    advice = advise(session, model, coverage, ensemble)
    nxt = advice.next_parameters
    assert np.all(nxt >= TABLE_5_2.lower) and np.all(nxt <= TABLE_5_2.upper)
    np.testing.assert_allclose(advice.update, model.recommend(session.state, session.parameters))
    members = session.parameters + ensemble.updates(session.state, session.parameters)
    np.testing.assert_allclose(advice.interval, np.quantile(members, [0.05, 0.95], axis=0))
    assert np.all(advice.interval[0] <= advice.interval[1])
    record = json.loads(json.dumps(advice.record()))
    jsonschema.validate(record, RECORD_SCHEMA)


def test_a_training_block_draws_no_coverage_warning_and_a_far_state_does(setup):
    session, model, coverage, ensemble = setup
    assert "coverage" not in advise(session, model, coverage, ensemble).warnings
    far = dataclasses.replace(session, features=session.features + 50 * np.abs(session.state))
    advice = advise(far, model, coverage, ensemble)
    assert "coverage" in advice.warnings and not advice.inside_hull


def test_the_other_warnings_fire_on_their_conditions(setup):
    session, model, coverage, _ = setup
    few = dataclasses.replace(session, n_valid=2, comfort=float("nan"))
    w = advise(few, model, coverage, None, AdviceSettings(support_distance=0.0)).warnings
    assert {"few_cycles", "unrated", "interval", "support"} <= set(w)
    assert "only 2 valid cycles" in w["few_cycles"]
    assert advise(few, model, coverage, None).interval is None


def test_a_block_without_a_state_is_refused(setup):
    session, model, coverage, ensemble = setup
    empty = dataclasses.replace(session, features=np.full(6, np.nan))
    with pytest.raises(ValueError, match="no valid gait cycle"):
        advise(empty, model, coverage, ensemble)


def test_landing_markdown_is_a_table_of_the_three_parameters(setup):
    from elsa_hitl.clinic import landing_markdown

    session, model, coverage, ensemble = setup
    advice = advise(session, model, coverage, ensemble)
    text = landing_markdown(advice, "m")
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    assert len(rows) == 4  # header + d_plant, theta_trig, tau_lim
    assert f"**{advice.next_parameters[1]:.3g}**" in rows[2]
    assert f"{advice.interval[0, 2]:.3g} to {advice.interval[1, 2]:.3g}" in rows[3]


def test_the_record_shows_the_blocks_features_against_the_references(setup):
    session, model, coverage, ensemble = setup
    record = advise(session, model, coverage, ensemble).record()
    ref = session.references.set_index("feature")
    for i, f in enumerate(("f1", "f2", "f3", "f4", "f5", "f6")):
        entry = record["features"][f]
        assert entry["value"] == pytest.approx(session.features[i], rel=1e-12)
        assert entry["reference"] == ref.loc[f, "value"] and entry["unit"] == ref.loc[f, "unit"]
    assert record["cycles"] == {"valid": session.n_valid, "detected": session.n_cycles}
