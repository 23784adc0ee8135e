"""Stage `clinic`: what `elsa-hitl recommend` reads beside the deployed model.

Fits the bootstrap ensemble of the deployed model (data/models/default_opi, the `default_opi`
stage) on the training transitions (data/transitions) and writes it to data/clinic/
(`clinic.ensemble.Ensemble.save`); then recommends, as the command does, from the last block of
every participant folder under data/raw (with the pipeline's references,
data/references/references.csv) and writes those records to
data/metrics/clinic.json (the book's worked example; the same as
`elsa-hitl recommend data/raw/<id> --json` prints), and the first participant's as the
landing page's table (data/clinic/recommendation.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.clinic import (
    Advice,
    AdviceSettings,
    Coverage,
    Ensemble,
    SessionBlock,
    advise,
    fit_ensemble,
    landing_markdown,
    model_hash,
    session_block,
)
from elsa_hitl.clinic.calibration import cohort_calibration
from elsa_hitl.gait.extract import extract_settings
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import TransitionSet, load_transition_set
from elsa_hitl.stages.common import data_root, participant_folders, round_metrics, write_json

FloatArray = NDArray[np.float64]


class ClinicResult(NamedTuple):
    """The ensemble, the coverage, and the worked recommendations of the stage."""

    model: OPIModel
    ensemble: Ensemble
    coverage: Coverage
    data: TransitionSet
    sessions: list[SessionBlock]
    advice: list[Advice]
    data_intervals: FloatArray
    """The ensemble's level-interval (calibrated when the cohort calibration applies) of the
    next parameters from every training block's mean state, physical units, (n_blocks, 2, 3)."""
    model_next: FloatArray
    """The model's own next parameters from every training block, (n_blocks, 3)."""


def run_clinic(
    resamples: int,
    seed: int,
    level: float,
    support_distance: float,
    *,
    speed_far_kmh: float,
    min_cycles_per_block: int,
    max_nan_run_s: float,
    root: Path | None = None,
    progress: bool = True,
    **extract: Any,
) -> ClinicResult:
    """Stage `clinic` (module docstring). The positional arguments are the `clinic` section;
    `speed_far_kmh`, `min_cycles_per_block` and `max_nan_run_s` come from the
    `build_references`, `build_transitions` and `acquire` sections, and `extract` is every
    field of the `extract_features` section (`gait.extract.extract_settings`), so that a
    session's state is the pipeline's."""
    base = data_root(root)
    folder = base / "models" / "default_opi"
    model = OPIModel.load(folder)
    data = load_transition_set(base / "transitions")
    ensemble = fit_ensemble(
        model,
        data,
        resamples,
        seed,
        model_hash(folder),
        progress,
        reward=True,
        calibration=cohort_calibration(base / "calibration"),
    )
    ensemble.save(base / "clinic")
    coverage = Coverage.of(data, model.normalisers.action_scale)
    settings = AdviceSettings(level, support_distance, min_cycles_per_block)
    references = pd.read_csv(base / "references" / "references.csv")
    sessions = [
        session_block(
            f,
            None,
            extract_settings(**extract),
            references,
            speed_far_kmh=speed_far_kmh,
            max_nan_run_s=max_nan_run_s,
        )
        for f in participant_folders(base / "raw")
    ]
    advice = [advise(s, model, coverage, ensemble, settings) for s in sessions]
    write_json(
        base / "metrics" / "clinic.json",
        {a.participant: round_metrics(a.record()) for a in advice},
    )
    (base / "clinic" / "recommendation.md").write_text(
        landing_markdown(advice[0], "default OPI, data/models/default_opi")
    )
    intervals, own = [], []
    for b, states in enumerate(data.states):
        s, p = states.mean(axis=0), data.params[b]
        intervals.append(ensemble.parameter_interval(s, p, level))
        own.append(p + model.recommend(s, p))
    return ClinicResult(
        model, ensemble, coverage, data, sessions, advice, np.stack(intervals), np.stack(own)
    )
