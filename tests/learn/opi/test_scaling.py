"""Normalisers fitted on the training transitions (Section 6.4, design decision 2)."""

import numpy as np

from elsa_hitl.device import TABLE_5_2
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import fit_normalisers
from elsa_hitl.learn.transitions import TransitionSet


def three_blocks():
    # block 2 is in no transition: its huge state must not enter the scales
    states = [
        np.array([[1.0, -4, 0, 2, 0, 0], [-3.0, 2, 0, 1, 0, 0]]),
        np.array([[2.0, 1, 0, -1, 0, 0]]),
        np.full((1, 6), 100.0),
    ]
    return TransitionSet(
        states=states,
        params=np.array([[0.1, 5, 20], [0.2, 6, 30], [0.3, 7, 40.0]]),
        comfort_z=np.zeros(3),
        assistance_z=np.zeros(3),
        pairs=np.array([[0, 1]]),
        participant=np.array(["P"] * 3),
        block=np.arange(3),
    )


def test_max_abs_scaling_keeps_zero_and_uses_only_transition_states():
    norm = fit_normalisers(three_blocks(), OPIConfig())
    assert norm.state_offset.tolist() == [0.0] * 6
    # max |s_f| over the three states of blocks 0 and 1; constant features keep scale 1
    assert norm.state_scale.tolist() == [3.0, 4.0, 1.0, 2.0, 1.0, 1.0]
    assert np.array_equal(norm.action_scale, TABLE_5_2.half_range)
    assert np.allclose(norm.states([[-3.0, 2, 0, 1, 0, 0]]), [[-1, 0.5, 0, 0.5, 0, 0]])
    assert np.allclose(norm.actions(TABLE_5_2.half_range), 1.0)


def test_minmax_scaling_maps_the_training_range_to_minus_one_one():
    norm = fit_normalisers(three_blocks(), OPIConfig(state_scaling="minmax"))
    # feature 1: range [-3, 2] -> offset -0.5, half range 2.5; feature 2: [-4, 2] -> -1, 3
    assert norm.state_offset[:2].tolist() == [-0.5, -1.0]
    assert norm.state_scale[:2].tolist() == [2.5, 3.0]
    s = norm.states(np.vstack(three_blocks().states[:2]))
    assert np.allclose(s[:, :2].min(axis=0), -1) and np.allclose(s[:, :2].max(axis=0), 1)
