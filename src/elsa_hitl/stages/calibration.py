"""Stage `calibration`: the clinic's intervals and coverage warning against the virtual cohort's
truth (`evaluation.calibration`), and the conformal factors the clinic applies.

Every member x seed of the closed-loop study's cohort walks the deployment protocol of the
default OPI on the study's own streams, trains the deployed configuration (the `default_opi`
section) and its bootstrap ensemble of the clinic's size (`clinic.resamples`, `clinic.seed`),
and every walked block is a query. Writes data/calibration/: the query tables (parameters,
objective, warnings, participants; CSV), the summary (`summarise`: raw and out-of-sample
calibrated coverage with binomial and participant-bootstrap intervals, warning hit rates) and
calibration.json, the factors learnt on the whole cohort (`cohort_factors`) that the `clinic`
and `participant@<id>` stages keep with their ensembles; and data/metrics/calibration.json,
the headline figures. Wall times are left out: outputs carry nothing that changes run to run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from elsa_hitl.clinic.calibration import FILE, IntervalCalibration
from elsa_hitl.evaluation.calibration import (
    CalibrationSettings,
    CohortCalibration,
    calibrate_cohort,
    cohort_factors,
    summarise,
)
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.stages.common import data_root, round_metrics, write_json

TABLES = ("parameters", "objective", "warnings", "participants")
"""The query tables of a `CohortCalibration`, written as <name>.csv."""


class CalibrationRun(NamedTuple):
    """What the stage computed (the notebook draws from it)."""

    settings: CalibrationSettings
    result: CohortCalibration
    summary: pd.DataFrame
    factors: IntervalCalibration
    metrics: dict[str, Any]


def headline(summary: pd.DataFrame) -> dict[str, Any]:
    """The summary as nested plain data {quantity: {subset: {kind: figures}}} (rates, exact
    binomial and participant-bootstrap 95 % intervals, counts, widths and factors)."""
    out: dict[str, Any] = {}
    keep = (
        "rate",
        "ci_lo",
        "ci_hi",
        "cluster_lo",
        "cluster_hi",
        "covered",
        "total",
        "width",
        "factor_a",
        "factor_b",
    )
    for _, row in summary.iterrows():
        figures = {k: float(row[k]) for k in keep if k in row and pd.notna(row[k])}
        for k in ("covered", "total"):
            figures[k] = int(figures[k])
        out.setdefault(str(row["quantity"]), {}).setdefault(str(row["subset"]), {})[
            str(row["kind"])
        ] = figures
    return out


def run_calibration(
    participants: int,
    seeds: int,
    workers: int,
    split_seed: int,
    *,
    cohort_seed: int,
    seed: int,
    exploration: int,
    deployed: int,
    config: OPIConfig,
    resamples: int,
    ensemble_seed: int,
    level: float,
    root: Path | None = None,
    progress: bool = True,
) -> CalibrationRun:
    """Stage `calibration` (module docstring). The positional arguments are the `calibration`
    section; `cohort_seed`, `seed`, `exploration` (deployment_exploration) and `deployed`
    (deployment_blocks) the `closed_loop` section's; `config` the `default_opi` section
    (`learn.config.config_from_params`); `resamples`, `ensemble_seed` and `level` the
    `clinic` section's, so that the calibrated intervals are the clinic's."""
    if participants < 2:
        raise ValueError(
            f"params.yaml calibration.participants: the out-of-sample check needs two halves "
            f"of the cohort, got {participants}"
        )
    settings = CalibrationSettings(
        config=config,
        exploration=exploration,
        session_blocks=exploration + deployed,
        seed=seed,
        resamples=resamples,
        ensemble_seed=ensemble_seed,
        level=level,
        split_seed=split_seed,
    )
    result = calibrate_cohort(
        participants, cohort_seed, settings, seeds, workers, progress=progress
    )
    if result.failures:
        raise RuntimeError(
            "calibration: participant runs failed, so the coverage would be over a selected "
            "cohort: " + "; ".join(result.failures)
        )
    summary = summarise(result, settings)
    runs = len(result.participants)
    source = (
        f"the virtual cohort (simulated; {participants} participants x {seeds} seed"
        f"{'' if seeds == 1 else 's'}, "
        f"{len(result.objective)} walked blocks, stage calibration)"
    )
    factors = cohort_factors(result, settings, source)
    out = data_root(root) / "calibration"
    out.mkdir(parents=True, exist_ok=True)
    timings = [c for c in result.participants.columns if c.startswith("seconds")]
    for name in TABLES:
        frame = getattr(result, name)
        if name == "participants":
            frame = frame.drop(columns=timings)
        frame.to_csv(out / f"{name}.csv", index=False, lineterminator="\n")
    summary.to_csv(out / "summary.csv", index=False, lineterminator="\n")
    factors.save(out / FILE)
    metrics = {
        "participant_runs": runs,
        "queries": len(result.objective),
        "hull_queries": len(result.warnings),
        "resamples": resamples,
        "level": level,
        "factors": factors.summary()["factors"],
        "coverage": headline(summary),
    }
    write_json(data_root(root) / "metrics" / "calibration.json", round_metrics(metrics))
    return CalibrationRun(settings, result, summary, factors, metrics)
