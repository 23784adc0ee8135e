"""Benchmark: the deployment study with one shared exploration protocol against one per OPI
strategy (`StrategySettings.shared_protocol`; no DVC, writes nothing).

Runs the deployment study of stage `deployment` (thesis OPI, GP-BO and the default OPI;
`closed_loop.deployment_exploration` protocol blocks, then `deployment_blocks` deployed) on a
few cohort members, in this process on one thread, with each OPI strategy drawing its own
protocol (the study before this change) and with the shared protocol, in alternation, and
prints for each: blocks walked (counted in the environment), seconds (best of the runs),
and the ratio. Also checks what must hold: GP-BO's episodes identical in both, the two OPI
strategies' exploration blocks identical with the shared protocol and different without.
Usage: python benchmarks/bench_deployment.py [--participants 3] [--seeds 1] [--repeats 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from threadpoolctl import threadpool_limits

from elsa_hitl.evaluation.closed_loop import EpisodeSpec, run_episodes
from elsa_hitl.evaluation.study import (
    ClosedLoopSettings,
    CohortWorld,
    compute_optima,
    deployment_settings,
    optima_rows,
    settings_from_params,
)
from elsa_hitl.sim.cohort import make_cohort
from elsa_hitl.stages.deployment import STRATEGIES

ROOT = Path(__file__).resolve().parents[1]


def run(world: CohortWorld, settings: ClosedLoopSettings) -> tuple[float, int, list[Any]]:
    """(seconds, walked blocks, results) of the deployment study's episodes, in process."""
    walked = 0
    inner = world.walk_batch(settings.budget)

    def counting(members, parameters, rngs, previous, block):  # type: ignore[no-untyped-def]
        nonlocal walked
        walked += len(parameters)
        return inner(members, parameters, rngs, previous, block)

    specs = [
        EpisodeSpec(m, s, name)
        for m in range(settings.participants)
        for s in range(settings.seeds)
        for name in STRATEGIES
    ]
    members = [world.member(i) for i in range(settings.participants)]
    truths = [world.truth(i) for i in range(settings.participants)]
    t = time.perf_counter()
    results = run_episodes(
        specs,
        members,
        truths,
        counting,
        settings.reward,
        settings.budget,
        settings.seed,
        settings.strategies,
        settings.threshold,
    )
    return time.perf_counter() - t, walked, list(results)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--participants", type=int, default=3)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    section = yaml.safe_load((ROOT / "params.yaml").read_text())["closed_loop"]
    section.update(participants=args.participants, seeds=args.seeds)
    shared = deployment_settings(settings_from_params(**section))
    own = dataclasses.replace(
        shared, strategies=dataclasses.replace(shared.strategies, shared_protocol=False)
    )
    members = make_cohort(shared.participants, shared.cohort_seed)
    optima = compute_optima(members, shared.reward, None, 1)
    world = CohortWorld(shared.participants, shared.cohort_seed, shared.reward, optima_rows(optima))
    k = shared.deployment_exploration
    times: dict[str, list[float]] = {"own": [], "shared": []}
    blocks: dict[str, int] = {}
    results: dict[str, list[Any]] = {}
    with threadpool_limits(1):
        for _ in range(args.repeats):
            for name, settings in (("own", own), ("shared", shared)):
                seconds, walked, res = run(world, settings)
                times[name].append(seconds)
                blocks[name], results[name] = walked, res
    n = len(STRATEGIES)
    gp = STRATEGIES.index("gp_bo")
    thesis, default = STRATEGIES.index("thesis_opi"), STRATEGIES.index("default_opi")
    gp_same = all(
        np.array_equal(a.walked, b.walked) and np.array_equal(a.regret, b.regret)
        for a, b in zip(results["own"][gp::n], results["shared"][gp::n], strict=True)
    )

    def explore_same(res: list[Any]) -> bool:
        return all(
            np.array_equal(a.walked[:k], b.walked[:k])
            for a, b in zip(res[thesis::n], res[default::n], strict=True)
        )

    episodes = shared.participants * shared.seeds * n
    print(
        f"deployment study, {shared.participants} participants x {shared.seeds} seeds x "
        f"{n} strategies ({episodes} episodes of {shared.budget} blocks: {k} protocol + "
        f"{shared.deployment_blocks} deployed), one thread, best of {args.repeats}:"
    )
    for name in ("own", "shared"):
        label = "own protocol per OPI strategy" if name == "own" else "shared protocol"
        print(f"  {label:30s} {blocks[name]:6d} blocks walked  {min(times[name]):7.1f} s")
    print(
        f"  ratio: {min(times['own']) / min(times['shared']):.2f}x time, "
        f"{blocks['own'] / blocks['shared']:.2f}x blocks"
    )
    print(
        f"  GP-BO identical in both: {gp_same}; OPI explorations identical: own "
        f"{explore_same(results['own'])}, shared {explore_same(results['shared'])}"
    )


if __name__ == "__main__":
    main()
