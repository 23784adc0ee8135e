"""What a reader of the book sees in a figure (issue 16): whose data it shows (the stamp),
text large enough at the book's width, legends beside the data rather than over it, labels
that do not overprint, math as math, a colourbar for colour, percent for shares, and SVG
output that is sharp, measurable and byte-identical on a rerun."""

from __future__ import annotations

import json
import re

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import PathCollection
from matplotlib.ticker import PercentFormatter

from elsa_hitl.figures import ablation as fa
from elsa_hitl.figures import acquire, opi, style
from elsa_hitl.figures import features as ff
from elsa_hitl.learn.config import OPIConfig
from tests.conftest import load_script
from tests.figures import legibility as L
from tests.figures.handmade import block_table, protocol_blocks
from tests.figures.test_ablation import _run
from tests.figures.test_features import _cycle

SIMULATED = {
    "id": "VP01",
    "mass_kg": 75.0,
    "side": "right",
    "speed_kmh": 1.0,
    "notes": "SIMULATED virtual participant (elsa-hitl virtual_participant), seed 1; not real.",
}
RECORDED = {"id": "LAB03", "mass_kg": 81.0, "side": "left", "speed_kmh": 1.2, "notes": "lab"}


@pytest.fixture(autouse=True)
def _book_style():
    """The notebooks' set-up: the book style and a stamp; afterwards, no stamp again."""
    with plt.rc_context():
        style.apply_style(stamp=style.Stamp("Simulated participant T1 (test)", simulated=True))
        yield
    style.set_stamp(None)


def _write(folder, info):
    folder.mkdir(parents=True)
    (folder / "participant.json").write_text(json.dumps(info))
    return folder / "participant.json"


# --------------------------------------------------------------------------- the stamp


def test_stamp_says_simulated_only_for_simulated_participants(tmp_path):
    sim = style.participant_stamp(_write(tmp_path / "VP01", SIMULATED))
    assert sim.simulated and sim.text.startswith("Simulated participant VP01")
    assert "not the thesis's data" in sim.text
    real = style.participant_stamp(_write(tmp_path / "LAB03", RECORDED))
    assert not real.simulated
    assert real.text == "Recorded participant LAB03 (elsa-hitl)"
    assert "simulated" not in real.text.lower()
    both = style.raw_data_stamp(tmp_path)  # every participant under data/raw
    assert both.simulated
    assert both.text == "Participants LAB03 (recorded), VP01 (simulated) (elsa-hitl)"
    assert style.COHORT_STAMP.simulated and "Simulated" in style.COHORT_STAMP.text


def test_stamp_is_one_line_and_a_simulated_one_must_say_so(tmp_path):
    with pytest.raises(ValueError, match="one non-empty line"):
        style.Stamp("two\nlines", simulated=False)
    with pytest.raises(ValueError, match="must say so"):
        style.Stamp("VP01 (elsa-hitl)", simulated=True)
    with pytest.raises(FileNotFoundError):
        style.raw_data_stamp(tmp_path)  # no participant folder


def _stamp_of(fig):
    (stamp,) = [t for t in fig.texts if t.get_gid() == style.STAMP_GID]
    return stamp


def test_every_book_figure_carries_the_stamp_in_its_corner_clear_of_the_axes():
    fig = opi.fig_8_5(np.random.default_rng(2).lognormal(0, 1, 200))
    L.draw(fig)
    stamp = _stamp_of(fig)
    assert stamp.get_text() == "Simulated participant T1 (test)"
    assert stamp.get_fontsize() == style.current_stamp().fontsize
    box = stamp.get_window_extent()
    width, height = fig.bbox.width, fig.bbox.height
    assert box.x1 > 0.97 * width and box.y0 < 0.03 * height  # lower right corner
    for ax in fig.axes:  # below every axes and its labels, overprinting nothing
        assert box.y1 <= ax.get_tightbbox().y0 + 1
    assert L.text_overlaps(fig) == []
    assert b"Simulated participant T1 (test)" in L.inline_svg(fig)  # in the image itself


def test_pyplot_figures_get_the_stamp_through_figure_hooks_and_none_without_a_stamp():
    fig = plt.figure()
    assert _stamp_of(fig).get_text() == "Simulated participant T1 (test)"
    plt.close(fig)
    style.set_stamp(None)
    assert not opi.fig_8_5(np.linspace(0.1, 1, 20)).texts


def test_stamp_is_drawn_once():
    fig = style.book_figure(6.0, 3.0)
    style.stamp_figure(fig)
    assert len([t for t in fig.texts if t.get_gid() == style.STAMP_GID]) == 1


def test_book_figures_are_at_most_the_book_width():
    with pytest.raises(ValueError, match="legible"):
        style.book_figure(style.MAX_WIDTH_IN + 1, 4.0)


# --------------------------------------------------------------------------- SVG output


def test_svg_keeps_text_as_text_has_no_date_and_is_byte_identical_on_a_rerun():
    def draw():
        return L.inline_svg(opi.fig_8_5(np.random.default_rng(2).lognormal(0, 1, 200)))

    first, second = draw(), draw()
    assert first == second
    assert b"<dc:date>" not in first
    assert b"<text" in first and b"Figure 8.5" in first  # text, not glyph outlines
    assert not re.search(rb'<path id="DejaVuSans-', first)
    assert style.STYLE["svg.fonttype"] == "none" and style.STYLE["svg.hashsalt"]


def test_checker_and_style_agree_on_the_minimum_text_size():
    assert load_script("check_book").MIN_TEXT_PX == style.MIN_TEXT_PX


# --------------------------------------------------------------------------- text size


def _s_matrix(n, seed=1):
    S = np.random.default_rng(seed).normal(size=(n, n))
    return (S + S.T) / 2


FIGURES = {
    "C.1 (three R_a variants)": lambda: fa.fig_s_differences(
        _run("R_a_per_dim_scale", ["1,1,5", "1,3,5", "1,5,5"]), "Figure C.1"
    ),
    "E.1 (three gammas)": lambda: fa.fig_s_differences(
        _run("gamma", ["0.8", "0.85", "0.95"]), "Figure E.1"
    ),
    "8.3": lambda: opi.fig_8_3(_s_matrix(10), OPIConfig()),
    "8.3 (parameters seen)": lambda: opi.fig_8_3(
        _s_matrix(13), OPIConfig(state="features+parameters")
    ),
    "8.7": lambda: fa.fig_saturation_by_config(
        _run("R_a_per_dim_scale", ["1,1,5", "1,3,5", "1,5,5"]), "Figure 8.7"
    ),
    "G.2": lambda: fa.fig_histories(_run("lambda_reg", ["1e-3", "1", "10"]), "Figure G.2"),
    "features vs parameters": lambda: ff.fig_features_vs_parameters(
        pd.DataFrame(
            {
                **{f"f{i}_mean": np.arange(8.0) * i for i in range(1, 7)},
                "d_plant": np.linspace(0, 0.5, 8),
                "theta_trig": np.linspace(3, 11, 8),
                "tau_lim": np.linspace(10, 60, 8),
            }
        )
    ),
    "state distributions": lambda: opi.fig_state_distributions(
        pd.DataFrame({f"s{i + 1}": np.linspace(-1, 1, 50) for i in range(6)}), np.ones(6)
    ),
    "ratings": lambda: acquire.fig_ratings(protocol_blocks(12, seed=5)),
}


@pytest.mark.parametrize("make", FIGURES.values(), ids=FIGURES.keys())
def test_no_text_renders_below_the_minimum_at_the_book_width(make):
    fig = make()
    smallest = L.smallest_text(fig)
    assert smallest.px >= style.MIN_TEXT_PX, smallest
    assert L.shown_width_in(fig) <= style.MAX_WIDTH_IN + 0.25
    assert L.text_overlaps(fig) == []


def test_rendered_scale_is_natural_size_or_the_page_width():
    assert style.rendered_scale(5.0) == pytest.approx(96 / 72)  # 480 px < 688: not scaled
    assert style.rendered_scale(8.0) == pytest.approx(688 / 576)


# --------------------------------------------------------------------------- legends


LEGENDS = {
    "8.5": lambda: opi.fig_8_5(np.random.default_rng(2).lognormal(0, 1, 400)),
    "8.9": lambda: fa.fig_saturation_budget(
        _run("R_a_per_dim_scale", ["1,1,5", "1,3,5", "1,5,5"]), "Figure 8.9"
    ),
    "G.1": lambda: fa.fig_regulariser_share(
        _run("lambda_reg", ["1e-5", "1e-3", "1e-1", "1", "10"]), "Figure G.1"
    ),
    "telemetry": lambda: acquire.fig_block_telemetry(
        block_table([10, 12, 8, 9], [40, 50, 45, 30]), t0=1.005, duration=3.0
    ),
    "5.1": lambda: ff.fig_5_1(block_table([10, 12, 8], [40, 50, 45]), _cycle()),
    "8.1": lambda: opi.fig_8_1(
        __import__("tests.figures.test_opi", fromlist=["_history"])._history(
            np.geomspace(3, 0.01, 12), 9
        )
    ),
}


@pytest.mark.parametrize("make", LEGENDS.values(), ids=LEGENDS.keys())
def test_legends_cover_no_plotted_data(make):
    fig = make()
    assert L.legends(fig), "the figure has a legend"
    assert L.legend_covers_data(fig) == []
    assert L.text_overlaps(fig) == []


def test_the_legend_check_sees_a_legend_over_data():
    fig = style.book_figure(6.0, 4.0)
    ax = fig.subplots()
    ax.plot(np.linspace(0, 1, 50), np.linspace(0, 1, 50), label="diagonal")
    ax.legend(loc="center")  # right on the line
    assert L.legend_covers_data(fig) != []


# --------------------------------------------------------------------------- labels


def test_fig_8_6_bar_labels_stay_clear_of_the_tick_and_axis_labels():
    effects = {"gamma": ("0.95", -7.0), "lambda_h": ("1", 4.0), "R_a_per_dim_scale": ("1,1,5", 0)}
    fig = fa.fig_8_6(effects)
    L.draw(fig)
    (ax,) = fig.axes
    assert [t.get_text() for t in ax.texts] == ["-7.0 pp", "+4.0 pp", "+0.0 pp"]
    assert L.text_overlaps(fig) == []
    inside = ax.get_window_extent()
    for t in ax.texts:  # every bar label within the axes, off the y tick labels
        box = t.get_window_extent()
        assert inside.x0 <= box.x0 and box.x1 <= inside.x1
    assert "$R_a$ = (1,1,5), thesis Ra_tau5" in [t.get_text() for t in ax.get_yticklabels()]


def test_math_is_mathtext_not_ascii():
    history = __import__("tests.figures.test_opi", fromlist=["_history"])._history
    fig = opi.fig_8_1(history([3, 1, 0.5], 2))
    assert fig.axes[0].get_ylabel() == r"$\|S^{(i)} - S^{(i-1)}\|_F$"
    fig = fa.fig_regulariser_share(_run("lambda_reg", ["1e-3", "1"]), "G.1")
    assert fig.axes[0].get_xlabel() == r"$\lambda_{reg}$"
    labels = [
        t.get_text()
        for f in (opi.fig_8_4({**_saturations(), "saturated_at_least_one": 0.5}),)
        for t in f.axes[0].get_xticklabels()
    ]
    assert labels == [r"$\Delta$$d_{plant}$", r"$\Delta$$\theta_{trig}$", r"$\Delta$$\tau_{lim}$"]
    for axis in _run("gamma", ["0.8"]).axis, _run("lambda_h", ["1"]).axis:
        assert axis.symbol.startswith("$\\")


def _saturations():
    return {
        f"saturation_{p}_{side}": 0.1
        for p in ("d_plant", "theta_trig", "tau_lim")
        for side in ("lower", "upper")
    }


def test_thesis_configuration_names_beside_ours_without_changing_the_keys():
    run = _run("R_a_per_dim_scale", ["1,1,5", "1,3,5", "1,5,5"])
    assert run.variants[0].name == "R_a_per_dim_scale=1,1,5"  # data files' key
    assert [fa.config_label(run, c) for c in run.configurations] == [
        "baseline",
        "$R_a$ = (1,1,5), thesis Ra_tau5",
        "$R_a$ = (1,3,5), thesis Ra_tau5_theta3",
        "$R_a$ = (1,5,5), thesis Ra_tau5_theta5",
    ]


# --------------------------------------------------------------------------- colour, units


def test_colour_that_encodes_a_value_has_a_colourbar():
    blocks = protocol_blocks(12, seed=5)
    fig = acquire.fig_ratings(blocks)
    _, ax_s, cbar = fig.axes
    (points,) = [c for c in ax_s.collections if isinstance(c, PathCollection)]
    assert np.allclose(points.get_array(), blocks["tau_lim"])
    assert points.colorbar is not None and points.colorbar.ax is cbar
    assert "[N m]" in cbar.get_ylabel()


def test_shares_are_shown_in_percent():
    fig = opi.fig_8_5(np.random.default_rng(2).lognormal(0, 1, 100))
    assert isinstance(fig.axes[0].yaxis.get_major_formatter(), PercentFormatter)
    fig = fa.fig_sensitivity_cdfs(_run("feature_weights", ["inverse_variance"]), "F.2")
    assert isinstance(fig.axes[0].yaxis.get_major_formatter(), PercentFormatter)
    fig = fa.fig_feature_shares(_run("feature_weights", ["inverse_variance"]), "F.1")
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "uniform target 16.7 %" in labels
