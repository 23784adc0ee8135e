"""The physical CSV files: encoding, separator, comment and blank lines, header, cell numbers.

Files are UTF-8 (a byte-order mark is accepted), comma separated, with LF or CRLF line ends.
Blank lines and lines starting with `#` are skipped but still counted, so every message names
the physical 1-based line of the file (`LineMap`). Nothing here judges the values: that is
`validate`.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.rawdata.contract import RawDataError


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


PLAIN_LINES = LineMap()
"""The line map of a file without blank or comment lines: header on line 1, row i on i + 2."""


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


def _drop_skipped_lines(
    raw: bytes, fname: str, problems: list[str]
) -> tuple[bytes, LineMap] | None:
    """The text without blank and '#' lines, and the physical lines of the rows kept."""
    lines = PLAIN_LINES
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
    return raw, lines


def _header_columns(
    header_bytes: bytes, fname: str, line: int, problems: list[str]
) -> list[str] | None:
    """Header fields; None, with a problem noted, for non-UTF-8 text, another separator or
    duplicated names."""
    try:
        header = header_bytes.decode("utf-8").rstrip("\r")
    except UnicodeDecodeError as exc:
        problems.append(f"{fname} line {line}: header is not UTF-8 text ({exc.reason})")
        return None
    columns = [c.strip() for c in header.split(",")]
    if len(columns) == 1:
        for sep, name in _SEPARATORS:
            if sep in header:
                problems.append(
                    f"{fname} line {line}: fields are separated by {name} ({sep!r}); "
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
            f"{fname} line {line}: column {name!r} appears {len(pos)} times in the header "
            f"(fields {where})"
        )
    return None if dups else columns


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
    kept = _drop_skipped_lines(raw, fname, problems)
    if kept is None:
        return None
    raw, lines = kept
    header_end = raw.find(b"\n")
    header_bytes = raw if header_end < 0 else raw[:header_end]
    columns = _header_columns(header_bytes, fname, lines.header, problems)
    if columns is None:
        return None
    if header_end < 0 or not raw[header_end:].strip():
        problems.append(f"{fname}: header only, no data rows")
        return None
    return CsvText(raw, columns, lines)


def numeric_column(
    col: pd.Series, name: str, fname: str, problems: list[str], lines: LineMap = PLAIN_LINES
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


def read_telemetry_csv(path: Path, problems: list[str]) -> tuple[pd.DataFrame, LineMap] | None:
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


def read_blocks_csv(path: Path) -> tuple[pd.DataFrame, LineMap]:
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
