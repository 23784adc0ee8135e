"""Figures of the feature and reference chapters (figures/features.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.figures import features as ff
from elsa_hitl.figures.style import SIM_COLOR
from elsa_hitl.gait.extract import REASONS
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.healthy import bundled_healthy_curves
from tests.figures.conftest import render
from tests.figures.handmade import block_table


def _vlines(ax):
    """x of the vertical lines (axvline) of an axis."""
    out = []
    for line in ax.lines:
        x = np.asarray(line.get_xdata(), float)
        if x.size == 2 and x[0] == x[1] and line.get_transform() != ax.transData:
            out.append(float(x[0]))
    return out


def _cycle(**extra):
    base = {
        "block": 2,
        "cycle": 1,
        "t_hs": 1.01,
        "stride_s": 1.0,
        "t_mpa": 1.15,
        "t_po_start": 1.41,
        "t_po_end": 1.61,
        "f1": -4.2,
        "f2": 0.26,
        "f3": 120.0,
        "f4": 0.2,
        "f5": 48.0,
        "f6": 7.5,
    }
    return pd.Series({**base, **extra})


def test_fig_5_1_marks_the_four_events_and_plots_the_cycle():
    table = block_table([10, 12, 8], [40, 50, 45])
    cycle = _cycle()
    fig = ff.fig_5_1(table, cycle)
    assert isinstance(fig, Figure)
    axes = fig.axes
    assert len(axes) == 3
    events = [cycle[k] - cycle["t_hs"] for k in ("t_hs", "t_mpa", "t_po_start", "t_po_end")]
    for ax in axes:
        assert np.allclose(_vlines(ax), events)
    t0, t1 = cycle["t_hs"], cycle["t_hs"] + cycle["stride_s"]
    sel = (table["t_s"] >= t0 - 0.05) & (table["t_s"] <= t1 + 0.05)
    part = table[sel]
    t = part["t_s"].to_numpy() - 1.01
    ang, tau = part["ankle_angle_deg"].to_numpy(), part["ankle_torque_nm"].to_numpy()
    power = tau * np.deg2rad(-part["ankle_velocity_dps"].to_numpy())
    for ax, y in zip(axes, (ang, tau, power), strict=True):
        data = [ln for ln in ax.lines if ln.get_transform() == ax.transData]
        assert np.allclose(data[0].get_xydata(), np.column_stack([t, y]))
    notes = {a.get_text(): a.xy[0] for a in axes[0].texts}
    assert notes == dict(zip(["HS", "MPA", "PO start", "PO end"], events, strict=True))
    title = fig.get_suptitle()
    assert title.startswith("Figure 5.1")
    assert "block 2, cycle 1" in title and "$f_1$ = -4.2 deg" in title
    assert "$f_5$ = 48 N m" in title


def _cycles_table():
    rng = np.random.default_rng(2)
    rows = []
    for b in range(4):
        for c in range(7):
            valid = c != 6
            row = {"block": b, "cycle": c, "valid": valid}
            row["reject_reason"] = "" if valid else REASONS[b]
            for i, f in enumerate(FEATURES):
                row[f] = (1000.0 if not valid else 0.0) + (i + 1) * b + rng.normal()
            rows.append(row)
    return pd.DataFrame(rows)


def test_fig_feature_distributions_medians_are_the_valid_cycles():
    cycles = _cycles_table()
    fig = ff.fig_feature_distributions(cycles)
    axes = fig.axes
    assert len(axes) == 6
    valid = cycles[cycles["valid"]]
    for ax, f in zip(axes, FEATURES, strict=True):
        medians = [
            ln.get_ydata()[0] for ln in ax.lines if ln.get_color() == SIM_COLOR
        ]  # medianprops colour; the invalid cycles (at 1000) would move them
        assert np.allclose(medians, valid.groupby("block")[f].median().to_numpy())
        assert f"${f[0]}_{f[1:]}$" in ax.get_ylabel()


def _blocks(n=8):
    rng = np.random.default_rng(1)
    blocks = pd.DataFrame({"block": np.arange(n)})
    for p, (lo, hi) in zip(TUNED_PARAMETERS, [(0, 0.5), (3, 11), (10, 60)], strict=True):
        blocks[p] = rng.uniform(lo, hi, n)
    for f in FEATURES:
        blocks[f"{f}_mean"] = rng.normal(size=n)
        blocks[f"{f}_sd"] = rng.uniform(0.1, 0.5, n)
    blocks["f5_mean"] = 2 * blocks["tau_lim"] + 1  # r = +1 with tau_lim
    return blocks


def test_fig_features_vs_parameters_is_a_feature_by_parameter_grid():
    blocks = _blocks()
    blocks.loc[0, "f1_mean"] = np.nan  # a block without valid cycles is left out
    fig = ff.fig_features_vs_parameters(blocks)
    assert len(fig.axes) == 18
    grid = np.array(fig.axes).reshape(6, 3)
    x, y = grid[0, 1].lines[0].get_xydata().T
    assert np.allclose(x, blocks["theta_trig"][1:]) and np.allclose(y, blocks["f1_mean"][1:])
    assert grid[4, 2].get_title() == "r = +1.00"
    assert grid[4, 2].title.get_fontweight() == "bold"
    r = np.corrcoef(blocks["d_plant"], blocks["f6_mean"])[0, 1]
    assert grid[5, 0].get_title() == f"r = {r:+.2f}"


def test_fig_rejections_bars_are_the_counts_per_reason():
    cycles = pd.DataFrame(
        {
            "valid": [True] * 17 + [False] * 3,
            "reject_reason": [""] * 17 + ["dropout", "dropout", "outlier"],
        }
    )
    fig = ff.fig_rejections(cycles)
    (ax,) = fig.axes
    widths = [p.get_width() for p in ax.patches]
    expected = [2 if r == "dropout" else 1 if r == "outlier" else 0 for r in REASONS]
    assert widths == expected
    assert [t.get_text() for t in ax.get_yticklabels()] == list(REASONS)
    assert ax.get_title() == "17 of 20 cycles valid (85.0 %)"


def test_fig_2_1_draws_the_healthy_angle_with_its_events():
    healthy = bundled_healthy_curves()
    fig = render(ff.fig_2_1(healthy))
    (ax,) = fig.axes
    assert "Figure 2.1" in ax.get_title()
    mean = next(ln for ln in ax.lines if ln.get_transform() == ax.transData)
    assert np.allclose(mean.get_ydata(), healthy["angle_deg_mean"])
    rom = healthy["angle_deg_mean"].max() - healthy["angle_deg_mean"].min()
    assert f"RoM {rom:.0f} deg" in ax.get_title()
    pct = healthy["percent"].to_numpy()
    toe = pct[(pct > 30) & (healthy["grf_z_per_bw_mean"].to_numpy() < 0.02)][0]
    marks = _vlines(ax)
    assert len(marks) == 5 and marks[0] == 0.0 and marks[-1] == toe
    assert marks == sorted(marks)  # HS, MPA, push-off start and end, toe-off in order
    names = [t.get_text().split("\n")[0] for t in ax.texts if "\n" in t.get_text()]
    assert names == ["HS", "MPA", "PO start", "PO end", "toe-off"]


def test_fig_blocks_vs_references_shows_the_reference_and_the_block_means():
    blocks = _blocks(5)
    refs = pd.DataFrame(
        {"feature": list(FEATURES), "value": [-5, 0.3, 150, 0.25, 80, 12], "sd": [1] * 6}
    )
    fig = ff.fig_blocks_vs_references(blocks, refs)
    assert len(fig.axes) == 6
    for ax, f, v in zip(fig.axes, FEATURES, refs["value"], strict=True):
        ref_line = ax.lines[0]
        assert np.allclose(ref_line.get_ydata(), v)
        band = ax.patches[0]
        assert np.isclose(band.get_y(), v - 1) and np.isclose(band.get_height(), 2.0)
        (eb,) = ax.containers
        assert np.allclose(eb.lines[0].get_ydata(), blocks[f"{f}_mean"])
        assert np.allclose(eb.lines[0].get_xdata(), blocks["block"])
