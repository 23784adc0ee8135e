"""Figures of the acquire chapter (figures/acquire.py)."""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS
from elsa_hitl.figures import acquire
from elsa_hitl.figures.style import PARAM_MATH
from tests.figures.handmade import block_table, protocol_blocks, raw_session


def _xy(line):
    return line.get_xydata()


def test_fig_protocol_plots_every_block_and_the_bounds():
    blocks = protocol_blocks(7)
    fig = acquire.fig_protocol(blocks)
    assert isinstance(fig, Figure)
    axes = fig.axes
    assert len(axes) == 4
    k = blocks["block"].to_numpy(float)
    for ax, name, lo, hi in zip(
        axes[:3], TUNED_PARAMETERS, TABLE_5_2.lower, TABLE_5_2.upper, strict=True
    ):
        step, dots, *bounds = ax.lines
        assert step.get_drawstyle() == "steps-post"
        assert np.allclose(_xy(step), np.column_stack([k, blocks[name]]))
        assert np.allclose(_xy(dots), np.column_stack([k, blocks[name]]))
        assert sorted(b.get_ydata()[0] for b in bounds) == [lo, hi]
        assert PARAM_MATH[name] in ax.get_ylabel()
    comfort, assistance = axes[3].lines
    assert np.allclose(comfort.get_ydata(), blocks["comfort"])
    assert np.allclose(assistance.get_ydata(), blocks["assistance"])
    assert axes[3].get_ylim() == (-0.5, 10.5)
    assert "Table 5.2" in fig.get_suptitle()


def test_fig_block_telemetry_shows_the_window_and_shades_stance_phases():
    table = block_table([10, 12, 8, 9], [40, 50, 45, 30])
    fig = acquire.fig_block_telemetry(table, t0=1.005, duration=2.0)
    ax_a, ax_t = fig.axes
    sel = (table["t_s"] >= 1.005) & (table["t_s"] <= 3.005)
    t = table.loc[sel, "t_s"].to_numpy()
    assert np.allclose(_xy(ax_a.lines[0]), np.column_stack([t, table.loc[sel, "ankle_angle_deg"]]))
    assert np.allclose(_xy(ax_t.lines[0]), np.column_stack([t, table.loc[sel, "ankle_torque_nm"]]))
    # the window (samples 101-300, 1.01-3.00 s) holds two whole cycles: three stance phases
    # each, 0.2 s long, shaded; swing is not
    spans = ax_t.patches
    assert len(spans) == 6
    assert np.allclose(sorted(p.get_x() for p in spans), [1.01, 1.21, 1.41, 2.01, 2.21, 2.41])
    assert np.allclose([p.get_width() for p in spans], 0.2)
    (legend,) = fig.legends  # above the panels, over no data
    assert len(legend.get_texts()) == 3


def test_normalised_cycles_known_shapes():
    raw = raw_session([block_table([10, 12], [40, 50]), block_table([8], [30])], mass_kg=80.0)
    c = acquire.normalised_cycles(raw)
    assert c["percent"].tolist() == list(np.linspace(0, 100, 101))
    assert c["angle"].shape == (3, 101) and c["torque_per_kg"].shape == (3, 101)
    assert c["block"].tolist() == [0, 0, 1]
    pct = c["percent"]
    for i, a in enumerate([10, 12, 8]):
        assert np.allclose(c["angle"][i], a * np.sin(2 * np.pi * pct / 100), atol=1e-9)
    assert np.allclose(c["torque_per_kg"].max(axis=1), np.array([40, 50, 30]) / 80.0)
    assert np.allclose(np.argmax(c["torque_per_kg"], axis=1), 30)
    only = acquire.normalised_cycles(raw, blocks=[1], n_points=51)
    assert only["angle"].shape == (1, 51) and only["block"].tolist() == [1]


def test_normalised_cycles_without_clean_cycles_keep_their_shape():
    table = block_table([10], [40]).iloc[:-2]  # no closing heel strike: no whole cycle
    c = acquire.normalised_cycles(raw_session([table]))
    assert c["angle"].shape == (0, 101) and c["torque_per_kg"].shape == (0, 101)
    assert c["block"].shape == (0,)


def _healthy():
    pct = np.arange(101.0)
    return pd.DataFrame(
        {
            "percent": pct,
            "angle_deg_mean": 5 * np.sin(2 * np.pi * pct / 100),
            "angle_deg_sd": np.full(101, 1.0),
            "moment_nm_per_kg_mean": np.interp(pct, [0, 50, 60, 100], [0, 1.4, 0, 0]),
            "moment_nm_per_kg_sd": np.full(101, 0.1),
        }
    )


def test_fig_against_healthy_draws_each_cycle_coloured_by_tau_lim_and_the_healthy_mean():
    raw = raw_session([block_table([10, 12, 8], [40, 50, 30])])
    cycles = acquire.normalised_cycles(raw)
    tau = np.array([10.0, 35.0, 60.0])
    healthy = _healthy()
    fig = acquire.fig_against_healthy(cycles, healthy, tau)
    ax_a, ax_t, cbar = fig.axes
    assert len(ax_a.lines) == len(ax_t.lines) == 4
    cmap = mpl.colormaps["viridis"]
    for i in range(3):
        assert np.allclose(ax_a.lines[i].get_ydata(), cycles["angle"][i])
        assert np.allclose(ax_t.lines[i].get_ydata(), cycles["torque_per_kg"][i])
        assert np.allclose(ax_a.lines[i].get_color(), cmap((tau[i] - 10) / 50))
    assert np.allclose(ax_a.lines[3].get_ydata(), healthy["angle_deg_mean"])
    assert np.allclose(ax_t.lines[3].get_ydata(), healthy["moment_nm_per_kg_mean"])
    assert PARAM_MATH["tau_lim"] in cbar.get_ylabel()


def test_fig_effects_plots_block_means_against_their_parameter_with_r():
    rng = np.random.default_rng(3)
    n = 9
    per_block = pd.DataFrame({p: rng.uniform(0, 1, n) for p in TUNED_PARAMETERS})
    per_block["drop_deg"] = -10 + 20 * per_block["d_plant"]  # r = +1
    per_block["delay_s"] = 1 - per_block["theta_trig"]  # r = -1
    for col in ("onset_pct", "peak_torque_nm", "peak_pf_velocity_dps", "energy_j_per_kg"):
        per_block[col] = rng.normal(size=n)
    fig = acquire.fig_effects(per_block)
    axes = fig.axes
    assert len(axes) == 6
    assert np.allclose(_xy(axes[0].lines[0]), per_block[["d_plant", "drop_deg"]].to_numpy())
    assert np.allclose(_xy(axes[5].lines[0]), per_block[["tau_lim", "energy_j_per_kg"]].to_numpy())
    assert axes[0].get_title() == "r = +1.00"
    assert axes[1].get_title() == "r = -1.00"
    r = np.corrcoef(per_block["tau_lim"], per_block["peak_torque_nm"])[0, 1]
    assert axes[3].get_title() == f"r = {r:+.2f}"


def test_fig_ratings_histogram_counts_the_ratings():
    blocks = protocol_blocks(12, seed=5)
    blocks.loc[3, "comfort"] = np.nan  # not rated: not counted
    fig = acquire.fig_ratings(blocks)
    ax_h, ax_s, cbar = fig.axes  # the colour of the points has its colourbar
    assert PARAM_MATH["tau_lim"] in cbar.get_ylabel()
    heights = np.array([p.get_height() for p in ax_h.patches])
    assert heights.size == 22  # 11 bins per rating
    comfort = np.bincount(blocks["comfort"].dropna().astype(int), minlength=11)
    assistance = np.bincount(blocks["assistance"].astype(int), minlength=11)
    assert heights[:11].tolist() == comfort.tolist()
    assert heights[11:].tolist() == assistance.tolist()
    assert heights[:11].sum() == 11
    offsets = ax_s.collections[0].get_offsets()
    assert len(offsets) == 12
    assert np.allclose(np.round(offsets[:, 0]), blocks["assistance"])


def test_fig_against_prosthesis_draws_the_band_means():
    pct = np.linspace(0, 100, 101)
    rng = np.random.default_rng(0)
    torque = rng.uniform(0, 1.5, (5, 101))
    cycles = {"percent": pct, "torque_per_kg": torque}
    tau = np.array([12.0, 20.0, 58.0, 60.0, 59.0])  # bands 10-25 and 55-60 only
    prof_pct = np.arange(100.0)
    profiles = pd.DataFrame(
        {
            "percent": prof_pct,
            "quesada_1": np.sin(prof_pct / 30),
            "quesada_2": np.cos(prof_pct / 30),
            "falisse_moment_nm_per_kg": prof_pct / 100,
        }
    )
    fig = acquire.fig_against_prosthesis(cycles, tau, profiles)
    (ax,) = fig.axes
    assert len(ax.lines) == 2 + 1 + 2
    assert np.allclose(ax.lines[0].get_ydata(), profiles["quesada_1"])
    assert np.allclose(ax.lines[2].get_ydata(), profiles["falisse_moment_nm_per_kg"])
    assert np.allclose(ax.lines[3].get_ydata(), torque[:2].mean(axis=0))
    assert np.allclose(ax.lines[4].get_ydata(), torque[2:].mean(axis=0))
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[-2:] == [
        r"simulated, $\tau_{lim}$ 10-25 N m",
        r"simulated, $\tau_{lim}$ 55-60 N m",
    ]


@pytest.mark.parametrize("n_blocks", [1, 3])
def test_fig_protocol_has_one_point_per_block(n_blocks):
    fig = acquire.fig_protocol(protocol_blocks(n_blocks))
    assert all(len(ax.lines[0].get_xdata()) == n_blocks for ax in fig.axes)
