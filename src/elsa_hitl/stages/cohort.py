"""Stage `cohort`: the virtual cohort and each participant's true optimum
(data/closed_loop/cohort/).

members.csv: one row per participant (`sim.cohort.cohort_table`: level, hard-participant
archetypes, body, gait, preference and rating-scale traits). optima.csv: the truth oracle's
p*, J*, worst value and whether p* is interior or on which bounds (`sim.truth.truth_summary`,
dense grid plus local refinement), for the study's reward configuration. Only evaluation
stages read optima.csv.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from elsa_hitl.evaluation.study import (
    ClosedLoopSettings,
    compute_optima,
    open_client,
    settings_from_params,
)
from elsa_hitl.sim.cohort import cohort_table, make_cohort
from elsa_hitl.stages.closed_loop import closed_loop_dir
from elsa_hitl.stages.common import data_root


class CohortResult(NamedTuple):
    """The cohort's traits and its optima."""

    members: pd.DataFrame
    optima: pd.DataFrame
    settings: ClosedLoopSettings


def run_cohort(root: Path | None = None, **section: Any) -> CohortResult:
    """Stage `cohort`; `section` is the closed_loop section of params.yaml."""
    settings = settings_from_params(**section)
    members = make_cohort(settings.participants, settings.cohort_seed)
    with open_client(settings.scheduler, settings.workers) as client:
        optima = compute_optima(members, settings.reward, client, settings.workers)
    table = cohort_table(members)
    table["comfort_range"] = table["comfort_range"].map(lambda r: f"{r[0]:.3f}-{r[1]:.3f}")
    table["assistance_range"] = table["assistance_range"].map(lambda r: f"{r[0]:.3f}-{r[1]:.3f}")
    out = closed_loop_dir(data_root(root)) / "cohort"
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "members.csv", index=False, lineterminator="\n", float_format="%.10g")
    optima.to_csv(out / "optima.csv", index=False, lineterminator="\n", float_format="%.12g")
    return CohortResult(table, optima, settings)
