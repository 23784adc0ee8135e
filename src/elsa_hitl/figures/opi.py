"""Figures of the transitions and training chapters: 8.1, 8.2, 8.3, B.1, B.2 and companions."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy.stats import norm

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.figures.style import PARAM_COLORS, SIM_COLOR
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import History, mu_layout


def fig_action_coverage(
    actions: np.ndarray,
    params_from: np.ndarray,
    half_range: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> Figure:
    """Real-transition actions (normalised) against the admissible box of their block."""
    fig = Figure(figsize=(10.0, 3.4), layout="constrained")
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
        ax.set_xlabel(f"{name} of the block")
        ax.set_ylabel(f"normalised update of {name}")
    axes[0].legend(loc="lower left")
    return fig


def fig_state_distributions(states: pd.DataFrame, scale: np.ndarray) -> Figure:
    """Distributions of the normalised states s / max|s| per feature."""
    fig = Figure(figsize=(10.0, 3.2), layout="constrained")
    axes = fig.subplots(1, 6, sharey=True)
    for i, ax in enumerate(axes):
        v = states[f"s{i + 1}"].to_numpy(float) / scale[i]
        ax.hist(v, bins=40, color=SIM_COLOR, alpha=0.8)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlim(-1.05, 1.05)
        ax.set_xlabel(f"s{i + 1} ({FEATURES[i]})")
    axes[0].set_ylabel("cycles")
    fig.suptitle("normalised states (0 = on the healthy reference)")
    return fig


def fig_8_1(history: History) -> Figure:
    """Figure 8.1: ||S(i) - S(i-1)||_F per iteration, the retained iterate, the stop."""
    d = np.asarray(history.delta)
    it = np.arange(1, d.size + 1)
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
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
        label=f"S_best: i = {history.best + 1}, ||dS||_F = {d[history.best]:.3g}",
    )
    ax.axvline(d.size, color="#d95f02", ls="--", label=f"stop: {history.stop_rule} at i = {d.size}")
    ax.set_xlabel("OPI iteration i")
    ax.set_ylabel("||S(i) - S(i-1)||_F")
    ax.set_title("Figure 8.1 - convergence of the baseline")
    ax.legend()
    return fig


def fig_b_1(history: History, tol: float, band_factor: float = 2.0) -> Figure:
    """Figure B.1: the contraction phase and the residual band of ||dS||_F.

    Phase 2 starts at the first iterate within band_factor of the final band level (the
    median of the last third of the history)."""
    d = np.asarray(history.delta)
    it = np.arange(1, d.size + 1)
    level = float(np.median(d[-max(3, d.size // 3) :]))
    start = int(np.argmax(d <= band_factor * level)) + 1
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.axvspan(0.5, start - 0.5, color="#fde0c5", lw=0, label="phase 1: contraction")
    ax.axvspan(start - 0.5, d.size + 0.5, color="#d6eaf8", lw=0, label="phase 2: residual band")
    lo, hi = d[start - 1 :].min(), d[start - 1 :].max()
    ax.axhspan(lo, hi, color="#2166ac", alpha=0.12, lw=0)
    ax.semilogy(it, d, "o-", color=SIM_COLOR, ms=4)
    ax.axhline(tol, color="k", ls=":", lw=0.8, label=f"strict tolerance {tol:g}")
    ax.set_xlabel("OPI iteration i")
    ax.set_ylabel("||S(i) - S(i-1)||_F")
    ax.set_title(f"Figure B.1 - two phases; band [{lo:.3g}, {hi:.3g}]")
    ax.legend(loc="upper right")
    return fig


def fig_8_2(residuals: np.ndarray) -> Figure:
    """Figure 8.2: histogram of the Bellman residuals with a fitted Gaussian."""
    mu, sd = float(residuals.mean()), float(residuals.std())
    rmse = float(np.sqrt(np.mean(residuals**2)))
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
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
        x, norm.pdf(x, mu, sd), color="#d95f02", lw=2, label=f"N(mu = {mu:.3f}, sigma = {sd:.3f})"
    )
    ax.set_xlabel("Bellman residual e = Q(s, a) - U - gamma Q(s', pi(s'))")
    ax.set_ylabel("density")
    ax.set_title(f"Figure 8.2 - Bellman residuals at S_best, RMSE = {rmse:.3f}")
    ax.legend()
    return fig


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
    labels = mu_labels(config)
    n = S.shape[0]
    lim = float(np.abs(S).max())
    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    ax = fig.subplots()
    im = ax.imshow(S, cmap="RdBu_r", vmin=-lim, vmax=lim)
    for i in range(n):
        for j in range(n):
            ax.text(j, i, f"{S[i, j]:.2f}", ha="center", va="center", fontsize=6.5)
    bias, ss, _ = mu_layout(config)
    for edge in ([0.5] if bias is not None else []) + [ss.stop - 0.5]:
        ax.axhline(edge, color="k", lw=1.5)
        ax.axvline(edge, color="k", lw=1.5)
    ax.set_xticks(range(n), labels)
    ax.set_yticks(range(n), labels)
    ax.grid(False)
    fig.colorbar(im, ax=ax, shrink=0.8)
    ax.set_title("Figure 8.3 - learned S (a1 = d_plant, a2 = theta_trig, a3 = tau_lim updates)")
    return fig


def fig_b_2(small: History, full: History, n_small: int, n_full: int) -> Figure:
    """Figure B.2: Frobenius histories trained on the first n_small vs all real transitions."""
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = fig.subplots()
    for h, n, col in ((small, n_small, "#d95f02"), (full, n_full, SIM_COLOR)):
        d = np.asarray(h.delta)
        ax.semilogy(
            np.arange(1, d.size + 1),
            d,
            "o-",
            ms=3,
            color=col,
            label=f"{n} real transitions: S_best {d[h.best]:.3g} at i = {h.best + 1}",
        )
    ax.set_xlabel("OPI iteration i")
    ax.set_ylabel("||S(i) - S(i-1)||_F")
    ax.set_title("Figure B.2 - histories by dataset size")
    ax.legend()
    return fig


def fig_8_4(metrics: dict[str, float]) -> Figure:
    """Figure 8.4: saturation rate per parameter, split by lower and upper bound."""
    fig = Figure(figsize=(7.0, 3.8), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(TUNED_PARAMETERS))
    lower = [100 * metrics[f"saturation_{p}_lower"] for p in TUNED_PARAMETERS]
    upper = [100 * metrics[f"saturation_{p}_upper"] for p in TUNED_PARAMETERS]
    b1 = ax.bar(x, lower, color="#6baed6", label="at the lower bound")
    b2 = ax.bar(x, upper, bottom=lower, color="#08519c", label="at the upper bound")
    for i, (lo, up) in enumerate(zip(lower, upper, strict=True)):
        ax.text(i, lo + up + 1, f"{lo + up:.1f} %", ha="center", fontsize=9)
    ax.set_xticks(x, [f"delta {p}" for p in TUNED_PARAMETERS])
    ax.set_ylabel("states with a saturated update [%]")
    ax.set_ylim(0, 110)
    ax.set_title(
        "Figure 8.4 - saturation; at least one parameter: "
        f"{100 * metrics['saturated_at_least_one']:.1f} %"
    )
    ax.legend(handles=[b1, b2], loc="upper right")
    return fig


def fig_8_5(sensitivity: np.ndarray) -> Figure:
    """Figure 8.5: CDF of ||delta a|| / ||delta s|| with median, p95 and max marked."""
    s = np.sort(sensitivity)
    cdf = np.arange(1, s.size + 1) / s.size
    med, p95, mx = np.median(s), np.quantile(s, 0.95), s.max()
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(s, cdf, color=SIM_COLOR, lw=2)
    for v, name, col in (
        (med, "median", "#1b9e77"),
        (p95, "p95", "#d95f02"),
        (mx, "max", "#7570b3"),
    ):
        ax.axvline(v, color=col, ls="--", label=f"{name} = {v:.2f}")
    ax.set_xscale("log")
    ax.set_xlabel("sensitivity ||delta a|| / ||delta s|| (normalised units)")
    ax.set_ylabel("share of states")
    ax.set_title("Figure 8.5 - policy sensitivity to a 2 % feature perturbation")
    ax.legend(loc="lower right")
    return fig


def fig_greedy_vs_data(actions: np.ndarray, data_actions: np.ndarray) -> Figure:
    """Greedy updates over every state against the dataset's updates, per parameter."""
    fig = Figure(figsize=(10.0, 3.3), layout="constrained")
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
        ax.set_xlabel(f"update of {name}")
    axes[0].legend()
    return fig
