"""The raw data contract (design.md, 'Data contracts'): reading, validating and writing.

One folder per participant::

    participant.json   id, mass_kg, side, speed_kmh, notes
    blocks.csv         block, d_plant, theta_trig, tau_lim, comfort, assistance
    block_NNN.csv      t_s, ankle_angle_deg, ankle_torque_nm, fsm_state[, ankle_velocity_dps]
    truth/             virtual participant only (ground truth; never read by learning stages)

Every problem is reported with the file, the line (the physical 1-based line in the file:
blank lines and `#` comment lines are skipped but still counted) or column, and what is wrong;
all problems found are listed in one `RawDataError`. Files are UTF-8 (a byte-order mark is
accepted), comma separated, with LF or CRLF line ends. Beyond the format, import checks the
plausibility of the units (angle in degrees, time in seconds, plantarflexion moment positive)
and says which unit was probably meant. Short runs of empty
samples (telemetry dropouts) are allowed up to `max_nan_run_s`; they are kept and left for
the feature stage to reject, never filled or dropped here.
"""

from __future__ import annotations

import io
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from scipy.signal import savgol_filter

from elsa_hitl.device import (
    FSM_PUSH_OFF,
    FSM_STATES,
    PARAMETER_UNITS,
    TABLE_5_2,
    TUNED_PARAMETERS,
    ParameterBounds,
)

BLOCK_COLUMNS = ("block", *TUNED_PARAMETERS, "comfort", "assistance")
RATING_COLUMNS = ("comfort", "assistance")
TELEMETRY_REQUIRED = ("t_s", "ankle_angle_deg", "ankle_torque_nm", "fsm_state")
SIGNAL_COLUMNS = ("ankle_angle_deg", "ankle_torque_nm", "fsm_state", "ankle_velocity_dps")
VELOCITY = "ankle_velocity_dps"

BLOCK_FILE = re.compile(r"^block_(\d{3,})\.csv$")
MAX_REPORTED = 25
PARTICIPANT_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
"""Safe participant ids: they name folders (data/raw/<id>/), so no separators, dots or spaces."""

MIN_ANGLE_RANGE_DEG = 2.0
"""An ankle angle spanning less than this over a block is probably in radians [deg]."""
MAX_SAMPLE_INTERVAL_S = 0.1
"""A median sample interval above this is not gait telemetry in seconds [s]."""
MAX_BLOCK_DURATION_S = 3600.0
"""A block longer than this is implausible (time probably not in seconds) [s]."""
MIN_PUSH_OFF_TORQUE_NM = 2.0
"""A median push-off torque below minus this means the moment sign is flipped [N m]."""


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


@dataclass(frozen=True)
class LineMap:
    """Physical 1-based file line of each data row (skipped blank / comment lines counted)."""

    physical: NDArray[np.int64] | None = None
    """Line of data row i, shape (n_rows,); None when row i is on line i + 2 (header line 1)."""
    header: int = 1
    """Line of the header."""

    def __call__(self, i: int) -> int:
        """Line of data row i (0-based)."""
        return int(self.physical[i]) if self.physical is not None else int(i) + 2


_line = LineMap()


@dataclass(frozen=True)
class CsvText:
    """A CSV file checked for its format, ready to parse."""

    data: bytes
    """The table text (comment and blank lines removed, BOM stripped)."""
    columns: list[str]
    """Header fields."""
    lines: LineMap
    """Physical line numbers of the data rows."""


_SEPARATORS = ((";", "semicolons"), ("\t", "tabs"), ("|", "vertical bars"))


def scan_csv(path: Path, problems: list[str]) -> CsvText | None:
    """Check a CSV file's format before parsing; None, with a problem noted, when unusable.

    Reports an empty file, a header-only file, a separator other than ',' and duplicated
    column names in the header line. Blank lines and lines starting with '#' are skipped;
    the physical line numbers of the data rows are kept for messages.
    """
    fname = path.name
    raw = path.read_bytes()
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    if not raw.strip():
        problems.append(
            f"{fname}: empty file ({path.stat().st_size} bytes), expected a header line"
        )
        return None
    lines = LineMap()
    if b"#" in raw or b"\n\n" in raw or b"\n\r\n" in raw or raw[:1] in (b"\n", b"\r"):
        text_lines = raw.splitlines()
        keep = [
            i for i, ln in enumerate(text_lines) if ln.strip() and not ln.lstrip().startswith(b"#")
        ]
        if not keep:
            problems.append(f"{fname}: no header line (only blank or comment lines)")
            return None
        lines = LineMap(np.array(keep[1:], dtype=np.int64) + 1, keep[0] + 1)
        raw = b"\n".join(text_lines[i] for i in keep) + b"\n"
    header_end = raw.find(b"\n")
    header_bytes = raw if header_end < 0 else raw[:header_end]
    try:
        header = header_bytes.decode("utf-8").rstrip("\r")
    except UnicodeDecodeError as exc:
        problems.append(f"{fname} line {lines.header}: header is not UTF-8 text ({exc.reason})")
        return None
    columns = [c.strip() for c in header.split(",")]
    if len(columns) == 1:
        for sep, name in _SEPARATORS:
            if sep in header:
                problems.append(
                    f"{fname} line {lines.header}: fields are separated by {name} ({sep!r}); "
                    "the contract uses commas (',')"
                )
                return None
    seen: dict[str, list[int]] = {}
    for k, name in enumerate(columns):
        seen.setdefault(name, []).append(k + 1)
    dups = {n: pos for n, pos in seen.items() if len(pos) > 1}
    for name, pos in dups.items():
        where = ", ".join(str(q) for q in pos)
        problems.append(
            f"{fname} line {lines.header}: column {name!r} appears {len(pos)} times in the header "
            f"(fields {where})"
        )
    if dups:
        return None
    if header_end < 0 or not raw[header_end:].strip():
        problems.append(f"{fname}: header only, no data rows")
        return None
    return CsvText(raw, columns, lines)


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the True runs of a boolean vector."""
    if not mask.any():
        return []
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(padded)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def _numeric(
    col: pd.Series, name: str, fname: str, problems: list[str], lines: LineMap = _line
) -> NDArray[np.float64]:
    """Column as floats (empty -> NaN); non-numbers and infinities are reported."""
    if pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col):
        values = col.to_numpy(dtype=float, na_value=np.nan, copy=True)
    else:
        values = pd.to_numeric(col, errors="coerce").to_numpy(dtype=float, copy=True)
        text = col.astype("string")
        blank = (text.str.strip() == "").fillna(True).to_numpy(dtype=bool)
        bad = np.isnan(values) & ~blank
        for i in np.flatnonzero(bad)[:3]:
            problems.append(
                f"{fname} line {lines(int(i))}, column {name}: {col.iloc[i]!r} is not a number"
            )
    inf = np.isinf(values)
    for i in np.flatnonzero(inf)[:3]:
        problems.append(f"{fname} line {lines(int(i))}, column {name}: value is infinite")
    values[inf] = np.nan
    return values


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


def validate_blocks(
    table: pd.DataFrame, bounds: ParameterBounds = TABLE_5_2, lines: LineMap = _line
) -> list[str]:
    """Problems of a blocks.csv table (empty list when valid); `lines` maps rows to file lines."""
    fname = "blocks.csv"
    problems: list[str] = []
    missing = [c for c in BLOCK_COLUMNS if c not in table.columns]
    if missing:
        return [f"{fname}: missing column(s) {', '.join(missing)}"]
    if len(table) == 0:
        return [f"{fname}: no blocks"]
    block = _numeric(table["block"], "block", fname, problems, lines)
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
        vals = _numeric(table[name], name, fname, problems, lines)
        for r in np.flatnonzero(np.isnan(vals) & table[name].isna().to_numpy()):
            problems.append(f"{fname} line {lines(int(r))}, column {name}: empty")
        out = (vals < lo[j]) | (vals > hi[j])
        for r in np.flatnonzero(out):
            problems.append(
                f"{fname} line {lines(int(r))}, column {name}: {vals[r]:g} {PARAMETER_UNITS[name]} "
                f"outside Table 5.2 bounds [{lo[j]:g}, {hi[j]:g}]"
            )
    for name in RATING_COLUMNS:
        vals = _numeric(table[name], name, fname, problems, lines)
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
    problems: list[str] = []
    dt = float(np.nanmedian(np.diff(t)))
    duration = float(np.nanmax(t) - np.nanmin(t))
    if dt > MAX_SAMPLE_INTERVAL_S:
        guess = (
            f"; in milliseconds it would be {dt / 1000:.6g} s ({1000 / dt:.4g} Hz): "
            "divide t_s by 1000"
            if dt <= 100.0
            else ""
        )
        problems.append(
            f"{fname}, column t_s: median sample interval {dt:.6g} s is implausible for gait "
            f"telemetry (expected seconds, e.g. 0.002 s at 500 Hz){guess}"
        )
    elif duration > MAX_BLOCK_DURATION_S:
        problems.append(
            f"{fname}, column t_s: the block lasts {duration:.6g} s, more than "
            f"{MAX_BLOCK_DURATION_S:g} s (expected seconds; is t_s in milliseconds?)"
        )
    finite = angle[np.isfinite(angle)]
    if finite.size:
        span = float(finite.max() - finite.min())
        if span == 0.0:
            problems.append(
                f"{fname}, column ankle_angle_deg: constant {finite[0]:g} over the block "
                "(a dead angle channel?)"
            )
        elif span < MIN_ANGLE_RANGE_DEG:
            problems.append(
                f"{fname}, column ankle_angle_deg: range of motion {span:.3g} over the block, "
                f"below {MIN_ANGLE_RANGE_DEG:g} deg; the angle looks like radians "
                f"({np.degrees(span):.3g} deg if so): multiply by 180/pi"
            )
    push = (fsm == FSM_PUSH_OFF) & np.isfinite(torque)
    if push.sum() >= 10:
        med = float(np.median(torque[push]))
        if med < -MIN_PUSH_OFF_TORQUE_NM:
            problems.append(
                f"{fname}, column ankle_torque_nm: median {med:.3g} N m during push-off "
                "(fsm_state 3); the contract has the plantarflexion moment positive: the sign "
                "looks flipped (multiply by -1)"
            )
    return problems


def validate_telemetry(
    table: pd.DataFrame,
    fname: str,
    max_nan_run_s: float,
    rate_tolerance: float = 0.1,
    lines: LineMap = _line,
) -> tuple[list[str], float, int]:
    """Problems of one block_NNN.csv table, its sample rate [Hz] and its number of NaN runs.

    An optional velocity column that is entirely empty counts as absent (it is derived).
    """
    problems: list[str] = []
    missing = [c for c in TELEMETRY_REQUIRED if c not in table.columns]
    if missing:
        return [f"{fname}: missing column(s) {', '.join(missing)}"], float("nan"), 0
    if len(table) < 3:
        return [f"{fname}: only {len(table)} samples"], float("nan"), 0
    t = _numeric(table["t_s"], "t_s", fname, problems, lines)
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
    good_dt = dt[np.isfinite(dt) & (dt > 0)]
    rate = float("nan")
    if good_dt.size:
        nominal = float(np.median(good_dt))
        rate = 1.0 / nominal
        off = np.flatnonzero(
            np.isfinite(dt) & (dt > 0) & (np.abs(dt - nominal) > rate_tolerance * nominal)
        )
        for i in off[:3]:
            problems.append(
                f"{fname} line {lines(int(i) + 1)}, column t_s: sample interval {dt[i]:.6g} s "
                f"differs from the nominal {nominal:.6g} s by more than {100 * rate_tolerance:g} % "
                "(the contract requires a constant sample rate)"
            )
    n_runs = 0
    max_len = int(np.floor(max_nan_run_s * rate)) if np.isfinite(rate) else 0
    signals: dict[str, NDArray[np.float64]] = {}
    for name in SIGNAL_COLUMNS:
        if name not in table.columns:
            continue
        vals = _numeric(table[name], name, fname, problems, lines)
        signals[name] = vals
        if name == VELOCITY and np.isnan(vals).all():
            continue  # an all-empty optional column: absent, derived later
        runs = _runs(np.isnan(vals))
        n_runs = max(n_runs, len(runs))
        for start, stop in runs:
            if stop - start > max_len:
                problems.append(
                    f"{fname} lines {lines(int(start))}-{lines(int(stop) - 1)}, column {name}: "
                    f"{stop - start} consecutive empty samples ({(stop - start) / rate:.3g} s), "
                    f"more than the {max_nan_run_s:g} s tolerated (acquire.max_nan_run_s)"
                )
        if name == "fsm_state":
            ok = ~np.isnan(vals)
            bad = ok & ~np.isin(vals, FSM_STATES)
            for i in np.flatnonzero(bad)[:3]:
                problems.append(
                    f"{fname} line {lines(int(i))}, column fsm_state: {vals[i]:g} is not a state "
                    "(0 swing, 1 early stance, 2 rollover, 3 push-off)"
                )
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


def _read_telemetry_csv(path: Path, problems: list[str]) -> tuple[pd.DataFrame, LineMap] | None:
    """Read one telemetry CSV quickly (pyarrow); None, with a problem noted, if unusable."""
    text = scan_csv(path, problems)
    if text is None:
        return None
    try:
        table = pd.read_csv(
            io.BytesIO(text.data), engine="pyarrow", keep_default_na=False, na_values=[""]
        )
    except Exception as exc:  # pyarrow raises its own error types for malformed CSV
        problems.append(f"{path.name}: not a readable CSV table ({str(exc).splitlines()[0]})")
        return None
    table.columns = [str(c).strip() for c in table.columns]
    return table, text.lines


def _read_blocks_csv(path: Path) -> tuple[pd.DataFrame, LineMap]:
    """blocks.csv as text columns with its line map; raises RawDataError if unusable."""
    problems: list[str] = []
    text = scan_csv(path, problems)
    if text is None:
        raise RawDataError(path.parent, problems)
    try:
        table = pd.read_csv(io.BytesIO(text.data), dtype=str, keep_default_na=False, na_values=[""])
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        msg = str(exc).strip().splitlines()[0]
        raise RawDataError(path.parent, [f"blocks.csv: not a readable CSV table ({msg})"]) from exc
    table.columns = [str(c).strip() for c in table.columns]
    return table, text.lines


def read_raw(
    folder: Path, max_nan_run_s: float = 0.5, bounds: ParameterBounds = TABLE_5_2
) -> RawSession:
    """Read and validate a participant folder; raises RawDataError listing every problem."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RawDataError(folder, [f"{folder}: not a folder"])
    participant = read_participant(folder)
    bpath = folder / "blocks.csv"
    if not bpath.is_file():
        raise RawDataError(folder, ["blocks.csv: file missing"])
    blocks, block_lines = _read_blocks_csv(bpath)
    problems = validate_blocks(blocks, bounds, block_lines)
    if problems:
        raise RawDataError(folder, problems)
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
    if problems:
        raise RawDataError(folder, problems)
    telemetry, rates, nan_runs = [], [], []
    for b in pd.to_numeric(blocks["block"]).astype(int):
        fname = block_file_name(b)
        read = _read_telemetry_csv(folder / fname, problems)
        if read is None:
            continue
        table, lines = read
        found, rate, runs = validate_telemetry(table, fname, max_nan_run_s, lines=lines)
        problems.extend(found)
        if not found:
            num = table.apply(pd.to_numeric)
            if VELOCITY in num.columns and num[VELOCITY].isna().all():
                num = num.drop(columns=VELOCITY)  # all empty: absent, derived downstream
            num["fsm_state"] = num["fsm_state"].astype("Int8")
            telemetry.append(num)
        rates.append(rate)
        nan_runs.append(runs)
    if problems:
        raise RawDataError(folder, problems)
    clean = blocks.copy()
    clean["block"] = pd.to_numeric(clean["block"]).astype(int)
    for name in TUNED_PARAMETERS:
        clean[name] = pd.to_numeric(clean[name]).astype(float)
    for name in RATING_COLUMNS:
        clean[name] = pd.to_numeric(clean[name]).astype("Int64")
    return RawSession(folder, participant, clean, telemetry, rates, nan_runs)


def derive_velocity(
    t_s: NDArray[np.float64], angle_deg: NDArray[np.float64], window_s: float = 0.03
) -> NDArray[np.float64]:
    """Ankle velocity [deg/s] from the angle by a Savitzky-Golay derivative (order 2).

    Samples within half a window of an empty sample are empty (no extrapolation over gaps).
    """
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
