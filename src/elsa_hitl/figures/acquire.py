"""Figures of the `acquire` chapter (raw data and the virtual participant)."""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from elsa_hitl.device import PARAMETER_UNITS, TABLE_5_2, TUNED_PARAMETERS, clean_cycles
from elsa_hitl.figures.style import (
    FSM_COLORS,
    FSM_LABELS,
    HEALTHY_COLOR,
    PARAM_COLORS,
    PARAM_MATH,
    RATING_COLORS,
    SIM_COLOR,
    book_figure,
    legend_beside,
)
from elsa_hitl.rawdata import RawSession


def fig_protocol(blocks: pd.DataFrame) -> Figure:
    """Parameters of every block (with Table 5.2 bounds) and the two ratings."""
    fig = book_figure(8.0, 7.0)
    axes = fig.subplots(4, 1, sharex=True)
    k = blocks["block"].to_numpy()
    for ax, name, lo, hi in zip(
        axes, TUNED_PARAMETERS, TABLE_5_2.lower, TABLE_5_2.upper, strict=False
    ):
        ax.step(k, blocks[name], where="post", color=PARAM_COLORS[name], lw=1.5)
        ax.plot(k, blocks[name], "o", ms=3, color=PARAM_COLORS[name])
        for b in (lo, hi):
            ax.axhline(b, color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"{PARAM_MATH[name]}\n[{PARAMETER_UNITS[name]}]")
    for name in ("comfort", "assistance"):
        axes[3].plot(k, blocks[name], "o-", ms=3, lw=1, color=RATING_COLORS[name], label=name)
    axes[3].set_ylim(-0.5, 10.5)
    axes[3].set_ylabel("rating [0-10]")
    legend_beside(axes[3])
    axes[3].set_xlabel("block")
    fig.suptitle("Protocol: parameters per block (dashed: Table 5.2 bounds) and ratings")
    return fig


def fig_block_telemetry(table: pd.DataFrame, t0: float, duration: float = 5.0) -> Figure:
    """Angle and torque of one block over a window, the FSM phases shaded."""
    sel = (table["t_s"] >= t0) & (table["t_s"] <= t0 + duration)
    part = table[sel]
    t = part["t_s"].to_numpy(float)
    fsm = part["fsm_state"].to_numpy(dtype=float, na_value=np.nan)
    fig = book_figure(8.0, 5.2)
    ax_a, ax_t = fig.subplots(2, 1, sharex=True)
    for ax in (ax_a, ax_t):
        change = np.flatnonzero(np.diff(fsm) != 0) + 1
        starts = np.r_[0, change]
        stops = np.r_[change, len(t) - 1]
        for s, e in zip(starts, stops, strict=True):
            state = fsm[s]
            if np.isnan(state) or state == 0:
                continue
            ax.axvspan(t[s], t[e], color=FSM_COLORS[int(state)], lw=0)
    ax_a.plot(t, part["ankle_angle_deg"], color=SIM_COLOR, lw=1)
    ax_a.set_ylabel("ankle angle [deg]\n(dorsiflexion +)")
    ax_t.plot(t, part["ankle_torque_nm"], color="k", lw=1)
    ax_t.set_ylabel("ankle torque [N m]\n(plantarflexion +)")
    ax_t.set_xlabel("time in block [s]")
    handles = [
        ax_a.fill_between([], [], color=FSM_COLORS[s], label=f"{s}: {FSM_LABELS[s]}")
        for s in (1, 2, 3)
    ]
    fig.legend(handles=handles, loc="outside upper center", ncols=3, title="FSM state")
    return fig


def normalised_cycles(
    raw: RawSession, blocks: list[int] | None = None, n_points: int = 101
) -> dict[str, np.ndarray]:
    """Clean cycles (state-channel segmentation) resampled to 0-100 % of the cycle.

    Returns arrays of shape (n_cycles, n_points): angle [deg], torque per kg [N m/kg], and
    the block of each cycle, shape (n_cycles,).
    """
    pct = np.linspace(0, 100, n_points)
    ang, tq, blk = [], [], []
    chosen = range(len(raw.telemetry)) if blocks is None else blocks
    for k in chosen:
        table = raw.telemetry[k]
        t = table["t_s"].to_numpy(float)
        fsm = table["fsm_state"].to_numpy(dtype=float, na_value=np.nan)
        a = table["ankle_angle_deg"].to_numpy(float)
        q = table["ankle_torque_nm"].to_numpy(float)
        for s, e in clean_cycles(t, fsm, np.column_stack([a, q, fsm])):
            x = 100 * (t[s : e + 1] - t[s]) / (t[e] - t[s])
            ang.append(np.interp(pct, x, a[s : e + 1]))
            tq.append(np.interp(pct, x, q[s : e + 1]) / raw.participant.mass_kg)
            blk.append(k)
    return {
        "percent": pct,
        "angle": np.array(ang).reshape(-1, n_points),
        "torque_per_kg": np.array(tq).reshape(-1, n_points),
        "block": np.array(blk, dtype=int),
    }


def fig_against_healthy(
    cycles: dict[str, np.ndarray], healthy: pd.DataFrame, tau_lim: np.ndarray
) -> Figure:
    """Simulated (or recorded) cycles over the healthy mean +- sd they were calibrated on.

    `tau_lim` has one value per cycle; cycles are coloured by it.
    """
    fig = book_figure(8.0, 4.4)
    ax_a, ax_t = fig.subplots(1, 2)
    pct = cycles["percent"]
    cmap = mpl.colormaps["viridis"]
    norm = mpl.colors.Normalize(TABLE_5_2.tau_lim[0], TABLE_5_2.tau_lim[1])
    for i in range(cycles["angle"].shape[0]):
        col = cmap(norm(tau_lim[i]))
        ax_a.plot(pct, cycles["angle"][i], color=col, lw=0.4, alpha=0.5)
        ax_t.plot(pct, cycles["torque_per_kg"][i], color=col, lw=0.4, alpha=0.5)
    hp = healthy["percent"]
    for ax, col in ((ax_a, "angle_deg"), (ax_t, "moment_nm_per_kg")):
        m, s = healthy[f"{col}_mean"], healthy[f"{col}_sd"]
        ax.fill_between(hp, m - s, m + s, color=HEALTHY_COLOR, alpha=0.25, lw=0)
        ax.plot(
            hp, m, color=HEALTHY_COLOR, lw=2.0, label="healthy mean ± sd (Moreira 2021, 1 km/h)"
        )
        ax.set_xlabel("gait cycle [%]")
    ax_a.set_ylabel("ankle angle [deg] (dorsiflexion +)")
    ax_t.set_ylabel("ankle moment [N m/kg] (plantarflexion +)")
    fig.legend(*ax_a.get_legend_handles_labels(), loc="outside upper center")
    sm = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax_t, label=f"{PARAM_MATH['tau_lim']} of the cycle's block [N m]")
    return fig


def fig_effects(per_block: pd.DataFrame) -> Figure:
    """Block means of the true cycle quantities against the parameter that should drive them."""
    fig = book_figure(8.0, 6.5)
    axes = fig.subplots(2, 3).ravel()
    pairs = [
        ("d_plant", "drop_deg", "plantarflexion drop [deg]"),
        ("theta_trig", "delay_s", "MPA to push-off delay [s]"),
        ("theta_trig", "onset_pct", "push-off onset [% of cycle]"),
        ("tau_lim", "peak_torque_nm", "peak push-off torque [N m]"),
        ("tau_lim", "peak_pf_velocity_dps", "peak plantarflexion velocity [deg/s]"),
        ("tau_lim", "energy_j_per_kg", "push-off energy [J/kg]"),
    ]
    for ax, (p, f, label) in zip(axes, pairs, strict=True):
        x, y = per_block[p].to_numpy(float), per_block[f].to_numpy(float)
        ax.plot(x, y, "o", ms=4, color=PARAM_COLORS[p])
        r = np.corrcoef(x, y)[0, 1]
        ax.set_title(f"r = {r:+.2f}", fontsize=9)
        ax.set_xlabel(f"{PARAM_MATH[p]} [{PARAMETER_UNITS[p]}]")
        ax.set_ylabel(label)
    return fig


def fig_ratings(blocks: pd.DataFrame) -> Figure:
    """Distribution of the ratings and their relation."""
    fig = book_figure(8.0, 3.6)
    ax_h, ax_s = fig.subplots(1, 2)
    bins = np.arange(-0.5, 11.0, 1.0)
    for name in ("comfort", "assistance"):
        ax_h.hist(
            blocks[name].dropna().astype(float),
            bins=bins,
            alpha=0.6,
            color=RATING_COLORS[name],
            label=name,
        )
    ax_h.set_xlabel("rating [0-10]")
    ax_h.set_ylabel("blocks")
    legend_beside(ax_h)
    jitter = np.linspace(-0.15, 0.15, len(blocks))
    points = ax_s.scatter(
        blocks["assistance"].astype(float) + jitter,
        blocks["comfort"].astype(float) - jitter,
        c=blocks["tau_lim"],
        cmap="viridis",
        norm=mpl.colors.Normalize(TABLE_5_2.tau_lim[0], TABLE_5_2.tau_lim[1]),
        s=18,
    )
    ax_s.set_xlabel("perceived assistance [0-10]")
    ax_s.set_ylabel("comfort [0-10]")
    ax_s.set_xlim(-0.5, 10.5)
    ax_s.set_ylim(-0.5, 10.5)
    fig.colorbar(points, ax=ax_s, label=f"{PARAM_MATH['tau_lim']} of the block [N m]")
    return fig


def fig_against_prosthesis(
    cycles: dict[str, np.ndarray], tau_lim: np.ndarray, profiles: pd.DataFrame
) -> Figure:
    """Mean simulated torque per kg by tau_lim band against the Quesada et al. (2016)
    prosthesis-emulator profiles and the Falisse et al. healthy adult moment."""
    fig = book_figure(8.0, 4.2)
    ax = fig.subplots()
    pct = profiles["percent"].to_numpy(float)
    for i, c in enumerate(col for col in profiles.columns if col.startswith("quesada_")):
        ax.plot(
            pct,
            profiles[c],
            color="#999999",
            lw=1,
            label="Quesada 2016 emulator profiles" if i == 0 else None,
        )
    ax.plot(
        pct,
        profiles["falisse_moment_nm_per_kg"],
        color=HEALTHY_COLOR,
        lw=2,
        ls="--",
        label="healthy adult (Falisse), normal speed",
    )
    bands = [(10, 25), (25, 40), (40, 55), (55, 61)]
    colors = ["#c6dbef", "#6baed6", "#2171b5", "#08306b"]
    for (lo, hi), col in zip(bands, colors, strict=True):
        sel = (tau_lim >= lo) & (tau_lim < hi)
        if sel.any():
            ax.plot(
                cycles["percent"],
                cycles["torque_per_kg"][sel].mean(axis=0),
                color=col,
                lw=2,
                label=f"simulated, {PARAM_MATH['tau_lim']} {lo}-{min(hi, 60)} N m",
            )
    ax.set_xlabel("gait cycle [%]")
    ax.set_ylabel("ankle moment [N m/kg] (plantarflexion +)")
    legend_beside(ax)
    return fig
