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

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from tqdm import tqdm

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.gait.events import (
    BlockEvents,
    EventSettings,
    EventSignals,
    FloatArray,
    HeelStrikes,
    block_events,
    count_in,
    heel_strikes,
    lowpass_rows,
    sample_rate,
    velocity_from_angle,
)
from elsa_hitl.gait.features import FEATURES, block_features
from elsa_hitl.gait.windows import window_reduce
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
class BlockChannels:
    """One block's recorded channels as arrays, each of shape (n_samples,): what the feature
    extraction reads of a telemetry table (`of`). The closed-loop environment hands the
    simulator's channels over this way, without a table."""

    t: FloatArray
    """t_s, time [s]."""
    fsm: FloatArray
    """fsm_state codes as floats, NaN where empty."""
    angle: FloatArray
    """ankle_angle_deg, as recorded [deg]."""
    torque: FloatArray
    """ankle_torque_nm, as recorded [N m]."""
    velocity: FloatArray | None
    """ankle_velocity_dps, as recorded [deg/s]; None when the table has no such column."""

    @classmethod
    def of(cls, table: pd.DataFrame) -> BlockChannels:
        """The channels of a telemetry table (`rawdata.read_raw`'s frames: float64 signals,
        a nullable integer state channel)."""
        return cls(
            t=table["t_s"].to_numpy(float),
            fsm=table["fsm_state"].to_numpy(dtype=float, na_value=np.nan),
            angle=table["ankle_angle_deg"].to_numpy(float),
            torque=table["ankle_torque_nm"].to_numpy(float),
            velocity=(
                table["ankle_velocity_dps"].to_numpy(float)
                if "ankle_velocity_dps" in table
                else None
            ),
        )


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
    fs: float
    """Sample rate [Hz] (`sample_rate` of t)."""


def _block_signals(ch: BlockChannels, ev: EventSettings) -> _BlockSignals:
    """The block's channels filtered as the event detection needs them."""
    t, fsm, angle_raw, torque_raw = ch.t, ch.fsm, ch.angle, ch.torque
    fs = sample_rate(t)
    # the recorded velocity, None when the channel is absent or empty (derived from the angle)
    vel_raw = ch.velocity
    if vel_raw is not None and np.isnan(vel_raw).all():
        vel_raw = None
    # (name, raw signal, cut-off): every channel filtered in one call, each at its cut-off
    jobs = [("angle", angle_raw, ev.angle_cutoff_hz), ("torque", torque_raw, ev.torque_cutoff_hz)]
    if ev.f1_cutoff_hz != ev.angle_cutoff_hz:
        jobs.append(("angle_f1", angle_raw, ev.f1_cutoff_hz))
    if vel_raw is not None:
        jobs.append(("vel", vel_raw, ev.angle_cutoff_hz))
    rows = lowpass_rows(
        np.stack([x for _, x, _ in jobs]), fs, [c for _, _, c in jobs], ev.filter_order
    )
    filtered = dict(zip([name for name, _, _ in jobs], rows, strict=True))
    angle, torque = filtered["angle"], filtered["torque"]
    angle_f1 = filtered.get("angle_f1", angle)
    vel = filtered["vel"] if vel_raw is not None else velocity_from_angle(angle, fs)
    empty = np.isnan(angle_raw) | np.isnan(torque_raw) | np.isnan(fsm) | np.isnan(vel)
    return _BlockSignals(t, fsm, angle_raw, torque_raw, angle, torque, angle_f1, vel, empty, fs)


_TIME_COLUMNS = ("t_hs", "t_mpa", "t_po_start", "t_po_end", "t_toe_off")
_UPGRADABLE = ("", "missing_events", "events_out_of_order", "reconstruction_failure")
"""Reasons that the stride check outranks (and over which the block median stride is taken)."""


def _std(x: FloatArray) -> float:
    """np.nanstd(x) of x (n,). For a finite x, numpy's own steps written out (mean as the sum
    over n, then the sum of squared deviations over n, then the square root): bit-identical,
    without the masking and dispatch overhead of nanstd / std on a short window."""
    if x.size == 0 or not np.isfinite(x).all():
        return float(np.nanstd(x))
    d = x - np.add.reduce(x) / x.size
    return math.sqrt(np.add.reduce(d * d) / x.size)


def _reject_reasons(
    s: _BlockSignals,
    sig: EventSignals,
    hs: HeelStrikes,
    ev: BlockEvents,
    settings: ReliabilitySettings,
) -> NDArray[np.str_]:
    """The first reason (module docstring order, before the stride and outlier screens) that
    rejects each cycle of the block, '' when it passes; shape (n_cycles,).

    The sample-level and event-order checks are counts and comparisons over all cycles at
    once; the torque checks of `reconstruction_failure` run on the cycles that reach them.
    """
    a, b = ev.hs, ev.end
    mpa, po_start, po_end = ev.mpa, ev.po_start, ev.po_end
    stance_any = count_in(np.flatnonzero(sig.stance_state), a, b) > 0
    double = count_in(hs.spurious, a + 1, b) > 0  # spurious heel strikes inside (a, b)
    checks = {
        # also a heel strike found just after a gap
        "dropout": count_in(np.flatnonzero(s.empty), np.maximum(a - 3, 0), b) > 0,
        "no_loading": np.full(a.size, not hs.stance),
        "missed_heel_strike": (hs.source[:-1] == "signal") & hs.state_trusted & ~stance_any,
        "double_heel_strike": double,
        "missing_events": np.minimum(np.minimum(mpa, po_start), po_end) < 0,
        "events_out_of_order": ~(
            (a < mpa) & (mpa < po_start) & (po_start < po_end) & (po_end <= b)
        ),
    }
    failure = np.zeros(a.size, dtype=bool)
    torque = s.torque
    cand = np.flatnonzero(~np.logical_or.reduce(list(checks.values())))
    # no positive power in push-off, a flat torque over stance, or a torque out of range
    # (np.fmax is np.nanmax without its all-NaN warning); the flat-torque check runs where
    # the first passes, as the `or` of the three evaluated it
    no_power = window_reduce(np.maximum, sig.power, po_start[cand], po_end[cand] + 1) <= 0
    too_high = window_reduce(np.fmax, np.abs(torque), a[cand], b[cand]) > settings.max_abs_torque_nm
    flat = np.zeros(cand.size, dtype=bool)
    for i in np.flatnonzero(~no_power).tolist():
        lo, stop = int(a[cand[i]]), int(ev.toe_off[cand[i]])
        flat[i] = _std(torque[lo:stop]) < settings.min_torque_sd_nm
    failure[cand] = no_power | flat | too_high
    checks["reconstruction_failure"] = failure
    return np.asarray(np.select(list(checks.values()), list(checks), default=""))


@dataclass(frozen=True)
class _BlockRows:
    """The rows of one block before the screens, one per cycle (n,), as columns."""

    block: NDArray[np.int64]
    """Block id."""
    cycle: NDArray[np.int64]
    """Cycle number within the block, 0..n-1."""
    times: FloatArray
    """t_hs, t_mpa, t_po_start, t_po_end, t_toe_off (NaN: not found), shape (5, n) [s]."""
    stride: FloatArray
    """Stride time [s]."""
    hs_source: list[str]
    po_start_source: list[str]
    features: FloatArray
    """f1-f6 (NaN when an event is missing), shape (6, n), FEATURES units."""
    reason: list[str]
    """First reject reason ('' when the cycle passes)."""


def _no_cycle_row(block: int, hs: HeelStrikes) -> _BlockRows:
    """The one row of a block without a complete cycle (the block must not vanish from
    cycles.parquet): cycle 0, no events, `no_cycles` or `no_loading`."""
    return _BlockRows(
        block=np.array([block], dtype=np.int64),
        cycle=np.zeros(1, dtype=np.int64),
        times=np.full((len(_TIME_COLUMNS), 1), np.nan),
        stride=np.full(1, np.nan),
        hs_source=["none"],
        po_start_source=["none"],
        features=np.full((len(FEATURES), 1), np.nan),
        reason=["no_cycles" if hs.stance else "no_loading"],
    )


def _block_cycles(ch: BlockChannels, block: int, settings: ExtractSettings) -> _BlockRows:
    """The rows of a block, one per cycle (heel strike to heel strike), before the screens:
    event times [s], stride [s], sources, features f1-f6 and the first reject reason.

    The block-wide signals (power, state masks) are formed once; events, reasons and
    features are found for all cycles at once (`block_events`, `_reject_reasons`,
    `block_features`), each equal to its per-cycle definition.
    """
    s = _block_signals(ch, settings.events)
    hs = heel_strikes(s.t, s.fsm, s.torque, settings.events, s.fs)
    n = hs.index.size - 1
    if n <= 0:
        return _no_cycle_row(block, hs)
    sig = EventSignals.of(s.angle_f1, s.torque, s.vel, s.fsm)
    ev = block_events(hs.index, sig, hs.stance, hs.state_trusted)
    t = s.t
    found = np.minimum(np.minimum(ev.mpa, ev.po_start), ev.po_end) >= 0
    feats = np.full((len(FEATURES), n), np.nan)
    feats[:, found] = block_features(
        t, s.angle_f1, s.vel, s.torque, *(x[found] for x in (ev.hs, ev.mpa, ev.po_start, ev.po_end))
    )
    times = np.stack(
        [
            t[ev.hs],
            *(np.where(x >= 0, t[x], np.nan) for x in (ev.mpa, ev.po_start, ev.po_end)),
            t[np.minimum(ev.toe_off, len(t) - 1)],
        ]
    )
    return _BlockRows(
        block=np.full(n, block, dtype=np.int64),
        cycle=np.arange(n, dtype=np.int64),
        times=times,
        stride=t[ev.end] - t[ev.hs],
        hs_source=[str(x) for x in hs.source[:-1]],
        po_start_source=ev.po_start_source,
        features=feats,
        reason=[str(r) for r in _reject_reasons(s, sig, hs, ev, settings.reliability)],
    )


def _nanmedian_rows(x: FloatArray) -> FloatArray:
    """``np.nanmedian(x, axis=1)`` of x (k, m) without its warning for an all-NaN row (NaN
    there): each row's finite values sorted (NaN sorts last), the middle one, or the two
    middle ones added and halved, as numpy takes the median of a small array (the sum of the
    low and high middle, divided by 2)."""
    ordered = np.sort(x, axis=1)
    count = np.count_nonzero(~np.isnan(x), axis=1)
    high = count // 2
    low = np.where(count % 2 == 1, high, high - 1)
    rows = np.arange(x.shape[0])
    out = (
        ordered[rows, np.maximum(low, 0)] + ordered[rows, np.minimum(high, x.shape[1] - 1)]
    ) / 2.0
    return np.asarray(np.where(count == 0, np.nan, out), dtype=float)


def _screen(
    block: NDArray[np.int64],
    stride: FloatArray,
    features: FloatArray,
    reason: list[str],
    settings: ReliabilitySettings,
) -> list[str]:
    """Stride plausibility (block median) and within-block robust outliers: the reasons
    (n,) after the screens, for cycles with block ids (n,), strides (n,) [s] and features
    (6, n). Medians are taken as pandas takes them (`np.nanmedian` of the non-empty values of
    a column; of the (6, m) feature rows along axis 1), so the outcome is that of the
    DataFrame screen this replaces."""
    out = np.array(reason, dtype=object)
    lo, hi = settings.stride_abs_s
    groups = [np.flatnonzero(block == k) for k in np.unique(block)]
    for idx in groups:
        st = stride[idx]
        ok = np.array([r in _UPGRADABLE for r in out[idx]], dtype=bool)
        pool = st[ok] if ok.any() else st
        pool = pool[~np.isnan(pool)]
        med = float(np.median(pool)) if pool.size else np.nan
        bad_stride = (np.abs(st - med) > settings.stride_rel_tol * med) | (st < lo) | (st > hi)
        # a stride check outranks the event checks but not the sample-level ones
        out[idx[bad_stride & ok]] = "implausible_stride"
    for idx in groups:
        passing = idx[out[idx] == ""]
        if passing.size == 0 or passing.size < settings.min_cycles_for_outliers:
            continue
        x = features[:, passing]
        centre = _nanmedian_rows(x)
        dev = np.abs(x - centre[:, None])
        mad = 1.4826 * _nanmedian_rows(dev)
        z = dev / np.where(mad == 0.0, np.nan, mad)[:, None]
        flagged = (z > settings.outlier_z).any(axis=0)
        out[passing[flagged]] = "outlier"
    return [str(r) for r in out]


def extract_participant(
    raw: RawSession, settings: ExtractSettings, progress: bool = True
) -> pd.DataFrame:
    """cycles.parquet content for one participant: one row per detected cycle (the table of
    `cycle_columns` on the channels of its telemetry)."""
    ids = raw.blocks["block"]
    channels = (
        (int(ids.iloc[k]), BlockChannels.of(table))
        for k, table in enumerate(
            tqdm(raw.telemetry, desc="extracting cycles", disable=not progress)
        )
    )
    return pd.DataFrame(cycle_columns(raw.participant.id, channels, settings))


def cycle_columns(
    participant: str,
    channels: Iterable[tuple[int, BlockChannels]],
    settings: ExtractSettings,
) -> dict[str, Any]:
    """The columns of cycles.parquet for one participant's blocks, given as (block id,
    channels) in block order: one entry per detected cycle (n_cycles,) in each column, in the
    table's column order."""
    blocks = [_block_cycles(ch, block, settings) for block, ch in channels]
    block = np.concatenate([r.block for r in blocks])
    stride = np.concatenate([r.stride for r in blocks])
    times = np.concatenate([r.times for r in blocks], axis=1)
    features = np.concatenate([r.features for r in blocks], axis=1)
    reason = _screen(
        block, stride, features, [x for r in blocks for x in r.reason], settings.reliability
    )
    return {
        "participant": [participant] * block.size,
        "block": block,
        "cycle": np.concatenate([r.cycle for r in blocks]),
        **dict(zip(_TIME_COLUMNS, times, strict=True)),
        "stride_s": stride,
        "hs_source": [x for r in blocks for x in r.hs_source],
        "po_start_source": [x for r in blocks for x in r.po_start_source],
        **dict(zip(FEATURES, features, strict=True)),
        "reject_reason": reason,
        "valid": np.array([r == "" for r in reason], dtype=bool),
    }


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
