"""Strip run-dependent metadata from an executed notebook, so outputs carry no timestamps.

Removes papermill's start/end times and durations, Jupyter's execution timestamps,
progress-bar streams (their text holds elapsed times and rates), empty stderr streams and
dask.distributed's log records with their tracebacks (a worker's heartbeat racing the
cluster's shutdown logs the time and the ports: run noise, never the sign of a failed task,
which raises in the notebook), and gives papermill's injected-parameters cell a fixed id
instead of a random one. Usage::

    python -m elsa_hitl.nbclean book/executed/01_acquire.ipynb
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

PROGRESS = re.compile(r"\d+%\|")
DASK_LOG = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d+ - distributed\.\S+ - [A-Z]+ - ")
"""The first line of a log record of dask.distributed."""
TRACEBACK_LINE = re.compile(
    r"^(\s|$|Traceback \(most recent call last\):|The above exception was the direct cause"
    r"|During handling of the above exception|[\w.]+(Error|Exception|Exit|Interrupt)\b)"
)
"""A line that continues a log record: its traceback, the chained exceptions, the error."""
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


def without_dask_logs(text: str) -> str:
    """stderr text without dask.distributed's log records (each record's first line and the
    traceback lines that follow it); every other line kept, in order."""
    kept: list[str] = []
    in_record = False
    for line in text.splitlines(keepends=True):
        if DASK_LOG.match(line):
            in_record = True
        elif not (in_record and TRACEBACK_LINE.match(line)):
            in_record = False
            kept.append(line)
    return "".join(kept)


def _drop_dask_logs(output: dict[str, Any]) -> dict[str, Any]:
    """A stderr stream output without dask.distributed's log records; any other unchanged."""
    if output.get("output_type") != "stream" or output.get("name") != "stderr":
        return output
    text = output.get("text", "")
    text = "".join(text) if isinstance(text, list) else str(text)
    if not any(DASK_LOG.match(line) for line in text.splitlines()):
        return output
    return {**output, "text": without_dask_logs(text)}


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
            outputs = [_drop_dask_logs(o) for o in cell["outputs"]]
            cell["outputs"] = [o for o in outputs if not _is_progress(o)]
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
