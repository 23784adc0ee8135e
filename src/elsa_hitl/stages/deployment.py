"""Stage `deployment`: issue 14's acceptance protocol on the virtual cohort
(data/closed_loop/deployment/).

Every participant x seed walks `deployment_exploration` random protocol blocks (52: the
thesis's data size), after which the thesis OPI (trained once, as the thesis does) and the
default OPI (retrained every `default_opi_every` blocks) are deployed for `deployment_blocks`
blocks; GP-BO walks the same total budget. Scored on the truth like the closed-loop study.

Writes episodes.parquet, traces.parquet, summary.csv (as closed_loop@), wilcoxon.csv (paired
against GP-BO, final and cumulative regret), stability.csv (per episode: flip-flop and
settling over the deployed blocks, `evaluation.metrics.deployment_stability`) and
data/metrics/deployment.json.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from elsa_hitl.evaluation.closed_loop import summarise, wilcoxon_against
from elsa_hitl.evaluation.metrics import deployment_stability
from elsa_hitl.evaluation.study import (
    ClosedLoopSettings,
    deployment_settings,
    open_client,
    run_study,
    settings_from_params,
)
from elsa_hitl.stages.closed_loop import closed_loop_dir, cohort_world, default_opi_config
from elsa_hitl.stages.common import data_root, round_metrics, write_json

STRATEGIES = ("thesis_opi", "gp_bo", "default_opi")
"""The strategies of the deployment study."""


class DeploymentRun(NamedTuple):
    """Episodes, traces, summary, tests and stability of the deployment study."""

    episodes: pd.DataFrame
    traces: pd.DataFrame
    summary: pd.DataFrame
    wilcoxon: pd.DataFrame
    stability: pd.DataFrame
    settings: ClosedLoopSettings


def run_deployment(root: Path | None = None, **section: Any) -> DeploymentRun:
    """Stage `deployment`; `section` is the closed_loop section of params.yaml."""
    base = data_root(root)
    settings = deployment_settings(
        settings_from_params(**section, default_opi=default_opi_config(base))
    )
    world = cohort_world(base, settings)
    with open_client(settings.scheduler, settings.workers) as client:
        episodes, traces = run_study(world, list(STRATEGIES), settings, client)
    summary = summarise(episodes, settings.interval, settings.n_boot, settings.seed)
    tests = pd.concat(
        [wilcoxon_against(episodes, m, "gp_bo") for m in ("final_regret", "cumulative_regret")],
        ignore_index=True,
    )
    first = settings.deployment_exploration + 1
    stability = deployment_stability(traces, first)
    out = closed_loop_dir(base) / "deployment"
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    episodes.to_parquet(out / "episodes.parquet", index=False)
    traces.to_parquet(out / "traces.parquet", index=False)
    for frame, name in ((summary, "summary"), (tests, "wilcoxon"), (stability, "stability")):
        frame.to_csv(out / f"{name}.csv", index=False, lineterminator="\n", float_format="%.10g")
    write_json(
        base / "metrics" / "deployment.json", round_metrics(metrics(summary, tests, stability))
    )
    return DeploymentRun(episodes, traces, summary, tests, stability, settings)


def metrics(summary: pd.DataFrame, tests: pd.DataFrame, stability: pd.DataFrame) -> dict[str, Any]:
    """The DVC metrics: per strategy median / mean final regret, settled share, reversal
    share; the paired p against GP-BO of the final regret."""
    out: dict[str, Any] = {}
    for rec in summary.to_dict("records"):
        for key in ("final_regret_median", "final_regret_mean"):
            out[f"{rec['strategy']}.{key}"] = float(rec[key])
    for name, part in stability.groupby("strategy"):
        out[f"{name}.settled_share"] = float(part["settled"].mean())
        out[f"{name}.reversal_share"] = float(part["reversal_share"].mean())
    for rec in tests[tests["metric"] == "final_regret"].to_dict("records"):
        out[f"{rec['strategy']}.final_regret_p_vs_gp_bo"] = float(rec["p_value"])
        out[f"{rec['strategy']}.final_regret_median_difference_vs_gp_bo"] = float(
            rec["median_difference"]
        )
    return out
