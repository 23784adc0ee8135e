"""Stage `acquire`: simulate the virtual participant, or import and validate a lab's
recordings, into data/raw/<participant>/ (the raw data contract)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any, NamedTuple

from elsa_hitl.rawdata import PARTICIPANT_ID, RawSession, canonical_copy, read_raw
from elsa_hitl.sim.recording import acquire_virtual, virtual_config, write_report
from elsa_hitl.stages.common import (
    data_root,
)


class AcquireResult(NamedTuple):
    """What the acquire stage wrote: the validated canonical copy and its report."""

    raw: RawSession
    report: dict[str, Any]


def run_acquire(
    source: str,
    participant_id: str,
    seed: int,
    n_blocks: int,
    cycles_per_block: int,
    rated_cycles: int,
    mass_kg: float,
    speed_kmh: float,
    side: str,
    sample_rate_hz: float,
    corruption_scale: float,
    max_nan_run_s: float,
    root: Path | None = None,
    progress: bool = True,
) -> AcquireResult:
    """Stage `acquire`: `source == "virtual"` simulates, anything else is a folder to import.

    Writes data/raw/ only, and only after the source has been read and validated.
    """
    out_root = data_root(root) / "raw"
    if source == "virtual":
        if not PARTICIPANT_ID.fullmatch(participant_id):
            raise ValueError(
                f"acquire.participant_id {participant_id!r}: must be 1-64 letters, digits, '_' "
                "or '-', starting with a letter or digit (it names the folder data/raw/<id>/)"
            )
        config = virtual_config(
            participant_id=participant_id,
            seed=seed,
            n_blocks=n_blocks,
            cycles_per_block=cycles_per_block,
            rated_cycles=rated_cycles,
            mass_kg=mass_kg,
            speed_kmh=speed_kmh,
            side=side,
            sample_rate_hz=sample_rate_hz,
            corruption_scale=corruption_scale,
        )
        _reset(out_root)
        raw, report = acquire_virtual(config, out_root, progress=progress)
        return AcquireResult(raw, report)
    path = Path(source).expanduser()
    if not path.is_dir():
        raise FileNotFoundError(f"acquire.source: {source!r} is neither 'virtual' nor a folder")
    if path.resolve().is_relative_to(out_root.resolve()):
        raise ValueError(
            f"acquire.source: {source!r} lies inside {out_root}, the stage's own output folder, "
            "which the stage replaces; keep the lab's recordings outside data/raw"
        )
    session = read_raw(path, max_nan_run_s=max_nan_run_s)  # validated before anything is deleted
    _reset(out_root)
    dest = out_root / session.participant.id
    report = canonical_copy(session, dest) | {"source": "folder"}
    write_report(dest, report)
    return AcquireResult(read_raw(dest, max_nan_run_s=max_nan_run_s), report)


def _reset(folder: Path) -> None:
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
