"""Benchmark: block simulation throughput, the session's way vs the batched block simulator.

Prints, side by side in one run, blocks per second of
* baseline: `simulate_session` of the landed baseline (commit BASELINE, extracted with
  `git archive` into a temporary folder and run in a subprocess), when git is available,
* old: `simulate_session` of this tree (one `simulate_cycles` call per 60-cycle block; the
  integrator's exact speed-ups of this branch included),
* new: `simulate_blocks` with B blocks of a 20-member cohort integrated in one vectorised call
  (same physics, variability, noise, corruption and ratings; each block exactly as alone),
* the environment `walk_many` (simulation + the pipeline's feature extraction), and
* the truth oracle (noise-free J evaluations per second).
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
_BASELINE_SCRIPT = """
import time
from elsa_hitl.sim.participant import simulate_session
from elsa_hitl.sim.recording import virtual_config
n = {n}
t0, c0 = time.perf_counter(), time.process_time()
simulate_session(virtual_config(n_blocks=n), progress=False)
print(n / (time.perf_counter() - t0), n / (time.process_time() - c0))
"""


def baseline(n_blocks: int) -> tuple[float, float] | None:
    """(blocks/s, CPU blocks/s) of the baseline commit's session, or None without git."""
    repo = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        try:
            archive = subprocess.run(
                ["git", "-C", str(repo), "archive", BASELINE, "src"],
                check=True,
                capture_output=True,
            ).stdout
            subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
            out = subprocess.run(
                [sys.executable, "-c", _BASELINE_SCRIPT.format(n=n_blocks)],
                check=True,
                capture_output=True,
                text=True,
                env={"PYTHONPATH": str(Path(tmp) / "src"), "PATH": "/usr/bin:/bin"},
            ).stdout.split()
        except (OSError, subprocess.CalledProcessError):
            return None
    return float(out[0]), float(out[1])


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


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:]]
    main(args[0] if args else 128, args[1] if len(args) > 1 else 4)
