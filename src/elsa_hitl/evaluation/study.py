"""The closed-loop study at scale: settings, the virtual cohort as a `World`, and Dask.

The study is a set of independent tasks, one per (participant, seed) with the requested
strategies in lockstep (`closed_loop.run_episodes`). Every random draw comes from integer-keyed
SeedSequences (closed_loop module docstring) and results are sorted by (participant, seed,
strategy), so the numbers do not depend on the number of workers, on which worker runs a task,
or on the order tasks finish.

Where it runs: `open_client(scheduler, workers)` connects to `scheduler` (params.yaml
`closed_loop.scheduler`) or, when that is empty, to the DASK_SCHEDULER_ADDRESS environment
variable; with neither it starts a LocalCluster of `workers` single-threaded processes (BLAS
pinned to one thread: the OPI solves are small and thread contention costs 4x here), forked
from this one on Linux (`WORKER_START`), whose allocator keeps the memory it has freed
(`WORKER_MALLOC`). `workers = 0` runs the tasks in
this process without Dask (debugging, tiny tests).
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.evaluation.closed_loop import (
    EpisodeResult,
    EpisodeSpec,
    FloatArray,
    Truth,
    WalkBatch,
    dataset_size_episode,
    episode_tables,
    run_episodes,
)
from elsa_hitl.evaluation.strategies import STRATEGIES, StrategySettings
from elsa_hitl.evaluation.strategies.bo import GPBOSettings
from elsa_hitl.evaluation.strategies.cmaes import CMAESSettings
from elsa_hitl.evaluation.strategies.opi import OPIStrategySettings
from elsa_hitl.learn.config import DEFAULT_OPI, OPIConfig, config_from_params
from elsa_hitl.sim.truth import RewardConfig


@dataclass(frozen=True)
class ClosedLoopSettings:
    """The `closed_loop` section of params.yaml, typed (`settings_from_params`)."""

    participants: int = 20
    """Cohort size (member 0 is VP01)."""
    seeds: int = 3
    """Independent repetitions per participant and strategy."""
    budget: int = 50
    """Walking blocks per episode, the same for every strategy."""
    cohort_seed: int = 20260101
    """Seed of `sim.cohort.make_cohort`."""
    seed: int = 20261214
    """Root of every SeedSequence of the study (environment noise and strategies)."""
    threshold: float = 0.05
    """Normalised regret counted as tuned (blocks until regret <= threshold)."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """The objective every strategy maximises and the truth scores (thesis baseline weights)."""
    strategies: StrategySettings = field(default_factory=StrategySettings)
    """Each strategy's settings."""
    dataset_sizes: tuple[int, ...] = (10, 15, 25, 52, 100, 200)
    """K of the dataset-size study (random protocol blocks before training)."""
    dataset_deployed: int = 10
    """Greedy blocks deployed after training in the dataset-size study."""
    dataset_seeds: int = 1
    """Seeds per participant of the dataset-size study."""
    interval: float = 0.9
    """Level of the bootstrap intervals over participants."""
    n_boot: int = 2000
    """Bootstrap resamples."""
    scheduler: str = ""
    """Dask scheduler address; empty: DASK_SCHEDULER_ADDRESS, else a LocalCluster."""
    workers: int = 2
    """LocalCluster worker processes (0: no Dask, in-process)."""
    deployment_exploration: int = 52
    """The deployment study (stage `deployment`, issue 14's acceptance protocol): protocol
    blocks before the first training run (the thesis's 52 transitions) ..."""
    deployment_blocks: int = 20
    """... then blocks deployed; GP-BO walks the same total."""
    chunk: int = 30
    """Most (participant, seed) episodes per Dask task, walked in lockstep (the environment is
    vectorised over blocks); fewer when needed to give each worker two tasks. The numbers do
    not depend on it."""


def settings_from_params(
    *,
    participants: int,
    seeds: int,
    budget: int,
    cohort_seed: int,
    seed: int,
    threshold: float,
    lambda_h: float,
    alpha: float,
    feature_weights: str,
    thesis_opi_exploration: int,
    iterated_opi_exploration: int,
    iterated_opi_every: int,
    default_opi_exploration: int,
    default_opi_every: int,
    deployment_exploration: int,
    deployment_blocks: int,
    gp_bo_initial: int,
    gp_bo_xi: float,
    gp_bo_candidates: int,
    cma_sigma0: float,
    cma_popsize: int,
    dataset_sizes: str,
    dataset_deployed: int,
    dataset_seeds: int,
    interval: float,
    n_boot: int,
    scheduler: str,
    workers: int,
    chunk: int,
    opi: dict[str, Any] | None = None,
    default_opi: OPIConfig | None = None,
) -> ClosedLoopSettings:
    """ClosedLoopSettings from the flat `closed_loop` section of params.yaml, every field
    required (the defaults live in `ClosedLoopSettings` and the strategies' settings, which
    params.yaml mirrors: tests/test_defaults.py). `opi` overrides fields of the thesis
    baseline OPI configuration both OPI strategies use (default: `OPIConfig()` unchanged, the
    Table 7.1 baseline that the train section mirrors); a whole `train` section is parsed like
    the train stage's. `default_opi` is the configuration of the `default_opi` strategy (the
    default_opi stage's saved model's; `learn.config.DEFAULT_OPI` when None)."""
    for name, k in (
        ("thesis_opi_exploration", thesis_opi_exploration),
        ("iterated_opi_exploration", iterated_opi_exploration),
        ("default_opi_exploration", default_opi_exploration),
    ):
        if not 3 <= int(k) < int(budget):
            raise ValueError(
                f"closed_loop.{name} = {k} must be at least 3 and below budget = {budget}: "
                "the policy would never be deployed"
            )
    weights = (
        (1.0,) * 6
        if feature_weights == "uniform"
        else tuple(float(x) for x in str(feature_weights).split(","))
    )
    reward = RewardConfig(lambda_h=float(lambda_h), alpha=float(alpha), weights=weights)
    train_params = dict(opi or {})
    train_params.pop("small_dataset_transitions", None)
    # the thesis baseline (OPIConfig's defaults, which params.yaml's train section mirrors):
    # the whole train section is parsed like the train stage's; a few fields override it
    full = set(train_params) >= set(inspect.signature(config_from_params).parameters)
    config = config_from_params(**train_params) if full else OPIConfig().replace(**train_params)
    strategies = StrategySettings(
        thesis_opi=OPIStrategySettings(int(thesis_opi_exploration), 0, config),
        iterated_opi=OPIStrategySettings(
            int(iterated_opi_exploration), int(iterated_opi_every), config
        ),
        gp_bo=GPBOSettings(int(gp_bo_initial), float(gp_bo_xi), int(gp_bo_candidates)),
        cma_es=CMAESSettings(float(cma_sigma0), int(cma_popsize)),
        default_opi=OPIStrategySettings(
            int(default_opi_exploration), int(default_opi_every), default_opi or DEFAULT_OPI
        ),
    )
    return ClosedLoopSettings(
        participants=int(participants),
        seeds=int(seeds),
        budget=int(budget),
        cohort_seed=int(cohort_seed),
        seed=int(seed),
        threshold=float(threshold),
        reward=reward,
        strategies=strategies,
        dataset_sizes=tuple(int(x) for x in str(dataset_sizes).split(",")),
        dataset_deployed=int(dataset_deployed),
        dataset_seeds=int(dataset_seeds),
        interval=float(interval),
        n_boot=int(n_boot),
        deployment_exploration=int(deployment_exploration),
        deployment_blocks=int(deployment_blocks),
        scheduler=str(scheduler or ""),
        workers=int(workers),
        chunk=max(int(chunk), 1),
    )


def deployment_settings(settings: ClosedLoopSettings) -> ClosedLoopSettings:
    """The deployment study's settings: budget = deployment_exploration + deployment_blocks,
    both OPI strategies (thesis and default) explore the same `deployment_exploration`
    protocol blocks first (`StrategySettings.shared_protocol`: one data set, walked once; the
    thesis OPI then deploys its one model, the default retrains as before)."""
    k = settings.deployment_exploration
    if k < 3 or settings.deployment_blocks < 1:
        raise ValueError(
            f"closed_loop.deployment_exploration = {k} must be >= 3 and "
            f"deployment_blocks = {settings.deployment_blocks} >= 1"
        )
    s = settings.strategies
    strategies = dataclasses.replace(
        s,
        thesis_opi=dataclasses.replace(s.thesis_opi, exploration=k),
        default_opi=dataclasses.replace(s.default_opi, exploration=k),
        shared_protocol=True,
    )
    return dataclasses.replace(
        settings, budget=k + settings.deployment_blocks, strategies=strategies
    )


# --------------------------------------------------------------------------- the world


class World(Protocol):
    """Participants, their truths and the environment, rebuilt cheaply in any worker."""

    def member(self, index: int) -> Any:
        """Participant `index`."""
        ...

    def truth(self, index: int) -> Truth:
        """The truth oracle of participant `index`."""
        ...

    def walk_batch(self, n_blocks: int) -> WalkBatch:
        """The block environment of a session of `n_blocks` blocks."""
        ...


@dataclass(frozen=True)
class MemberTruth:
    """A member's truth with its optimum and worst value precomputed (the cohort stage's
    optima table), J evaluated by `sim.truth.objective`."""

    member: Any
    reward: RewardConfig
    p_star: FloatArray
    j_star: float
    j_min: float

    def value(self, p: ArrayLike) -> FloatArray:
        from elsa_hitl.sim.truth import objective

        return np.asarray(objective(self.member, self.reward, np.atleast_2d(p)), dtype=float)


@dataclass(frozen=True)
class CohortWorld:
    """The virtual cohort (`sim.cohort.make_cohort`) with its optima table (one row per
    member: d_plant_star, theta_trig_star, tau_lim_star, J_star, J_min)."""

    participants: int
    cohort_seed: int
    reward: RewardConfig
    optima: tuple[tuple[float, float, float, float, float], ...]

    def _members(self) -> list[Any]:
        from elsa_hitl.sim.cohort import make_cohort

        return make_cohort(self.participants, self.cohort_seed)

    def member(self, index: int) -> Any:
        return self._members()[index]

    def truth(self, index: int) -> Truth:
        d, t, tau, j_star, j_min = self.optima[index]
        return MemberTruth(self.member(index), self.reward, np.array([d, t, tau]), j_star, j_min)

    def walk_batch(self, n_blocks: int) -> WalkBatch:
        from elsa_hitl.evaluation.environment import walk_many

        def batch(
            members: Sequence[Any],
            parameters: FloatArray,
            rngs: Sequence[np.random.Generator],
            previous: FloatArray,
            block: int | NDArray[np.int64],
        ) -> Sequence[Any]:
            return walk_many(list(members), parameters, list(rngs), previous, block, n_blocks)

        return batch


def optima_rows(frame: pd.DataFrame) -> tuple[tuple[float, float, float, float, float], ...]:
    """The optima table (cohort stage output) as CohortWorld wants it, in member order."""
    cols = ["d_plant_star", "theta_trig_star", "tau_lim_star", "J_star", "J_min"]
    return tuple(tuple(float(x) for x in row) for row in frame[cols].to_numpy(float))  # type: ignore[misc]


# --------------------------------------------------------------------------- running

WORKER_MALLOC = {"MALLOC_TRIM_THRESHOLD_": "1073741824", "MALLOC_MMAP_THRESHOLD_": "33554432"}
"""glibc allocator settings of the LocalCluster's worker processes. Dask's nanny starts
workers with MALLOC_TRIM_THRESHOLD_=65536 (distributed.nanny.pre-spawn-environ), which also
fixes the mmap threshold at 128 KiB: every large NumPy temporary of a walked block was then
mapped, faulted in page by page and unmapped again, about 21,600 page faults and 31 ms of
system time per block (82 ms a block instead of 49; benchmarks/bench_closed_loop.py). Freed
memory stays with the worker up to 1 GiB and arrays up to 32 MiB come from its heap. The
numbers do not change, only where the memory comes from. A remote cluster (`scheduler`)
keeps its own settings: set these variables in its workers' environment there."""

WORKER_START = "fork" if sys.platform == "linux" else "spawn"
"""How the LocalCluster's nannies start their workers (multiprocessing's start method) unless
the environment variable ELSA_HITL_WORKER_START names another (`worker_start`). Linux forks:
a worker then begins with what this process has imported (NumPy, pandas, SciPy, numba, the
simulator, Dask), where a spawned one imports all of it again and loads the rest of its
first task's code from scratch. On the two cores of the development machine a cluster was up
and closed 2 s sooner and ran the same tasks as fast (benchmarks/bench_stage_overhead.py).
The tasks never rely on state inherited this way: each rebuilds its world, streams and
thread limits, so the numbers are those of spawned workers (tests/evaluation/test_study.py).
Elsewhere (macOS: system libraries that are not safe to fork) workers are spawned. A forked
worker inherits the allocator this process started with, so `WORKER_MALLOC` is applied to it
with mallopt (`worker_malloc`) instead of through its environment. Forking a process that
runs threads (a Jupyter kernel's, the cluster's event loop) is what Dask itself avoids by
default: distributed resets its own locks in a forked worker and no stage has hung here,
but should a cluster ever hang while it starts, ELSA_HITL_WORKER_START=spawn is the switch
(Dask's default; the numbers do not change)."""


def worker_start() -> str:
    """The LocalCluster's start method: ELSA_HITL_WORKER_START when set, else WORKER_START;
    ValueError naming the variable when it is not a start method of this platform."""
    import multiprocessing

    chosen = os.environ.get("ELSA_HITL_WORKER_START", "")
    method = chosen or WORKER_START
    known = multiprocessing.get_all_start_methods()
    if method not in known:
        source = f"ELSA_HITL_WORKER_START={chosen!r}" if chosen else f"WORKER_START={method!r}"
        raise ValueError(f"{source}: not a start method here; use one of {', '.join(known)}")
    return method


WORKER_CONFIG = {"distributed.worker.profile.enabled": False}
"""Dask settings of the LocalCluster's workers: no statistical profiler. It samples the
running task's Python stack every 10 ms for the dashboard's profile page, which this study
never reads: the small study of benchmarks/bench_closed_loop.py took 1.12x as long with it.
The numbers do not change. A remote cluster keeps its own configuration."""


_MALLOPT = {"MALLOC_TRIM_THRESHOLD_": -1, "MALLOC_MMAP_THRESHOLD_": -3}
"""glibc's mallopt parameter numbers (M_TRIM_THRESHOLD, M_MMAP_THRESHOLD) of WORKER_MALLOC."""


def worker_malloc() -> dict[str, int]:
    """Set `WORKER_MALLOC` in this worker process with glibc's mallopt, the same parameters
    its environment variables set when a process starts (the LocalCluster's forked workers,
    `client.run`; the calibration's process pool, as its initializer). Returns mallopt's result
    per variable (1: set); {} where the C library has no mallopt (not glibc): the numbers do
    not depend on it, only where memory comes from."""
    import ctypes

    mallopt = getattr(ctypes.CDLL(None), "mallopt", None)
    if mallopt is None:
        return {}
    return {key: int(mallopt(_MALLOPT[key], int(value))) for key, value in WORKER_MALLOC.items()}


def _resource_tracker_running() -> bool:
    """Whether this process's multiprocessing resource tracker is running (False where the
    interpreter's multiprocessing has no such tracker)."""
    from multiprocessing import resource_tracker

    return getattr(getattr(resource_tracker, "_resource_tracker", None), "_fd", None) is not None


def _stop_resource_tracker() -> None:
    """Stop this process's multiprocessing resource tracker (multiprocessing starts a new one
    when a process is spawned again). Why: nannies that spawn their workers (`worker_start`
    off Linux; forking needs no tracker) start the tracker as a child of this process, and it
    ignores SIGTERM; a Jupyter kernel that ran a stage signals its children with SIGTERM at
    shutdown and waits for them, so papermill's kernel took 2.4 s longer to shut down (until
    jupyter_client terminated it) in every stage that ran such a LocalCluster
    (benchmarks/bench_stage_overhead.py). Closing its pipe is how multiprocessing itself
    stops it."""
    import gc
    import multiprocessing
    from multiprocessing import resource_tracker

    if multiprocessing.active_children():
        return  # a child still holds the tracker's pipe: stopping would wait for it
    gc.collect()  # the nannies' queues unregister their semaphores when they are collected
    tracker = getattr(resource_tracker, "_resource_tracker", None)
    stop = getattr(tracker, "_stop", None)
    if callable(stop):
        with contextlib.suppress(ChildProcessError):  # someone reaped it already
            stop()


@contextlib.contextmanager
def open_client(scheduler: str = "", workers: int = 2, processes: bool = True) -> Iterator[Any]:
    """A Dask client (module docstring); None when workers == 0 and no scheduler is set. A
    LocalCluster that started multiprocessing's resource tracker stops it again on closing
    (`_stop_resource_tracker`); one that found it running leaves it. So nothing that
    multiprocessing tracks (a process, queue, lock or shared memory made with its spawn
    context inside the `with`) may outlive the `with`: the tracker would clean it up."""
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS", "")
    if not address and workers <= 0:
        yield None
        return
    from distributed import Client, LocalCluster

    if address:
        with Client(address) as client:  # type: ignore[no-untyped-call]
            yield client
        return
    import dask

    extra: dict[str, Any] = {}
    if processes:  # the nanny sets these before the worker imports numpy
        extra["env"] = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    # the allocator reads its variables when a process starts: before the nanny spawns it;
    # the nanny hands the worker the configuration in force when it starts
    spawn_env = {f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_MALLOC.items()}
    method = worker_start()
    start = {"distributed.worker.multiprocessing-method": method}
    tracker_was_running = _resource_tracker_running()
    try:
        with (
            dask.config.set({**spawn_env, **start, **WORKER_CONFIG}),
            LocalCluster(  # type: ignore[no-untyped-call]
                n_workers=workers,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=":0",
                **extra,
            ) as cluster,
            Client(cluster) as client,  # type: ignore[no-untyped-call]
        ):
            if processes and method != "spawn":  # forked from this process or a server
                client.run(worker_malloc)
            yield client
    finally:
        if not tracker_was_running and _resource_tracker_running():
            _stop_resource_tracker()


def _single_thread(fn: Callable[..., Any], *args: Any) -> Any:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return fn(*args)


def _episode_task(
    world: World,
    specs: tuple[EpisodeSpec, ...],
    settings: ClosedLoopSettings,
) -> list[EpisodeResult]:
    idx = sorted({s.member_index for s in specs})
    members = {i: world.member(i) for i in idx}
    truths = {i: world.truth(i) for i in idx}
    n = max(idx) + 1
    return list(
        run_episodes(
            specs,
            [members.get(i) for i in range(n)],
            [truths.get(i) for i in range(n)],  # type: ignore[misc]
            world.walk_batch(settings.budget),
            settings.reward,
            settings.budget,
            settings.seed,
            settings.strategies,
            settings.threshold,
        )
    )


def _dataset_task(
    world: World, member_index: int, seed: int, settings: ClosedLoopSettings
) -> pd.DataFrame:
    n_blocks = max(settings.dataset_sizes) + settings.dataset_deployed
    return dataset_size_episode(
        member_index,
        seed,
        world.member(member_index),
        world.truth(member_index),
        world.walk_batch(n_blocks),
        settings.dataset_sizes,
        settings.dataset_deployed,
        settings.seed,
        settings.strategies.thesis_opi,
    )


def _map(client: Any, fn: Callable[..., Any], calls: list[tuple[Any, ...]]) -> list[Any]:
    """fn(*call) for every call, on the client's workers or in process, in call order."""
    if client is None:
        return [_single_thread(fn, *c) for c in calls]
    futures = [client.submit(_single_thread, fn, *c, pure=False) for c in calls]
    return list(client.gather(futures))


def run_study(
    world: World,
    strategies: Sequence[str],
    settings: ClosedLoopSettings,
    client: Any = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(episodes, traces) of every participant x seed x strategy, sorted (module docstring)."""
    unknown = [s for s in strategies if s not in STRATEGIES]
    if unknown:
        raise ValueError(f"unknown strategies {unknown}; known: {', '.join(STRATEGIES)}")
    pairs = [(m, s) for m in range(settings.participants) for s in range(settings.seeds)]
    # at most `chunk` episodes per task, and enough tasks to keep every worker busy (the
    # grouping never changes the numbers: each episode has its own streams)
    size = max(1, min(settings.chunk, -(-len(pairs) // (2 * max(settings.workers, 1)))))
    calls = [
        (
            world,
            tuple(EpisodeSpec(m, s, name) for m, s in pairs[i : i + size] for name in strategies),
            settings,
        )
        for i in range(0, len(pairs), size)
    ]
    results = [r for part in _map(client, _episode_task, calls) for r in part]
    return episode_tables(results)


def run_dataset_size(
    world: World, settings: ClosedLoopSettings, client: Any = None
) -> pd.DataFrame:
    """Rows (member, seed, K) of the dataset-size study, sorted."""
    calls = [
        (world, m, s, settings)
        for m in range(settings.participants)
        for s in range(settings.dataset_seeds)
    ]
    frames: list[pd.DataFrame] = _map(client, _dataset_task, calls)
    return (
        pd.concat(frames, ignore_index=True)
        .sort_values(["member", "seed", "K"])
        .reset_index(drop=True)
    )


def _optima_chunk(members: Sequence[Any], reward: RewardConfig) -> pd.DataFrame:
    from elsa_hitl.sim.truth import optima_table

    return optima_table(list(members), reward)


def compute_optima(
    members: Sequence[Any], reward: RewardConfig, client: Any = None, workers: int = 2
) -> pd.DataFrame:
    """The optima table of a cohort (`sim.truth.optima_table`: one batched search per chunk of
    members, the chunks in parallel), in member order."""
    n = max(1, min(len(members), 2 * max(workers, 1)))
    size = -(-len(members) // n)
    calls = [(list(members[i : i + size]), reward) for i in range(0, len(members), size)]
    frames: list[pd.DataFrame] = _map(client, _optima_chunk, calls)
    return pd.concat(frames, ignore_index=True)
