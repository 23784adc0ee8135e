"""Stage `default_opi`: the project's default OPI configuration beside the thesis's.

The default (params.yaml `default_opi`, chosen on the virtual cohort: docs/decisions.md,
decision 14) is trained on the default participant's transitions
(data/transitions) like the thesis-faithful baseline of the `train` stage, validated with the
same checks including the four failure checks, and both models' one-step recommendations from
every block are scored on the participant's noise-free objective when the data are the
simulated default participant (`evaluation.one_step`; a lab's recording has no truth, and the
table is then empty).

Writes data/models/default_opi/ (model.json, iterates.npy), data/metrics/default_opi.json
(the validation metrics, as baseline.json), data/metrics/default_opi_one_step.csv (per block)
and data/metrics/default_opi_one_step.json (the shares). Reads VP01's true optimum from the
cohort stage's table for the chapter.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.evaluation.one_step import DEFAULT_PARTICIPANT, score_default_participant
from elsa_hitl.learn.config import config_from_params
from elsa_hitl.learn.opi import OPIModel, train
from elsa_hitl.learn.transitions import TransitionSet, load_transition_set
from elsa_hitl.learn.validate import Validation, ValidationSettings, validate
from elsa_hitl.stages.common import data_root, round_frame, round_metrics, write_json
from elsa_hitl.stages.validate import load_validation

FloatArray = NDArray[np.float64]


class DefaultOPIRun(NamedTuple):
    """Both models, their validations and the one-step scoring on the truth."""

    model: OPIModel
    """The default configuration trained on data/transitions."""
    baseline: OPIModel
    """The thesis-faithful baseline (train stage)."""
    validation: Validation
    baseline_validation: Validation
    data: TransitionSet
    one_step: pd.DataFrame
    """One row per block (`evaluation.one_step.one_step_table`); empty without a truth."""
    summary: dict[str, float]
    """Per model: blocks improved, scored, share, mean change of J."""
    p_star: FloatArray | None
    """The participant's true optimum (the cohort stage's optima, VP01's row); None for a
    lab's recording or without the cohort table."""


def run_default_opi(root: Path | None = None, **section: Any) -> DefaultOPIRun:
    """Stage `default_opi` (module docstring); `section` is the `default_opi` section of
    params.yaml, the fields of the train section (`learn.config.config_from_params`, which
    requires every one of them)."""
    base = data_root(root)
    config = config_from_params(**section)
    data = load_transition_set(base / "transitions")
    model = train(data, config)
    model.save(base / "models" / "default_opi")
    baseline = OPIModel.load(base / "models" / "baseline")
    result = validate(model, data, ValidationSettings())
    write_json(base / "metrics" / "default_opi.json", round_metrics(result.metrics))
    table, summary = score_default_participant({"thesis": baseline, "default": model}, data, config)
    round_frame(table).to_csv(
        base / "metrics" / "default_opi_one_step.csv", index=False, lineterminator="\n"
    )
    write_json(base / "metrics" / "default_opi_one_step.json", round_metrics(summary))
    return DefaultOPIRun(
        model,
        baseline,
        result,
        load_validation(base / "validation" / "baseline.npz"),
        data,
        table,
        summary,
        true_optimum(base) if len(table) else None,
    )


def true_optimum(base: Path) -> FloatArray | None:
    """VP01's p* from data/closed_loop/cohort/optima.csv (None when the table is absent)."""
    path = base / "closed_loop" / "cohort" / "optima.csv"
    if not path.is_file():
        return None
    optima = pd.read_csv(path).set_index("participant")
    if DEFAULT_PARTICIPANT not in optima.index:
        return None
    cols = [f"{name}_star" for name in TUNED_PARAMETERS]
    return np.asarray(optima.loc[DEFAULT_PARTICIPANT, cols].to_numpy(float), dtype=float)
