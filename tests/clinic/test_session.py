"""A session's block as the clinic reads it: the same state as the pipeline's."""

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.clinic import session_block
from elsa_hitl.gait.extract import ExtractSettings, extract_participant
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.gait.references import bundled_references, participant_references
from elsa_hitl.rawdata import RawDataError, read_raw


@pytest.fixture(scope="module")
def project(mini_project):
    return mini_project


def test_the_state_of_a_training_block_is_the_pipelines(project):
    """With the pipeline's references, the block-mean state equals the mean of that block's
    cycle states in the training transitions (an independent path: extract_features ->
    build_references -> build_transitions)."""
    root, out = project
    refs = pd.read_csv(root / "data/references/references.csv")
    data = out["build_transitions"].data
    folder = root / "data/raw/VP09"
    for k in (0, len(data.block) - 1):
        session = session_block(folder, int(data.block[k]), ExtractSettings(), refs)
        np.testing.assert_allclose(session.state, data.states[k].mean(axis=0), rtol=1e-12)
        assert session.n_valid == len(data.states[k])
        np.testing.assert_array_equal(session.parameters, data.params[k])


def test_the_default_block_is_the_last_one_walked(project):
    root, _ = project
    session = session_block(root / "data/raw/VP09")
    assert session.block == int(read_raw(root / "data/raw/VP09").blocks["block"].iloc[-1])


def test_a_participant_not_in_the_references_gets_the_bundled_ones_at_the_blocks_stride(project):
    root, _ = project
    folder = root / "data/raw/VP09"
    session = session_block(folder, 3, references=None)
    raw = read_raw(folder, only_blocks=[3])
    cycles = extract_participant(raw, ExtractSettings(), progress=False)
    stride = float(cycles.loc[cycles["valid"], "stride_s"].median())
    expected = participant_references(bundled_references(), stride, 75.0, 1.0)
    np.testing.assert_allclose(
        session.references.set_index("feature").loc[list(FEATURES), "value"],
        expected.set_index("feature").loc[list(FEATURES), "value"],
    )
    valid = cycles[cycles["valid"]][list(FEATURES)].to_numpy(float)
    np.testing.assert_allclose(session.features, valid.mean(axis=0))


def test_a_block_that_does_not_exist_is_named(project):
    root, _ = project
    with pytest.raises(RawDataError, match=r"blocks\.csv: no block 99"):
        session_block(root / "data/raw/VP09", 99)
