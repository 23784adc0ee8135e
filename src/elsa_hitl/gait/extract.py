"""Stage `extract_features`: cycles, events, features f1-f6 and cycle reliability (5.3.2).

Every detected cycle is kept in `cycles.parquet` with `valid` and `reject_reason`; the
reasons are checked in this order and the first that applies is recorded:

* ``dropout``: an empty sample inside the cycle;
* ``no_loading``: the block's torque never leaves the swing level (a flat or dead torque
  channel); its cycles come from the state channel alone, and a block with no heel strike
  at all keeps one row (cycle 0, no events) with this reason;
* ``no_cycles``: the block is loaded but holds no complete cycle (one row, cycle 0);
* ``missed_heel_strike``: the controller did not register this heel strike (its state
  channel stayed in swing through the stance);
* ``double_heel_strike``: a spurious second heel-strike detection inside the cycle;
* ``implausible_stride``: stride outside ``stride_rel_tol`` of the block median, or outside
  ``stride_abs_s``;
* ``missing_events``: no maximal plantarflexion, push-off start or end found;
* ``events_out_of_order``: not t_HS < t_MPA < t_PO,start < t_PO,end <= next t_HS;
* ``reconstruction_failure``: torque/power unusable (push-off power never positive, torque
  flat over the stance, or beyond the physical range);
* ``outlier``: a feature with a robust z-score (median / 1.4826 MAD within the block, over the
  cycles that passed the checks above) beyond ``outlier_z``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from tqdm import tqdm

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.gait.events import (
    CycleEvents,
    EventSettings,
    FloatArray,
    HeelStrikes,
    cycle_events,
    heel_strikes,
    lowpass,
    velocity_from_angle,
)
from elsa_hitl.gait.features import FEATURES, cycle_features
from elsa_hitl.rawdata import RawSession

REASONS = (
    "dropout",
    "no_loading",
    "no_cycles",
    "missed_heel_strike",
    "double_heel_strike",
    "implausible_stride",
    "missing_events",
    "events_out_of_order",
    "reconstruction_failure",
    "outlier",
)


@dataclass(frozen=True)
class ReliabilitySettings:
    """Cycle reliability thresholds (Section 5.3.2)."""

    stride_rel_tol: float = 0.3
    """Largest relative distance of a stride from the block median [-]."""
    stride_abs_s: tuple[float, float] = (0.6, 3.5)
    """Plausible stride times at any speed [s]."""
    outlier_z: float = 3.5
    """Robust z-score beyond which a cycle is a within-block outlier [-]."""
    min_cycles_for_outliers: int = 8
    """Blocks with fewer passing cycles are not screened for outliers."""
    max_abs_torque_nm: float = 250.0
    """Torque beyond this is a reconstruction failure [N m]."""
    min_torque_sd_nm: float = 0.5
    """A stance torque flatter than this is a reconstruction failure [N m]."""


@dataclass(frozen=True)
class ExtractSettings:
    """Everything the stage needs (the `extract_features` section of params.yaml)."""

    events: EventSettings = field(default_factory=EventSettings)
    reliability: ReliabilitySettings = field(default_factory=ReliabilitySettings)


@dataclass(frozen=True)
class _BlockSignals:
    """One block's channels, raw and filtered; every array has shape (n_samples,)."""

    t: FloatArray
    """Time [s]."""
    fsm: FloatArray
    """State codes (NaN = empty)."""
    angle_raw: FloatArray
    """Ankle angle as recorded [deg]."""
    torque_raw: FloatArray
    """Ankle torque as recorded [N m]."""
    angle: FloatArray
    """Angle low-passed at `angle_cutoff_hz` [deg]."""
    torque: FloatArray
    """Torque low-passed at `torque_cutoff_hz` [N m]."""
    angle_f1: FloatArray
    """Angle low-passed at `f1_cutoff_hz` (the angle the events and features use) [deg]."""
    vel: FloatArray
    """Ankle velocity [deg/s]: the recorded one low-passed, or derived from `angle`."""
    empty: NDArray[np.bool_]
    """Samples where the raw angle, raw torque, state or velocity is empty."""


def _block_signals(table: pd.DataFrame, ev: EventSettings) -> _BlockSignals:
    """The block's channels filtered as the event detection needs them."""
    t = table["t_s"].to_numpy(float)
    fs = 1.0 / float(np.median(np.diff(t)))
    fsm = table["fsm_state"].to_numpy(dtype=float, na_value=np.nan)
    angle_raw = table["ankle_angle_deg"].to_numpy(float)
    torque_raw = table["ankle_torque_nm"].to_numpy(float)
    angle = lowpass(angle_raw, fs, ev.angle_cutoff_hz, ev.filter_order)
    torque = lowpass(torque_raw, fs, ev.torque_cutoff_hz, ev.filter_order)
    angle_f1 = (
        lowpass(angle_raw, fs, ev.f1_cutoff_hz, ev.filter_order)
        if ev.f1_cutoff_hz != ev.angle_cutoff_hz
        else angle
    )
    if "ankle_velocity_dps" in table.columns and table["ankle_velocity_dps"].notna().any():
        vel = lowpass(
            table["ankle_velocity_dps"].to_numpy(float), fs, ev.angle_cutoff_hz, ev.filter_order
        )
    else:
        vel = velocity_from_angle(angle, fs)
    empty = np.isnan(np.column_stack([angle_raw, torque_raw, fsm, vel])).any(axis=1)
    return _BlockSignals(t, fsm, angle_raw, torque_raw, angle, torque, angle_f1, vel, empty)


def _cycle_row(
    s: _BlockSignals, hs: HeelStrikes, block: int, c: int, e: CycleEvents
) -> dict[str, object]:
    """Event times and features f1-f6 of cycle c (NaN features when an event is missing)."""
    t = s.t
    a, b = int(hs.index[c]), int(hs.index[c + 1])
    row: dict[str, object] = {
        "block": block,
        "cycle": c,
        "t_hs": t[a],
        "t_mpa": t[e.mpa] if e.mpa >= 0 else np.nan,
        "t_po_start": t[e.po_start] if e.po_start >= 0 else np.nan,
        "t_po_end": t[e.po_end] if e.po_end >= 0 else np.nan,
        "t_toe_off": t[min(e.toe_off, len(t) - 1)],
        "stride_s": t[b] - t[a],
        "hs_source": str(hs.source[c]),
        "po_start_source": e.po_start_source,
    }
    feats = (
        cycle_features(t, s.angle_f1, s.vel, s.torque, a, e.mpa, e.po_start, e.po_end)
        if _events_found(e)
        else dict.fromkeys(FEATURES, np.nan)
    )
    row.update(feats)
    return row


def _events_found(e: CycleEvents) -> bool:
    """Whether maximal plantarflexion, push-off start and push-off end were all found."""
    return min(e.mpa, e.po_start, e.po_end) >= 0


def _reject_reason(
    s: _BlockSignals, hs: HeelStrikes, c: int, e: CycleEvents, settings: ReliabilitySettings
) -> str:
    """The first reason (module docstring order, before the stride and outlier screens) that
    rejects cycle c, or '' when it passes."""
    a, b = int(hs.index[c]), int(hs.index[c + 1])
    if s.empty[max(a - 3, 0) : b].any():  # also a heel strike found just after a gap
        return "dropout"
    if not hs.stance:
        return "no_loading"
    stance_states = np.isin(s.fsm[a:b], (1, 2, 3))
    if hs.source[c] == "signal" and hs.state_trusted and not stance_states.any():
        return "missed_heel_strike"
    if ((hs.spurious > a) & (hs.spurious < b)).any():
        return "double_heel_strike"
    if not _events_found(e):
        return "missing_events"
    if not (a < e.mpa < e.po_start < e.po_end <= b):
        return "events_out_of_order"
    torque, vel = s.torque, s.vel
    win = torque[e.po_start : e.po_end + 1] * np.deg2rad(-vel[e.po_start : e.po_end + 1])
    stance_tau = torque[a : e.toe_off]
    if (
        win.max() <= 0
        or np.nanstd(stance_tau) < settings.min_torque_sd_nm
        or np.nanmax(np.abs(torque[a:b])) > settings.max_abs_torque_nm
    ):
        return "reconstruction_failure"
    return ""


def _no_cycle_row(block: int, hs: HeelStrikes) -> dict[str, object]:
    """The one row of a block without a complete cycle (the block must not vanish from
    cycles.parquet): cycle 0, no events, `no_cycles` or `no_loading`."""
    return {
        "block": block,
        "cycle": 0,
        **dict.fromkeys(("t_hs", "t_mpa", "t_po_start", "t_po_end", "t_toe_off"), np.nan),
        "stride_s": np.nan,
        "hs_source": "none",
        "po_start_source": "none",
        **dict.fromkeys(FEATURES, np.nan),
        "reject_reason": "no_cycles" if hs.stance else "no_loading",
    }


def _block_cycles(
    table: pd.DataFrame, block: int, settings: ExtractSettings
) -> list[dict[str, object]]:
    """One row per cycle of a block (heel strike to heel strike), before the screens."""
    s = _block_signals(table, settings.events)
    hs = heel_strikes(s.t, s.fsm, s.torque, settings.events)
    rows: list[dict[str, object]] = []
    for c in range(hs.index.size - 1):
        a, b = int(hs.index[c]), int(hs.index[c + 1])
        e = cycle_events(a, b, s.angle_f1, s.torque, s.vel, s.fsm, hs.stance, hs.state_trusted)
        row = _cycle_row(s, hs, block, c, e)
        row["reject_reason"] = _reject_reason(s, hs, c, e, settings.reliability)
        rows.append(row)
    if not rows:
        rows.append(_no_cycle_row(block, hs))
    return rows


def _screen(cycles: pd.DataFrame, settings: ReliabilitySettings) -> pd.DataFrame:
    """Stride plausibility (block median) and within-block robust outliers, in place order."""
    out = cycles.copy()
    lo, hi = settings.stride_abs_s
    for _, idx in out.groupby("block").groups.items():
        block = out.loc[idx]
        ok = block["reject_reason"].isin(
            ["", "missing_events", "events_out_of_order", "reconstruction_failure"]
        )
        med = (
            float(block.loc[ok, "stride_s"].median())
            if ok.any()
            else float(block["stride_s"].median())
        )
        bad_stride = (
            (np.abs(block["stride_s"] - med) > settings.stride_rel_tol * med)
            | (block["stride_s"] < lo)
            | (block["stride_s"] > hi)
        )
        # a stride check outranks the event checks but not the sample-level ones
        upgradable = block["reject_reason"].isin(
            ["", "missing_events", "events_out_of_order", "reconstruction_failure"]
        )
        out.loc[block.index[bad_stride & upgradable], "reject_reason"] = "implausible_stride"
    for _, idx in out.groupby("block").groups.items():
        block = out.loc[idx]
        passing = block[block["reject_reason"] == ""]
        if len(passing) < settings.min_cycles_for_outliers:
            continue
        x = passing[list(FEATURES)]
        centre = x.median()
        mad = 1.4826 * (x - centre).abs().median()
        z = (x - centre).abs() / mad.replace(0.0, np.nan)
        flagged = (z > settings.outlier_z).any(axis=1)
        out.loc[passing.index[flagged], "reject_reason"] = "outlier"
    out["valid"] = out["reject_reason"] == ""
    return out


def extract_participant(
    raw: RawSession, settings: ExtractSettings, progress: bool = True
) -> pd.DataFrame:
    """cycles.parquet content for one participant: one row per detected cycle."""
    rows: list[dict[str, object]] = []
    for k, table in enumerate(tqdm(raw.telemetry, desc="extracting cycles", disable=not progress)):
        rows.extend(_block_cycles(table, int(raw.blocks["block"].iloc[k]), settings))
    cycles = _screen(pd.DataFrame(rows), settings.reliability)
    cycles.insert(0, "participant", raw.participant.id)
    return cycles


def block_summary(cycles: pd.DataFrame, raw: RawSession) -> pd.DataFrame:
    """blocks.parquet: parameters, ratings, cycle counts by reason, and the mean and sd of
    each feature over the block's valid cycles."""
    b = raw.blocks[["block", *TUNED_PARAMETERS, "comfort", "assistance"]].copy()
    b.insert(0, "participant", raw.participant.id)
    g = cycles.groupby("block")
    b["n_cycles"] = b["block"].map(g.size()).fillna(0).astype(int)
    b["n_valid"] = b["block"].map(g["valid"].sum()).fillna(0).astype(int)
    for reason in REASONS:
        counts = cycles[cycles["reject_reason"] == reason].groupby("block").size()
        b[f"n_{reason}"] = b["block"].map(counts).fillna(0).astype(int)
    valid = cycles[cycles["valid"]].groupby("block")
    b["stride_s"] = b["block"].map(valid["stride_s"].mean())
    for f in FEATURES:
        b[f"{f}_mean"] = b["block"].map(valid[f].mean())
        b[f"{f}_sd"] = b["block"].map(valid[f].std())
    return b


def extract_settings(
    *,
    angle_cutoff_hz: float,
    torque_cutoff_hz: float,
    filter_order: int,
    load_threshold_nm: float,
    bridge_s: float,
    min_stance_s: float,
    match_tol_s: float,
    min_state_trust: float,
    stride_rel_tol: float,
    outlier_z: float,
    min_cycles_for_outliers: int,
    f1_cutoff_hz: float,
    hs_confirm_s: float,
) -> ExtractSettings:
    """The settings from the flat `extract_features` section of params.yaml (every field;
    the defaults live in EventSettings and ReliabilitySettings, which params.yaml mirrors)."""
    return ExtractSettings(
        events=EventSettings(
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
        ),
        reliability=ReliabilitySettings(
            stride_rel_tol=stride_rel_tol,
            outlier_z=outlier_z,
            min_cycles_for_outliers=min_cycles_for_outliers,
        ),
    )
