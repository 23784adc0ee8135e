"""The clinic's calibration on the virtual cohort: coverage of its intervals, hit rates of its
coverage warning (stage `calibration`, `evaluation.calibration.summarise`)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.figures.style import PARAM_COLORS, book_figure, legend_beside

QUANTITIES = (*TUNED_PARAMETERS, "joint (3 parameters)", "next-block objective")
"""The rows of the coverage panel, in order."""
LABELS = {
    "d_plant": r"$d_{plant}$",
    "theta_trig": r"$\theta_{trig}$",
    "tau_lim": r"$\tau_{lim}$",
    "joint (3 parameters)": "all three\nat once",
    "next-block objective": "next-block\nreward",
}


def _row(summary: pd.DataFrame, quantity: str, kind: str, subset: str | None = None) -> pd.Series:
    rows = summary[(summary["quantity"] == quantity) & (summary["kind"] == kind)]
    if subset is not None:
        rows = rows[rows["subset"] == subset]
    if rows.empty:
        raise ValueError(f"calibration summary: no row for {quantity!r} ({kind}, {subset})")
    return rows.iloc[0]


def _hit_order(kind: str) -> tuple[int, float, str]:
    """Inside first, then outside by margin, then the queries of unknown side."""
    if kind.startswith("inside"):
        return (0, 0.0, kind)
    if kind.startswith("outside"):
        return (1, float(kind.split(":")[1].split("%")[0]), kind)
    return (2, 0.0, kind)


def coverage_rows(summary: pd.DataFrame) -> pd.DataFrame:
    """One row per quantity and kind (raw; calibrated out of sample with one factor per
    parameter, as the clinic applies them, also for the joint row): rate and
    participant-bootstrap interval, as shares."""
    out = []
    for q in QUANTITIES:
        subset = "J on the pipeline's scales" if q == "next-block objective" else "all queries"
        for kind in ("raw", "calibrated"):
            r = _row(summary, q, kind, subset)
            out.append(
                {
                    "quantity": q,
                    "kind": kind,
                    "rate": float(r["rate"]),
                    "lo": float(r["cluster_lo"]),
                    "hi": float(r["cluster_hi"]),
                    "total": int(r["total"]),
                }
            )
    return pd.DataFrame(out)


def fig_calibration(summary: pd.DataFrame, level: float, band: tuple[float, float]) -> Figure:
    """Top: coverage of the clinic's level-intervals over the cohort's queries, raw and
    calibrated on the other half of the cohort (bars: participant-bootstrap 95 % intervals),
    against the target band. Bottom: how often the coverage warning fires, per kind of query
    (outside the hull must fire, inside must not)."""
    rows = coverage_rows(summary)
    fig = book_figure(8.0, 7.2)
    ax, bx = fig.subplots(2, 1, height_ratios=(1.0, 1.1))
    y = np.arange(len(QUANTITIES))
    for j, (kind, color, dy) in enumerate(
        (("raw", "#999999", 0.18), ("calibrated", "#2166ac", -0.18))
    ):
        part = rows[rows["kind"] == kind].set_index("quantity").loc[list(QUANTITIES)]
        rate = 100 * part["rate"].to_numpy()
        err = 100 * np.abs(part[["lo", "hi"]].to_numpy().T - part["rate"].to_numpy())
        ax.errorbar(
            rate,
            y + dy,
            xerr=err,
            fmt="o",
            color=color,
            capsize=3,
            label="raw ensemble quantiles" if j == 0 else "calibrated (other half)",
        )
    ax.axvspan(
        100 * band[0],
        100 * band[1],
        color="#b8e186",
        alpha=0.4,
        lw=0,
        label=f"target {band[0]:.0%}-{band[1]:.0%}",
    )
    ax.axvline(100 * level, color="k", lw=0.8, ls="--")
    ax.set_yticks(y, [LABELS[q] for q in QUANTITIES])
    ax.invert_yaxis()
    ax.set_xlabel(f"queries whose truth lies in the {level:.0%} interval [%]")
    ax.set_xlim(min(40.0, 100 * rows["lo"].min() - 5), 100)
    ax.set_title("Coverage of the clinic's intervals")
    legend_beside(ax)
    for t, q in zip(ax.get_yticklabels(), QUANTITIES, strict=True):
        if q in PARAM_COLORS:
            t.set_color(PARAM_COLORS[q])

    hits = summary[summary["quantity"] == "coverage warning fires"].copy()
    hits = hits.iloc[
        sorted(range(len(hits)), key=lambda i: _hit_order(str(hits["subset"].iloc[i])))
    ]
    yb = np.arange(len(hits))
    colors = [
        "#d6604d"
        if str(s).startswith("outside")
        else "#4393c3"
        if str(s).startswith("inside")
        else "#999999"
        for s in hits["subset"]
    ]
    bx.barh(yb, 100 * hits["rate"].to_numpy(), color=colors)
    bx.errorbar(
        100 * hits["rate"].to_numpy(),
        yb,
        fmt="none",
        ecolor="k",
        capsize=2,
        lw=0.8,
        xerr=100 * np.abs(hits[["ci_lo", "ci_hi"]].to_numpy().T - hits["rate"].to_numpy()),
    )
    bx.axvline(90, color="#d6604d", lw=0.8, ls="--")
    bx.axvline(10, color="#4393c3", lw=0.8, ls="--")
    bx.set_yticks(
        yb, [f"{s} (n = {int(n)})" for s, n in zip(hits["subset"], hits["total"], strict=True)]
    )
    bx.invert_yaxis()
    bx.set_xlim(0, 100)
    bx.set_xlabel("queries on which the coverage warning fires [%]")
    bx.set_title("Coverage warning")
    return fig
