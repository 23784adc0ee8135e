"""One style for every figure of the book."""

from __future__ import annotations

from typing import Any

import matplotlib as mpl

PARAM_COLORS = {"d_plant": "#1b9e77", "theta_trig": "#d95f02", "tau_lim": "#7570b3"}
RATING_COLORS = {"comfort": "#e7298a", "assistance": "#66a61e"}
FSM_COLORS = {0: "#ffffff", 1: "#fde0c5", 2: "#d6eaf8", 3: "#d5f5e3"}
FSM_LABELS = {0: "swing", 1: "early stance", 2: "rollover", 3: "push-off"}
HEALTHY_COLOR = "#4d4d4d"
SIM_COLOR = "#2166ac"

STYLE: dict[str, Any] = {
    "figure.dpi": 110,
    "savefig.dpi": 110,
    "figure.figsize": (8.0, 4.5),
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "font.family": "DejaVu Sans",
    "svg.hashsalt": "elsa-hitl",
}


def apply_style() -> None:
    """Apply the book style to matplotlib (call once per notebook)."""
    mpl.rcParams.update(STYLE)  # type: ignore[arg-type]  # keys are checked by matplotlib
