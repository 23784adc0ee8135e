"""Benchmark: per-block feature extraction, the landed code (commit BASELINE) vs this tree.

Prints, side by side in one run, seconds per 60-cycle block of
* `measure` (environment.py: the block's cycles, the states, the references and the truth's
  scales; up to commit aa8cd54 through the block's raw session and `extract_participant`,
  since then on the block's channels through `cycle_columns`, the same extraction without
  the tables), and
* `extract_participant` alone,
for the baseline commit (extracted with `git archive` into a temporary folder and run in a
subprocess) and for this tree, on the same simulated blocks (a 20-member cohort at random
parameters of the Table 5.2 box, seeded), and the ratio old / new. Wall clock and CPU time
(less sensitive to a shared, loaded machine); each the best of `repeats` passes over the
blocks, with BLAS / OpenMP limited to one thread.
Usage: python benchmarks/bench_extract.py [n_blocks] [repeats]
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

BASELINE = "aad147f"
_SCRIPT = """
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from elsa_hitl.evaluation.environment import measure, raw_block
from elsa_hitl.gait.extract import ExtractSettings, extract_participant
from elsa_hitl.sim.cohort import make_cohort
from elsa_hitl.sim.participant import simulate_blocks
from elsa_hitl.sim.truth import prepare

n, repeats = int(sys.argv[1]), int(sys.argv[2])
cohort = make_cohort(20)
cfgs = [cohort[i % len(cohort)].config for i in range(n)]
rng = np.random.default_rng(0)
lo, hi = np.array([0.0, 3.0, 20.0]), np.array([0.5, 11.0, 50.0])
params = np.round(lo + rng.random((n, 3)) * (hi - lo), 2)


def best(f):
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        f()
        wall.append((time.perf_counter() - t0) / n)
        cpu.append((time.process_time() - c0) / n)
    return min(wall), min(cpu)


with threadpool_limits(1):
    prepare(cfgs)  # the truth's scales of every participant (the simulator's, not measured)
    sims = simulate_blocks(cfgs, params, [np.random.default_rng(s) for s in range(n)])
    raws = [raw_block(cfgs[i], sims[i]) for i in range(n)]
    settings = ExtractSettings()
    measure(cfgs[0], sims[0])  # imports and first-call set-up outside the timing
    out = {
        "measure": best(lambda: [measure(cfgs[i], sims[i]) for i in range(n)]),
        "extract_participant": best(
            lambda: [extract_participant(r, settings, progress=False) for r in raws]
        ),
        "cycles_per_block": float(np.mean([len(sims[i].telemetry) for i in range(n)])),
    }
    n_cycles = [len(extract_participant(r, settings, progress=False)) for r in raws]
    out["cycles_per_block"] = float(np.mean(n_cycles))
print(json.dumps(out))
"""


def run(src: Path, n_blocks: int, repeats: int) -> dict[str, list[float]]:
    """Timings of the code under `src` (a folder holding the elsa_hitl package)."""
    out = subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(n_blocks), str(repeats)],
        check=True,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"},
    ).stdout
    result: dict[str, list[float]] = json.loads(out.splitlines()[-1])
    return result


def main(n_blocks: int, repeats: int) -> None:
    repo = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(
            ["git", "-C", str(repo), "archive", BASELINE, "src"], check=True, capture_output=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        old = run(Path(tmp) / "src", n_blocks, repeats)
    new = run(repo / "src", n_blocks, repeats)
    print(
        f"{n_blocks} simulated blocks, {new['cycles_per_block']:.1f} cycles per block, "
        f"best of {repeats}; seconds per block"
    )
    head = f"{'':22s}{'old ' + BASELINE:>14s}{'new':>10s}{'old/new':>9s}"
    print(f"{head}{'CPU old':>11s}{'CPU new':>10s}{'old/new':>9s}")
    for key in ("measure", "extract_participant"):
        (ow, oc), (nw, nc) = old[key], new[key]
        print(f"{key:22s}{ow:14.4f}{nw:10.4f}{ow / nw:8.1f}x{oc:11.4f}{nc:10.4f}{oc / nc:8.1f}x")


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:]]
    main(args[0] if args else 16, args[1] if len(args) > 1 else 3)
