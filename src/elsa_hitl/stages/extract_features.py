"""Stage `extract_features`: gait cycles, events and features f1-f6 of every participant
(data/features/cycles.parquet, blocks.parquet)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import pandas as pd

from elsa_hitl.gait.extract import block_summary, extract_participant, extract_settings
from elsa_hitl.rawdata import read_raw
from elsa_hitl.stages.common import (
    data_root,
    participant_folders,
)


class ExtractResult(NamedTuple):
    """cycles.parquet (every cycle, valid or not) and blocks.parquet (per-block summary)."""

    cycles: pd.DataFrame
    blocks: pd.DataFrame


def run_extract_features(
    angle_cutoff_hz: float,
    f1_cutoff_hz: float,
    torque_cutoff_hz: float,
    filter_order: int,
    load_threshold_nm: float,
    bridge_s: float,
    min_stance_s: float,
    match_tol_s: float,
    hs_confirm_s: float,
    min_state_trust: float,
    stride_rel_tol: float,
    outlier_z: float,
    min_cycles_for_outliers: int,
    root: Path | None = None,
    progress: bool = True,
) -> ExtractResult:
    """Stage `extract_features`: every participant under data/raw -> data/features/."""
    base = data_root(root)
    settings = extract_settings(
        angle_cutoff_hz=angle_cutoff_hz,
        f1_cutoff_hz=f1_cutoff_hz,
        torque_cutoff_hz=torque_cutoff_hz,
        filter_order=filter_order,
        load_threshold_nm=load_threshold_nm,
        bridge_s=bridge_s,
        min_stance_s=min_stance_s,
        match_tol_s=match_tol_s,
        hs_confirm_s=hs_confirm_s,
        min_state_trust=min_state_trust,
        stride_rel_tol=stride_rel_tol,
        outlier_z=outlier_z,
        min_cycles_for_outliers=min_cycles_for_outliers,
    )
    folders = participant_folders(base / "raw")
    cycles, blocks = [], []
    for folder in folders:
        raw = read_raw(folder)
        c = extract_participant(raw, settings, progress=progress)
        cycles.append(c)
        blocks.append(block_summary(c, raw))
    all_cycles = pd.concat(cycles, ignore_index=True)
    all_blocks = pd.concat(blocks, ignore_index=True)
    out = base / "features"
    out.mkdir(parents=True, exist_ok=True)
    all_cycles.to_parquet(out / "cycles.parquet", index=False)
    all_blocks.to_parquet(out / "blocks.parquet", index=False)
    return ExtractResult(all_cycles, all_blocks)
