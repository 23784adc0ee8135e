"""Shared by the benchmarks that time a `dvc repro`: run it in a clone and time every stage
from DVC's "Running stage" line to the next one (or to the end of the run), as the output
streams. Not a benchmark itself (imported by bench_repro.py and bench_study.py)."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

STAGE_LINE = re.compile(r"^Running stage '([^']+)':")
VENV_BIN = Path(sys.executable).absolute().parent
"""The running environment's bin folder (the venv's, not its interpreter's): its dvc runs
the repro, by an absolute path, since the clone is the working folder."""


def timed_repro(
    clone: Path,
    env: dict[str, str],
    targets: Sequence[str] = (),
    echo: bool = False,
) -> tuple[float, list[tuple[str, float]]]:
    """(wall seconds, [(stage, seconds)] in the order run) of `dvc repro [targets]` in the
    clone, with the environment's dvc (`VENV_BIN`); `echo` prints each stage's
    name as it starts. Raises SystemExit with the output's last 40 lines when it fails."""
    start = time.perf_counter()
    marks: list[tuple[str, float]] = []
    tail: list[str] = []
    with subprocess.Popen(
        [str(VENV_BIN / "dvc"), "repro", *targets],
        cwd=clone,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
    ) as proc:
        assert proc.stdout is not None
        for line in proc.stdout:
            tail = [*tail[-39:], line]
            found = STAGE_LINE.match(line)
            if found:
                marks.append((found.group(1), time.perf_counter()))
                if echo:
                    print(f"  {found.group(1)} ...", flush=True)
        code = proc.wait()
    end = time.perf_counter()
    if code != 0:
        raise SystemExit(f"dvc repro failed ({code}):\n{''.join(tail)}")
    stops = [t for _, t in marks[1:]] + [end] * bool(marks)  # none ran: no stage
    stages = [(name, stop - began) for (name, began), stop in zip(marks, stops, strict=True)]
    return end - start, stages
