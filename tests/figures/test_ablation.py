"""Figures of the ablation chapters (figures/ablation.py) on small hand-made axis runs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib.figure import Figure

from elsa_hitl.campaign.axes import AXES
from elsa_hitl.campaign.presets import feature_contributions
from elsa_hitl.campaign.results import AxisRun, VariantRun
from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.figures import ablation as fa
from elsa_hitl.figures.style import PARAM_COLORS
from elsa_hitl.learn.opi import History, fit_normalisers
from elsa_hitl.learn.validate import Validation
from tests.learn.synthetic import model_with, random_set

AXIS = {a.name: a for a in AXES}


def _variant(name, value, S, sat, delta, best, sens, residuals, config=None):
    metrics = {f"saturation_{p}": v for p, v in zip(TUNED_PARAMETERS, sat, strict=True)}
    metrics["saturated_at_least_one"] = max(sat)
    model = model_with(S)
    model = dataclasses.replace(
        model,
        config=config or model.config,
        history=History(list(delta), ["CLARABEL"] * len(delta), [S] * len(delta), "plateau", best),
    )
    val = Validation(metrics, residuals, np.sort(sens), np.zeros((1, 3)), np.zeros((1, 3)))
    return VariantRun(name, value, model, val)


def _run(axis_name, values, seed=0):
    """A baseline and one variant per value, with known S, metrics and histories."""
    rng = np.random.default_rng(seed)
    axis = AXIS[axis_name]
    confs = []
    for i, v in enumerate([None, *values]):
        S = rng.normal(size=(10, 10))
        sat = tuple(np.round(rng.uniform(0, 0.6, 3), 3))
        delta = np.sort(rng.uniform(0.01, 5, 6 + i))[::-1]
        name = "baseline" if v is None else f"{axis.name}={axis.parse(v)}"
        confs.append(
            _variant(
                name,
                axis.parse(v) if v is not None else None,
                S,
                sat,
                delta,
                best=len(delta) - 1,
                sens=rng.lognormal(0.0, 1.0, 50),
                residuals=rng.normal(size=30),
            )
        )
    return AxisRun(axis, confs[0], confs[1:], random_set(np.random.default_rng(seed)))


def test_fig_saturation_by_config_bars_are_the_metrics():
    run = _run("R_a_per_dim_scale", ["1,1,5", "1,5,5"])
    fig = fa.fig_saturation_by_config(run, "Figure 8.7 - saturation")
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert ax.get_title() == "Figure 8.7 - saturation"
    assert len(ax.containers) == 3  # one group of bars per configuration
    for bars, c in zip(ax.containers, run.configurations, strict=True):
        m = c.validation.metrics
        expected = [100 * m[f"saturation_{p}"] for p in TUNED_PARAMETERS]
        expected.append(100 * m["saturated_at_least_one"])
        assert np.allclose([b.get_height() for b in bars], expected)
    names = [t.get_text() for t in ax.get_legend().get_texts()]
    # our configurations with the thesis's names beside them (config keys unchanged)
    assert names == [
        "baseline",
        "$R_a$ = (1,1,5), thesis Ra_tau5",
        "$R_a$ = (1,5,5), thesis Ra_tau5_theta5",
    ]
    assert [c.name for c in run.configurations][1] == "R_a_per_dim_scale=1,1,5"


def test_fig_sensitivity_cdfs_one_log_cdf_per_configuration():
    run = _run("feature_weights", ["inverse_variance"])
    fig = fa.fig_sensitivity_cdfs(run, "Figure F.2 - sensitivity")
    (ax,) = fig.axes
    assert ax.get_xscale() == "log"
    assert len(ax.lines) == 2
    for line, c in zip(ax.lines, run.configurations, strict=True):
        s = np.sort(c.validation.sensitivity)
        x, y = line.get_xydata().T
        assert np.allclose(x, np.maximum(s, 1e-6)) and np.allclose(y, np.arange(1, 51) / 50)
    assert ax.lines[0].get_linewidth() > ax.lines[1].get_linewidth()  # the baseline stands out
    p95 = np.quantile(run.baseline.validation.sensitivity, 0.95)
    assert ax.get_legend().get_texts()[0].get_text() == f"baseline (p95 {p95:.2f})"


def test_fig_saturation_budget_stacks_the_parameters():
    run = _run("R_a_per_dim_scale", ["1,1,5", "1,3,5", "1,5,5"])
    fig = fa.fig_saturation_budget(run, "Figure 8.9")
    (ax,) = fig.axes
    assert len(ax.containers) == 3  # one stack layer per parameter
    top = np.zeros(4)
    for bars, p in zip(ax.containers, TUNED_PARAMETERS, strict=True):
        vals = [100 * c.validation.metrics[f"saturation_{p}"] for c in run.configurations]
        assert np.allclose([b.get_height() for b in bars], vals)
        assert np.allclose([b.get_y() for b in bars], top)
        assert np.allclose(bars[0].get_facecolor()[:3], _rgb(PARAM_COLORS[p]))
        top += vals
    budget = [
        100 * sum(c.validation.metrics[f"saturation_{p}"] for p in TUNED_PARAMETERS)
        for c in run.configurations
    ]
    assert np.allclose(top, budget)


def _rgb(colour):
    from matplotlib.colors import to_rgb

    return to_rgb(colour)


def test_fig_s_differences_are_variant_minus_baseline_on_one_scale():
    run = _run("gamma", ["0.80", "0.85", "0.95"])
    fig = fa.fig_s_differences(run, "Figure E.1")
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 3
    diffs = [v.model.S - run.baseline.model.S for v in run.variants]
    lim = max(np.abs(d).max() for d in diffs)
    for ax, d, v in zip(panels, diffs, run.variants, strict=True):
        assert np.allclose(ax.images[0].get_array(), d)
        assert ax.images[0].get_clim() == (-lim, lim)
        assert ax.get_title() == f"{run.axis.figure_label(v.value)}\nminus baseline"
    assert fig.get_suptitle() == "Figure E.1"


def test_fig_s_differences_only_selects_by_axis_key():
    run = _run("lambda_h", ["0", "0.25", "1"])
    fig = fa.fig_s_differences(run, "Figure 8.10", only=("1",))
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 1
    assert np.allclose(
        panels[0].images[0].get_array(), run.variants[2].model.S - run.baseline.model.S
    )


def test_fig_feature_contributions_bars_and_uniform_line():
    before = np.array([0.5, 0.1, 0.1, 0.1, 0.1, 0.1])
    after = np.full(6, 1 / 6)
    fig = fa.fig_feature_contributions(before, after, "Figure F.1")
    (ax,) = fig.axes
    b1, b2 = ax.containers
    assert np.allclose([b.get_height() for b in b1], 100 * before)
    assert np.allclose([b.get_height() for b in b2], 100 * after)
    assert np.allclose(ax.lines[0].get_ydata(), 100 / 6)
    assert ax.get_title() == "Figure F.1"


def test_fig_feature_shares_uses_the_variant_weights_on_the_baseline_normalisers():
    run = _run("feature_weights", ["inverse_variance"])
    weights = (3.0, 1.0, 0.5, 0.5, 0.5, 0.5)
    variant = run.variants[0]
    model = dataclasses.replace(
        variant.model, config=dataclasses.replace(variant.model.config, feature_weights=weights)
    )
    run = dataclasses.replace(run, variants=[dataclasses.replace(variant, model=model)])
    fig = fa.fig_feature_shares(run, "Figure F.1")
    b1, b2 = fig.axes[0].containers
    cfg = run.baseline.model.config
    norm = fit_normalisers(run.data, cfg)
    before, after = [np.array([b.get_height() for b in bars]) / 100 for bars in (b1, b2)]
    assert before.sum() == pytest.approx(1.0) and after.sum() == pytest.approx(1.0)
    assert np.allclose(before, feature_contributions(run.data, norm, cfg))
    # w_i <x_i^2> / sum_j w_j <x_j^2>: the weighted shares follow from the uniform ones
    w = np.array(weights)
    assert np.allclose(after, w * before / np.sum(w * before))


def test_fig_regulariser_share_is_sse_against_lambda_times_s_squared():
    run = _run("lambda_reg", ["1e-3", "1", "10"])
    fig = fa.fig_regulariser_share(run, "Figure G.1")
    (ax,) = fig.axes
    fit_bars, reg_bars = ax.containers
    for f, r, v in zip(fit_bars, reg_bars, run.variants, strict=True):
        sse = np.sum(v.validation.residuals**2)
        reg = v.value * np.sum(v.model.S**2)
        assert f.get_height() == pytest.approx(100 * sse / (sse + reg))
        assert r.get_y() == pytest.approx(f.get_height())
        assert f.get_height() + r.get_height() == pytest.approx(100.0)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.001", "1", "10"]
    assert ax.get_xlabel() == r"$\lambda_{reg}$"


def test_fig_histories_one_log_line_per_configuration_and_its_best():
    run = _run("lambda_reg", ["1e-5", "1e-2"])
    fig = fa.fig_histories(run, "Figure G.2")
    (ax,) = fig.axes
    assert ax.get_yscale() == "log"
    lines = ax.lines
    assert len(lines) == 6  # a history and a star per configuration
    for k, c in enumerate(run.configurations):
        d = np.asarray(c.model.history.delta)
        hist, star = lines[2 * k], lines[2 * k + 1]
        assert np.allclose(hist.get_xydata(), np.column_stack([np.arange(1, d.size + 1), d]))
        assert star.get_xydata().tolist() == [[c.model.history.best + 1, d[c.model.history.best]]]
        assert star.get_color() == hist.get_color()


def test_fig_8_6_bars_are_the_effects():
    effects = {"gamma": ("0.95", -12.5), "lambda_h": ("1", 4.0), "alpha": ("0", 0.0)}
    fig = fa.fig_8_6(effects)
    (ax,) = fig.axes
    assert "8.6" in ax.get_title()
    bars = ax.containers[0]
    assert [b.get_width() for b in bars] == [-12.5, 4.0, 0.0]
    assert [t.get_text() for t in ax.get_yticklabels()] == [
        r"$\gamma$ = 0.95",
        r"$\lambda_h$ = 1",
        r"$\alpha$ = 0",
    ]
    green, orange = _rgb("#1b9e77"), _rgb("#d95f02")
    assert [tuple(b.get_facecolor()[:3]) for b in bars] == [green, orange, orange]
    assert [t.get_text() for t in ax.texts] == ["-12.5 pp", "+4.0 pp", "+0.0 pp"]


@pytest.mark.parametrize("spec", [s for a in AXES for s in a.figures], ids=lambda s: s.figure)
def test_every_registered_figure_is_drawn_with_its_title_and_has_a_caption(spec):
    axis = next(a for a in AXES if spec in a.figures)
    run = _run(axis.name, list(axis.thesis_values))
    fig = fa.draw_axis_figure(spec, run)
    assert isinstance(fig, Figure)
    titles = [fig.get_suptitle(), *(ax.get_title() for ax in fig.axes)]
    assert spec.title in titles
    assert spec.figure in spec.title
    caption = fa.axis_figure_caption(spec)
    assert caption == f"**Figure {spec.figure}.** {fa.CAPTIONS[spec.caption_key or spec.figure]}"
