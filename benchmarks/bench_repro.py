"""Benchmark: `dvc repro` from a clean clone to the rendered book, then a second `dvc repro`
that must do nothing. Uses the project's installed environment (.venv: `make all` adds the
install, about half a minute to a minute); the clone starts with an empty DVC cache, so every
stage runs.

Prints the wall time of every stage (from DVC's "Running stage" line to the next stage's, as
the output streams), the totals of the stage groups below and of the whole run, and the
second run's stage count. The groups: the thesis pipeline (issues up to the redesign),
issue 13's closed-loop study (the cohort and the closed_loop@ strategies, as
benchmarks/bench_study.py times them), the rest of issue 13 (dataset_size, compare), and
every other stage (the stages of later issues: default OPI, deployment, calibration, clinic,
participants, diagnosis; and the book). A stage that no group names falls in the last.
Usage: python benchmarks/bench_repro.py   (commit first: the clone is of HEAD)
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

from dvc_stages import VENV_BIN, timed_repro

ROOT = Path(__file__).resolve().parents[1]

GROUPS = {
    "thesis pipeline": (
        "code", "acquire", "extract_features", "build_references", "build_transitions", "train",
        "validate", "ablate", "retain", "report",
    ),
    "issue 13: the study (cohort, closed_loop@)": ("cohort", "closed_loop"),
    "issue 13: dataset_size, compare": ("dataset_size", "compare"),
}  # fmt: skip
"""Stage groups by the stage's name before '@' (foreach items join their stage)."""
OTHER = "later issues' stages and the book"


def group_of(stage: str) -> str:
    """The group of a stage name (`GROUPS`; OTHER when none names it)."""
    base = stage.split("@")[0]
    for name, members in GROUPS.items():
        if base in members:
            return name
    return OTHER


def main() -> None:
    env = dict(os.environ)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env['PATH']}"
    env.pop("ELSA_HITL_ROOT", None)
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "elsa-hitl"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        env["ELSA_HITL_ROOT"] = str(clone)
        wall, stages = timed_repro(clone, env)
        again, second = timed_repro(clone, env)
        book = (clone / "book" / "_build" / "html" / "intro.html").is_file()
    print(f"{'stage':<40} {'group':<44} {'s':>6}")
    for stage, seconds in stages:
        print(f"{stage:<40} {group_of(stage):<44} {seconds:6.1f}")
    totals: dict[str, float] = {}
    for stage, seconds in stages:
        totals[group_of(stage)] = totals.get(group_of(stage), 0.0) + seconds
    print()
    for name in (*GROUPS, OTHER):
        print(f"{name:<60} {totals.get(name, 0.0):7.1f} s")
    print(
        f"first dvc repro from a clean clone: {len(stages)} stages in {wall:.0f} s "
        f"({wall / 60:.2f} min, install not included); book rendered: {book}"
    )
    print(f"second dvc repro: {len(second)} stages in {again:.1f} s (target: nothing runs)")


if __name__ == "__main__":
    main()
