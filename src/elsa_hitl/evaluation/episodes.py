"""Closed-loop episodes of tuning strategies run in lockstep, scored on the truth.

An episode is one (participant, seed, strategy): `budget` blocks, each proposed by the
strategy, walked in the block environment and observed; after every block the strategy's
current recommendation is scored by the truth oracle. Random streams are keyed by integers
only (`stream`; the families are listed in the `closed_loop` docstring).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.evaluation.metrics import (
    FloatArray,
    Truth,
    blocks_to_threshold,
    regret_of,
    values_at,
)
from elsa_hitl.evaluation.strategies import (
    OPI_STRATEGIES,
    STRATEGIES,
    MeasuredBlock,
    Strategy,
    StrategySettings,
    make_strategy,
)
from elsa_hitl.evaluation.strategies.opi import OPIStrategy

ENV_STREAM, STRATEGY_STREAM, DATASET_STREAM, DEPLOY_STREAM, PROTOCOL_STREAM = 0, 1, 2, 3, 4
"""First spawn-key entry of each family of random streams."""

WalkBatch = Callable[
    [
        Sequence[Any],
        FloatArray,
        Sequence[np.random.Generator],
        FloatArray,
        "int | NDArray[np.int64]",
    ],
    Sequence[MeasuredBlock],
]
"""walk_batch(members, parameters (m, 3), rngs, previous (m, 3), block) -> m blocks: previous
holds the parameters of each one's preceding block (a NaN row: none, no carry-over); block is
the position in the session (the environment's fatigue drift), one for all or one per block."""


def stream(root: int, *key: int) -> np.random.Generator:
    """The generator of one random stream (see the `closed_loop` module docstring)."""
    return np.random.default_rng(np.random.SeedSequence(root, spawn_key=tuple(int(k) for k in key)))


@dataclass(frozen=True)
class EpisodeResult:
    """One closed-loop episode, scored on the truth."""

    member: int
    seed: int
    strategy: str
    walked: FloatArray
    """Parameters of every walked block, (budget, 3)."""
    recommended: FloatArray
    """Recommendation after every block, (budget, 3)."""
    regret: FloatArray
    """Normalised regret of the recommendation after every block, (budget,)."""
    walked_regret: FloatArray
    """Normalised regret of every walked block, (budget,)."""
    threshold: float = 0.05
    one_step_improved: int = 0
    one_step_total: int = 0
    failures: int = 0
    """Strategy-internal failures (OPI training runs without a usable model)."""
    curvature: float = float("nan")
    """OPI strategies: lambda_min of S_aa of the first trained model (normalised units);
    NaN for the others or when no training succeeded."""

    @property
    def final_regret(self) -> float:
        return float(self.regret[-1])

    @property
    def cumulative_regret(self) -> float:
        return float(np.sum(self.walked_regret))

    @property
    def blocks_to_threshold(self) -> float:
        return blocks_to_threshold(self.regret, self.threshold)

    def summary(self) -> dict[str, Any]:
        """One flat row (episodes table)."""
        share = (
            self.one_step_improved / self.one_step_total if self.one_step_total else float("nan")
        )
        return {
            "member": self.member,
            "seed": self.seed,
            "strategy": self.strategy,
            "final_regret": self.final_regret,
            "blocks_to_threshold": self.blocks_to_threshold,
            "reached_threshold": bool(np.isfinite(self.blocks_to_threshold)),
            "cumulative_regret": self.cumulative_regret,
            "mean_walked_regret": float(np.mean(self.walked_regret)),
            "one_step_improved": self.one_step_improved,
            "one_step_total": self.one_step_total,
            "one_step_share": share,
            "failures": self.failures,
            "curvature_min": self.curvature,
        }

    def trace(self) -> pd.DataFrame:
        """One row per block (traces table)."""
        n = len(self.regret)
        out = pd.DataFrame(
            {
                "member": self.member,
                "seed": self.seed,
                "strategy": self.strategy,
                "block": np.arange(1, n + 1),
                "regret": self.regret,
                "walked_regret": self.walked_regret,
            }
        )
        for i, name in enumerate(TUNED_PARAMETERS):
            out[f"walked_{name}"] = self.walked[:, i]
            out[f"recommended_{name}"] = self.recommended[:, i]
        return out


# --------------------------------------------------------------------------- episodes


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to run: who, which seed, which strategy."""

    member_index: int
    seed: int
    strategy: str


def run_episodes(
    specs: Sequence[EpisodeSpec],
    members: Sequence[Any],
    truths: Sequence[Truth],
    walk_batch: WalkBatch,
    reward: object,
    budget: int,
    root_seed: int,
    settings: StrategySettings | None = None,
    threshold: float = 0.05,
) -> list[EpisodeResult]:
    """Run episodes in lockstep (one batched walk per block over all episodes that observe),
    each with its own streams, so results do not depend on how episodes are grouped; then
    score them on the truth, one batched truth call per member.

    members[i], truths[i] belong to member index i of the specs."""
    settings = settings or StrategySettings()
    strategies = _make_strategies(specs, truths, reward, root_seed, settings)
    walked, recommended = _run_lockstep(specs, members, strategies, walk_batch, budget, root_seed)
    results: dict[int, EpisodeResult] = {}
    for m in sorted({sp.member_index for sp in specs}):
        mine = [e for e, sp in enumerate(specs) if sp.member_index == m]
        results.update(
            _score_member(mine, specs, truths[m], strategies, walked, recommended, threshold)
        )
    return [results[e] for e in range(len(specs))]


def strategy_stream(
    root_seed: int, spec: EpisodeSpec, settings: StrategySettings
) -> np.random.Generator:
    """The generator an episode's strategy draws from: its own stream (STRATEGY_STREAM,
    member, seed, strategy index), or, with `settings.shared_protocol`, for an OPI strategy
    (whose only draws are its exploration schedule) the protocol stream (PROTOCOL_STREAM,
    member, seed) that every OPI strategy of the same (member, seed) shares."""
    if settings.shared_protocol and spec.strategy in OPI_STRATEGIES:
        return stream(root_seed, PROTOCOL_STREAM, spec.member_index, spec.seed)
    key = (spec.member_index, spec.seed, STRATEGIES.index(spec.strategy))
    return stream(root_seed, STRATEGY_STREAM, *key)


def _make_strategies(
    specs: Sequence[EpisodeSpec],
    truths: Sequence[Truth],
    reward: object,
    root_seed: int,
    settings: StrategySettings,
) -> list[Strategy]:
    """One strategy per episode, each on its stream (`strategy_stream`; the oracle is told
    p*)."""
    strategies: list[Strategy] = []
    for sp in specs:
        strategies.append(
            make_strategy(
                sp.strategy,
                strategy_stream(root_seed, sp, settings),
                reward,
                truths[sp.member_index].p_star if sp.strategy == "oracle" else None,
                settings,
            )
        )
    return strategies


def _run_lockstep(
    specs: Sequence[EpisodeSpec],
    members: Sequence[Any],
    strategies: Sequence[Strategy],
    walk_batch: WalkBatch,
    budget: int,
    root_seed: int,
) -> tuple[FloatArray, FloatArray]:
    """(walked, recommended), each (episodes, budget, 3): every block proposed by every
    strategy, walked in one batch over the episodes that observe, then recommended.

    Episodes of one (member, seed) that propose the same parameters after the same previous
    block walk the same block (the same environment stream, the same inputs: see
    `_distinct_walks`); it is walked once and every one of them observes it."""
    n = len(specs)
    walked = np.empty((n, budget, 3))
    recommended = np.empty((n, budget, 3))
    previous = np.full((n, 3), np.nan)
    active = [e for e, st in enumerate(strategies) if st.observes]
    for b in range(budget):
        for e, st in enumerate(strategies):
            walked[e, b] = st.propose()
        if active:
            first, of = _distinct_walks(specs, active, walked[:, b], previous)
            blocks = walk_batch(
                [members[specs[e].member_index] for e in first],
                walked[first, b],
                [
                    stream(root_seed, ENV_STREAM, specs[e].member_index, specs[e].seed, b)
                    for e in first
                ],
                previous[first],
                b,
            )
            for e, j in zip(active, of, strict=True):
                strategies[e].observe(blocks[j])
            previous[active] = walked[active, b]
        for e, st in enumerate(strategies):
            recommended[e, b] = st.recommend()
    return walked, recommended


def _distinct_walks(
    specs: Sequence[EpisodeSpec],
    active: Sequence[int],
    proposed: FloatArray,
    previous: FloatArray,
) -> tuple[list[int], list[int]]:
    """(first, of): the episodes among `active` whose block this step is walked (the first of
    each group with the same member, seed, proposed parameters (episodes, 3) and previous
    parameters, compared bit for bit, NaN rows equal), and for every active episode the
    position in `first` of the block it observes. A block is a function of those inputs
    alone (its environment stream is keyed by member, seed and block; batching never changes
    a block), so the groups' blocks are identical."""
    first: list[int] = []
    of: list[int] = []
    seen: dict[tuple[int, int, bytes, bytes], int] = {}
    for e in active:
        key = (
            specs[e].member_index,
            specs[e].seed,
            np.ascontiguousarray(proposed[e]).tobytes(),
            np.ascontiguousarray(previous[e]).tobytes(),
        )
        if key not in seen:
            seen[key] = len(first)
            first.append(e)
        of.append(seen[key])
    return first, of


def _score_member(
    mine: Sequence[int],
    specs: Sequence[EpisodeSpec],
    truth: Truth,
    strategies: Sequence[Strategy],
    walked: FloatArray,
    recommended: FloatArray,
    threshold: float,
) -> dict[int, EpisodeResult]:
    """The results of one member's episodes (indices `mine`), in one batched truth call."""
    sets: list[ArrayLike] = []
    for e in mine:
        st = strategies[e]
        steps = st.greedy_steps if isinstance(st, OPIStrategy) else []
        sets += [recommended[e], walked[e]]
        sets += [np.vstack([a for a, _ in steps]) if steps else np.empty((0, 3))]
        sets += [np.vstack([c for _, c in steps]) if steps else np.empty((0, 3))]
    vals = values_at(truth, *sets)
    results: dict[int, EpisodeResult] = {}
    for i, e in enumerate(mine):
        rec, wal, before, after = vals[4 * i : 4 * i + 4]
        st = strategies[e]
        results[e] = EpisodeResult(
            member=specs[e].member_index,
            seed=specs[e].seed,
            strategy=specs[e].strategy,
            walked=walked[e],
            recommended=recommended[e],
            regret=regret_of(truth, rec),
            walked_regret=regret_of(truth, wal),
            threshold=threshold,
            one_step_improved=int(np.sum(after > before)),
            one_step_total=len(after),
            failures=st.failures if isinstance(st, OPIStrategy) else 0,
            curvature=st.curvatures[0]
            if isinstance(st, OPIStrategy) and st.curvatures
            else float("nan"),
        )
    return results


def episode_tables(results: Sequence[EpisodeResult]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(episodes, traces), sorted by member, seed, strategy (and block)."""
    order = sorted(results, key=lambda r: (r.member, r.seed, STRATEGIES.index(r.strategy)))
    episodes = pd.DataFrame([r.summary() for r in order])
    traces = pd.concat([r.trace() for r in order], ignore_index=True)
    return episodes, traces
