"""Strip run-dependent metadata from an executed notebook, so outputs carry no timestamps.

Removes papermill's start/end times and durations, Jupyter's execution timestamps,
progress-bar streams (their text holds elapsed times and rates) and empty stderr streams,
and gives papermill's injected-parameters cell a fixed id instead of a random one. Usage::

    python -m elsa_hitl.nbclean book/executed/01_acquire.ipynb
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

PROGRESS = re.compile(r"\d+%\|")
NOTEBOOK_PAPERMILL_KEYS = (
    "start_time",
    "end_time",
    "duration",
    "exception",
    "environment_variables",
)


def _is_progress(output: dict[str, Any]) -> bool:
    if output.get("output_type") != "stream" or output.get("name") != "stderr":
        return False
    text = output.get("text", "")
    text = "".join(text) if isinstance(text, list) else str(text)
    return bool(PROGRESS.search(text)) or not text.strip()


def clean_notebook(nb: dict[str, Any]) -> dict[str, Any]:
    """The notebook without timing metadata and progress bars (in place, also returned)."""
    pm = nb.get("metadata", {}).get("papermill", {})
    for key in NOTEBOOK_PAPERMILL_KEYS:
        pm.pop(key, None)
    for cell in nb.get("cells", []):
        meta = cell.get("metadata", {})
        if "injected-parameters" in meta.get("tags", []):
            cell["id"] = "injected-parameters"  # papermill draws a random id for this cell
            if "hide-input" not in meta["tags"]:
                meta["tags"].append("hide-input")  # shown in the book behind a toggle
        meta.pop("execution", None)
        cpm = meta.get("papermill")
        if isinstance(cpm, dict):
            for key in ("start_time", "end_time", "duration", "exception", "status"):
                cpm.pop(key, None)
            if not cpm:
                meta.pop("papermill")
        if "outputs" in cell:
            cell["outputs"] = [o for o in cell["outputs"] if not _is_progress(o)]
    return nb


def clean_file(path: Path) -> None:
    """Clean an .ipynb file in place, written with sorted keys and a final newline."""
    nb = json.loads(path.read_text(encoding="utf-8"))
    path.write_text(
        json.dumps(clean_notebook(nb), indent=1, sort_keys=True, ensure_ascii=False) + "\n",
        encoding="utf-8",
    )


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: python -m elsa_hitl.nbclean NOTEBOOK.ipynb [...]", file=sys.stderr)
        return 2
    for name in argv:
        clean_file(Path(name))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
