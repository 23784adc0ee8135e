"""Figures of the transitions and training chapters: 8.1, 8.2, 8.3, B.1, B.2 and companions."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import PercentFormatter
from scipy.stats import norm

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.figures.style import (
    PARAM_COLORS,
    PARAM_MATH,
    SIM_COLOR,
    book_figure,
    legend_above,
    legend_beside,
)
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import History, mu_layout
from elsa_hitl.learn.opi.loop import residual_band


def fig_action_coverage(
    actions: np.ndarray,
    params_from: np.ndarray,
    half_range: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> Figure:
    """Real-transition actions (normalised) against the admissible box of their block."""
    fig = book_figure(8.0, 3.6)
    axes = fig.subplots(1, 3)
    for i, (ax, name) in enumerate(zip(axes, TUNED_PARAMETERS, strict=True)):
        x = params_from[:, i]
        a = actions[:, i] / half_range[i]
        ax.fill_between(
            np.sort(x),
            (lo[:, i] / half_range[i])[np.argsort(x)],
            (hi[:, i] / half_range[i])[np.argsort(x)],
            color="#eeeeee",
            label="admissible (Eq. 5.4)",
        )
        ax.plot(x, a, "o", ms=4, color=PARAM_COLORS[name])
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel(f"{PARAM_MATH[name]} of the block")
        ax.set_ylabel(f"normalised update of {PARAM_MATH[name]}")
    legend_above(fig, axes[0], ncols=1)
    return fig


def fig_state_distributions(states: pd.DataFrame, scale: np.ndarray) -> Figure:
    """Distributions of the normalised states s / max|s| per feature."""
    fig = book_figure(8.0, 4.8)
    axes = fig.subplots(2, 3, sharey=True).ravel()
    for i, ax in enumerate(axes):
        v = states[f"s{i + 1}"].to_numpy(float) / scale[i]
        ax.hist(v, bins=40, color=SIM_COLOR, alpha=0.8)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlim(-1.05, 1.05)
        ax.set_xlabel(f"$s_{i + 1}$ ({FEATURES[i]})")
    axes[0].set_ylabel("cycles")
    axes[3].set_ylabel("cycles")
    fig.suptitle("normalised states (0 = on the healthy reference)")
    return fig


def fig_8_1(history: History) -> Figure:
    """Figure 8.1: ||S(i) - S(i-1)||_F per iteration, the retained iterate, the stop."""
    d = np.asarray(history.delta)
    it = np.arange(1, d.size + 1)
    fig = book_figure(8.0, 4.0)
    ax = fig.subplots()
    ax.semilogy(it, d, "o-", color=SIM_COLOR, ms=4)
    ax.plot(
        history.best + 1,
        d[history.best],
        "o",
        ms=11,
        mfc="none",
        mec="#1b9e77",
        mew=2,
        label=f"$S_{{best}}$: $i$ = {history.best + 1}, "
        f"$\\|\\Delta S\\|_F$ = {d[history.best]:.3g}",
    )
    ax.axvline(
        d.size, color="#d95f02", ls="--", label=f"stop: {history.stop_rule} at $i$ = {d.size}"
    )
    ax.set_xlabel("OPI iteration $i$")
    ax.set_ylabel(FROBENIUS_STEP)
    ax.set_title("Figure 8.1 - convergence of the baseline")
    legend_beside(ax)
    return fig


def fig_b_1(history: History, tol: float, band_from: int) -> Figure:
    """Figure B.1: the contraction phase and the residual band of ||dS||_F.

    The two phases exist only when a neighbourhood detector stopped the run (limit cycle,
    plateau, no progress: `loop.NEIGHBOURHOOD_STOPS`); the band is then the range from
    iteration `band_from` on, as the reproduction report measures it (params.yaml
    report.band_from_iteration). A run still contracting at its iteration limit, or strictly
    converged, is drawn without phases and says so in its title."""
    d = np.asarray(history.delta)
    it = np.arange(1, d.size + 1)
    fig = book_figure(8.0, 4.0)
    ax = fig.subplots()
    band = residual_band(history, band_from)
    if band is not None:
        ax.axvspan(0.5, band_from - 0.5, color="#fde0c5", lw=0, label="phase 1: contraction")
        ax.axvspan(
            band_from - 0.5, d.size + 0.5, color="#d6eaf8", lw=0, label="phase 2: residual band"
        )
        ax.axhspan(*band, color="#2166ac", alpha=0.12, lw=0)
        title = (
            f"Figure B.1 - two phases; band [{band[0]:.3g}, {band[1]:.3g}] from $i$ = {band_from}"
        )
    else:
        title = f"Figure B.1 - no residual band: stop {history.stop_rule} at $i$ = {d.size}"
    ax.semilogy(it, d, "o-", color=SIM_COLOR, ms=4)
    ax.axhline(tol, color="k", ls=":", lw=0.8, label=f"strict tolerance {tol:g}")
    ax.set_xlabel("OPI iteration $i$")
    ax.set_ylabel(FROBENIUS_STEP)
    ax.set_title(title)
    legend_beside(ax)
    return fig


def fig_8_2(residuals: np.ndarray) -> Figure:
    """Figure 8.2: histogram of the Bellman residuals with a fitted Gaussian."""
    mu, sd = float(residuals.mean()), float(residuals.std())
    rmse = float(np.sqrt(np.mean(residuals**2)))
    fig = book_figure(8.0, 4.0)
    ax = fig.subplots()
    ax.hist(
        residuals,
        bins=120,
        density=True,
        color=SIM_COLOR,
        alpha=0.7,
        label=f"{residuals.size:,} pseudo-transitions",
    )
    x = np.linspace(residuals.min(), residuals.max(), 400)
    ax.plot(
        x,
        norm.pdf(x, mu, sd),
        color="#d95f02",
        lw=2,
        label=f"$\\mathcal{{N}}(\\mu$ = {mu:.3f}, $\\sigma$ = {sd:.3f})",
    )
    ax.set_xlabel("Bellman residual $e = Q(s, a) - U - \\gamma\\, Q(s', \\pi(s'))$")
    ax.set_ylabel("density")
    ax.set_title(f"Figure 8.2 - Bellman residuals at $S_{{best}}$, RMSE = {rmse:.3f}")
    legend_beside(ax)
    return fig


FROBENIUS_STEP = r"$\|S^{(i)} - S^{(i-1)}\|_F$"
"""Axis label of the OPI convergence figures (8.1, B.1, B.2, G.2)."""
SENSITIVITY = r"sensitivity $\|\delta a\| \,/\, \|\delta s\|$"
"""Axis label of the sensitivity figures (8.5, 8.8, F.2)."""


def mu_tex_labels(config: OPIConfig) -> list[str]:
    """`mu_labels` as mathtext: $1$, $x_1$.., $p_1$.., $a_1$.. ($p_1{+}a_1$.. post-decision)."""
    out = []
    for label in mu_labels(config):
        if label == "1":
            out.append("$1$")
        elif label.startswith("p+a"):
            out.append(f"$p_{label[3:]}{{+}}a_{label[3:]}$")
        else:
            out.append(f"${label[0]}_{label[1:]}$")
    return out


def mu_labels(config: OPIConfig) -> list[str]:
    """Labels of mu: 1, x1..x6 (the features), p1..p3 (the parameters), a1..a3 (the actions;
    p+a1..p+a3 for a post-decision Q-function), as config.state has them."""
    labels = ["1"] if config.use_bias else []
    if config.sees_features:
        labels += [f"x{i + 1}" for i in range(config.n_features)]
    if config.sees_parameters:
        labels += [f"p{i + 1}" for i in range(config.n_actions)]
    act = "p+a" if config.post_decision else "a"
    return labels + [f"{act}{i + 1}" for i in range(config.n_actions)]


def fig_8_3(S: np.ndarray, config: OPIConfig) -> Figure:
    """Figure 8.3: the learned S with bias, state and action blocks separated."""
    labels = mu_tex_labels(config)
    n = S.shape[0]
    lim = float(np.abs(S).max())
    fig = book_figure(7.5, 6.8)
    ax = fig.subplots()
    im = ax.imshow(S, cmap="RdBu_r", vmin=-lim, vmax=lim)
    size = 7.5 if n <= 10 else 7.0
    for i in range(n):
        for j in range(n):
            ax.text(j, i, f"{S[i, j]:.2f}", ha="center", va="center", fontsize=size)
    bias, ss, _ = mu_layout(config)
    for edge in ([0.5] if bias is not None else []) + [ss.stop - 0.5]:
        ax.axhline(edge, color="k", lw=1.5)
        ax.axvline(edge, color="k", lw=1.5)
    ax.set_xticks(range(n), labels)
    ax.set_yticks(range(n), labels)
    ax.grid(False)
    fig.colorbar(im, ax=ax, shrink=0.8, label="entry of $S$")
    ax.set_title(
        "Figure 8.3 - learned $S$ ($a_1, a_2, a_3$: updates of "
        + ", ".join(PARAM_MATH[p] for p in TUNED_PARAMETERS)
        + ")"
    )
    return fig


def fig_b_2(small: History, full: History, n_small: int, n_full: int) -> Figure:
    """Figure B.2: Frobenius histories trained on the first n_small vs all real transitions."""
    fig = book_figure(8.0, 4.0)
    ax = fig.subplots()
    for h, n, col in ((small, n_small, "#d95f02"), (full, n_full, SIM_COLOR)):
        d = np.asarray(h.delta)
        ax.semilogy(
            np.arange(1, d.size + 1),
            d,
            "o-",
            ms=3,
            color=col,
            label=f"{n} real transitions: $S_{{best}}$ {d[h.best]:.3g} at $i$ = {h.best + 1}",
        )
    ax.set_xlabel("OPI iteration $i$")
    ax.set_ylabel(FROBENIUS_STEP)
    ax.set_title("Figure B.2 - histories by dataset size")
    legend_beside(ax)
    return fig


def fig_8_4(metrics: dict[str, float]) -> Figure:
    """Figure 8.4: saturation rate per parameter, split by lower and upper bound."""
    fig = book_figure(7.0, 3.8)
    ax = fig.subplots()
    x = np.arange(len(TUNED_PARAMETERS))
    lower = [100 * metrics[f"saturation_{p}_lower"] for p in TUNED_PARAMETERS]
    upper = [100 * metrics[f"saturation_{p}_upper"] for p in TUNED_PARAMETERS]
    b1 = ax.bar(x, lower, color="#6baed6", label="at the lower bound")
    b2 = ax.bar(x, upper, bottom=lower, color="#08519c", label="at the upper bound")
    for i, (lo, up) in enumerate(zip(lower, upper, strict=True)):
        ax.text(i, lo + up + 1, f"{lo + up:.1f} %", ha="center", fontsize=9)
    ax.set_xticks(x, [f"$\\Delta${PARAM_MATH[p]}" for p in TUNED_PARAMETERS])
    ax.set_ylabel("states with a saturated update [%]")
    ax.set_ylim(0, 110)
    ax.set_title(
        "Figure 8.4 - saturation; at least one parameter: "
        f"{100 * metrics['saturated_at_least_one']:.1f} %"
    )
    legend_beside(ax, handles=[b1, b2])
    return fig


def fig_8_5(sensitivity: np.ndarray) -> Figure:
    """Figure 8.5: CDF of ||delta a|| / ||delta s|| with median, p95 and max marked."""
    s = np.sort(sensitivity)
    cdf = np.arange(1, s.size + 1) / s.size
    med, p95, mx = np.median(s), np.quantile(s, 0.95), s.max()
    fig = book_figure(8.0, 4.0)
    ax = fig.subplots()
    ax.plot(s, cdf, color=SIM_COLOR, lw=2)
    for v, name, col in (
        (med, "median", "#1b9e77"),
        (p95, "p95", "#d95f02"),
        (mx, "max", "#7570b3"),
    ):
        ax.axvline(v, color=col, ls="--", label=f"{name} = {v:.2f}")
    ax.set_xscale("log")
    ax.set_xlabel(SENSITIVITY + " (normalised units)")
    ax.set_ylabel("share of states")
    ax.yaxis.set_major_formatter(PercentFormatter(1.0))
    ax.set_title("Figure 8.5 - policy sensitivity to a 2 % feature perturbation")
    legend_beside(ax)
    return fig


def fig_greedy_vs_data(actions: np.ndarray, data_actions: np.ndarray) -> Figure:
    """Greedy updates over every state against the dataset's updates, per parameter."""
    fig = book_figure(8.0, 3.5)
    axes = fig.subplots(1, 3)
    for i, (ax, name) in enumerate(zip(axes, TUNED_PARAMETERS, strict=True)):
        lo = min(actions[:, i].min(), data_actions[:, i].min())
        hi = max(actions[:, i].max(), data_actions[:, i].max())
        bins = np.linspace(lo, hi, 30)
        ax.hist(
            data_actions[:, i], bins=bins, alpha=0.6, color="#999999", label="dataset", density=True
        )
        ax.hist(
            actions[:, i],
            bins=bins,
            alpha=0.6,
            color=PARAM_COLORS[name],
            label="greedy policy",
            density=True,
        )
        ax.set_xlabel(f"update of {PARAM_MATH[name]}")
    axes[0].set_ylabel("density")
    legend_above(fig, axes[0], ncols=2)
    return fig
