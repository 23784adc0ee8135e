"""Writing a participant folder in the contract: `write_raw` (byte-for-byte deterministic)
and `canonical_copy` (a validated session, velocity derived where absent)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
from numpy.typing import NDArray

from elsa_hitl.rawdata.contract import (
    BLOCK_COLUMNS,
    RATING_COLUMNS,
    TELEMETRY_REQUIRED,
    VELOCITY,
    RawSession,
    block_file_name,
)


def derive_velocity(
    t_s: NDArray[np.float64], angle_deg: NDArray[np.float64], window_s: float = 0.03
) -> NDArray[np.float64]:
    """Ankle velocity [deg/s] from the angle by a Savitzky-Golay derivative (order 2).

    Samples within half a window of an empty sample are empty (no extrapolation over gaps).
    """
    from scipy.signal import savgol_filter  # here: importing scipy.signal takes about 0.5 s

    dt = float(np.median(np.diff(t_s)))
    win = max(5, round(window_s / dt) | 1)
    filled = pd.Series(angle_deg).interpolate(limit_direction="both").to_numpy()
    vel = savgol_filter(filled, win, 2, deriv=1, delta=dt)
    near_gap = pd.Series(np.isnan(angle_deg)).rolling(win, center=True, min_periods=1).max()
    vel[near_gap.to_numpy(dtype=bool)] = np.nan
    return np.asarray(vel, dtype=float)


def _clean_float(x: pd.Series, decimals: int) -> pd.Series:
    return x.round(decimals) + 0.0  # + 0.0 turns -0.0 into 0.0


def _write_csv_fast(table: pd.DataFrame, path: Path) -> None:
    """CSV with a plain header, shortest float representation and empty cells for NaN."""
    arrow = pa.Table.from_pandas(table, preserve_index=False)
    with path.open("wb") as fh:
        fh.write((",".join(table.columns) + "\n").encode())
        pacsv.write_csv(arrow, fh, write_options=pacsv.WriteOptions(include_header=False))


def write_raw(
    folder: Path,
    participant: dict[str, Any],
    blocks: pd.DataFrame,
    telemetry: list[pd.DataFrame],
) -> None:
    """Write a participant folder in the contract, byte-for-byte deterministic."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "participant.json").write_text(
        json.dumps(participant, indent=2, sort_keys=True) + "\n", encoding="utf-8"
    )
    b = blocks.copy()
    for name in RATING_COLUMNS:
        b[name] = b[name].astype("Int64")
    b.to_csv(folder / "blocks.csv", index=False, lineterminator="\n")
    decimals = {"t_s": 6, "ankle_angle_deg": 4, "ankle_torque_nm": 3, VELOCITY: 2}
    for k, table in enumerate(telemetry):
        out = table.copy()
        for name, dec in decimals.items():
            if name in out.columns:
                out[name] = _clean_float(out[name].astype(float), dec)
        out["fsm_state"] = out["fsm_state"].astype("Int8")
        _write_csv_fast(out, folder / block_file_name(int(b["block"].iloc[k])))


def canonical_copy(session: RawSession, dest: Path) -> dict[str, Any]:
    """Write the validated session to dest (deriving velocity where absent); returns a report."""
    derived = []
    telemetry = []
    for k, table in enumerate(session.telemetry):
        out = table.copy()
        if VELOCITY not in out.columns or out[VELOCITY].isna().all():
            out[VELOCITY] = derive_velocity(
                out["t_s"].to_numpy(float), out["ankle_angle_deg"].to_numpy(float)
            )
            derived.append(k)
        cols = [*TELEMETRY_REQUIRED, VELOCITY] + [
            c for c in out.columns if c not in (*TELEMETRY_REQUIRED, VELOCITY)
        ]
        telemetry.append(out[cols])
    participant = session.participant.model_dump()
    write_raw(dest, participant, session.blocks[list(BLOCK_COLUMNS)], telemetry)
    return {
        "participant": participant["id"],
        "n_blocks": len(telemetry),
        "n_samples": int(sum(len(t) for t in telemetry)),
        "sample_rate_hz": [round(r, 3) for r in session.sample_rate_hz],
        "nan_runs_per_block": session.nan_runs,
        "velocity_derived_blocks": derived,
        "unrated_blocks": [
            int(b)
            for b in session.blocks["block"][
                session.blocks[list(RATING_COLUMNS)].isna().any(axis=1)
            ]
        ],
    }
