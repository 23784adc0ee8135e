"""Figures of "Making OPI tune": the curvature collapse and the default beside the thesis's.

Every function reads saved stage tables (data/diagnosis/, data/metrics/default_opi_*) as
DataFrames; none imports the simulator or the evaluation package (layering contract).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from elsa_hitl.figures.style import SIM_COLOR, book_figure, legend_beside


def fig_curvature_trajectory(trajectory: pd.DataFrame, sdp_eps: float) -> Figure:
    """lambda_min(S_aa) over the policy-iteration steps of each mechanism experiment, on a
    log axis, with the SDP floor sdp_eps drawn."""
    fig = book_figure(8.0, 4.2)
    ax = fig.subplots()
    for label, part in trajectory.groupby("variant", sort=False):
        ax.plot(part["iteration"], part["lambda_min"], "o-", ms=3, label=str(label))
    ax.axhline(sdp_eps, color="k", ls=":", lw=1)
    ax.annotate("SDP floor $\\epsilon$", (1, sdp_eps), xytext=(0, 4), textcoords="offset points")
    ax.set_yscale("log")
    ax.set_xlabel("policy-iteration step")
    ax.set_ylabel("$\\lambda_{min}(S_{aa})$ (normalised units)")
    ax.set_title("Curvature of Q in the action (simulated participant VP01)")
    legend_beside(ax)
    return fig


def _spread_out(x: np.ndarray, y: np.ndarray, first: int = 0, gap: float = 0.07) -> list[int]:
    """Points to label so that no two labels overprint: `first`, then every point farther
    than `gap` (in fractions of the data's range on each axis) from every labelled one."""

    def unit(v: np.ndarray) -> np.ndarray:
        span = float(np.nanmax(v) - np.nanmin(v)) or 1.0
        return np.asarray((v - np.nanmin(v)) / span, dtype=float)

    u, w = unit(x), unit(y)
    chosen: list[int] = []
    for k in [first, *(i for i in range(len(u)) if i != first)]:
        if all(abs(u[k] - u[j]) > gap * 2.5 or abs(w[k] - w[j]) > gap for j in chosen):
            chosen.append(k)
    return chosen


def fig_cohort_curvature(cohort: pd.DataFrame, sdp_eps: float) -> Figure:
    """Per participant: median lambda_min of the thesis OPI's S_aa against the median final
    regret of the closed-loop study (hollow: optimum on a bound of the box)."""
    fig = book_figure(7.5, 4.2)
    ax = fig.subplots()
    interior = cohort["optimum_interior"].astype(bool).to_numpy()
    x = np.maximum(cohort["lambda_min_median"].to_numpy(float), sdp_eps / 10)
    y = cohort["final_regret_median"].to_numpy(float)
    ax.scatter(x[interior], y[interior], color=SIM_COLOR, label="interior optimum")
    ax.scatter(
        x[~interior],
        y[~interior],
        facecolor="none",
        edgecolor=SIM_COLOR,
        label="optimum on a bound",
    )
    for k in _spread_out(np.log10(x), y, first=list(cohort["participant"]).index("VP01")
                         if "VP01" in set(cohort["participant"]) else 0):  # fmt: skip
        name = cohort["participant"].iloc[k]
        ax.annotate(
            str(name), (x[k], y[k]), xytext=(3, 2), textcoords="offset points", fontsize=7.5
        )
    ax.axvline(sdp_eps, color="k", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("median $\\lambda_{min}(S_{aa})$ of the first model")
    ax.set_ylabel("median final regret (thesis OPI)")
    ax.set_title("Virtual cohort (simulated): curvature and regret")
    legend_beside(ax)
    return fig


def fig_one_step(table: pd.DataFrame, labels: dict[str, str]) -> Figure:
    """J at every block's parameters (x) against J at each model's one-step recommendation
    from that block (y), one panel per model; above the diagonal: improved."""
    fig = book_figure(8.0, 4.4)
    axes = fig.subplots(1, len(labels), sharex=True, sharey=True, squeeze=False)[0]
    x = table["J"].to_numpy(float)
    for ax, (key, title) in zip(axes, labels.items(), strict=True):
        y = table[f"{key}_J"].to_numpy(float)
        better = y > x
        ax.scatter(x[better], y[better], s=14, color="#2ca02c", label="improved")
        ax.scatter(x[~better], y[~better], s=14, color="#d62728", label="worse")
        lim = [np.nanmin([x, y]), np.nanmax([x, y])]
        ax.plot(lim, lim, "k:", lw=1)
        ax.set_title(f"{title}: {int(better.sum())} of {len(x)} blocks improve", fontsize=10)
        ax.set_xlabel("true $J$ at the block's parameters")
    axes[0].set_ylabel("true $J$ at the recommendation")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right upper")
    fig.suptitle("One-step recommendations on the simulated participant VP01", fontsize=11)
    return fig
