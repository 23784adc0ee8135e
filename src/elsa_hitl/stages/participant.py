"""Stage `participant@<id>` (foreach over params.yaml `participants`): one participant's own
model, validation and next-session recommendation (data/participants/<id>/).

The thesis chapters learn from the default participant (the `acquire` stage's data/raw); a
lab adds its participants with `elsa-hitl add FOLDER`, which writes `<id>: <folder>` into the
`participants` section, and this stage then runs the pipeline's steps on that folder alone,
with the pipeline's settings: the raw data contract (`rawdata.read_raw`), feature extraction
(`extract_features`), the Moreira references in the participant's units (`build_references`),
the real transitions (`build_transitions`), the project's default OPI configuration
(`default_opi`), the checks of Section 6.5 and the four failure checks (`validate`), and the
bootstrap ensemble and recommendation of the clinic (`clinic`) from the last block.

Writes, under data/participants/<id>/: features/ (cycles.parquet, blocks.parquet),
references.csv, transitions/, model/ (the participant's default OPI), ensemble/ (what
`elsa-hitl recommend` reads beside that model); and data/metrics/participants/<id>.json (counts,
validation metrics, the recommendation record). For the default participant the model equals
the `default_opi` stage's (same transitions, same configuration).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from elsa_hitl.clinic import (
    Advice,
    AdviceSettings,
    Coverage,
    Ensemble,
    SessionBlock,
    advise,
    fit_ensemble,
    model_hash,
    session_block,
)
from elsa_hitl.clinic.calibration import cohort_calibration
from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.gait.extract import ExtractSettings, block_summary, extract_participant
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import OPIModel, train
from elsa_hitl.learn.transitions import TransitionSet, save_transitions
from elsa_hitl.learn.validate import Validation, ValidationSettings, validate
from elsa_hitl.paths import project_root
from elsa_hitl.rawdata import read_raw
from elsa_hitl.stages.build_references import native_references, references_of
from elsa_hitl.stages.build_transitions import select_transitions
from elsa_hitl.stages.common import data_root, round_metrics, write_json

PARTICIPANTS = Path("participants")
"""Under data/: one folder per participant of the `participants` section."""


class ParticipantRun(NamedTuple):
    """Everything the participant's page shows."""

    participant: str
    folder: Path
    virtual: bool
    """The folder holds a simulated participant (its truth/ folder)."""
    info: dict[str, Any]
    """participant.json (id, mass_kg, side, speed_kmh, notes)."""
    cycles: pd.DataFrame
    blocks: pd.DataFrame
    references: pd.DataFrame
    data: TransitionSet
    excluded: pd.DataFrame
    notes: list[str]
    model: OPIModel
    validation: Validation
    ensemble: Ensemble
    session: SessionBlock
    advice: Advice
    metrics: dict[str, Any]


def participant_dir(participant: str, root: Path | None = None) -> Path:
    """data/participants/<participant>/ of the project at `root`."""
    return data_root(root) / PARTICIPANTS / participant


def resolve_folder(folder: str | Path, root: Path | None = None) -> Path:
    """A participant folder as written in params.yaml: absolute, or relative to the project."""
    path = Path(folder).expanduser()
    return path if path.is_absolute() else (project_root() if root is None else root) / path


def run_participant(
    participant: str,
    folder: str,
    *,
    extract: ExtractSettings,
    references_source: str,
    moreira_participants: str,
    speed_far_kmh: float,
    min_cycles_per_block: int,
    max_share_ratio: float,
    max_nan_run_s: float,
    config: OPIConfig,
    validation: ValidationSettings,
    resamples: int,
    seed: int,
    level: float,
    support_distance: float,
    root: Path | None = None,
    progress: bool = True,
) -> ParticipantRun:
    """Stage `participant@<participant>` (module docstring) on the raw folder `folder`.

    `extract` is built from the `extract_features` section (`gait.extract.extract_settings`);
    `references_source`, `moreira_participants` and `speed_far_kmh` are the `build_references`
    section; `min_cycles_per_block` and `max_share_ratio` the `build_transitions` section;
    `max_nan_run_s` acquire's; `config` the `default_opi` section
    (`learn.config.config_from_params`); `validation` the `validate` section; the last four the
    `clinic` section. Raises
    `rawdata.RawDataError` for a folder the raw data contract rejects and ValueError when the
    folder's participant.json names another participant than its key in params.yaml.
    """
    path = resolve_folder(folder, root)
    raw = read_raw(path, max_nan_run_s=max_nan_run_s)
    if raw.participant.id != participant:
        raise ValueError(
            f"params.yaml participants.{participant}: {path / 'participant.json'} has id "
            f"{raw.participant.id!r}; the key must be the participant's id"
        )
    cycles = extract_participant(raw, extract, progress=progress)
    blocks = block_summary(cycles, raw)
    native = native_references(references_source, moreira_participants)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        refs = references_of(path, cycles, native, speed_far_kmh)
    out = participant_dir(participant, root)
    data, states, excluded, notes = select_transitions(
        cycles, blocks, refs, min_cycles_per_block, max_share_ratio, path / "blocks.csv"
    )
    notes = [str(w.message) for w in caught] + notes
    (out / "features").mkdir(parents=True, exist_ok=True)
    cycles.to_parquet(out / "features" / "cycles.parquet", index=False)
    blocks.to_parquet(out / "features" / "blocks.parquet", index=False)
    refs.to_csv(out / "references.csv", index=False, lineterminator="\n")
    save_transitions(out / "transitions", states, blocks, data)
    excluded.to_csv(out / "transitions" / "excluded_blocks.csv", index=False, lineterminator="\n")

    model = train(data, config)
    model.save(out / "model")
    checked = validate(model, data, validation)
    ensemble = fit_ensemble(
        model,
        data,
        resamples,
        seed,
        model_hash(out / "model"),
        progress,
        reward=True,
        calibration=cohort_calibration(data_root(root) / "calibration"),
    )
    ensemble.save(out / "ensemble")
    coverage = Coverage.of(data, model.normalisers.action_scale)
    session = session_block(
        path, None, extract, refs, speed_far_kmh=speed_far_kmh, max_nan_run_s=max_nan_run_s
    )
    advice = advise(
        session,
        model,
        coverage,
        ensemble,
        AdviceSettings(level, support_distance, min_cycles_per_block),
    )
    metrics = {
        "participant": participant,
        "virtual": (path / "truth").is_dir(),
        "blocks": len(blocks),
        "cycles": len(cycles),
        "valid_cycles": int(cycles["valid"].sum()),
        "blocks_excluded": len(excluded),
        "transitions": len(data.pairs),
        "validation": checked.metrics,
        "recommendation": advice.record(),
    }
    write_json(
        data_root(root) / "metrics" / PARTICIPANTS / f"{participant}.json", round_metrics(metrics)
    )
    return ParticipantRun(
        participant,
        path,
        bool(metrics["virtual"]),
        raw.participant.model_dump(),
        cycles,
        blocks,
        refs,
        data,
        excluded,
        notes,
        model,
        checked,
        ensemble,
        session,
        advice,
        metrics,
    )


def parameter_ranges(blocks: pd.DataFrame) -> pd.DataFrame:
    """Min, median and max of each tuned parameter over the walked blocks (physical units),
    one row per parameter."""
    return blocks[list(TUNED_PARAMETERS)].agg(["min", "median", "max"]).T.astype(float)
