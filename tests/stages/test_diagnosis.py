"""Stage `diagnosis`: its cohort, dataset-size and reward tables from hand-made stage outputs."""

import json

import numpy as np
import pandas as pd
import pytest

from elsa_hitl.stages.diagnosis import cohort_table, dataset_size_table, rewards_table

FLOOR = 1e-5  # 10 x sdp_eps


@pytest.fixture()
def base(tmp_path):
    runs = tmp_path / "closed_loop" / "runs" / "thesis_opi"
    runs.mkdir(parents=True)
    pd.DataFrame(
        {
            "member": [0, 0, 1, 1],
            "seed": [0, 1, 0, 1],
            "curvature_min": [1e-6, 2e-6, 0.3, 1e-6],
            "final_regret": [0.4, 0.2, 0.1, 0.3],
            "one_step_improved": [1, 3, 5, 5],
            "one_step_total": [10, 10, 10, 10],
        }
    ).to_parquet(runs / "episodes.parquet")
    (tmp_path / "closed_loop" / "cohort").mkdir()
    pd.DataFrame(
        {
            "participant": ["VP01", "VC02"],
            "interior": [False, True],
            "on_bounds": ["theta_trig=max", None],
        }
    ).to_csv(tmp_path / "closed_loop" / "cohort" / "optima.csv", index=False)
    (tmp_path / "closed_loop" / "dataset_size").mkdir()
    pd.DataFrame(
        {
            "member": [0, 1, 0, 1],
            "K": [10, 10, 52, 52],
            "curvature_min": [1e-6, np.nan, 0.2, 1e-6],
            "final_regret": [0.5, np.nan, 0.1, 0.3],
        }
    ).to_parquet(tmp_path / "closed_loop" / "dataset_size" / "results.parquet")
    abl = tmp_path / "metrics" / "ablations"
    abl.mkdir(parents=True)
    metrics = {"failure_curvature_lambda_min": 1e-6, "failure_curvature_direction": "d_plant"}
    for axis, value in (("gamma", 1e-6), ("lambda_h", 0.2)):
        (abl / f"{axis}.json").write_text(json.dumps({
            "baseline": metrics,
            f"{axis}=x": {**metrics, "failure_curvature_lambda_min": value},
        }))  # fmt: skip
    return tmp_path


def test_cohort_table_counts_floored_seeds_per_participant(base):
    t = cohort_table(base, FLOOR).set_index("participant")
    assert t.loc["VP01", "floored_share"] == 1.0 and t.loc["VC02", "floored_share"] == 0.5
    assert t.loc["VP01", "final_regret_median"] == pytest.approx(0.3)
    assert t.loc["VC02", "one_step_share"] == pytest.approx(0.5)
    assert t.loc["VP01", "optimum_on_bounds"] == "theta_trig=max"
    assert not t.loc["VP01", "optimum_interior"]


def test_dataset_size_table_leaves_failed_trainings_out(base):
    t = dataset_size_table(base, FLOOR).set_index("K")
    assert t.loc[10, "models"] == 1 and t.loc[10, "floored_share"] == 1.0
    assert t.loc[52, "models"] == 2 and t.loc[52, "floored_share"] == 0.5


def test_rewards_table_has_the_baseline_once_and_every_variant(base):
    t = rewards_table(base, FLOOR)
    assert list(t["variant"]) == ["baseline", "gamma=x", "lambda_h=x"]
    assert list(t["floored"]) == [True, True, False]
