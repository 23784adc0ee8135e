"""Figures of "Does it tune? Ground truth on a virtual cohort": the cohort and its optima,
regret curves, final-regret distributions and the dataset-size learning curve.

Every function reads saved stage tables (data/closed_loop/...) as DataFrames; none imports
the simulator or the evaluation package (layering contract).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter, PercentFormatter

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS
from elsa_hitl.figures.style import PARAM_MATH, SIM_COLOR, book_figure

STRATEGY_COLORS = {
    "thesis_opi": "#d62728",
    "iterated_opi": "#ff7f0e",
    "gp_bo": "#1f77b4",
    "cma_es": "#2ca02c",
    "random_search": "#9467bd",
    "clinician_default": "#7f7f7f",
    "oracle": "#000000",
    "default_opi": "#17becf",
}
STRATEGY_LABELS = {
    "thesis_opi": "thesis OPI",
    "iterated_opi": "iterated OPI",
    "gp_bo": "GP-BO",
    "cma_es": "CMA-ES",
    "random_search": "random search",
    "clinician_default": "clinician default",
    "oracle": "oracle p*",
    "default_opi": "default OPI (post-decision)",
}
UNITS = {"d_plant": "N m/(deg/s)", "theta_trig": "deg", "tau_lim": "N m"}


def _order(names: Sequence[str]) -> list[str]:
    known = [n for n in STRATEGY_COLORS if n in set(names)]
    return known + sorted(set(names) - set(known))


def fig_cohort(members: pd.DataFrame, optima: pd.DataFrame) -> Figure:
    """The population (mass, speed, rating noise, preferred damping) and where each
    participant's true optimum p* lies in the box (three projections; hollow: on a bound)."""
    fig = book_figure(8.0, 6.2)
    axes = fig.subplots(2, 3)
    lo, hi = TABLE_5_2.lower, TABLE_5_2.upper
    interior = optima["interior"].astype(bool).to_numpy()
    hard = members["archetypes"].fillna("").astype(str).to_numpy() != ""
    pairs = [(0, 1), (0, 2), (1, 2)]
    for ax, (i, j) in zip(axes[0], pairs, strict=True):
        x = optima[f"{TUNED_PARAMETERS[i]}_star"].to_numpy(float)
        y = optima[f"{TUNED_PARAMETERS[j]}_star"].to_numpy(float)
        for mask, face, label in (
            (interior, SIM_COLOR, "interior p*"),
            (~interior, "none", "p* on a bound"),
        ):
            ax.scatter(x[mask], y[mask], s=40, facecolors=face, edgecolors=SIM_COLOR, label=label)
        marked: list[tuple[float, float]] = []  # in fractions of the box
        for k in np.flatnonzero(hard):
            u, w = (x[k] - lo[i]) / (hi[i] - lo[i]), (y[k] - lo[j]) / (hi[j] - lo[j])
            if any(abs(u - a) < 0.06 and abs(w - b) < 0.08 for a, b in marked):
                continue  # one mark where hard optima (nearly) coincide: no overprint
            marked.append((u, w))
            ax.annotate("h", (x[k], y[k]), fontsize=8, xytext=(3, 3), textcoords="offset points")
        ax.set_xlim(lo[i] - 0.03 * (hi[i] - lo[i]), hi[i] + 0.03 * (hi[i] - lo[i]))
        ax.set_ylim(lo[j] - 0.03 * (hi[j] - lo[j]), hi[j] + 0.03 * (hi[j] - lo[j]))
        ax.set_xlabel(f"{PARAM_MATH[TUNED_PARAMETERS[i]]} [{UNITS[TUNED_PARAMETERS[i]]}]")
        ax.set_ylabel(f"{PARAM_MATH[TUNED_PARAMETERS[j]]} [{UNITS[TUNED_PARAMETERS[j]]}]")
    fig.legend(*axes[0][0].get_legend_handles_labels(), loc="outside upper right", ncols=2)
    fig.suptitle(
        "True optima $p^*$ of $J$ (h: hard participant: flat, narrow or noisy)",
        fontsize=10,
        x=0.02,
        ha="left",
    )
    for ax, (col, label) in zip(
        axes[1],
        (
            ("mass_kg", "body mass [kg]"),
            ("speed_kmh", "walking speed [km/h]"),
            ("noise_sd", "rating noise sd [points]"),
        ),
        strict=True,
    ):
        ax.hist(members[col].to_numpy(float), bins=10, color=SIM_COLOR, alpha=0.8)
        ax.set_xlabel(label)
        ax.set_ylabel("participants")
    return fig


def _participant_traces(traces: pd.DataFrame, column: str) -> pd.DataFrame:
    """Blocks x (strategy, member) of a trace column, averaged over seeds."""
    return traces.pivot_table(
        index="block", columns=["strategy", "member"], values=column, aggfunc="mean"
    )


def fig_regret_curves(traces: pd.DataFrame, threshold: float = 0.05) -> Figure:
    """Normalised regret of each strategy's recommendation after every block: median over
    participants (seed means) and the 25-75 % band; right: regret of the walked blocks."""
    fig = book_figure(8.0, 4.6)
    ax_rec, ax_walk = fig.subplots(1, 2, sharey=True)
    for ax, column, title in (
        (ax_rec, "regret", "recommendation\nafter block $k$"),
        (ax_walk, "walked_regret", "block $k$ as walked\n(what the user lives through)"),
    ):
        table = _participant_traces(traces, column)
        for name in _order(list(traces["strategy"].unique())):
            part = table[name].to_numpy(float)
            k = table.index.to_numpy(int)
            med = np.median(part, axis=1)
            q1, q3 = np.quantile(part, [0.25, 0.75], axis=1)
            color = STRATEGY_COLORS.get(name, "k")
            ax.plot(k, med, color=color, label=STRATEGY_LABELS.get(name, name), lw=1.6)
            ax.fill_between(k, q1, q3, color=color, alpha=0.12, lw=0)
        ax.axhline(threshold, color="k", lw=0.8, ls=":")
        ax.set_xlabel("block $k$")
        ax.set_title(title, fontsize=10)
        ax.set_ylim(-0.02, 1.0)
    ax_rec.set_ylabel("normalised regret (median, 25-75 % band)")
    fig.legend(*ax_rec.get_legend_handles_labels(), loc="outside upper center", ncols=4)
    return fig


def fig_final_regret(episodes: pd.DataFrame) -> Figure:
    """Final regret per strategy: one dot per participant (seed mean), box over them."""
    fig = book_figure(8.0, 4.2)
    ax = fig.subplots()
    per = episodes.groupby(["strategy", "member"])["final_regret"].mean()
    names = _order(list(episodes["strategy"].unique()))
    data = [per[n].to_numpy(float) for n in names]
    ax.boxplot(data, positions=np.arange(len(names)), widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)  # jitter only
    for i, (n, v) in enumerate(zip(names, data, strict=True)):
        ax.scatter(
            i + rng.uniform(-0.15, 0.15, len(v)),
            v,
            s=14,
            color=STRATEGY_COLORS.get(n, "k"),
            zorder=3,
        )
    ax.set_xticks(
        np.arange(len(names)),
        [STRATEGY_LABELS.get(n, n).replace(" (", "\n(") for n in names],
        rotation=30,
        ha="right",
        rotation_mode="anchor",
    )
    ax.set_ylabel("final normalised regret")
    ax.set_ylim(-0.02, 1.0)
    return fig


def fig_learning_curve(curve: pd.DataFrame, deployed: int = 10) -> Figure:
    """Thesis OPI trained offline on K random blocks: final regret after `deployed` greedy
    blocks (mean and bootstrap interval over participants) and the one-step improvement
    shares (deployed steps; offline from every training block)."""
    fig = book_figure(8.0, 4.2)
    ax_r, ax_s = fig.subplots(1, 2)
    K = curve["K"].to_numpy(float)
    ax_r.plot(K, curve["final_regret_mean"], "o-", color=STRATEGY_COLORS["thesis_opi"])
    ax_r.fill_between(
        K,
        curve["final_regret_lo"],
        curve["final_regret_hi"],
        color=STRATEGY_COLORS["thesis_opi"],
        alpha=0.2,
    )
    ax_r.set_xscale("log")
    ax_r.set_xticks(K, [str(int(k)) for k in K])
    ax_r.xaxis.set_minor_formatter(NullFormatter())  # within a decade, log minor ticks get labels
    ax_r.set_xlabel("random blocks $K$ before training")
    ax_r.set_ylabel(f"final regret after {deployed} greedy blocks")
    ax_r.set_ylim(-0.02, 1.0)
    for col, label, style in (
        ("deployed_share", "deployed steps", "o-"),
        ("offline_share", "from every training block", "s--"),
    ):
        ax_s.plot(K, curve[f"{col}_mean"], style, label=label)
        ax_s.fill_between(K, curve[f"{col}_lo"], curve[f"{col}_hi"], alpha=0.15)
    ax_s.axhline(0.5, color="k", lw=0.8, ls=":")
    ax_s.set_xscale("log")
    ax_s.set_xticks(K, [str(int(k)) for k in K])
    ax_s.xaxis.set_minor_formatter(NullFormatter())  # within a decade, log minor ticks get labels
    ax_s.set_xlabel("random blocks $K$ before training")
    ax_s.set_ylabel("share of updates that improve the true $J$")
    ax_s.set_ylim(0, 1)
    ax_s.yaxis.set_major_formatter(PercentFormatter(1.0))
    fig.legend(*ax_s.get_legend_handles_labels(), loc="outside upper center", ncols=2)
    return fig
