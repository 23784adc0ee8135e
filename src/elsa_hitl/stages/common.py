"""What every stage shares: where the project is, deterministic JSON and metric rounding."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from elsa_hitl.paths import project_root

METRIC_SIGNIFICANT = 4
"""Significant digits of floats written to tracked metric files (git, not the DVC cache).

The SDP solver's answers agree to about 1e-7 relative, and between machines (BLAS builds) the
metrics of one run were seen to differ by up to 5e-6 relative (docs/decisions.md). Four
significant digits keep the files identical across machines unless a value sits on a
rounding boundary, and are more than the thesis prints."""
METRIC_ABSOLUTE = 1e-6
"""Floats are also rounded to this absolute quantum: values that are zero up to solver noise
(a residual mean of 1e-5 whose digits are noise) do not carry noise digits."""


def data_root(root: Path | None) -> Path:
    """data/ of the project at `root` (default: the project the user runs in)."""
    return (project_root() if root is None else Path(root)) / "data"


def round_metric(x: float) -> float:
    """x to METRIC_SIGNIFICANT significant digits and at most 6 decimals (METRIC_ABSOLUTE)."""
    if not math.isfinite(x) or x == 0.0:
        return x
    digits = METRIC_SIGNIFICANT - 1 - math.floor(math.log10(abs(x)))
    return float(round(x, min(digits, -round(math.log10(METRIC_ABSOLUTE)))))


def round_metrics(metrics: Any) -> Any:
    """Every float of a (nested) metrics structure rounded by `round_metric`; other values,
    dict keys and list order unchanged."""
    if isinstance(metrics, float):
        return round_metric(metrics)
    if isinstance(metrics, dict):
        return {k: round_metrics(v) for k, v in metrics.items()}
    if isinstance(metrics, list | tuple):
        return [round_metrics(v) for v in metrics]
    return metrics


def round_frame(table: pd.DataFrame) -> pd.DataFrame:
    """A table with every float column rounded by `round_metric` (for tracked CSV files)."""
    out = table.copy()
    for col in out.columns[[pd.api.types.is_float_dtype(d) for d in out.dtypes]]:
        out[col] = [round_metric(float(v)) for v in out[col]]
    return out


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
