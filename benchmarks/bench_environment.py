"""Benchmark: block simulation throughput, the session's way vs the batched block simulator.

Prints, side by side in one run, blocks per second of
* baseline: `simulate_session` of the landed baseline (commit BASELINE, extracted with
  `git archive` into a temporary folder and run in a subprocess), when git is available,
* old: `simulate_session` of this tree (one `simulate_cycles` call per 60-cycle block; the
  integrator's exact speed-ups of this branch included),
* new: `simulate_blocks` with B blocks of a 20-member cohort integrated in one vectorised call
  (same physics, variability, noise, corruption and ratings; each block exactly as alone),
* the environment `walk_many` (simulation + the pipeline's feature extraction), and
* the truth oracle (noise-free J evaluations per second), and
* seconds per block of `simulate_blocks` at each B of BLOCK_BATCHES (10, 40, 60) of the
  commit before the exact block-simulator speed-ups (BLOCKS_BASELINE), of the first round of
  them (BLOCKS_ROUND1), of the last commit with the NumPy stance loop (KERNEL_BASELINE, before
  the compiled `sim.stance_kernel`), of the last commit with the NumPy drive terms, swing
  and resampling (SWING_BASELINE), of the last commit with scipy's zero-phase filter, the
  swing's NumPy powers and the NumPy window sums of the true cycles (FILTER_BASELINE), of the
  last commit with the per-cycle maxima and arg-extremes of the extraction and the stance
  shapes derived per call (WINDOWS_BASELINE) and of this tree, on identical inputs (a
  20-member cohort, one thread, best of REPEATS), each in a subprocess, and the ratios of
  this tree to each;
* seconds per block of the environment `walk_many` (simulation + feature extraction, what
  the closed-loop study pays per walked block) at the study's batches (WALK_BATCHES) of
  KERNEL_BASELINE, SWING_BASELINE, FILTER_BASELINE, WINDOWS_BASELINE, TABLES_BASELINE (the
  last commit whose environment made each walked block's telemetry table, raw session and
  cycles table) and this tree, the same way, in alternation.
Usage: python benchmarks/bench_environment.py [batch] [old_blocks]
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from elsa_hitl.evaluation.environment import walk_many
from elsa_hitl.sim.cohort import make_cohort
from elsa_hitl.sim.participant import simulate_blocks, simulate_session
from elsa_hitl.sim.recording import virtual_config
from elsa_hitl.sim.truth import RewardConfig, box_grid, objective

BASELINE = "a724e5d"
BLOCKS_BASELINE = "aad147f"
BLOCKS_ROUND1 = "6f82f5b"
KERNEL_BASELINE = "e1b23a3"
SWING_BASELINE = "c0b8373"
FILTER_BASELINE = "ce09126"
WINDOWS_BASELINE = "29bc2ce"
TABLES_BASELINE = "aa8cd54"
BLOCK_COMMITS = (
    BLOCKS_BASELINE,
    BLOCKS_ROUND1,
    KERNEL_BASELINE,
    SWING_BASELINE,
    FILTER_BASELINE,
    WINDOWS_BASELINE,
)
"""The commits `simulate_blocks` is timed at, besides this tree."""
WALK_COMMITS = (
    KERNEL_BASELINE,
    SWING_BASELINE,
    FILTER_BASELINE,
    WINDOWS_BASELINE,
    TABLES_BASELINE,
)
"""The commits `walk_many` is timed at, besides this tree."""
BLOCK_BATCHES = (10, 40, 60)
WALK_BATCHES = (15, 30)
REPEATS = 3
_BLOCKS_SCRIPT = """
import time
import numpy as np
from threadpoolctl import threadpool_limits
from elsa_hitl.sim.block import simulate_blocks
from elsa_hitl.sim.cohort import make_cohort
cohort = make_cohort(20)
lo, hi = np.array([0.0, 3.0, 20.0]), np.array([0.5, 11.0, 50.0])
out = []
with threadpool_limits(1):
    for b in {batches}:
        params = lo + np.random.default_rng(b).random((b, 3)) * (hi - lo)
        cfgs = [cohort[i % len(cohort)].config for i in range(b)]
        best = np.inf
        for _ in range({repeats}):
            rngs = [np.random.default_rng(s) for s in range(b)]
            t0 = time.perf_counter()
            simulate_blocks(cfgs, params, rngs, block=np.arange(b) % 50, n_blocks=50)
            best = min(best, (time.perf_counter() - t0) / b)
        out.append(best)
print(*out)
"""
_WALK_SCRIPT = """
import time
import numpy as np
from threadpoolctl import threadpool_limits
from elsa_hitl.evaluation.environment import walk_many
from elsa_hitl.sim.cohort import make_cohort
cohort = make_cohort(20)
lo, hi = np.array([0.0, 3.0, 20.0]), np.array([0.5, 11.0, 50.0])
out = []
with threadpool_limits(1):
    walk_many(cohort, np.tile((lo + hi) / 2, (20, 1)), [np.random.default_rng(0)] * 20)  # caches
    for b in {batches}:
        params = lo + np.random.default_rng(b).random((b, 3)) * (hi - lo)
        members = [cohort[i % len(cohort)] for i in range(b)]
        best = np.inf
        for _ in range({repeats}):
            rngs = [np.random.default_rng(s) for s in range(b)]
            t0 = time.perf_counter()
            walk_many(members, params, rngs, params[::-1], np.arange(b) % 50, 50)
            best = min(best, (time.perf_counter() - t0) / b)
        out.append(best)
print(*out)
"""
_BASELINE_SCRIPT = """
import time
from elsa_hitl.sim.participant import simulate_session
from elsa_hitl.sim.recording import virtual_config
n = {n}
t0, c0 = time.perf_counter(), time.process_time()
simulate_session(virtual_config(n_blocks=n), progress=False)
print(n / (time.perf_counter() - t0), n / (time.process_time() - c0))
"""


def run_at(commit: str | None, script: str) -> list[float] | None:
    """The numbers `script` prints, run on the src of `commit` (extracted with `git archive`;
    None: this tree), or None without git."""
    repo = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        try:
            src = repo / "src"
            if commit is not None:
                archive = subprocess.run(
                    ["git", "-C", str(repo), "archive", commit, "src"],
                    check=True,
                    capture_output=True,
                ).stdout
                subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
                src = Path(tmp) / "src"
            out = subprocess.run(
                [sys.executable, "-c", script],
                check=True,
                capture_output=True,
                text=True,
                env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"},
            ).stdout.split()
        except (OSError, subprocess.CalledProcessError):
            return None
    return [float(x) for x in out]


def baseline(n_blocks: int) -> tuple[float, float] | None:
    """(blocks/s, CPU blocks/s) of the baseline commit's session, or None without git."""
    out = run_at(BASELINE, _BASELINE_SCRIPT.format(n=n_blocks))
    return None if out is None else (out[0], out[1])


def block_seconds() -> list[list[float]] | None:
    """s/block of simulate_blocks at each of BLOCK_BATCHES: [each of BLOCK_COMMITS, this
    tree], or None without git."""
    script = _BLOCKS_SCRIPT.format(batches=BLOCK_BATCHES, repeats=REPEATS)
    runs = [run_at(c, script) for c in (*BLOCK_COMMITS, None)]
    return None if any(r is None for r in runs) else [r for r in runs if r is not None]


def walk_seconds() -> list[list[float]] | None:
    """s/block of walk_many at each of WALK_BATCHES: [each of WALK_COMMITS, this tree] (the
    same inputs, twice in alternation so that a change of the machine's load hits all; the
    better of the two), or None without git."""
    script = _WALK_SCRIPT.format(batches=WALK_BATCHES, repeats=REPEATS)
    commits = (*WALK_COMMITS, None)
    found = [run_at(c, script) for _ in range(2) for c in commits]
    runs = [r for r in found if r is not None]
    if len(runs) < len(found):
        return None
    k = len(commits)
    return [np.minimum(runs[i], runs[i + k]).tolist() for i in range(k)]


def main(batch: int, old_blocks: int) -> None:
    base = baseline(old_blocks)
    cfg = virtual_config(n_blocks=old_blocks)
    t0, c0 = time.perf_counter(), time.process_time()
    simulate_session(cfg, progress=False)
    old = old_blocks / (time.perf_counter() - t0)
    old_cpu = old_blocks / (time.process_time() - c0)

    cohort = make_cohort(20)
    rng = np.random.default_rng(0)
    cfgs = [cohort[i % len(cohort)].config for i in range(batch)]
    lo, hi = np.array([0.0, 3.0, 10.0]), np.array([0.5, 11.0, 60.0])
    params = np.round(lo + rng.random((batch, 3)) * (hi - lo), 2)
    rngs = [np.random.default_rng(s) for s in range(batch)]
    t0, c0 = time.perf_counter(), time.process_time()
    simulate_blocks(cfgs, params, rngs, block=np.arange(batch) % 50, n_blocks=50)
    new = batch / (time.perf_counter() - t0)
    new_cpu = batch / (time.process_time() - c0)

    n_env = min(batch, 16)
    members = [cohort[i % len(cohort)] for i in range(n_env)]
    t0 = time.perf_counter()
    walk_many(members, params[:n_env], [np.random.default_rng(s) for s in range(n_env)])
    env = n_env / (time.perf_counter() - t0)

    grid = box_grid((8, 8, 8))
    objective(cohort[0], RewardConfig(), grid[:2])  # the participant's scales, once
    t0 = time.perf_counter()
    objective(cohort[0], RewardConfig(), grid)
    oracle = len(grid) / (time.perf_counter() - t0)

    # wall clock, and CPU time of this process (less sensitive to a shared, loaded machine)
    print(f"{'':38s}{'blocks/s':>10s}{'s/block':>10s}{'CPU blocks/s':>14s}")
    if base is not None:
        print(
            f"{f'baseline {BASELINE}: simulate_session':38s}"
            f"{base[0]:10.2f}{1 / base[0]:10.3f}{base[1]:14.2f}"
        )
    print(f"{'old: simulate_session (per block)':38s}{old:10.2f}{1 / old:10.3f}{old_cpu:14.2f}")
    print(f"{f'new: simulate_blocks (batch {batch})':38s}{new:10.2f}{1 / new:10.3f}{new_cpu:14.2f}")
    print(f"{'speed-up vs old':38s}{new / old:9.1f}x{'':10s}{new_cpu / old_cpu:13.1f}x")
    if base is not None:
        print(
            f"{'speed-up vs baseline':38s}{new / base[0]:9.1f}x{'':10s}{new_cpu / base[1]:13.1f}x"
        )
    print(f"{f'environment walk_many (batch {n_env})':38s}{env:10.2f}{1 / env:10.3f}")
    print(f"{'truth oracle J(p) evaluations/s':38s}{oracle:10.1f}")
    blocks = block_seconds()
    if blocks is not None:
        print_ratios("simulate_blocks s/block", BLOCK_COMMITS, BLOCK_BATCHES, blocks)
    walks = walk_seconds()
    if walks is not None:
        print_ratios("walk_many s/block", WALK_COMMITS, WALK_BATCHES, walks)


def print_ratios(
    title: str, names: tuple[str, ...], batches: tuple[int, ...], runs: list[list[float]]
) -> None:
    """A table of s/block per batch (rows) for the commits `names` and this tree (runs, one
    list per commit, this tree last), with each commit's ratio to this tree."""
    print(
        f"{title:30s}"
        + "".join(f"{c:>10s}" for c in (*names, "this tree"))
        + "".join(f"{'ratio ' + c:>15s}" for c in names)
    )
    for k, b in enumerate(batches):
        t = [run[k] for run in runs]
        print(
            f"{f'  batch {b}':30s}"
            + "".join(f"{x:10.4f}" for x in t)
            + "".join(f"{x / t[-1]:14.2f}x" for x in t[:-1])
        )


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:]]
    main(args[0] if args else 128, args[1] if len(args) > 1 else 4)
