"""Stage `build_references`: Moreira et al. (2021) normative features in each
participant's units (data/references/)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import pandas as pd

from elsa_hitl.gait.references import (
    bundled_references,
    participant_references,
    tree_reference_table,
)
from elsa_hitl.stages.common import (
    data_root,
    participant_folders,
)


class ReferencesResult(NamedTuple):
    """The native reference table (all speeds) and the per-participant references."""

    native: pd.DataFrame
    references: pd.DataFrame
    blocks: pd.DataFrame
    """data/features/blocks.parquet, for the figure of blocks against references."""


def run_build_references(
    source: str,
    moreira_participants: str,
    speed_far_kmh: float,
    root: Path | None = None,
) -> ReferencesResult:
    """Stage `build_references`: Moreira references in each participant's units.

    source is "bundled" or the root of the published ASCII tree; moreira_participants a
    comma-separated list of participant numbers of that tree. The participant's stride time
    is the median stride of its valid cycles; mass and speed come from participant.json.
    """
    base = data_root(root)
    native = native_references(source, moreira_participants)
    cycles = pd.read_parquet(base / "features" / "cycles.parquet")
    rows = [
        references_of(folder, cycles, native, speed_far_kmh)
        for folder in participant_folders(base / "raw")
    ]
    participant = pd.concat(rows, ignore_index=True)
    out = base / "references"
    out.mkdir(parents=True, exist_ok=True)
    native.to_csv(out / "reference_table.csv", index=False, lineterminator="\n")
    participant.to_csv(out / "references.csv", index=False, lineterminator="\n")
    blocks = pd.read_parquet(base / "features" / "blocks.parquet")
    return ReferencesResult(native, participant, blocks)


def native_references(source: str, moreira_participants: str) -> pd.DataFrame:
    """The native reference table (all speeds): the bundled one (`source` "bundled") or the
    published ASCII tree at `source` for the comma-separated participant numbers."""
    if source == "bundled":
        return bundled_references()
    ids = [int(x) for x in str(moreira_participants).split(",") if x.strip()]
    if not ids:
        raise ValueError("build_references.moreira_participants: no participant numbers")
    return tree_reference_table(Path(source).expanduser(), ids)


def references_of(
    folder: Path, cycles: pd.DataFrame, native: pd.DataFrame, speed_far_kmh: float
) -> pd.DataFrame:
    """The six references in the units of the participant of `folder` (participant.json's mass
    and speed; stride time: the median stride of its valid cycles in `cycles`), with a first
    column `participant`."""
    info = json.loads((folder / "participant.json").read_text())
    mine = cycles[(cycles["participant"] == info["id"]) & cycles["valid"]]
    if mine.empty:
        raise ValueError(f"{folder.name}: no valid cycles to take a stride time from")
    ref = participant_references(
        native,
        float(mine["stride_s"].median()),
        float(info["mass_kg"]),
        float(info["speed_kmh"]),
        speed_far_kmh,
    )
    ref.insert(0, "participant", info["id"])
    return ref
