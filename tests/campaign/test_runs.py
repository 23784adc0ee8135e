"""The ablation grid: one factor at a time from the baseline (Table 7.1)."""

import numpy as np
import pytest

from elsa_hitl.campaign.axes import AXES, thesis_grid
from elsa_hitl.campaign.runs import run_axis, s_correlation, variants
from elsa_hitl.figures.ablation import draw_axis_figure
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import fit_normalisers, train
from elsa_hitl.learn.validate import ValidationSettings, validate
from tests.learn.synthetic import random_set


def test_grid_yields_exactly_table_7_1():
    data = random_set(np.random.default_rng(1))
    cfg = OPIConfig()
    grid = thesis_grid()
    vs = variants(cfg, grid, data, fit_normalisers(data, cfg))
    assert len(vs) == 23 and vs[0].name == "baseline"  # 22 variants plus the baseline
    counts = {a: sum(v.axis == a for v in vs) for a in grid}
    assert counts == {
        "feature_weights": 1,
        "R_a_per_dim_scale": 3,
        "gamma": 3,
        "lambda_reg": 7,
        "lambda_h": 4,
        "alpha": 4,
    }
    for v in vs[1:]:  # one factor at a time
        changed = [k for k, val in v.config.to_dict().items() if val != cfg.to_dict()[k]]
        assert changed == [v.axis], (v.name, changed)
    assert [v.config.gamma for v in vs if v.axis == "gamma"] == [0.8, 0.85, 0.95]
    assert [v.config.R_a_per_dim_scale for v in vs if v.axis == "R_a_per_dim_scale"] == [
        (1, 1, 5),
        (1, 3, 5),
        (1, 5, 5),
    ]


def test_variant_names_are_the_metrics_file_keys():
    """The names key metrics/ablations/<axis>.json and name the model folders: unchanged."""
    data = random_set(np.random.default_rng(1))
    cfg = OPIConfig()
    grid = {"lambda_h": "0;0.25", "lambda_reg": "1e-5;10", "R_a_per_dim_scale": "1,1,5"}
    names = [v.name for v in variants(cfg, grid, data, fit_normalisers(data, cfg))]
    assert names == [
        "baseline",
        "R_a_per_dim_scale=1,1,5",
        "lambda_reg=1e-05",
        "lambda_reg=10.0",
        "lambda_h=0.0",
        "lambda_h=0.25",
    ]
    with pytest.raises(ValueError, match="unknown axis"):
        variants(cfg, {"beta": "1"})


def test_s_correlation_ignores_the_bias_slot():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(10, 10))
    B = 3.0 * A
    B[0, 0] = -100.0
    assert s_correlation(B, A) == pytest.approx(1.0)


@pytest.mark.parametrize("axis", AXES, ids=[a.name for a in AXES])
def test_run_axis_draws_every_registered_figure(axis):
    """Each axis run (first and last tested value) through run_axis, then every figure the
    registry lists for the axis, as notebook 07 draws them."""
    from matplotlib.figure import Figure

    data = random_set(np.random.default_rng(4), n_blocks=8)
    model = train(data, OPIConfig(n_iterations=3))
    settings = ValidationSettings(cv_folds=2, seed=0)
    values = list(dict.fromkeys([axis.thesis_values[0], axis.thesis_values[-1]]))
    run = run_axis(axis, values, model, validate(model, data, settings), data, settings)
    assert [v.name for v in run.variants] == [f"{axis.name}={axis.parse(v)}" for v in values]
    assert run.baseline.validation.metrics["S_corr_baseline"] == 1.0
    assert all(-1 <= v.validation.metrics["S_corr_baseline"] <= 1 for v in run.variants)
    for spec in axis.figures:
        assert isinstance(draw_axis_figure(spec, run), Figure), spec.figure
