"""Figures of the ablation chapters: 8.6-8.10, C.1, E.1, F.1, F.2, G.1, G.2.

The per-axis figures take an `AxisRun` and a title (plus options the axis registry,
`campaign.axes`, attaches to each figure), so notebook 07 draws an axis's figures by looping
over its registered `FigureSpec`s.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import PercentFormatter
from numpy.typing import NDArray

from elsa_hitl.campaign.axes import FigureSpec, get_axis
from elsa_hitl.campaign.presets import feature_contributions
from elsa_hitl.campaign.results import AxisRun, VariantRun
from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.figures.opi import FROBENIUS_STEP, SENSITIVITY, mu_tex_labels
from elsa_hitl.figures.style import (
    MAX_WIDTH_IN,
    PARAM_COLORS,
    PARAM_MATH,
    SIM_COLOR,
    book_figure,
    legend_beside,
)
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.learn.opi import fit_normalisers


def config_label(run: AxisRun, config: VariantRun) -> str:
    """How figures name a configuration of an axis run: "baseline", or the axis's symbol and
    value with the thesis's name of the configuration ("$R_a$ = (1,1,5), thesis Ra_tau5")."""
    if config is run.baseline or config.value is None:
        return "baseline"
    return run.axis.figure_label(config.value)


def fig_saturation_by_config(run: AxisRun, title: str) -> Figure:
    """Figure 8.7: saturation per parameter and at least one, per configuration."""
    cfgs = run.configurations
    fig = book_figure(8.0, 4.0)
    ax = fig.subplots()
    width = 0.8 / len(cfgs)
    labels = [PARAM_MATH[p] for p in TUNED_PARAMETERS] + [r"$\geq$ 1 parameter"]
    x = np.arange(len(labels))
    for i, c in enumerate(cfgs):
        m = c.validation.metrics
        vals = [100 * m[f"saturation_{p}"] for p in TUNED_PARAMETERS] + [
            100 * m["saturated_at_least_one"]
        ]
        ax.bar(x + (i - (len(cfgs) - 1) / 2) * width, vals, width, label=config_label(run, c))
    ax.set_xticks(x, labels)
    ax.set_ylabel("saturated states [%]")
    ax.set_title(title)
    legend_beside(ax)
    return fig


def fig_sensitivity_cdfs(run: AxisRun, title: str) -> Figure:
    """Figures 8.8 / F.2: sensitivity CDFs of the baseline and the variants."""
    fig = book_figure(8.0, 4.0)
    ax = fig.subplots()
    for c in run.configurations:
        name = c.name
        s = np.sort(c.validation.sensitivity)
        ax.plot(
            np.maximum(s, 1e-6),
            np.arange(1, s.size + 1) / s.size,
            lw=2 if name == "baseline" else 1.2,
            label=f"{config_label(run, c)} (p95 {np.quantile(s, 0.95):.2f})",
        )
    ax.set_xscale("log")
    ax.set_xlabel(SENSITIVITY)
    ax.set_ylabel("share of states")
    ax.yaxis.set_major_formatter(PercentFormatter(1.0))
    ax.set_title(title)
    legend_beside(ax)
    return fig


def fig_saturation_budget(run: AxisRun, title: str) -> Figure:
    """Figure 8.9: saturation budget (sum over parameters) per configuration, by parameter."""
    cfgs = run.configurations
    fig = book_figure(8.0, 4.4)
    ax = fig.subplots()
    bottom = np.zeros(len(cfgs))
    names = [config_label(run, c).replace(", thesis ", "\nthesis ") for c in cfgs]
    for p in TUNED_PARAMETERS:
        vals = np.array([100 * c.validation.metrics[f"saturation_{p}"] for c in cfgs])
        ax.bar(names, vals, bottom=bottom, color=PARAM_COLORS[p], label=PARAM_MATH[p])
        bottom += vals
    ax.set_ylabel("saturation budget [%, summed\nover parameters]")
    ax.set_title(title)
    legend_beside(ax)
    return fig


def fig_s_differences(run: AxisRun, title: str, only: tuple[str, ...] | None = None) -> Figure:
    """Figures C.1 / E.1 / 8.10: S_variant - S_baseline heatmaps on a shared colour scale;
    `only`: the values (Axis.key spelling) to show, default every variant."""
    base_model = run.baseline.model
    chosen_runs = [v for v in run.variants if only is None or run.axis.key(v.value) in only]
    chosen = [(v.name, v.model) for v in chosen_runs]
    diffs = [m.S - base_model.S for _, m in chosen]
    lim = max(float(np.abs(d).max()) for d in diffs) or 1.0
    labels = mu_tex_labels(base_model.config)
    cols = min(len(chosen), 2)
    rows = math.ceil(len(chosen) / cols)
    panel = min(4.5, (MAX_WIDTH_IN - 1.0) / cols)
    fig = book_figure(min(MAX_WIDTH_IN, panel * cols + 1.0), panel * rows + 0.6)
    grid = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax in grid[len(chosen) :]:
        ax.set_visible(False)
    axes = grid[: len(chosen)]
    for ax, v, d in zip(axes, chosen_runs, diffs, strict=True):
        im = ax.imshow(d, cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.set_xticks(range(len(labels)), labels, fontsize=8)
        ax.set_yticks(range(len(labels)), labels, fontsize=8)
        ax.grid(False)
        ax.set_title(f"{config_label(run, v)}\nminus baseline", fontsize=9)
    fig.colorbar(im, ax=list(axes), shrink=0.8, label=r"$S_{abl} - S_{base}$")
    fig.suptitle(title)
    return fig


def fig_feature_contributions(
    before: NDArray[np.float64], after: NDArray[np.float64], title: str
) -> Figure:
    """Figure F.1: per-feature share of the feature cost term, uniform W vs the preset."""
    fig = book_figure(8.0, 3.8)
    ax = fig.subplots()
    x = np.arange(len(FEATURES))
    ax.bar(x - 0.2, 100 * before, 0.4, color="#999999", label="W uniform (baseline)")
    ax.bar(x + 0.2, 100 * after, 0.4, color=SIM_COLOR, label="inverse-variance preset")
    ax.axhline(
        100 / len(FEATURES),
        color="k",
        ls="--",
        lw=0.8,
        label=f"uniform target {100 / len(FEATURES):.1f} %",
    )
    ax.set_xticks(x, list(FEATURES))
    ax.set_ylabel("share of the feature term [%]")
    ax.set_title(title)
    legend_beside(ax)
    return fig


def fig_feature_shares(run: AxisRun, title: str) -> Figure:
    """Figure F.1 from the feature_weights axis: the shares under the baseline's weights and
    under its (first) variant's, the inverse-variance preset, on the baseline's normalisers."""
    config = run.baseline.model.config
    norm = fit_normalisers(run.data, config)
    weights = run.variants[0].model.config.feature_weights
    return fig_feature_contributions(
        feature_contributions(run.data, norm, config),
        feature_contributions(run.data, norm, config, weights),
        title,
    )


def fig_regulariser_share(run: AxisRun, title: str) -> Figure:
    """Figure G.1: data-fit vs Tikhonov shares of the policy-evaluation objective."""
    names, fit, reg = [], [], []
    for v in run.variants:
        sse = float(np.sum(np.square(v.validation.residuals)))
        r = float(v.value) * float(np.sum(np.square(v.model.S)))
        names.append(run.axis.display(v.value))
        fit.append(sse / (sse + r))
        reg.append(r / (sse + r))
    fig = book_figure(8.0, 3.8)
    ax = fig.subplots()
    ax.bar(names, 100 * np.array(fit), color=SIM_COLOR, label="data fit")
    ax.bar(
        names, 100 * np.array(reg), bottom=100 * np.array(fit), color="#7570b3", label="regulariser"
    )
    ax.set_xlabel(run.axis.symbol or run.axis.name)
    ax.set_ylabel("share of the objective [%]")
    ax.set_ylim(0, 100)
    ax.set_title(title)
    legend_beside(ax)
    return fig


def fig_histories(run: AxisRun, title: str) -> Figure:
    """Figure G.2: ||dS||_F histories of every configuration, S_best starred."""
    fig = book_figure(8.0, 4.0)
    ax = fig.subplots()
    for c in run.configurations:
        model = c.model
        d = np.asarray(model.history.delta)
        line = ax.semilogy(np.arange(1, d.size + 1), d, lw=1.2, label=config_label(run, c))[0]
        ax.plot(model.history.best + 1, d[model.history.best], "*", ms=10, color=line.get_color())
    ax.set_xlabel("OPI iteration $i$")
    ax.set_ylabel(FROBENIUS_STEP)
    ax.set_title(title)
    legend_beside(ax)
    return fig


def fig_8_6(effects: dict[str, tuple[str, float]]) -> Figure:
    """Figure 8.6: net effect (pp) of each axis's most impactful value on the share of
    states with at least one saturated parameter."""
    axes_ = list(effects)
    vals = [effects[a][1] for a in axes_]
    fig = book_figure(8.0, 3.8)
    ax = fig.subplots()
    colors = ["#1b9e77" if v < 0 else "#d95f02" for v in vals]
    bars = ax.barh([_effect_label(a, effects[a][0]) for a in axes_], vals, color=colors)
    ax.bar_label(bars, fmt="%+.1f pp", padding=3, fontsize=8)
    ax.axvline(0, color="k", lw=0.8)
    # room for the labels inside the axes, on both sides: a label never reaches the tick
    # labels (left) or the axes' edge
    span = max([abs(v) for v in vals] + [1.0])
    lo, hi = min([*vals, 0.0]), max([*vals, 0.0])
    ax.set_xlim(lo - 0.3 * span, hi + 0.3 * span)
    ax.set_xlabel(
        r"change of the share of states with $\geq$ 1 saturated parameter vs the baseline"
        "\n[percentage points; negative = better]"
    )
    ax.set_title("Figure 8.6 - most impactful value of each axis")
    return fig


def _effect_label(axis: str, value: str) -> str:
    """`axis = value` with the axis's symbol and the thesis's configuration name."""
    try:
        found = get_axis(axis)
    except ValueError:
        return f"{axis} = {value}"
    try:
        parsed = found.parse(str(value))
    except ValueError:
        return f"{found.symbol or axis} = {value}"
    return found.figure_label(parsed)


CAPTIONS: dict[str, str] = {
    "8.7": "Saturation rate of each parameter, and of at least one, per configuration. Look at "
    "the tau_lim bars: the thesis sees them collapse under the x5 rescaling (68.4 % to 6.0 %) "
    "while d_plant rises.",
    "8.8": "Cumulative distribution of the policy's sensitivity to a 2 % feature perturbation. "
    "Look at the right end: a shorter upper tail means steadier recommendations from one "
    "block to the next.",
    "8.9": "Saturation budget: the sum of the per-parameter saturation rates, split by "
    "parameter. Look for the budget moving from one parameter to another (the thesis's "
    "balloon squeeze) rather than shrinking.",
    "C.1": "S_abl - S_base entry by entry (red: grew, blue: shrank). Look at the bottom-right "
    "action block and at the state-action couplings beside it.",
    "8.10": "S(lambda_h = 1) - S_baseline. Look at the diagonal of the bottom-right 3 x 3 "
    "action block: in the thesis it is uniformly negative (the curvature collapse); the "
    "finding 'the action curvature collapses at lambda_h = 1' on this page says whether this "
    "run shows it.",
    "E.1": "S_abl - S_base per discount factor. Look at the top-left entry S[1,1]: in the "
    "thesis it dominates every panel (bias absorption, Appendix E).",
    "F.1": "Share of each feature in the feature term of the reward; the dashed line is the "
    "uniform 1/6. Look at how unequal the bars are under W = I; under the inverse-variance "
    "preset they are equal by construction.",
    "F.2": "Sensitivity CDFs under uniform and inverse-variance weights. Look at whether the "
    "inverse-variance curve lies to the right (a more sensitive policy), as in the thesis.",
    "G.1": "Shares of the data fit and of the Tikhonov term in the policy-evaluation "
    "objective. Look at the lambda_reg where the regulariser's share becomes visible: it "
    "scales with the size of the data-fit term (Eq. G.2).",
    "G.2": "||S(i) - S(i-1)||_F per iteration for every lambda_reg, stars at S_best. Look at "
    "whether the curves separate before lambda_reg reaches 1e-2.",
}
"""What to look at in each ablation figure (shown under the figure in the book)."""


def draw_axis_figure(spec: FigureSpec, run: AxisRun) -> Figure:
    """The figure an axis registers (`campaign.axes.FigureSpec`), drawn for this run."""
    draw: Callable[..., Figure] = globals()[spec.draw]
    return draw(run, spec.title, **spec.options)


def axis_figure_caption(spec: FigureSpec) -> str:
    """The figure's label and what to look at in it (shown under it in the book)."""
    return f"**Figure {spec.figure}.** {CAPTIONS[spec.caption_key or spec.figure]}"
