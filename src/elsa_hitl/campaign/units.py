"""Rows and display units of the per-axis tables (Tables 8.1, D.1, E.1, F.1, G.1): which
validation metrics they show, under which label, and shares printed in percent like the
thesis."""

from __future__ import annotations

from typing import Any

import numpy as np

TABLE_ROWS = (
    ("bellman_rmse", "Bellman RMSE"),
    ("relative_rmse", "relative RMSE [%]"),
    ("saturated_at_least_one", "sat. >= 1 dim [%]"),
    ("saturation_d_plant", "sat. d_plant [%]"),
    ("saturation_theta_trig", "sat. theta_trig [%]"),
    ("saturation_tau_lim", "sat. tau_lim [%]"),
    ("saturation_budget", "saturation budget [%]"),
    ("sensitivity_median", "sens. median"),
    ("sensitivity_p95", "sens. p95"),
    ("sensitivity_max", "sens. max"),
    ("cv_train_rmse", "CV train RMSE"),
    ("cv_val_rmse", "CV val RMSE"),
    ("cv_overfit_ratio", "CV overfit ratio"),
    ("S_frobenius", "||S||_F"),
    ("S11", "S[1,1] (bias)"),
    ("S_aa_d_plant", "S_aa[d_plant]"),
    ("S_aa_theta_trig", "S_aa[theta_trig]"),
    ("S_aa_tau_lim", "S_aa[tau_lim]"),
    ("S_corr_baseline", "corr(S, S_baseline), bias excluded"),
    ("inaccurate_solves", "evaluation solves at reduced accuracy"),
)
"""Rows of the per-axis tables (Tables 8.1, D.1, E.1, F.1, G.1); [%] rows are shares
printed as percentages, like the thesis."""

PERCENT_ROWS = frozenset(
    {
        "relative_rmse",
        "saturated_at_least_one",
        "saturation_d_plant",
        "saturation_theta_trig",
        "saturation_tau_lim",
        "saturation_budget",
        "saturation_tau_lim_upper",
    }
)
"""Metrics that are shares (fractions in the metrics files, percent in every table)."""


def display_value(key: str, value: float) -> float:
    """A metric in the thesis's units: shares (PERCENT_ROWS) in percent, others as they are."""
    return 100.0 * value if key in PERCENT_ROWS else value


def format_axis_table(table: Any) -> Any:
    """Display strings for axis_table / axis_comparison: shares in percent with one
    decimal, counts as integers, everything else to four significant digits, '-' where a
    number is missing."""
    labels = dict(TABLE_ROWS)
    percent = {labels[k] for k in PERCENT_ROWS if k in labels}
    counts = {labels["inaccurate_solves"]}

    def cell(label: str, value: float) -> str:
        if not np.isfinite(value):
            return "-"
        if label in percent:
            return f"{value:.1f}"
        if label in counts:
            return f"{value:.0f}"
        return f"{value:.4g}"

    out = table.astype(object)
    for label in table.index:
        out.loc[label] = [cell(str(label), float(v)) for v in table.loc[label]]
    return out
