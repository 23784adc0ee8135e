"""Figures of the feature and reference chapters: Figures 2.1 and 5.1 and their companions."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from elsa_hitl.device import PARAMETER_UNITS, TUNED_PARAMETERS
from elsa_hitl.figures.style import (
    FSM_COLORS,
    FSM_LABELS,
    HEALTHY_COLOR,
    PARAM_COLORS,
    PARAM_MATH,
    SIM_COLOR,
    book_figure,
)
from elsa_hitl.gait.extract import REASONS
from elsa_hitl.gait.features import FEATURE_NAMES, FEATURE_UNITS, FEATURES
from elsa_hitl.gait.references import stride_events

EVENT_STYLE = {
    "t_hs": ("HS", "#000000"),
    "t_mpa": ("MPA", "#d95f02"),
    "t_po_start": ("PO start", "#1b9e77"),
    "t_po_end": ("PO end", "#7570b3"),
}


def fig_5_1(table: pd.DataFrame, cycle: pd.Series) -> Figure:
    """Figure 5.1: one cycle of telemetry (angle, torque, power) with its four events."""
    t0, t1 = float(cycle["t_hs"]), float(cycle["t_hs"] + cycle["stride_s"])
    sel = (table["t_s"] >= t0 - 0.05) & (table["t_s"] <= t1 + 0.05)
    part = table[sel]
    t = part["t_s"].to_numpy(float) - t0
    ang = part["ankle_angle_deg"].to_numpy(float)
    tau = part["ankle_torque_nm"].to_numpy(float)
    vel = part["ankle_velocity_dps"].to_numpy(float)
    fsm = part["fsm_state"].to_numpy(dtype=float, na_value=np.nan)
    fig = book_figure(8.0, 6.8)
    axes = fig.subplots(3, 1, sharex=True)
    series = (
        (ang, "ankle angle [deg]\n(dorsiflexion +)"),
        (tau, "ankle torque [N m]\n(plantarflexion +)"),
        (tau * np.deg2rad(-vel), "ankle power [W]\n(generation +)"),
    )
    for ax, (y, label) in zip(axes, series, strict=True):
        for state in (1, 2, 3):
            on = fsm == state
            ax.fill_between(
                t,
                0,
                1,
                where=on,
                color=FSM_COLORS[state],
                transform=ax.get_xaxis_transform(),
                lw=0,
                label=FSM_LABELS[state],
            )
        ax.plot(t, y, color=SIM_COLOR, lw=1.2)
        ax.set_ylabel(label)
        for key, (_, col) in EVENT_STYLE.items():
            ax.axvline(float(cycle[key]) - t0, color=col, ls="--", lw=1.0)
    for key, (name, col) in EVENT_STYLE.items():
        axes[0].annotate(
            name,
            (float(cycle[key]) - t0, 1.0),
            xycoords=("data", "axes fraction"),
            color=col,
            ha="center",
            va="bottom",
            fontsize=8,
        )
    axes[2].axhline(0, color="k", lw=0.6)
    axes[2].set_xlabel("time from heel strike [s]")
    fig.suptitle(
        f"Figure 5.1 - block {int(cycle['block'])}, cycle {int(cycle['cycle'])}: "
        f"$f_1$ = {cycle['f1']:.1f} deg, $f_2$ = {cycle['f2']:.2f} s, "
        f"$f_4$ = {cycle['f4']:.2f} s, $f_5$ = {cycle['f5']:.0f} N m, $f_6$ = {cycle['f6']:.1f} J"
    )
    fig.legend(
        *axes[1].get_legend_handles_labels(),
        loc="outside right center",
        ncols=1,
        title="FSM state (shaded)",
    )
    return fig


def fig_feature_distributions(cycles: pd.DataFrame) -> Figure:
    """Valid-cycle distributions of f1-f6 per block (box plots in walking order)."""
    valid = cycles[cycles["valid"]]
    fig = book_figure(8.0, 7.5)
    axes = fig.subplots(3, 2, sharex=True).ravel()
    blocks = sorted(valid["block"].unique())
    for ax, f in zip(axes, FEATURES, strict=True):
        data = [valid.loc[valid["block"] == b, f].to_numpy() for b in blocks]
        ax.boxplot(
            data, positions=blocks, widths=0.6, showfliers=False, medianprops={"color": SIM_COLOR}
        )
        ax.set_ylabel(f"${f[0]}_{f[1:]}$ [{FEATURE_UNITS[f]}]")
        ax.set_title(FEATURE_NAMES[f], fontsize=9)
    for ax in axes[-2:]:
        ax.set_xlabel("block")
        ticks = blocks[:: max(1, len(blocks) // 10)]
        ax.set_xticks(ticks, [str(b) for b in ticks])
    return fig


def fig_features_vs_parameters(blocks: pd.DataFrame) -> Figure:
    """Block means of every feature against every tuned parameter, with Pearson r."""
    fig = book_figure(8.0, 11.0)
    axes = fig.subplots(len(FEATURES), 3)
    for i, f in enumerate(FEATURES):
        y = blocks[f"{f}_mean"].to_numpy(float)
        for j, p in enumerate(TUNED_PARAMETERS):
            ax = axes[i, j]
            x = blocks[p].to_numpy(float)
            ok = np.isfinite(x) & np.isfinite(y)
            ax.plot(x[ok], y[ok], "o", ms=3, color=PARAM_COLORS[p])
            r = np.corrcoef(x[ok], y[ok])[0, 1] if ok.sum() > 2 else np.nan
            ax.set_title(
                f"r = {r:+.2f}", fontsize=8, fontweight="bold" if abs(r) > 0.7 else "normal"
            )
            if i == len(FEATURES) - 1:
                ax.set_xlabel(f"{PARAM_MATH[p]} [{PARAMETER_UNITS[p]}]")
            if j == 0:
                ax.set_ylabel(f"${f[0]}_{f[1:]}$ [{FEATURE_UNITS[f]}]")
    return fig


def fig_rejections(cycles: pd.DataFrame) -> Figure:
    """Rejected cycles by reason."""
    counts = cycles["reject_reason"].value_counts()
    values = [int(counts.get(r, 0)) for r in REASONS]
    fig = book_figure(8.0, 3.2)
    ax = fig.subplots()
    bars = ax.barh(list(REASONS), values, color=SIM_COLOR)
    ax.bar_label(bars, padding=2, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("cycles")
    n, v = len(cycles), int(cycles["valid"].sum())
    ax.set_title(f"{v} of {n} cycles valid ({100 * v / n:.1f} %)")
    return fig


def fig_2_1(healthy: pd.DataFrame) -> Figure:
    """Figure 2.1: healthy ankle trajectory over the cycle with HS, MPA, push-off, toe-off."""
    pct = healthy["percent"].to_numpy(float)
    ang = healthy["angle_deg_mean"].to_numpy(float)
    sd = healthy["angle_deg_sd"].to_numpy(float)
    mom = healthy["moment_nm_per_kg_mean"].to_numpy(float)
    grf = healthy["grf_z_per_bw_mean"].to_numpy(float)
    e = stride_events(pct, ang, mom)
    toe = float(pct[(pct > 30) & (grf < 0.02)][0])
    fig = book_figure(8.0, 4.2)
    ax = fig.subplots()
    ax.axvspan(0, toe, color="#f2f2f2", lw=0)
    ax.text(toe / 2, 0.02, "stance", transform=ax.get_xaxis_transform(), ha="center", fontsize=9)
    ax.text(
        (toe + 100) / 2, 0.02, "swing", transform=ax.get_xaxis_transform(), ha="center", fontsize=9
    )
    ax.fill_between(pct, ang - sd, ang + sd, color=HEALTHY_COLOR, alpha=0.2, lw=0)
    ax.plot(pct, ang, color=HEALTHY_COLOR, lw=2)
    marks = [
        ("HS", 0.0),
        ("MPA", e["mpa"]),
        ("PO start", e["po_start"]),
        ("PO end", e["po_end"]),
        ("toe-off", toe),
    ]
    offsets = [(4, 8), (4, 8), (4, 8), (-46, -4), (6, -26)]
    for (name, x), off in zip(marks, offsets, strict=True):
        ax.axvline(x, color="k", ls=":", lw=0.8)
        ax.annotate(
            f"{name}\n{x:.0f} %",
            (x, np.interp(x, pct, ang)),
            textcoords="offset points",
            xytext=off,
            fontsize=8,
        )
    rom = ang.max() - ang.min()
    ax.set_title(
        "Figure 2.1 - healthy ankle angle, Moreira et al. 2021 P1 at 1 km/h (mean ± sd); "
        f"RoM {rom:.0f} deg"
    )
    ax.set_xlabel("gait cycle [%]")
    ax.set_ylabel("ankle angle [deg] (dorsiflexion +)")
    return fig


def fig_blocks_vs_references(blocks: pd.DataFrame, refs: pd.DataFrame) -> Figure:
    """Per-block feature means of the participant against the reference mean +- sd."""
    fig = book_figure(8.0, 7.5)
    axes = fig.subplots(3, 2, sharex=True).ravel()
    value = dict(zip(refs["feature"], refs["value"].astype(float), strict=True))
    spread = dict(zip(refs["feature"], refs["sd"].astype(float), strict=True))
    for ax, f in zip(axes, FEATURES, strict=True):
        v, s = value[f], spread[f]
        ax.axhspan(v - s, v + s, color=HEALTHY_COLOR, alpha=0.2, lw=0)
        ax.axhline(v, color=HEALTHY_COLOR, lw=1.5, label="healthy reference ± sd")
        ax.errorbar(
            blocks["block"],
            blocks[f"{f}_mean"],
            yerr=blocks[f"{f}_sd"],
            fmt="o",
            ms=3,
            lw=0.8,
            color=SIM_COLOR,
            label="block mean ± sd",
        )
        ax.set_ylabel(f"${f[0]}_{f[1:]}$ [{FEATURE_UNITS[f]}]")
        ax.set_title(FEATURE_NAMES[f], fontsize=9)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside upper center", ncols=2)
    for ax in axes[-2:]:
        ax.set_xlabel("block")
    return fig
