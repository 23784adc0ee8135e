"""The audit trail of `elsa-hitl recommend`: one JSON line per recommendation.

Each record names what the recommendation was computed from (the session's content hash, the
model's and the ensemble's hashes, the package version) and what it said (the `Advice`
record: parameters, interval, warnings), so that a recommendation can be traced and
recomputed later. Nothing depends on the wall clock unless the caller passes `timestamp`.
"""

from __future__ import annotations

import hashlib
import json
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from elsa_hitl.clinic.advice import Advice
from elsa_hitl.rawdata import BLOCK_FILE

SCHEMA = 1
"""Version of the record layout."""


def package_version() -> str:
    """The installed elsa-hitl version ("unknown" when run from a source tree)."""
    try:
        return version("elsa-hitl")
    except PackageNotFoundError:
        return "unknown"


def session_hash(folder: Path) -> str:
    """sha256 over the files of the raw data contract in `folder` (participant.json,
    blocks.csv, block_NNN.csv; names and bytes, in sorted order): any other file, such as a
    log, leaves it unchanged."""
    folder = Path(folder)
    names = sorted(
        p.name
        for p in folder.iterdir()
        if p.is_file()
        and (p.name in ("participant.json", "blocks.csv") or BLOCK_FILE.match(p.name))
    )
    h = hashlib.sha256()
    for name in names:
        h.update(name.encode() + b"\0")
        h.update(hashlib.sha256((folder / name).read_bytes()).digest())
    return h.hexdigest()


def audit_record(
    advice: Advice,
    inputs: str,
    model: str,
    ensemble: str | None,
    timestamp: str | None = None,
) -> dict[str, Any]:
    """The log line of one recommendation (hashes from `session_hash` and
    `ensemble.model_hash`)."""
    out: dict[str, Any] = {
        "schema": SCHEMA,
        "package_version": package_version(),
        "inputs_sha256": inputs,
        "model_sha256": model,
        "ensemble_model_sha256": ensemble,
        "recommendation": advice.record(),
    }
    if timestamp is not None:
        out["timestamp"] = timestamp
    return out


def append_record(log: Path, record: dict[str, Any]) -> None:
    """Append one record as a JSON line (sorted keys) to `log`, creating it and its folder."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a", encoding="utf-8") as f:
        f.write(json.dumps(record, sort_keys=True) + "\n")
