import itertools

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from elsa_hitl.device import (
    TABLE_5_2,
    clean_cycles,
    fsm_heel_strike_indices,
    fsm_heel_strikes,
)


def test_table_5_2_bounds():
    assert TABLE_5_2.lower.tolist() == [0.0, 3.0, 10.0]
    assert TABLE_5_2.upper.tolist() == [0.5, 11.0, 60.0]
    assert np.allclose(TABLE_5_2.half_range, [0.25, 4.0, 25.0])  # design decision 2


params = st.tuples(st.floats(0.0, 0.5), st.floats(3.0, 11.0), st.floats(10.0, 60.0))
actions = st.tuples(st.floats(-1, 1), st.floats(-10, 10), st.floats(-60, 60))


@given(params, actions)
def test_clip_update_is_admissible_and_matches_action_box(p, a):
    p = np.array(p)
    nxt = TABLE_5_2.clip_update(p, np.array(a))
    assert not TABLE_5_2.violations(nxt).any()
    lo, hi = TABLE_5_2.action_box(p)
    realised = nxt - p
    assert np.all(realised >= lo - 1e-12) and np.all(realised <= hi + 1e-12)  # Eq. 5.4
    inside = (np.array(a) >= lo) & (np.array(a) <= hi)
    assert np.allclose(realised[inside], np.array(a)[inside])  # clip is a no-op inside the box


def test_violations_flags_nan_and_out_of_range():
    v = TABLE_5_2.violations([[0.6, 5.0, np.nan], [0.1, 2.0, 30.0]])
    assert v.tolist() == [[True, False, True], [False, True, False]]


# --- state channel: heel strikes and clean cycles --------------------------------------------


def _fsm(*phases):
    """A state channel from (state, n_samples) runs."""
    return np.concatenate([np.full(n, s, dtype=float) for s, n in phases])


def test_fsm_heel_strike_indices_are_the_swing_to_early_stance_samples():
    fsm = _fsm((0, 3), (1, 2), (2, 2), (3, 2), (0, 3), (1, 2), (2, 1), (0, 2))
    # swing -> early stance at samples 3 and 12; 3 -> 0, 2 -> 0, 1 -> 2 are not heel strikes
    assert fsm_heel_strike_indices(fsm).tolist() == [3, 12]


def test_fsm_heel_strike_indices_ignore_starts_and_other_transitions():
    assert fsm_heel_strike_indices(_fsm((1, 4), (2, 2))).size == 0  # starts in stance
    assert fsm_heel_strike_indices(np.array([2.0, 1.0, 3.0, 1.0])).size == 0  # not from swing
    assert fsm_heel_strike_indices(np.array([0.0, 2.0, 0.0, 3.0, 0.0, 1.0])).tolist() == [5]
    assert fsm_heel_strike_indices(np.array([], dtype=float)).size == 0


def test_nan_is_never_a_transition():
    fsm = np.array([0, np.nan, 1, 1, 0, 0, 1, np.nan, 0, 1], dtype=float)
    # 0 -> NaN -> 1 is no heel strike (the dropout hides it); 0 -> 1 at 6 and 9 are
    assert fsm_heel_strike_indices(fsm).tolist() == [6, 9]
    t = np.arange(fsm.size) * 0.5
    assert fsm_heel_strikes(t, fsm).tolist() == [3.0, 4.5]


def test_fsm_heel_strikes_are_the_times_of_the_indices():
    fsm = np.tile(_fsm((0, 4), (1, 3), (2, 3), (3, 2)), 3)  # 12-sample cycles
    t = 10.0 + np.arange(fsm.size) / 500.0
    hs = fsm_heel_strikes(t, fsm)
    assert np.allclose(hs, 10.0 + np.array([4, 16, 28]) / 500.0)
    assert hs.dtype == np.float64


def _walk(strides_samples, rate=100.0):
    """Cycles that start with a heel strike (1), stance (1, 2, 3) then swing (0): a trailing
    swing before the first cycle so the first heel strike is seen. Returns t, fsm, heel-strike
    sample indices."""
    parts = [np.zeros(5)]
    hs = []
    n = 5
    for m in strides_samples:
        st = int(0.6 * m)
        hs.append(n)
        third = st // 3
        parts.append(np.r_[np.ones(third), np.full(third, 2.0), np.full(st - 2 * third, 3.0)])
        parts.append(np.zeros(m - st))
        n += m
    parts.append(np.ones(3))  # a last heel strike closes the last cycle
    hs.append(n)
    fsm = np.concatenate(parts)
    return np.arange(fsm.size) / rate, fsm, hs


def test_clean_cycles_are_heel_strike_to_heel_strike():
    t, fsm, hs = _walk([100, 104, 98, 102])
    sig = np.column_stack([np.sin(t), t, fsm])
    got = clean_cycles(t, fsm, sig)
    assert got == list(itertools.pairwise(hs))


def test_clean_cycles_exclude_a_stride_outside_the_tolerance():
    t, fsm, hs = _walk([100, 100, 140, 100, 100])  # median 100; 140 is 40 % off
    sig = fsm[:, None]
    got = clean_cycles(t, fsm, sig, rel_tolerance=0.3)
    assert (hs[2], hs[3]) not in got
    assert len(got) == 4
    # a looser tolerance keeps it, even one just above the 40 % deviation
    assert (hs[2], hs[3]) in clean_cycles(t, fsm, sig, rel_tolerance=0.5)
    assert (hs[2], hs[3]) in clean_cycles(t, fsm, sig, rel_tolerance=0.4 + 1e-9)
    t2, fsm2, hs2 = _walk([100, 100, 69, 100])  # 31 % short
    assert (hs2[2], hs2[3]) not in clean_cycles(t2, fsm2, fsm2[:, None])


def test_clean_cycles_exclude_a_cycle_with_an_empty_sample():
    t, fsm, hs = _walk([100, 100, 100, 100])
    sig = np.column_stack([np.cos(t), np.ones_like(t)])
    sig[hs[1] + 30, 1] = np.nan  # inside the second cycle only
    got = clean_cycles(t, fsm, sig)
    assert got == [(hs[0], hs[1]), (hs[2], hs[3]), (hs[3], hs[4])]
    sig2 = np.ones((t.size, 1))
    sig2[hs[2]] = np.nan  # the third cycle's first sample: that cycle goes, not the second
    assert (hs[1], hs[2]) in clean_cycles(t, fsm, sig2)
    assert (hs[2], hs[3]) not in clean_cycles(t, fsm, sig2)


def test_clean_cycles_need_two_heel_strikes():
    t = np.arange(50) / 100.0
    fsm = _fsm((0, 10), (1, 40))
    assert clean_cycles(t, fsm, fsm[:, None]) == []
    assert clean_cycles(t, np.zeros(50), np.zeros((50, 1))) == []
