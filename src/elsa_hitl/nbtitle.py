"""Give an executed notebook its own page title: the first markdown cell's level-1 heading is
replaced, so that pages executed from one notebook (one per participant) are told apart in the
book's sidebar, browser tab and prev/next links. Usage::

    python -m elsa_hitl.nbtitle book/executed/participants/VP01.ipynb "Participant VP01"
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def retitle(nb: dict[str, Any], title: str) -> dict[str, Any]:
    """The notebook with the first markdown cell's first "# " line set to "# <title>" (in
    place, also returned). Raises ValueError when no markdown cell starts with such a line."""
    for cell in nb.get("cells", []):
        if cell.get("cell_type") != "markdown":
            continue
        source = cell["source"]
        lines = ("".join(source) if isinstance(source, list) else str(source)).splitlines(True)
        if lines and lines[0].startswith("# "):
            lines[0] = f"# {title}\n"
            cell["source"] = lines
            return nb
        break
    raise ValueError("the notebook's first markdown cell does not start with a '# ' heading")


def main(argv: list[str]) -> int:
    if len(argv) != 2 or not argv[1].strip():
        print("usage: python -m elsa_hitl.nbtitle NOTEBOOK.ipynb TITLE", file=sys.stderr)
        return 2
    path = Path(argv[0])
    nb = retitle(json.loads(path.read_text(encoding="utf-8")), argv[1].strip())
    path.write_text(
        json.dumps(nb, indent=1, sort_keys=True, ensure_ascii=False) + "\n", encoding="utf-8"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
