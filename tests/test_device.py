import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from elsa_hitl.device import TABLE_5_2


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
