"""Figures of the transitions and training chapters (figures/opi.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS
from elsa_hitl.figures import opi
from elsa_hitl.figures.style import PARAM_MATH
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import History
from tests.figures.conftest import render


def _history(delta, best, rule="plateau"):
    return History(list(delta), ["CLARABEL"] * len(delta), [np.eye(2)] * len(delta), rule, best)


def _vlines(ax):
    return [
        float(ln.get_xdata()[0])
        for ln in ax.lines
        if len(ln.get_xdata()) == 2 and ln.get_xdata()[0] == ln.get_xdata()[1]
    ]


def _hlines(ax):
    return [
        float(ln.get_ydata()[0])
        for ln in ax.lines
        if len(ln.get_ydata()) == 2 and ln.get_ydata()[0] == ln.get_ydata()[1]
    ]


DELTA = [5.0, 1.0, 0.2, 0.05, 0.03, 0.04, 0.03, 0.035]


def test_fig_8_1_plots_the_history_on_a_log_axis_with_best_and_stop():
    h = _history(DELTA, best=4)
    fig = opi.fig_8_1(h)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert "8.1" in ax.get_title()
    assert ax.get_yscale() == "log"
    assert np.allclose(ax.lines[0].get_xydata(), np.column_stack([np.arange(1, 9), DELTA]))
    assert ax.lines[1].get_xydata().tolist() == [[5.0, 0.03]]  # S_best, 1-based
    assert _vlines(ax) == [8.0]
    legend = " ".join(t.get_text() for t in ax.get_legend().get_texts())
    assert "$i$ = 5" in legend and "plateau at $i$ = 8" in legend


def test_fig_b_1_phases_and_band():
    h = _history(DELTA, best=4)
    fig = opi.fig_b_1(h, tol=1e-3, band_from=4)
    (ax,) = fig.axes
    assert ax.get_title().startswith("Figure B.1")
    assert ax.get_yscale() == "log"
    # the band from i = 4 on, as the report measures it: [0.03, 0.05]
    assert "band [0.03, 0.05] from $i$ = 4" in ax.get_title()
    phase1, phase2, band = ax.patches
    assert np.isclose(phase1.get_x() + phase1.get_width(), 3.5)
    assert np.isclose(phase2.get_x(), 3.5) and np.isclose(phase2.get_x() + phase2.get_width(), 8.5)
    assert np.isclose(band.get_y(), 0.03) and np.isclose(band.get_y() + band.get_height(), 0.05)
    assert 1e-3 in _hlines(ax)
    assert np.allclose(ax.lines[0].get_ydata(), DELTA)


def test_fig_b_1_draws_no_phases_for_a_run_still_contracting():
    h = _history([5.0, 1.0, 0.2, 0.05, 0.02], best=4, rule="max_iterations")
    (ax,) = opi.fig_b_1(h, tol=1e-3, band_from=2).axes
    assert not ax.patches
    assert "no residual band: stop max_iterations at $i$ = 5" in ax.get_title()


def test_fig_8_2_histogram_is_a_density_with_the_fitted_gaussian():
    rng = np.random.default_rng(0)
    e = rng.normal(0.1, 0.5, 4000)
    fig = opi.fig_8_2(e)
    (ax,) = fig.axes
    bars = ax.patches
    assert len(bars) == 120
    area = sum(b.get_height() * b.get_width() for b in bars)
    assert area == pytest.approx(1.0)
    x, y = ax.lines[0].get_xydata().T
    assert x[0] == e.min() and x[-1] == e.max()
    peak = 1 / (e.std() * np.sqrt(2 * np.pi))
    assert y.max() == pytest.approx(peak, rel=1e-3)
    rmse = np.sqrt(np.mean(e**2))
    assert ax.get_title() == f"Figure 8.2 - Bellman residuals at $S_{{best}}$, RMSE = {rmse:.3f}"
    assert "4,000 pseudo-transitions" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_mu_labels():
    assert opi.mu_labels(OPIConfig()) == ["1", "x1", "x2", "x3", "x4", "x5", "x6", "a1", "a2", "a3"]
    assert opi.mu_labels(OPIConfig(use_bias=False))[0] == "x1"
    assert len(opi.mu_labels(OPIConfig(use_bias=False))) == 9


def test_fig_8_3_shows_S_with_block_separators_and_values():
    rng = np.random.default_rng(1)
    S = rng.normal(size=(10, 10))
    S = (S + S.T) / 2
    fig = render(opi.fig_8_3(S, OPIConfig()))
    ax = fig.axes[0]
    assert "8.3" in ax.get_title()
    (im,) = ax.images
    assert np.allclose(im.get_array(), S)
    lim = np.abs(S).max()
    assert im.get_clim() == (-lim, lim)  # symmetric colour scale
    assert len(ax.texts) == 100
    assert ax.texts[12].get_text() == f"{S[1, 2]:.2f}"
    assert sorted(set(_vlines(ax))) == [0.5, 6.5]  # after the bias, after the states
    assert sorted(set(_hlines(ax))) == [0.5, 6.5]
    assert [t.get_text() for t in ax.get_xticklabels()] == opi.mu_tex_labels(OPIConfig())
    assert opi.mu_tex_labels(OPIConfig())[:2] == ["$1$", "$x_1$"]


def test_fig_b_2_compares_the_two_histories():
    small, full = _history([3, 1, 0.5], 2), _history(DELTA, 4)
    fig = opi.fig_b_2(small, full, 12, 52)
    (ax,) = fig.axes
    assert "B.2" in ax.get_title() and ax.get_yscale() == "log"
    assert np.allclose(ax.lines[0].get_ydata(), [3, 1, 0.5])
    assert np.allclose(ax.lines[1].get_ydata(), DELTA)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0].startswith("12 real transitions") and "$i$ = 3" in labels[0]
    assert labels[1].startswith("52 real transitions") and "$i$ = 5" in labels[1]


def test_fig_8_4_stacks_lower_and_upper_saturation():
    m = {
        "saturation_d_plant_lower": 0.10,
        "saturation_d_plant_upper": 0.05,
        "saturation_theta_trig_lower": 0.0,
        "saturation_theta_trig_upper": 0.20,
        "saturation_tau_lim_lower": 0.01,
        "saturation_tau_lim_upper": 0.60,
        "saturated_at_least_one": 0.684,
    }
    fig = opi.fig_8_4(m)
    (ax,) = fig.axes
    lower, upper = ax.containers
    assert np.allclose([b.get_height() for b in lower], [10, 0, 1])
    assert np.allclose([b.get_height() for b in upper], [5, 20, 60])
    assert np.allclose([b.get_y() for b in upper], [10, 0, 1])
    assert [t.get_text() for t in ax.texts] == ["15.0 %", "20.0 %", "61.0 %"]
    assert "8.4" in ax.get_title() and "68.4 %" in ax.get_title()


def test_fig_8_5_cdf_on_a_log_axis_with_its_markers():
    rng = np.random.default_rng(2)
    s = rng.lognormal(0, 1, 200)
    fig = opi.fig_8_5(s)
    (ax,) = fig.axes
    assert "8.5" in ax.get_title()
    assert ax.get_xscale() == "log"
    x, y = ax.lines[0].get_xydata().T
    assert np.allclose(x, np.sort(s)) and np.allclose(y, np.arange(1, 201) / 200)
    assert np.allclose(_vlines(ax), [np.median(s), np.quantile(s, 0.95), s.max()])


def test_fig_action_coverage_normalises_by_the_half_range():
    rng = np.random.default_rng(3)
    p = TABLE_5_2.lower + (TABLE_5_2.upper - TABLE_5_2.lower) * rng.random((9, 3))
    lo, hi = TABLE_5_2.action_box(p)
    a = lo + (hi - lo) * rng.random((9, 3))
    fig = opi.fig_action_coverage(a, p, TABLE_5_2.half_range, lo, hi)
    assert len(fig.axes) == 3
    for i, ax in enumerate(fig.axes):
        x, y = ax.lines[0].get_xydata().T
        assert np.allclose(x, p[:, i]) and np.allclose(y, a[:, i] / TABLE_5_2.half_range[i])
        assert PARAM_MATH[TUNED_PARAMETERS[i]] in ax.get_xlabel()


def test_fig_state_distributions_counts_every_state():
    rng = np.random.default_rng(4)
    states = pd.DataFrame(rng.uniform(-2, 2, (300, 6)), columns=[f"s{i + 1}" for i in range(6)])
    scale = np.abs(states.to_numpy()).max(axis=0)
    fig = opi.fig_state_distributions(states, scale)
    assert len(fig.axes) == 6
    for i, ax in enumerate(fig.axes):
        heights = [b.get_height() for b in ax.patches]
        counts, _ = np.histogram(states[f"s{i + 1}"] / scale[i], bins=40)
        assert heights == counts.tolist()
        assert ax.get_xlim() == (-1.05, 1.05)


def test_fig_greedy_vs_data_histograms_are_densities():
    rng = np.random.default_rng(5)
    greedy, data = rng.normal(size=(50, 3)), rng.normal(1, 1, size=(40, 3))
    fig = opi.fig_greedy_vs_data(greedy, data)
    assert len(fig.axes) == 3
    for i, ax in enumerate(fig.axes):
        bars = ax.patches
        assert len(bars) == 58  # 29 bins per histogram
        for part in (bars[:29], bars[29:]):
            assert sum(b.get_height() * b.get_width() for b in part) == pytest.approx(1.0)
        lo = min(greedy[:, i].min(), data[:, i].min())
        assert bars[0].get_x() == pytest.approx(lo)
