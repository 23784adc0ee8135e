"""The values of blocks.csv and block_NNN.csv: every check of the contract beyond the format.

Each check returns (or adds to `problems`) messages naming the file, the physical line (via
the file's `LineMap`) or column, and what is wrong. Beyond the format, the plausibility of
the units is checked (angle in degrees, time in seconds, plantarflexion moment positive, see
the constants below) and the message says which unit was probably meant. Short runs of empty
samples (telemetry dropouts) are allowed up to `max_nan_run_s`; they are kept and left for
the feature stage to reject, never filled or dropped here.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.device import (
    FSM_PUSH_OFF,
    FSM_STATES,
    PARAMETER_UNITS,
    TABLE_5_2,
    TUNED_PARAMETERS,
    ParameterBounds,
)
from elsa_hitl.rawdata.contract import (
    BLOCK_COLUMNS,
    RATING_COLUMNS,
    SIGNAL_COLUMNS,
    TELEMETRY_REQUIRED,
    VELOCITY,
)
from elsa_hitl.rawdata.csvfiles import PLAIN_LINES, LineMap, numeric_column

MIN_ANGLE_RANGE_DEG = 2.0
"""An ankle angle spanning less than this over a block is probably in radians [deg]."""
MAX_SAMPLE_INTERVAL_S = 0.1
"""A median sample interval above this is not gait telemetry in seconds [s]."""
MAX_BLOCK_DURATION_S = 3600.0
"""A block longer than this is implausible (time probably not in seconds) [s]."""
MIN_PUSH_OFF_TORQUE_NM = 2.0
"""A median push-off torque below minus this means the moment sign is flipped [N m]."""


def validate_blocks(
    table: pd.DataFrame, bounds: ParameterBounds = TABLE_5_2, lines: LineMap = PLAIN_LINES
) -> list[str]:
    """Problems of a blocks.csv table (empty list when valid); `lines` maps rows to file lines."""
    fname = "blocks.csv"
    problems: list[str] = []
    missing = [c for c in BLOCK_COLUMNS if c not in table.columns]
    if missing:
        return [f"{fname}: missing column(s) {', '.join(missing)}"]
    if len(table) == 0:
        return [f"{fname}: no blocks"]
    block = numeric_column(table["block"], "block", fname, problems, lines)
    first: dict[float, int] = {}
    for i, b in enumerate(block):
        if np.isnan(b):
            problems.append(f"{fname} line {lines(i)}, column block: empty")
            continue
        if b in first:
            problems.append(
                f"{fname} line {lines(i)}, column block: block {b:g} listed again "
                f"(first on line {lines(first[b])}); each block has one row"
            )
        else:
            first[b] = i
        if b != i:
            problems.append(
                f"{fname} line {lines(i)}, column block: {b:g}, expected {i} "
                "(blocks are numbered 0..K-1 in walking order)"
            )
    lo, hi = bounds.lower, bounds.upper
    for j, name in enumerate(TUNED_PARAMETERS):
        vals = numeric_column(table[name], name, fname, problems, lines)
        for r in np.flatnonzero(np.isnan(vals) & table[name].isna().to_numpy()):
            problems.append(f"{fname} line {lines(int(r))}, column {name}: empty")
        out = (vals < lo[j]) | (vals > hi[j])
        for r in np.flatnonzero(out):
            problems.append(
                f"{fname} line {lines(int(r))}, column {name}: {vals[r]:g} {PARAMETER_UNITS[name]} "
                f"outside Table 5.2 bounds [{lo[j]:g}, {hi[j]:g}]"
            )
    for name in RATING_COLUMNS:
        vals = numeric_column(table[name], name, fname, problems, lines)
        ok = ~np.isnan(vals)
        for r in np.flatnonzero(ok & (vals != np.round(vals))):
            problems.append(
                f"{fname} line {lines(int(r))}, column {name}: {vals[r]:g} is not an integer"
            )
        for r in np.flatnonzero(ok & ((vals < 0) | (vals > 10))):
            problems.append(
                f"{fname} line {lines(int(r))}, column {name}: {vals[r]:g} outside 0-10"
            )
    return problems


def _time_units(t: NDArray[np.float64], fname: str) -> list[str]:
    """t_s [s], shape (n,), looks like seconds: median interval and block duration."""
    dt = float(np.nanmedian(np.diff(t)))
    duration = float(np.nanmax(t) - np.nanmin(t))
    if dt > MAX_SAMPLE_INTERVAL_S:
        guess = (
            f"; in milliseconds it would be {dt / 1000:.6g} s ({1000 / dt:.4g} Hz): "
            "divide t_s by 1000"
            if dt <= 100.0
            else ""
        )
        return [
            f"{fname}, column t_s: median sample interval {dt:.6g} s is implausible for gait "
            f"telemetry (expected seconds, e.g. 0.002 s at 500 Hz){guess}"
        ]
    if duration > MAX_BLOCK_DURATION_S:
        return [
            f"{fname}, column t_s: the block lasts {duration:.6g} s, more than "
            f"{MAX_BLOCK_DURATION_S:g} s (expected seconds; is t_s in milliseconds?)"
        ]
    return []


def _angle_units(angle: NDArray[np.float64], fname: str) -> list[str]:
    """ankle_angle_deg [deg], shape (n,), moves, and by more than radians would."""
    finite = angle[np.isfinite(angle)]
    if not finite.size:
        return []
    span = float(finite.max() - finite.min())
    if span == 0.0:
        return [
            f"{fname}, column ankle_angle_deg: constant {finite[0]:g} over the block "
            "(a dead angle channel?)"
        ]
    if span < MIN_ANGLE_RANGE_DEG:
        return [
            f"{fname}, column ankle_angle_deg: range of motion {span:.3g} over the block, "
            f"below {MIN_ANGLE_RANGE_DEG:g} deg; the angle looks like radians "
            f"({np.degrees(span):.3g} deg if so): multiply by 180/pi"
        ]
    return []


def _torque_sign(torque: NDArray[np.float64], fsm: NDArray[np.float64], fname: str) -> list[str]:
    """ankle_torque_nm [N m], shape (n,), is positive (plantarflexion) during push-off."""
    push = (fsm == FSM_PUSH_OFF) & np.isfinite(torque)
    if push.sum() < 10:
        return []
    med = float(np.median(torque[push]))
    if med < -MIN_PUSH_OFF_TORQUE_NM:
        return [
            f"{fname}, column ankle_torque_nm: median {med:.3g} N m during push-off "
            "(fsm_state 3); the contract has the plantarflexion moment positive: the sign "
            "looks flipped (multiply by -1)"
        ]
    return []


def _plausibility(
    t: NDArray[np.float64],
    angle: NDArray[np.float64],
    torque: NDArray[np.float64],
    fsm: NDArray[np.float64],
    fname: str,
) -> list[str]:
    """Unit and sign plausibility of a block whose format is valid (see the module constants).

    Shapes (n,): t [s], angle [deg], torque [N m], fsm state codes (NaN = empty).
    """
    return [*_time_units(t, fname), *_angle_units(angle, fname), *_torque_sign(torque, fsm, fname)]


def _time_column(
    table: pd.DataFrame, fname: str, problems: list[str], lines: LineMap
) -> NDArray[np.float64]:
    """t_s [s], shape (n,), with empty, duplicated and backwards times noted in `problems`."""
    t = numeric_column(table["t_s"], "t_s", fname, problems, lines)
    for i in np.flatnonzero(np.isnan(t))[:3]:
        problems.append(f"{fname} line {lines(int(i))}, column t_s: empty or not a number")
    dt = np.diff(t)
    for i in np.flatnonzero(dt == 0)[:3]:
        problems.append(
            f"{fname} line {lines(int(i) + 1)}, column t_s: duplicated time {t[i + 1]:g} s "
            f"(same as line {lines(int(i))})"
        )
    for i in np.flatnonzero(dt < 0)[:3]:
        problems.append(
            f"{fname} line {lines(int(i) + 1)}, column t_s: time goes backwards "
            f"({t[i]:g} s then {t[i + 1]:g} s); time must be strictly increasing"
        )
    return t


def _sample_rate(
    t: NDArray[np.float64],
    fname: str,
    rate_tolerance: float,
    problems: list[str],
    lines: LineMap,
) -> float:
    """Sample rate [Hz] from the median positive interval of t [s] (NaN when there is none);
    intervals off the nominal by more than `rate_tolerance` (relative) are noted."""
    dt = np.diff(t)
    good_dt = dt[np.isfinite(dt) & (dt > 0)]
    if not good_dt.size:
        return float("nan")
    nominal = float(np.median(good_dt))
    off = np.flatnonzero(
        np.isfinite(dt) & (dt > 0) & (np.abs(dt - nominal) > rate_tolerance * nominal)
    )
    for i in off[:3]:
        problems.append(
            f"{fname} line {lines(int(i) + 1)}, column t_s: sample interval {dt[i]:.6g} s "
            f"differs from the nominal {nominal:.6g} s by more than {100 * rate_tolerance:g} % "
            "(the contract requires a constant sample rate)"
        )
    return 1.0 / nominal


def _long_empty_runs(
    vals: NDArray[np.float64],
    name: str,
    fname: str,
    rate: float,
    max_nan_run_s: float,
    lines: LineMap,
) -> tuple[list[str], int]:
    """Runs of empty samples of one signal longer than `max_nan_run_s` [s], and the number
    of runs (long or not)."""
    max_len = int(np.floor(max_nan_run_s * rate)) if np.isfinite(rate) else 0
    runs = _runs(np.isnan(vals))
    problems = [
        f"{fname} lines {lines(int(start))}-{lines(int(stop) - 1)}, column {name}: "
        f"{stop - start} consecutive empty samples ({(stop - start) / rate:.3g} s), "
        f"more than the {max_nan_run_s:g} s tolerated (acquire.max_nan_run_s)"
        for start, stop in runs
        if stop - start > max_len
    ]
    return problems, len(runs)


def _unknown_states(fsm: NDArray[np.float64], fname: str, lines: LineMap) -> list[str]:
    """fsm_state values that are not a state code (empty samples aside), first three."""
    bad = ~np.isnan(fsm) & ~np.isin(fsm, FSM_STATES)
    return [
        f"{fname} line {lines(int(i))}, column fsm_state: {fsm[i]:g} is not a state "
        "(0 swing, 1 early stance, 2 rollover, 3 push-off)"
        for i in np.flatnonzero(bad)[:3]
    ]


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the True runs of a boolean vector."""
    if not mask.any():
        return []
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(padded)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def validate_telemetry(
    table: pd.DataFrame,
    fname: str,
    max_nan_run_s: float,
    rate_tolerance: float = 0.1,
    lines: LineMap = PLAIN_LINES,
) -> tuple[list[str], float, int]:
    """Problems of one block_NNN.csv table, its sample rate [Hz] and its number of NaN runs.

    An optional velocity column that is entirely empty counts as absent (it is derived).
    The checks run in this order (so the messages do): time column, sample rate, then per
    signal column its numbers, empty runs and (fsm_state) state codes; the plausibility of
    the units only when everything else passed.
    """
    problems: list[str] = []
    missing = [c for c in TELEMETRY_REQUIRED if c not in table.columns]
    if missing:
        return [f"{fname}: missing column(s) {', '.join(missing)}"], float("nan"), 0
    if len(table) < 3:
        return [f"{fname}: only {len(table)} samples"], float("nan"), 0
    t = _time_column(table, fname, problems, lines)
    rate = _sample_rate(t, fname, rate_tolerance, problems, lines)
    n_runs = 0
    signals: dict[str, NDArray[np.float64]] = {}
    for name in SIGNAL_COLUMNS:
        if name not in table.columns:
            continue
        vals = numeric_column(table[name], name, fname, problems, lines)
        signals[name] = vals
        if name == VELOCITY and np.isnan(vals).all():
            continue  # an all-empty optional column: absent, derived later
        long_runs, n = _long_empty_runs(vals, name, fname, rate, max_nan_run_s, lines)
        problems.extend(long_runs)
        n_runs = max(n_runs, n)
        if name == "fsm_state":
            problems.extend(_unknown_states(vals, fname, lines))
    if not problems:
        problems.extend(
            _plausibility(
                t,
                signals["ankle_angle_deg"],
                signals["ankle_torque_nm"],
                signals["fsm_state"],
                fname,
            )
        )
    return problems, rate, n_runs
