"""Stage `diagnosis`: why the thesis OPI does not tune, and when (data/diagnosis/).

Four tables, each a CSV under data/diagnosis/:

* mechanism.csv: the experiments of `evaluation.diagnosis` on the default participant's data
  (the thesis baseline, gamma = 0, lambda_h = 0, parameters in the state, the post-decision
  default): smallest eigenvalue of S_aa, floored or not, direction, greedy steps on a bound,
  the truth's one-step share; trajectory.csv: lambda_min at every policy-iteration step;
* cohort.csv: per participant of the virtual cohort, the thesis OPI's first model in the
  closed-loop study (data/closed_loop/runs/thesis_opi): share of seeds whose S_aa is floored,
  median lambda_min, median final regret, and where the participant's optimum lies;
* dataset_size.csv: per K of the dataset-size study, the share of floored models and the
  median lambda_min;
* rewards.csv: per ablation variant of Table 7.1 (data/metrics/ablations), lambda_min and
  whether it is floored.

Floored: lambda_min(S_aa) <= floor_factor x sdp_eps (failure check 1, the validate section's
floor_factor).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from elsa_hitl.evaluation.diagnosis import curvature_trajectory, mechanism_table
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import load_transition_set
from elsa_hitl.stages.common import data_root, round_frame


class Diagnosis(NamedTuple):
    """The four tables of the module docstring (and the VP01 trajectory)."""

    mechanism: pd.DataFrame
    trajectory: pd.DataFrame
    cohort: pd.DataFrame
    dataset_size: pd.DataFrame
    rewards: pd.DataFrame
    sdp_eps: float


def run_diagnosis(floor_factor: float, root: Path | None = None) -> Diagnosis:
    """Stage `diagnosis` (module docstring)."""
    base = data_root(root)
    baseline = OPIModel.load(base / "models" / "baseline")
    eps = baseline.config.sdp_eps
    data = load_transition_set(base / "transitions")
    mechanism, models = mechanism_table(data, baseline.config, floor_factor)
    trajectory = curvature_trajectory(models)
    cohort = cohort_table(base, floor_factor * eps)
    sizes = dataset_size_table(base, floor_factor * eps)
    rewards = rewards_table(base, floor_factor * eps)
    out = base / "diagnosis"
    out.mkdir(parents=True, exist_ok=True)
    for name, table in (
        ("mechanism", mechanism),
        ("trajectory", trajectory),
        ("cohort", cohort),
        ("dataset_size", sizes),
        ("rewards", rewards),
    ):
        round_frame(table).to_csv(out / f"{name}.csv", index=False, lineterminator="\n")
    return Diagnosis(mechanism, trajectory, cohort, sizes, rewards, eps)


def cohort_table(base: Path, floor: float) -> pd.DataFrame:
    """Per participant: the thesis OPI's first model over seeds (module docstring)."""
    runs = base / "closed_loop" / "runs" / "thesis_opi" / "episodes.parquet"
    episodes = pd.read_parquet(runs)
    optima = pd.read_csv(base / "closed_loop" / "cohort" / "optima.csv")
    grouped = episodes.assign(floored=episodes["curvature_min"] <= floor).groupby("member")
    table = pd.DataFrame(
        {
            "floored_share": grouped["floored"].mean(),
            "lambda_min_median": grouped["curvature_min"].median(),
            "final_regret_median": grouped["final_regret"].median(),
            "one_step_share": grouped["one_step_improved"].sum()
            / grouped["one_step_total"].sum().clip(lower=1),
        }
    ).reset_index()
    table.insert(1, "participant", optima["participant"].iloc[table["member"]].to_numpy())
    table["optimum_interior"] = optima["interior"].iloc[table["member"]].to_numpy()
    table["optimum_on_bounds"] = (
        optima["on_bounds"].fillna("").iloc[table["member"]].to_numpy().astype(str)
    )
    return table


def dataset_size_table(base: Path, floor: float) -> pd.DataFrame:
    """Per K of the dataset-size study: floored share, median lambda_min, models trained."""
    results = pd.read_parquet(base / "closed_loop" / "dataset_size" / "results.parquet")
    ok = results[np.isfinite(results["curvature_min"])]
    grouped = ok.assign(floored=ok["curvature_min"] <= floor).groupby("K")
    return pd.DataFrame(
        {
            "models": grouped.size(),
            "floored_share": grouped["floored"].mean(),
            "lambda_min_median": grouped["curvature_min"].median(),
            "final_regret_median": grouped["final_regret"].median(),
        }
    ).reset_index()


def rewards_table(base: Path, floor: float) -> pd.DataFrame:
    """Per ablation variant (Table 7.1's axes): lambda_min of S_aa and floored."""
    rows: list[dict[str, Any]] = []
    for path in sorted((base / "metrics" / "ablations").glob("*.json")):
        for variant, metrics in json.loads(path.read_text()).items():
            if variant == "baseline" and any(r["variant"] == "baseline" for r in rows):
                continue  # every axis file repeats the baseline
            lam = float(metrics["failure_curvature_lambda_min"])
            rows.append(
                {
                    "axis": "-" if variant == "baseline" else path.stem,
                    "variant": variant,
                    "lambda_min": lam,
                    "floored": bool(lam <= floor),
                    "direction": metrics.get("failure_curvature_direction", ""),
                }
            )
    return pd.DataFrame(rows)
