"""The book's figure style (figures/style.py)."""

from __future__ import annotations

import matplotlib as mpl
from matplotlib.colors import is_color_like, to_hex

from elsa_hitl.device import FSM_STATES, TUNED_PARAMETERS
from elsa_hitl.figures import style


def test_every_parameter_rating_and_state_has_a_distinct_colour():
    assert tuple(style.PARAM_COLORS) == TUNED_PARAMETERS
    assert set(style.RATING_COLORS) == {"comfort", "assistance"}
    assert tuple(style.FSM_COLORS) == FSM_STATES
    for table in (style.PARAM_COLORS, style.RATING_COLORS, style.FSM_COLORS):
        assert all(is_color_like(c) for c in table.values())
        assert len({to_hex(c) for c in table.values()}) == len(table)
    assert is_color_like(style.HEALTHY_COLOR) and is_color_like(style.SIM_COLOR)


def test_fsm_labels_are_the_contract_names():
    # design.md: 0 swing, 1 early stance / plantarflexion, 2 rollover, 3 push-off
    assert style.FSM_LABELS == {0: "swing", 1: "early stance", 2: "rollover", 3: "push-off"}


def _plain(value):
    return list(value) if isinstance(value, (tuple, list)) else value


def test_apply_style_sets_every_key_and_only_those():
    outside = mpl.rcParams["axes.spines.top"]
    with mpl.rc_context():
        mpl.rcdefaults()
        before = dict(mpl.rcParams)
        style.apply_style()
        after = dict(mpl.rcParams)
        assert {k for k in after if after[k] != before[k]} <= set(style.STYLE)
        for key, value in style.STYLE.items():
            got = _plain(after[key])
            assert got in (_plain(value), [value]), key  # font.family is stored as a list
    assert mpl.rcParams["axes.spines.top"] == outside  # the context restored what was there


def test_style_makes_svg_output_deterministic():
    assert style.STYLE["svg.hashsalt"]  # fixed ids in SVG output (no random hash salt)
    assert style.STYLE["savefig.dpi"] == style.STYLE["figure.dpi"]
