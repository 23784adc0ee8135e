"""Benchmark: `dvc repro` from a clean clone to the rendered book (target < 5 min on the
2-core machine), then a second `dvc repro` that must do nothing. Uses the project's installed
environment (.venv); the clone starts with an empty DVC cache, so every stage runs.
Usage: python benchmarks/bench_repro.py   (commit first: the clone is of HEAD)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    env.pop("ELSA_HITL_ROOT", None)
    dvc = str(Path(sys.executable).parent / "dvc")
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "elsa-hitl"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        env["ELSA_HITL_ROOT"] = str(clone)
        times, outputs = [], []
        for _ in range(2):
            t = time.perf_counter()
            proc = subprocess.run(
                [dvc, "repro"], cwd=clone, env=env, capture_output=True, text=True, check=True
            )
            times.append(time.perf_counter() - t)
            outputs.append(proc.stdout + proc.stderr)
        stages = outputs[0].count("Running stage")
        book = (clone / "book" / "_build" / "html" / "intro.html").is_file()
        print(
            f"first dvc repro from a clean clone: {stages} stages in {times[0]:.0f} s "
            f"({times[0] / 60:.2f} min, target < 5 min); book rendered: {book}"
        )
        print(
            f"second dvc repro: {outputs[1].count('Running stage')} stages in {times[1]:.1f} s "
            "(target: nothing runs)"
        )


if __name__ == "__main__":
    main()
