"""Project paths. Nothing depends on the working directory.

The root is the folder holding `dvc.yaml`: `ELSA_HITL_ROOT` when set, else the checkout this
package is installed from (editable install, the project's own set-up).
"""

from __future__ import annotations

import os
from pathlib import Path


def project_root() -> Path:
    """The project root (contains dvc.yaml and params.yaml)."""
    env = os.environ.get("ELSA_HITL_ROOT")
    root = Path(env) if env else Path(__file__).resolve().parents[2]
    if not (root / "dvc.yaml").is_file():
        raise FileNotFoundError(
            f"{root}: no dvc.yaml; set ELSA_HITL_ROOT to the elsa-hitl checkout"
        )
    return root


def data_dir() -> Path:
    """data/ under the root: every stage output."""
    return project_root() / "data"


def raw_dir() -> Path:
    """data/raw/: one folder per participant, in the raw data contract."""
    return data_dir() / "raw"


def shared_data_dir() -> Path:
    """../shared/data beside the checkout (development and CI only; may not exist)."""
    return project_root().parent / "shared" / "data"
