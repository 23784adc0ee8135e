"""Benchmark: the closed-loop study as the default DAG runs it, against issue 13's 5 minutes.

The study is the `cohort` stage and the seven `closed_loop@<strategy>` stages (six
strategies and the oracle; 20 participants x 3 seeds x 50 blocks, params.yaml's
`closed_loop` section). They depend on nothing but their parameters and the code, so in a
fresh clone of HEAD (empty DVC cache) `dvc repro cohort closed_loop` runs exactly them, after
the `code` stage's fingerprints. Each stage is timed from DVC's "Running stage" line to the
next one (or to the end): its notebook's kernel, its LocalCluster, its work, its figures and
DVC's bookkeeping, as `make all` pays them. Printed: seconds per stage, the study's total
(`code` excluded) and its ratio to 300 s, the CPU seconds of the whole process tree (user +
system of every waited-for descendant: kernels, Dask workers; less sensitive than the wall
clock to a shared machine's load, and not what a user waits for), for each of --repeats
runs of each of --commits (each run in its own clone, the commits in alternation, so that a
change of the machine's load hits all of them), and with several commits the ratios of
each one's best study time and CPU to the last one's. Uses the project's installed
environment (.venv). Commit first: the clones are of commits.
Usage: python benchmarks/bench_study.py [--repeats 1] [--commits aa8cd54,HEAD]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import tempfile
from pathlib import Path

import yaml
from dvc_stages import VENV_BIN, timed_repro

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 300.0


def children_cpu() -> float:
    """User + system CPU seconds of this process's waited-for descendants so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--commits", default="HEAD", help="comma-separated commits to time")
    args = ap.parse_args()
    env = dict(os.environ)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env['PATH']}"
    commits = [c.strip() for c in args.commits.split(",") if c.strip()]
    totals: dict[str, list[float]] = {c: [] for c in commits}
    cpus: dict[str, list[float]] = {c: [] for c in commits}
    for r in range(args.repeats):
        for commit in commits:
            before = children_cpu()
            totals[commit].append(study_seconds(commit, r, args.repeats, env))
            cpus[commit].append(children_cpu() - before)
            print(f"  CPU of the process tree (study and code stage): {cpus[commit][-1]:.0f} s")
    for commit in commits:
        runs = ", ".join(f"{t:.0f} s" for t in totals[commit])
        cpu = ", ".join(f"{t:.0f} s" for t in cpus[commit])
        print(f"{commit}: study {runs} (best {min(totals[commit]):.0f} s); CPU {cpu}")
    if len(commits) > 1:
        last, last_cpu = min(totals[commits[-1]]), min(cpus[commits[-1]])
        for commit in commits[:-1]:
            print(
                f"ratio {commit} / {commits[-1]} (best of each): wall "
                f"{min(totals[commit]) / last:.2f}x, CPU {min(cpus[commit]) / last_cpu:.2f}x"
            )


def study_seconds(commit: str, r: int, repeats: int, env: dict[str, str]) -> float:
    """The study's seconds at `commit` in a fresh clone (printed stage by stage)."""
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "elsa-hitl"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        subprocess.run(["git", "-C", str(clone), "checkout", "-q", commit], check=True)
        env = {**env, "ELSA_HITL_ROOT": str(clone)}
        print(f"{commit}, run {r + 1} of {repeats}: dvc repro cohort closed_loop", flush=True)
        _, stages = timed_repro(clone, env, ("cohort", "closed_loop"), echo=True)
        study = [(name, s) for name, s in stages if name != "code"]
        names = {name for name, _ in study}
        # the study's stages as the clone's dvc.yaml defines them: cohort, closed_loop@<item>
        items = yaml.safe_load((clone / "dvc.yaml").read_text())["stages"]["closed_loop"]
        expected = {"cohort"} | {f"closed_loop@{item}" for item in items["foreach"]}
        if names != expected:
            raise SystemExit(f"ran {sorted(names)}, expected {sorted(expected)}")
        for name, s in stages:
            print(f"  {name:32s}{s:8.1f} s")
        total = sum(s for _, s in study)
        print(
            f"  {'study (cohort + 7 closed_loop)':32s}{total:8.1f} s = {total / 60:.2f} min, "
            f"{total / TARGET_S:.2f} x the 5-minute target"
        )
    return total


if __name__ == "__main__":
    main()
