"""Project paths: the one place that knows where a stage reads and writes.

The root is the project the user runs in: `ELSA_HITL_ROOT` when set, else the nearest folder at
or above the working directory that holds `dvc.yaml` (DVC runs every stage from there). It is
never derived from where the library is installed, so a copied project or a second clone that
shares the first one's environment writes into itself (design.md, Conventions).
"""

from __future__ import annotations

import os
from pathlib import Path


def project_root(start: Path | None = None) -> Path:
    """The project root (contains dvc.yaml and params.yaml).

    `start` (default: the working directory) is where the search upwards begins.
    """
    env = os.environ.get("ELSA_HITL_ROOT")
    if env:
        root = Path(env).resolve()
        if not (root / "dvc.yaml").is_file():
            raise FileNotFoundError(f"ELSA_HITL_ROOT={env}: no dvc.yaml there")
        return root
    here = (start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        if (folder / "dvc.yaml").is_file():
            return folder
    raise FileNotFoundError(
        f"{here}: no dvc.yaml here or above; run inside an elsa-hitl project "
        "or set ELSA_HITL_ROOT to one"
    )


def data_dir() -> Path:
    """data/ under the root: every stage output."""
    return project_root() / "data"


def raw_dir() -> Path:
    """data/raw/: one folder per participant, in the raw data contract."""
    return data_dir() / "raw"


def shared_data_dir() -> Path:
    """../shared/data beside the project (development and CI only; may not exist)."""
    return project_root().parent / "shared" / "data"
