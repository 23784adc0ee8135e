"""Reading a participant folder: `read_raw` returns a validated `RawSession` or raises
`RawDataError` listing every problem (file, line or column, what is wrong)."""

from __future__ import annotations

import json
from collections.abc import Collection
from pathlib import Path
from typing import Literal

import pandas as pd
from pydantic import ValidationError

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS, ParameterBounds
from elsa_hitl.rawdata.contract import (
    RATING_COLUMNS,
    VELOCITY,
    ParticipantInfo,
    RawDataError,
    RawSession,
    block_file_name,
)
from elsa_hitl.rawdata.csvfiles import LineMap, read_blocks_csv, read_telemetry_csv
from elsa_hitl.rawdata.validate import validate_blocks, validate_telemetry


def read_participant(folder: Path) -> ParticipantInfo:
    """Read and validate participant.json (UTF-8, a byte-order mark accepted)."""
    path = folder / "participant.json"
    if not path.is_file():
        raise RawDataError(folder, ["participant.json: file missing"])
    text = path.read_text(encoding="utf-8-sig")
    if not text.strip():
        raise RawDataError(
            folder,
            [
                f"participant.json: empty file ({path.stat().st_size} bytes), expected a JSON "
                "object with id, mass_kg, side, speed_kmh"
            ],
        )
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RawDataError(
            folder, [f"participant.json line {exc.lineno}: invalid JSON ({exc.msg})"]
        ) from exc
    if not isinstance(data, dict):
        raise RawDataError(folder, ["participant.json: expected a JSON object"])
    try:
        return ParticipantInfo.model_validate(data)
    except ValidationError as exc:
        problems = [
            f"participant.json, field {'.'.join(str(p) for p in err['loc']) or '?'}: {err['msg']}"
            f" (got {err.get('input')!r})"
            for err in exc.errors()
        ]
        raise RawDataError(folder, problems) from exc


def _block_files(folder: Path, blocks: pd.DataFrame, block_lines: LineMap) -> list[str]:
    """Telemetry files listed in blocks.csv but missing, and present but not listed."""
    problems = []
    listed = {block_file_name(int(b)) for b in pd.to_numeric(blocks["block"])}
    present = {p.name for p in folder.glob("block_*.csv")}
    for i, b in enumerate(pd.to_numeric(blocks["block"]).astype(int)):
        if block_file_name(b) not in present:
            problems.append(
                f"{block_file_name(b)}: file missing (blocks.csv line {block_lines(i)} lists "
                f"block {b})"
            )
    for name in sorted(present - listed):
        problems.append(f"{name}: telemetry file not listed in blocks.csv (it would be ignored)")
    return problems


def _typed_blocks(blocks: pd.DataFrame) -> pd.DataFrame:
    """A valid blocks.csv table (text columns) with int blocks, float parameters, Int64 ratings."""
    clean = blocks.copy()
    clean["block"] = pd.to_numeric(clean["block"]).astype(int)
    for name in TUNED_PARAMETERS:
        clean[name] = pd.to_numeric(clean[name]).astype(float)
    for name in RATING_COLUMNS:
        clean[name] = pd.to_numeric(clean[name]).astype("Int64")
    return clean


def _typed_telemetry(table: pd.DataFrame) -> pd.DataFrame:
    """A valid telemetry table as numbers, Int8 states, an all-empty velocity column dropped."""
    num: pd.DataFrame = table.apply(pd.to_numeric)
    if VELOCITY in num.columns and num[VELOCITY].isna().all():
        num = num.drop(columns=VELOCITY)  # all empty: absent, derived downstream
    num["fsm_state"] = num["fsm_state"].astype("Int8")
    return num


def read_raw(
    folder: Path,
    max_nan_run_s: float = 0.5,
    bounds: ParameterBounds = TABLE_5_2,
    only_blocks: Collection[int] | Literal["last"] | None = None,
) -> RawSession:
    """Read and validate a participant folder; raises RawDataError listing every problem.

    `only_blocks` (block numbers, or "last": the last row of blocks.csv) reads and validates
    the telemetry of those blocks only, and the session then holds only their rows of
    blocks.csv (participant.json, blocks.csv and
    the presence of every listed telemetry file are still checked in full): what a
    recommendation from one block needs, without parsing the whole session."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RawDataError(folder, [f"{folder}: not a folder"])
    participant = read_participant(folder)
    bpath = folder / "blocks.csv"
    if not bpath.is_file():
        raise RawDataError(folder, ["blocks.csv: file missing"])
    blocks, block_lines = read_blocks_csv(bpath)
    problems = validate_blocks(blocks, bounds, block_lines)
    if problems:
        raise RawDataError(folder, problems)
    problems = _block_files(folder, blocks, block_lines)
    if problems:
        raise RawDataError(folder, problems)
    if only_blocks is not None:
        numbers = pd.to_numeric(blocks["block"]).astype(int)
        if only_blocks == "last":
            only_blocks = [int(numbers.iloc[-1])]
        unknown = sorted(set(only_blocks) - set(numbers))
        if unknown:
            raise RawDataError(folder, [f"blocks.csv: no block {b}" for b in unknown])
        blocks = blocks[numbers.isin(list(only_blocks)).to_numpy()].reset_index(drop=True)
    telemetry, rates, nan_runs = [], [], []
    for b in pd.to_numeric(blocks["block"]).astype(int):
        fname = block_file_name(b)
        read = read_telemetry_csv(folder / fname, problems)
        if read is None:
            continue
        table, lines = read
        found, rate, runs = validate_telemetry(table, fname, max_nan_run_s, lines=lines)
        problems.extend(found)
        if not found:
            telemetry.append(_typed_telemetry(table))
        rates.append(rate)
        nan_runs.append(runs)
    if problems:
        raise RawDataError(folder, problems)
    return RawSession(folder, participant, _typed_blocks(blocks), telemetry, rates, nan_runs)
