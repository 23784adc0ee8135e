"""The names of the raw data contract (design.md, 'Data contracts'): columns, files, records.

One folder per participant::

    participant.json   id, mass_kg, side, speed_kmh, notes          -> ParticipantInfo
    blocks.csv         block, d_plant, theta_trig, tau_lim, comfort, assistance
    block_NNN.csv      t_s, ankle_angle_deg, ankle_torque_nm, fsm_state[, ankle_velocity_dps]
    truth/             virtual participant only (ground truth; never read by learning stages)

A folder that passed validation is a `RawSession`; one that did not raises `RawDataError`
with every problem found.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, field_validator

from elsa_hitl.device import TUNED_PARAMETERS

BLOCK_COLUMNS = ("block", *TUNED_PARAMETERS, "comfort", "assistance")
RATING_COLUMNS = ("comfort", "assistance")
TELEMETRY_REQUIRED = ("t_s", "ankle_angle_deg", "ankle_torque_nm", "fsm_state")
SIGNAL_COLUMNS = ("ankle_angle_deg", "ankle_torque_nm", "fsm_state", "ankle_velocity_dps")
VELOCITY = "ankle_velocity_dps"

BLOCK_FILE = re.compile(r"^block_(\d{3,})\.csv$")
MAX_REPORTED = 25
PARTICIPANT_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
"""Safe participant ids: they name folders (data/raw/<id>/), so no separators, dots or spaces."""


class RawDataError(ValueError):
    """Invalid raw data; `problems` lists every message (file, line/column, what is wrong)."""

    def __init__(self, folder: Path, problems: list[str]) -> None:
        self.problems = problems
        shown = problems[:MAX_REPORTED]
        more = len(problems) - len(shown)
        text = "\n  - ".join(shown)
        tail = f"\n  ... and {more} more" if more > 0 else ""
        super().__init__(f"invalid raw data in {folder}:\n  - {text}{tail}")


class ParticipantInfo(BaseModel):
    """participant.json. Extra fields are allowed and kept in the canonical copy."""

    model_config = ConfigDict(extra="allow")

    id: str
    mass_kg: float = Field(gt=20.0, lt=300.0)
    side: Literal["left", "right"]
    speed_kmh: float = Field(gt=0.0, le=10.0)
    notes: str = ""

    @field_validator("id")
    @classmethod
    def _safe_id(cls, value: str) -> str:
        if not PARTICIPANT_ID.fullmatch(value):
            raise ValueError(
                "must be 1-64 letters, digits, '_' or '-', starting with a letter or digit "
                "(the id names the participant's folders; no '/', '.', spaces)"
            )
        return value


@dataclass(frozen=True)
class RawSession:
    """A validated participant folder."""

    folder: Path
    participant: ParticipantInfo
    blocks: pd.DataFrame
    telemetry: list[pd.DataFrame]
    sample_rate_hz: list[float]
    nan_runs: list[int] = field(default_factory=list)
    """Number of runs of empty samples per block (dropouts kept for the feature stage)."""


def block_file_name(block: int) -> str:
    """File name of a block's telemetry, e.g. block_007.csv."""
    return f"block_{block:03d}.csv"
