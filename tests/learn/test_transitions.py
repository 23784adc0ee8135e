"""States, real transitions and the all-to-all set (Eqs. 5.2, 5.3, 7.1) on hand-made tables."""

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.learn.transitions import (
    STATE_COLUMNS,
    build_transition_set,
    cycle_states,
    load_transition_set,
    save_transitions,
    states_per_block,
)


def states_table(counts):
    """counts[(participant, block)] valid cycles; state s1 = 10 * block + cycle, others 0."""
    rows = []
    for (p, b), n in counts.items():
        for c in range(n):
            rows.append({"participant": p, "block": b, "cycle": c, "s1": 10.0 * b + c})
    out = pd.DataFrame(rows)
    for col in STATE_COLUMNS[1:]:
        out[col] = 0.0
    return out


def blocks_table(participant, params, comfort, assistance):
    return pd.DataFrame(
        {
            "participant": participant,
            "block": np.arange(len(params)),
            "d_plant": [p[0] for p in params],
            "theta_trig": [p[1] for p in params],
            "tau_lim": [p[2] for p in params],
            "comfort": comfort,
            "assistance": assistance,
        }
    )


PARAMS = [(0.1, 5.0, 20.0), (0.3, 4.0, 35.0), (0.2, 8.0, 30.0)]


def test_three_blocks_give_two_transitions_with_their_actions_and_z_scores():
    blocks = blocks_table("P", PARAMS, [2, 4, 6], [5, 5, np.nan])
    data = build_transition_set(states_table({("P", 0): 2, ("P", 1): 1, ("P", 2): 3}), blocks)
    assert data.pairs.tolist() == [[0, 1], [1, 2]]
    # a_k = p_{k+1} - p_k (Eq. 5.3)
    assert np.allclose(data.actions, [[0.2, -1.0, 15.0], [-0.1, 4.0, -5.0]])
    # Eq. 7.1: 2 x 1 + 1 x 3 pseudo-transitions
    assert data.n_pseudo == 5
    assert [s[:, 0].tolist() for s in data.states] == [[0.0, 1.0], [10.0], [20.0, 21.0, 22.0]]
    # comfort 2, 4, 6: mean 4, population sd sqrt(8 / 3)
    assert data.comfort_z == pytest.approx(np.array([-2.0, 0.0, 2.0]) / np.sqrt(8 / 3))
    # assistance 5, 5 and one unrated: sd 0 gives zeros, the unrated stays NaN
    assert data.assistance_z[:2].tolist() == [0.0, 0.0] and np.isnan(data.assistance_z[2])


def test_no_transition_across_a_dropped_block_or_between_participants():
    blocks = pd.concat(
        [
            blocks_table("P", PARAMS, [1, 2, 3], [1, 2, 3]),
            blocks_table("Q", PARAMS[:2], [1, 2], [1, 2]),
        ],
        ignore_index=True,
    )
    # P's block 1 has no valid cycle: blocks 0 and 2 are kept but are not consecutive
    counts = {("P", 0): 1, ("P", 2): 2, ("Q", 0): 1, ("Q", 1): 1}
    data = build_transition_set(states_table(counts), blocks)
    assert list(zip(data.participant, data.block, strict=True)) == [
        ("P", 0),
        ("P", 2),
        ("Q", 0),
        ("Q", 1),
    ]
    assert data.pairs.tolist() == [[2, 3]]  # only Q 0 -> 1
    # ratings are z-scored per participant over the kept blocks: P's (1, 3) -> (-1, 1)
    assert data.comfort_z.tolist() == [-1.0, 1.0, -1.0, 1.0]
    sub = data.subset(np.array([0]))
    assert sub.pairs.tolist() == [[2, 3]] and sub.states is data.states


def test_cycle_states_subtract_the_participants_reference():
    cycles = pd.DataFrame(
        {
            "participant": ["P", "P", "P"],
            "block": [0, 0, 1],
            "cycle": [0, 1, 0],
            "valid": [True, False, True],
            **{f"f{i + 1}": [float(i), 100.0, float(2 * i)] for i in range(6)},
        }
    )
    refs = pd.DataFrame(
        {"participant": "P", "feature": [f"f{i + 1}" for i in range(6)], "value": 1.0}
    )
    s = cycle_states(cycles, refs)
    assert s[["block", "cycle"]].values.tolist() == [[0, 0], [1, 0]]  # the invalid cycle dropped
    assert s[list(STATE_COLUMNS)].values.tolist() == [
        [-1.0, 0.0, 1.0, 2.0, 3.0, 4.0],
        [-1.0, 1.0, 3.0, 5.0, 7.0, 9.0],
    ]
    with pytest.raises(ValueError, match=r"no reference for participant\(s\) \['P'\]"):
        cycle_states(cycles, refs.assign(participant="Q"))


def test_saved_transitions_load_back_identically(tmp_path):
    states = states_table({("P", 0): 2, ("P", 1): 1, ("P", 2): 3})
    data = build_transition_set(states, blocks_table("P", PARAMS, [2, 4, 6], [1, 5, 3]))
    table = save_transitions(
        tmp_path, states, blocks_table("P", PARAMS, [2, 4, 6], [1, 5, 3]), data
    )
    assert table["n_pseudo"].tolist() == [2, 3]
    again = load_transition_set(tmp_path)
    assert again.pairs.tolist() == data.pairs.tolist()
    assert all(np.array_equal(a, b) for a, b in zip(again.states, data.states, strict=True))
    assert np.array_equal(again.params, data.params)
    assert np.array_equal(again.comfort_z, data.comfort_z)


def test_states_per_block_is_the_groupby_bit_for_bit_and_layout():
    """The one-sort split equals pandas' groupby: the same keys in the same order, the same
    rows in table order within a block, and the same memory layout (so that every reduction
    over a block adds in the same order); an empty table has no blocks."""
    rng = np.random.default_rng(3)
    n = 400
    states = pd.DataFrame(
        {
            "participant": rng.choice(["P02", "P01", "VP01"], n),
            "block": rng.integers(0, 9, n),
            "cycle": np.arange(n),
            **{c: rng.normal(size=n) for c in STATE_COLUMNS},
        }
    )
    expected = {
        k: g[list(STATE_COLUMNS)].to_numpy(float)
        for k, g in states.groupby(["participant", "block"])
    }
    got = states_per_block(states)
    assert list(got) == list(expected)
    for key, rows in expected.items():
        assert np.array_equal(got[key], rows)
        assert got[key].strides == rows.strides
    assert states_per_block(states.iloc[:0]) == {}
