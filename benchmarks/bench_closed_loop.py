"""Benchmark of the closed-loop study on the virtual cohort (no DVC; writes nothing).

Prints, in one run:
1. the truth oracle: optimum + worst per participant (the cohort stage's cost);
2. the environment: seconds per walked block, one at a time and batched (walk_many);
3. each strategy's decision cost alone (propose/observe/recommend on a cheap stand-in
   environment, so the environment is not counted twice);
4. a small real study (participants x seeds x budget, every strategy, on Dask) end to end,
   and the projection to the default study (20 x 3 x 50, 6 strategies + oracle, 2 workers)
   against the 5-minute target;
5. on a LocalCluster, the same small study with the workers' allocator as Dask's nanny sets
   it (MALLOC_TRIM_THRESHOLD_=65536) and again with `study.WORKER_MALLOC`, in alternation
   after 4., with the ratio and whether the episodes are identical;
6. the same small study with Dask's statistical profiler on in the workers (Dask's default)
   and off (`study.WORKER_CONFIG`), in alternation, with the ratio and whether the episodes
   are identical.
Usage: python benchmarks/bench_closed_loop.py [--participants 2] [--seeds 1] [--budget 10]
       [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from threadpoolctl import threadpool_limits

import elsa_hitl.evaluation.study as study_module
from elsa_hitl.evaluation.closed_loop import EpisodeSpec, run_episodes
from elsa_hitl.evaluation.environment import walk, walk_many
from elsa_hitl.evaluation.strategies import STRATEGIES
from elsa_hitl.evaluation.study import (
    ClosedLoopSettings,
    CohortWorld,
    compute_optima,
    open_client,
    optima_rows,
    run_study,
    settings_from_params,
)
from elsa_hitl.sim.cohort import make_cohort

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.evaluation.fakes import FakeWorld

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ClosedLoopSettings()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--participants", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--budget", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    section = yaml.safe_load((ROOT / "params.yaml").read_text())["closed_loop"]
    section.update(
        participants=args.participants,
        seeds=args.seeds,
        budget=args.budget,
        workers=args.workers,
        thesis_opi_exploration=min(section["thesis_opi_exploration"], args.budget // 2),
        iterated_opi_exploration=min(section["iterated_opi_exploration"], args.budget // 2),
        iterated_opi_every=min(section["iterated_opi_every"], args.budget // 2),
        default_opi_exploration=min(section["default_opi_exploration"], args.budget // 2),
    )
    settings = settings_from_params(**section)
    members = make_cohort(settings.participants, settings.cohort_seed)

    with threadpool_limits(1):
        # 2. environment
        p = np.array([0.25, 7.0, 35.0])
        prev = np.array([0.1, 9.0, 45.0])  # a preceding block: the carry-over anchor is walked
        walk(members[0], p, np.random.default_rng(0))  # warm the member's caches
        t = time.perf_counter()
        for i in range(3):
            walk(members[0], p, np.random.default_rng(i), prev, i, 50)
        one = (time.perf_counter() - t) / 3
        B = 15  # the default study's batch: 60 episodes in 4 tasks
        t = time.perf_counter()
        walk_many(
            [members[i % len(members)] for i in range(B)],
            np.tile(p, (B, 1)),
            [np.random.default_rng(i) for i in range(B)],
            np.tile(prev, (B, 1)),
            3,
            50,
        )
        many = (time.perf_counter() - t) / B
        print(f"environment: {one:.3f} s/block alone, {many:.3f} s/block batched x{B}")

        # 3. decision cost per strategy on the stand-in environment (50 blocks)
        fake = FakeWorld()
        decide = {}
        for name in STRATEGIES:
            t = time.perf_counter()
            run_episodes(
                [EpisodeSpec(0, 0, name)],
                [0],
                [fake.truth(0)],
                fake.walk_batch(50),
                None,
                50,
                1,
                DEFAULT.strategies,
            )
            decide[name] = time.perf_counter() - t
            print(f"decision cost {name:18s} {decide[name]:7.2f} s / 50-block episode")

    # 1 and 4 on Dask
    with open_client(settings.scheduler, settings.workers) as client:
        t = time.perf_counter()
        optima = compute_optima(members, settings.reward, client, settings.workers)
        t_opt = time.perf_counter() - t
        print(
            f"truth oracle: {t_opt:.1f} s for {len(members)} participants on {args.workers} workers"
        )
        world = CohortWorld(
            settings.participants, settings.cohort_seed, settings.reward, optima_rows(optima)
        )
        t = time.perf_counter()
        episodes, _ = run_study(world, list(STRATEGIES), settings, client)
        t_study = time.perf_counter() - t
    n_ep = settings.participants * settings.seeds
    print(
        f"study {settings.participants} x {settings.seeds} x {settings.budget} blocks, "
        f"{len(STRATEGIES)} strategies: {t_study:.1f} s on {args.workers} workers"
    )
    if args.workers > 0 and not settings.scheduler:
        allocator_comparison(world, settings, episodes, t_study)
        profiler_comparison(world, settings, episodes, t_study)
    print(episodes.groupby("strategy", sort=False)["final_regret"].median().round(3).to_string())
    walked = sum(1 for n in STRATEGIES if n not in ("clinician_default", "oracle"))
    default_eps = DEFAULT.participants * DEFAULT.seeds
    env_cost = default_eps * walked * DEFAULT.budget * many
    decide_cost = default_eps * sum(decide.values())
    oracle_cost = DEFAULT.participants * t_opt * args.workers / max(len(members), 1)
    print(
        f"projection, default study on {DEFAULT.workers} workers: environment "
        f"{env_cost / DEFAULT.workers:.0f} s + decisions {decide_cost / DEFAULT.workers:.0f} s "
        f"= {(env_cost + decide_cost) / DEFAULT.workers:.0f} s (target 300 s); "
        f"cohort optima {oracle_cost / DEFAULT.workers:.0f} s; measured {n_ep} episodes/strategy"
    )


def _rerun(
    world: CohortWorld, settings: ClosedLoopSettings, episodes: pd.DataFrame
) -> tuple[float, bool]:
    """(seconds, episodes identical to `episodes`) of the small study on a fresh LocalCluster
    started with the study module's current worker settings."""
    with open_client(settings.scheduler, settings.workers) as client:
        t = time.perf_counter()
        again, _ = run_study(world, list(STRATEGIES), settings, client)
        seconds = time.perf_counter() - t
    return seconds, bool(again.equals(episodes))


def allocator_comparison(
    world: CohortWorld, settings: ClosedLoopSettings, episodes: pd.DataFrame, first: float
) -> None:
    """The small study on a LocalCluster with Dask's allocator settings, then with ours."""
    ours = study_module.WORKER_MALLOC
    times: dict[str, list[float]] = {"dask": [], "ours": [first]}
    same = True
    for name, malloc in (("dask", {}), ("ours", ours)):
        study_module.WORKER_MALLOC = malloc
        for key in ours:  # the nanny leaves its pre-spawn variables in this process's environ
            os.environ.pop(key, None)
        try:
            seconds, identical = _rerun(world, settings, episodes)
        finally:
            study_module.WORKER_MALLOC = ours
        times[name].append(seconds)
        same &= identical
    dask_s, ours_s = min(times["dask"]), min(times["ours"])
    print(
        f"workers' allocator: Dask's nanny (MALLOC_TRIM_THRESHOLD_=65536) {dask_s:.1f} s, "
        f"study.WORKER_MALLOC {ours_s:.1f} s (best of {len(times['ours'])}): "
        f"{dask_s / ours_s:.2f}x; episodes identical: {same}"
    )


def profiler_comparison(
    world: CohortWorld, settings: ClosedLoopSettings, episodes: pd.DataFrame, first: float
) -> None:
    """The small study on a LocalCluster with the workers' profiler on (Dask's default), then
    off (ours), twice in alternation."""
    ours = study_module.WORKER_CONFIG
    times: dict[str, list[float]] = {"on": [], "off": [first]}
    same = True
    for name in ("on", "off", "on", "off"):
        study_module.WORKER_CONFIG = {} if name == "on" else ours
        try:
            seconds, identical = _rerun(world, settings, episodes)
        finally:
            study_module.WORKER_CONFIG = ours
        times[name].append(seconds)
        same &= identical
    on_s, off_s = min(times["on"]), min(times["off"])
    print(
        f"workers' profiler: on (Dask's default) {on_s:.1f} s, off (study.WORKER_CONFIG) "
        f"{off_s:.1f} s (best of {len(times['on'])} and {len(times['off'])}): "
        f"{on_s / off_s:.2f}x; episodes identical: {same}"
    )


if __name__ == "__main__":
    main()
