"""Benchmark: the closed-loop study as the default DAG runs it, against issue 13's 5 minutes.

The study is the `cohort` stage and the seven `closed_loop@<strategy>` stages (six
strategies and the oracle; 20 participants x 3 seeds x 50 blocks, params.yaml's
`closed_loop` section). They depend on nothing but their parameters and the code, so in a
fresh clone of HEAD (empty DVC cache) `dvc repro cohort closed_loop` runs exactly them, after
the `code` stage's fingerprints. Each stage is timed from DVC's "Running stage" line to the
next one (or to the end): its notebook's kernel, its LocalCluster, its work, its figures and
DVC's bookkeeping, as `make all` pays them. Printed: seconds per stage, the study's total
(`code` excluded) and its ratio to 300 s, for each of --repeats runs (each in its own clone).
Uses the project's installed environment (.venv). Commit first: the clone is of HEAD.
Usage: python benchmarks/bench_study.py [--repeats 1]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 300.0
STAGE_LINE = re.compile(r"Running stage '([^']+)'")


def timed_repro(clone: Path, env: dict[str, str]) -> list[tuple[str, float]]:
    """(stage, seconds) of `dvc repro cohort closed_loop` in `clone`, in the order run."""
    dvc = str(Path(sys.executable).parent / "dvc")
    marks: list[tuple[str, float]] = []
    with subprocess.Popen(
        [dvc, "repro", "cohort", "closed_loop"],
        cwd=clone,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    ) as proc:
        assert proc.stdout is not None
        tail: list[str] = []
        for line in proc.stdout:
            tail = [*tail, line][-40:]
            found = STAGE_LINE.search(line)
            if found:
                marks.append((found.group(1), time.perf_counter()))
                print(f"  {found.group(1)} ...", flush=True)
        end = time.perf_counter()
    if proc.returncode != 0:
        raise SystemExit(f"dvc repro failed ({proc.returncode}):\n{''.join(tail)}")
    stops = [t for _, t in marks[1:]] + [end]
    return [(name, stop - start) for (name, start), stop in zip(marks, stops, strict=True)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    totals = []
    for r in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            clone = Path(tmp) / "elsa-hitl"
            subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
            env["ELSA_HITL_ROOT"] = str(clone)
            print(f"run {r + 1} of {args.repeats}: dvc repro cohort closed_loop", flush=True)
            stages = timed_repro(clone, env)
        study = [(name, s) for name, s in stages if name != "code"]
        names = {name for name, _ in study}
        expected = {"cohort"} | {
            f"closed_loop@{s}"
            for s in (
                "thesis_opi",
                "iterated_opi",
                "gp_bo",
                "cma_es",
                "random_search",
                "clinician_default",
                "oracle",
            )
        }
        if names != expected:
            raise SystemExit(f"ran {sorted(names)}, expected {sorted(expected)}")
        for name, s in stages:
            print(f"  {name:32s}{s:8.1f} s")
        total = sum(s for _, s in study)
        totals.append(total)
        print(
            f"  {'study (cohort + 7 closed_loop)':32s}{total:8.1f} s = {total / 60:.2f} min, "
            f"{total / TARGET_S:.2f} x the 5-minute target"
        )
    if len(totals) > 1:
        print(f"study over {len(totals)} runs: " + ", ".join(f"{t:.0f} s" for t in totals))


if __name__ == "__main__":
    main()
