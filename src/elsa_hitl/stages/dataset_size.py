"""Stage `dataset_size`: how many random blocks the thesis OPI needs
(data/closed_loop/dataset_size/).

Per participant (and dataset seed): one random protocol walk of max(K) blocks; the thesis
baseline OPI trained offline on its first K blocks for every K of `dataset_sizes`, then
deployed greedily for `dataset_deployed` blocks. results.parquet has one row per
(participant, seed, K): final regret after the deployed blocks, the deployed and offline
one-step improvement shares; curve.csv the learning curve over participants (mean, median and
bootstrap interval per K).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from elsa_hitl.evaluation import study
from elsa_hitl.evaluation.closed_loop import learning_curve
from elsa_hitl.evaluation.study import ClosedLoopSettings, open_client, settings_from_params
from elsa_hitl.stages.closed_loop import closed_loop_dir, cohort_world
from elsa_hitl.stages.common import data_root


class DatasetSizeResult(NamedTuple):
    """Rows per (participant, seed, K) and the learning curve."""

    results: pd.DataFrame
    curve: pd.DataFrame
    settings: ClosedLoopSettings


def run_dataset_size(root: Path | None = None, **section: Any) -> DatasetSizeResult:
    """Stage `dataset_size`; `section` is the closed_loop section of params.yaml."""
    base = data_root(root)
    settings = settings_from_params(**section)
    world = cohort_world(base, settings)
    with open_client(settings.scheduler, settings.workers) as client:
        results = study.run_dataset_size(world, settings, client)
    curve = learning_curve(results, settings.interval, settings.n_boot, settings.seed)
    out = closed_loop_dir(base) / "dataset_size"
    out.mkdir(parents=True, exist_ok=True)
    results.to_parquet(out / "results.parquet", index=False)
    curve.to_csv(out / "curve.csv", index=False, lineterminator="\n", float_format="%.10g")
    return DatasetSizeResult(results, curve, settings)
