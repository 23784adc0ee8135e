"""Tracked metric files carry the digits the solver supports, the same on every machine."""

import math

import pandas as pd
import pytest

from elsa_hitl.stages.common import round_frame, round_metric, round_metrics


@pytest.mark.parametrize(
    "x, expected",
    [
        (11.7280255577, 11.73),
        (11.7280252089, 11.73),  # the same metric on another machine (BLAS): same digits
        (0.04667792715982122, 0.04668),
        (-0.2998238851, -0.2998),
        (16.4523152081, 16.45),
        (1.48951e-05, 1.5e-05),  # zero up to solver noise: at most 6 decimals
        (2.3e-09, 0.0),
        (83200.0, 83200.0),
        (123456.7, 123500.0),
        (0.0, 0.0),
    ],
)
def test_round_metric_known_answers(x, expected):
    assert round_metric(x) == expected


def test_non_finite_and_non_float_values_pass_through():
    assert math.isnan(round_metric(float("nan")))
    assert round_metric(float("inf")) == float("inf")
    nested = {"a": 1, "b": "max_iterations", "c": [0.123456, 2], "d": {"e": 3.14159}}
    assert round_metrics(nested) == {"a": 1, "b": "max_iterations", "c": [0.1235, 2],
                                     "d": {"e": 3.142}}  # fmt: skip


def test_round_frame_rounds_float_columns_only():
    table = pd.DataFrame({"fold": [0, 1], "rmse": [0.0955729337, 0.2446992957]})
    out = round_frame(table)
    assert out["fold"].tolist() == [0, 1]
    assert out["rmse"].tolist() == [0.09557, 0.2447]
    assert table["rmse"].iloc[0] == 0.0955729337  # the input is not modified
