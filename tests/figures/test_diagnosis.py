"""Figures of "Making OPI tune" (figures/diagnosis.py): the data drawn equal the inputs."""

from __future__ import annotations

import numpy as np
import pandas as pd

from elsa_hitl.figures import diagnosis
from elsa_hitl.figures.opi import mu_labels
from elsa_hitl.learn.config import DEFAULT_OPI, OPIConfig
from tests.figures.conftest import render


def test_curvature_trajectory_draws_each_variant_and_the_floor():
    traj = pd.DataFrame(
        {
            "variant": ["a", "a", "a", "b", "b"],
            "iteration": [1, 2, 3, 1, 2],
            "lambda_min": [0.5, 0.01, 1e-6, 0.3, 0.2],
            "delta": [1.0] * 5,
        }
    )
    ax = render(diagnosis.fig_curvature_trajectory(traj, 1e-6)).axes[0]
    lines = [ln for ln in ax.lines if ln.get_label() in ("a", "b")]
    assert [ln.get_label() for ln in lines] == ["a", "b"]
    np.testing.assert_array_equal(lines[0].get_ydata(), [0.5, 0.01, 1e-6])
    assert ax.get_yscale() == "log"
    assert any(np.allclose(ln.get_ydata(), 1e-6) for ln in ax.lines if ln not in lines)


def test_cohort_curvature_hollow_marks_the_optima_on_bounds():
    cohort = pd.DataFrame(
        {
            "participant": ["VP01", "VC02", "VC03"],
            "lambda_min_median": [1e-6, 0.2, 0.05],
            "final_regret_median": [0.3, 0.05, 0.1],
            "optimum_interior": [False, True, True],
        }
    )
    ax = render(diagnosis.fig_cohort_curvature(cohort, 1e-6)).axes[0]
    filled, hollow = ax.collections[:2]
    np.testing.assert_allclose(filled.get_offsets(), [[0.2, 0.05], [0.05, 0.1]])
    np.testing.assert_allclose(hollow.get_offsets(), [[1e-6, 0.3]])


def test_one_step_counts_improvements_per_model():
    table = pd.DataFrame({"J": [-1.0, -2.0, -3.0], "m_J": [-0.5, -2.5, -1.0]})
    fig = render(diagnosis.fig_one_step(table, {"m": "model"}))
    ax = fig.axes[0]
    assert ax.get_title() == "model: 2 of 3 blocks improve"
    better, worse = ax.collections[:2]
    np.testing.assert_allclose(better.get_offsets(), [[-1.0, -0.5], [-3.0, -1.0]])
    np.testing.assert_allclose(worse.get_offsets(), [[-2.0, -2.5]])


def test_mu_labels_follow_what_the_q_function_sees():
    assert mu_labels(OPIConfig()) == ["1", "x1", "x2", "x3", "x4", "x5", "x6", "a1", "a2", "a3"]
    assert mu_labels(DEFAULT_OPI) == ["1", "p+a1", "p+a2", "p+a3"]
    both = OPIConfig(state="features+parameters")
    assert mu_labels(both)[7:10] == ["p1", "p2", "p3"] and len(mu_labels(both)) == both.n_mu
