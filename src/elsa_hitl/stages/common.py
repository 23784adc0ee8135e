"""What every stage shares: where the project is, deterministic JSON and metric rounding."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from elsa_hitl.paths import project_root

METRIC_DIGITS = 10
"""Decimal places of floats written to tracked metric files."""


def data_root(root: Path | None) -> Path:
    """data/ of the project at `root` (default: the project the user runs in)."""
    return (project_root() if root is None else Path(root)) / "data"


def round_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """Floats rounded to METRIC_DIGITS; everything else unchanged."""
    return {k: (round(v, METRIC_DIGITS) if isinstance(v, float) else v) for k, v in metrics.items()}


def write_json(path: Path, payload: Any) -> None:
    """Deterministic JSON (sorted keys, no timestamps, trailing newline)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=1, sort_keys=True) + "\n", encoding="utf-8")


def participant_folders(raw_root: Path) -> list[Path]:
    """The participant folders under data/raw, sorted by name."""
    folders = sorted(p for p in raw_root.iterdir() if p.is_dir()) if raw_root.is_dir() else []
    if not folders:
        raise FileNotFoundError(f"{raw_root}: no participant folders (run the acquire stage)")
    return folders
