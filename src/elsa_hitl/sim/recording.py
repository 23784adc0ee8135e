"""Stage `acquire`: simulate the virtual participant or import a lab's recordings.

Both paths end in the same place, `data/raw/<participant>/` in the raw data contract, written
deterministically and validated by reading it back with `rawdata.read_raw`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path
from typing import Any, TypeVar

import pandas as pd

from elsa_hitl.rawdata import RawSession, canonical_copy, read_raw, write_raw
from elsa_hitl.sim.participant import (
    SimulatedSession,
    VirtualParticipantConfig,
    simulate_session,
)

REPORT = "acquire_report.json"

_T = TypeVar("_T")


def virtual_config(
    *,
    participant_id: str | None = None,
    seed: int | None = None,
    n_blocks: int | None = None,
    cycles_per_block: int | None = None,
    rated_cycles: int | None = None,
    mass_kg: float | None = None,
    speed_kmh: float | None = None,
    side: str | None = None,
    sample_rate_hz: float | None = None,
    corruption_scale: float = 1.0,
) -> VirtualParticipantConfig:
    """The virtual participant configured by the `acquire` section of params.yaml.

    Every argument left out (None) keeps the documented default of its dataclass field
    (VirtualParticipantConfig, GaitConfig, SensorModel, ProtocolConfig), the one place the
    defaults live; params.yaml mirrors them (tests/test_defaults.py checks).
    `corruption_scale` multiplies the default rates of corrupted cycles (0 gives clean data).
    """
    if not 0 <= corruption_scale < math.inf:  # NaN would silently give clean data
        raise ValueError(
            f"acquire.corruption_scale must be a finite number >= 0, got {corruption_scale}"
        )
    base = VirtualParticipantConfig()
    protocol = _replace(
        base.protocol,
        n_blocks=n_blocks,
        cycles_per_block=cycles_per_block,
        rated_cycles=rated_cycles,
    )
    if protocol.rated_cycles > protocol.cycles_per_block:
        raise ValueError(
            f"acquire.rated_cycles ({protocol.rated_cycles}) exceeds cycles_per_block "
            f"({protocol.cycles_per_block})"
        )
    corruption = dataclasses.replace(
        base.corruption,
        p_missed_hs=base.corruption.p_missed_hs * corruption_scale,
        p_double_hs=base.corruption.p_double_hs * corruption_scale,
        p_dropout=base.corruption.p_dropout * corruption_scale,
    )
    return _replace(
        base,
        participant_id=participant_id,
        side=side,
        seed=seed,
        gait=_replace(base.gait, mass_kg=mass_kg, speed_kmh=speed_kmh),
        sensor=_replace(base.sensor, sample_rate_hz=sample_rate_hz),
        corruption=corruption,
        protocol=protocol,
    )


def _replace(obj: _T, **changes: Any) -> _T:
    """dataclasses.replace with the changes that are not None."""
    return dataclasses.replace(obj, **{k: v for k, v in changes.items() if v is not None})  # type: ignore[type-var]


def write_truth(folder: Path, session: SimulatedSession) -> None:
    """truth/: latent model, per-block and per-cycle true values (ground-truth evaluation only)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "latent.json").write_text(
        json.dumps(session.latent, indent=2, sort_keys=True) + "\n", encoding="utf-8"
    )
    session.truth_blocks.to_csv(folder / "blocks.csv", index=False, lineterminator="\n")
    session.truth_cycles.to_csv(folder / "cycles.csv", index=False, lineterminator="\n")


def write_report(folder: Path, report: dict[str, Any]) -> None:
    """acquire_report.json beside the participant's raw files (sorted keys, no timestamps)."""
    (folder / REPORT).write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")


def acquire_virtual(
    config: VirtualParticipantConfig, out_root: Path, progress: bool = True
) -> tuple[RawSession, dict[str, Any]]:
    """Simulate, write `out_root/<id>/` (with truth/), validate by reading back."""
    session = simulate_session(config, progress=progress)
    dest = out_root / config.participant_id
    if dest.exists():
        shutil.rmtree(dest)
    write_raw(dest, session.participant, session.blocks, session.telemetry)
    write_truth(dest / "truth", session)
    raw = read_raw(dest)
    report = {
        "source": "virtual",
        "participant": config.participant_id,
        "seed": config.seed,
        "n_blocks": len(raw.telemetry),
        "n_samples": int(sum(len(t) for t in raw.telemetry)),
        "corrupted_cycles": session.truth_cycles["corruption"].value_counts().to_dict(),
    }
    write_report(dest, report)
    return raw, report


def acquire_folder(
    source: Path, out_root: Path, max_nan_run_s: float = 0.5
) -> tuple[RawSession, dict[str, Any]]:
    """Validate a lab's participant folder and write its canonical copy to `out_root/<id>/`."""
    raw = read_raw(Path(source), max_nan_run_s=max_nan_run_s)
    dest = out_root / raw.participant.id
    if dest.exists():
        shutil.rmtree(dest)
    report = canonical_copy(raw, dest)
    report["source"] = "folder"
    write_report(dest, report)
    return read_raw(dest, max_nan_run_s=max_nan_run_s), report


def load_truth_cycles(participant_folder: Path) -> pd.DataFrame:
    """truth/cycles.csv of a virtual participant (ground-truth evaluation and tests only)."""
    return pd.read_csv(participant_folder / "truth" / "cycles.csv")
