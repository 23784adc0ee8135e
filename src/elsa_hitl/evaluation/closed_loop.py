"""Closed-loop episodes of a tuning strategy on a virtual participant, scored on the truth.

An episode is one (participant, seed, strategy): `budget` blocks, each proposed by the
strategy, walked in the block environment and observed; after every block the strategy's
current recommendation is scored by the truth oracle. Randomness (design: same noise for
every strategy) comes from numpy SeedSequences keyed by integers only:

- the environment's noise of block b: SeedSequence(root, spawn_key=(0, member, seed, b)),
  the same for every strategy (common random numbers: paired comparisons);
- the strategy's own draws: SeedSequence(root, spawn_key=(1, member, seed, strategy index));
- the dataset-size study: (2, member, seed) for its protocol, (3, member, seed, K, j) for the
  environment of deployed block j after training on K blocks.

Metrics per episode (`EpisodeResult`): normalised regret of the recommendation after every
block; blocks until it is <= `threshold`; final regret; cumulative regret of the blocks
actually walked (what the user lives through); for OPI strategies the share of greedy
one-step updates that improved the true J. `summarise` aggregates over participants (seeds
averaged within a participant first): mean, median, 90 % percentile-bootstrap interval of the
mean; `wilcoxon_against` pairs participants against a reference strategy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.evaluation.strategies import (
    STRATEGIES,
    MeasuredBlock,
    Strategy,
    StrategySettings,
    make_strategy,
)
from elsa_hitl.evaluation.strategies.opi import (
    OPIStrategy,
    OPIStrategySettings,
    trainable,
    transition_set,
)
from elsa_hitl.learn.opi import SolverError, train
from elsa_hitl.sim.protocol import ProtocolConfig, random_schedule

FloatArray = NDArray[np.float64]

ENV_STREAM, STRATEGY_STREAM, DATASET_STREAM, DEPLOY_STREAM = 0, 1, 2, 3
"""First spawn-key entry of each family of random streams."""


class Truth(Protocol):
    """What the scoring needs from a participant's truth oracle (evaluation code only)."""

    @property
    def p_star(self) -> FloatArray:
        """The true optimum, shape (3,)."""
        ...

    def value(self, p: ArrayLike) -> FloatArray:
        """Noise-free J at parameters (m, 3) -> (m,)."""
        ...

    def regret(self, p: ArrayLike) -> FloatArray:
        """Normalised regret (J* - J(p)) / (J* - J_min) in [0, 1], (m, 3) -> (m,)."""
        ...


WalkBatch = Callable[
    [Sequence[Any], FloatArray, Sequence[np.random.Generator], Sequence[Any]],
    Sequence[MeasuredBlock],
]
"""walk_batch(members, parameters (m, 3), rngs, previous blocks or None) -> m blocks."""


def stream(root: int, *key: int) -> np.random.Generator:
    """The generator of one random stream (see the module docstring)."""
    return np.random.default_rng(np.random.SeedSequence(root, spawn_key=tuple(int(k) for k in key)))


# --------------------------------------------------------------------------- metrics


def blocks_to_threshold(trace: ArrayLike, threshold: float = 0.05) -> float:
    """Blocks walked until the recommendation's regret is <= threshold (1-based: the trace's
    entry b follows block b + 1); NaN when never reached."""
    r = np.asarray(trace, float)
    hit = np.flatnonzero(r <= threshold)
    return float(hit[0] + 1) if hit.size else float("nan")


def one_step_share(truth: Truth, steps: Sequence[tuple[FloatArray, FloatArray]]) -> tuple[int, int]:
    """(improving, total): greedy steps p_k -> p_{k+1} with J(p_{k+1}) > J(p_k)."""
    if not steps:
        return 0, 0
    before = truth.value(np.vstack([a for a, _ in steps]))
    after = truth.value(np.vstack([b for _, b in steps]))
    return int(np.sum(after > before)), len(steps)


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
    extra: dict[str, float] = field(default_factory=dict)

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
    each with its own streams: the results do not depend on how episodes are grouped.

    members[i], truths[i] belong to member index i of the specs."""
    settings = settings or StrategySettings()
    strategies: list[Strategy] = []
    for sp in specs:
        rng = stream(
            root_seed, STRATEGY_STREAM, sp.member_index, sp.seed, STRATEGIES.index(sp.strategy)
        )
        strategies.append(
            make_strategy(sp.strategy, rng, reward, truths[sp.member_index].p_star, settings)
        )
    n = len(specs)
    walked = np.empty((n, budget, 3))
    recommended = np.empty((n, budget, 3))
    previous: list[Any] = [None] * n
    for b in range(budget):
        for e, st in enumerate(strategies):
            walked[e, b] = st.propose()
        active = [e for e, st in enumerate(strategies) if st.observes]
        if active:
            blocks = walk_batch(
                [members[specs[e].member_index] for e in active],
                walked[active, b],
                [
                    stream(root_seed, ENV_STREAM, specs[e].member_index, specs[e].seed, b)
                    for e in active
                ],
                [previous[e] for e in active],
            )
            for e, block in zip(active, blocks, strict=True):
                strategies[e].observe(block)
                previous[e] = block
        for e, st in enumerate(strategies):
            recommended[e, b] = st.recommend()
    results = []
    for e, (sp, st) in enumerate(zip(specs, strategies, strict=True)):
        truth = truths[sp.member_index]
        improved = total = failures = 0
        if isinstance(st, OPIStrategy):
            improved, total = one_step_share(truth, st.greedy_steps)
            failures = st.failures
        results.append(
            EpisodeResult(
                member=sp.member_index,
                seed=sp.seed,
                strategy=sp.strategy,
                walked=walked[e],
                recommended=recommended[e],
                regret=np.asarray(truth.regret(recommended[e]), float),
                walked_regret=np.asarray(truth.regret(walked[e]), float),
                threshold=threshold,
                one_step_improved=improved,
                one_step_total=total,
                failures=failures,
            )
        )
    return results


def episode_tables(results: Sequence[EpisodeResult]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(episodes, traces), sorted by member, seed, strategy (and block)."""
    order = sorted(results, key=lambda r: (r.member, r.seed, STRATEGIES.index(r.strategy)))
    episodes = pd.DataFrame([r.summary() for r in order])
    traces = pd.concat([r.trace() for r in order], ignore_index=True)
    return episodes, traces


# --------------------------------------------------------------------------- dataset size


def dataset_size_episode(
    member_index: int,
    seed: int,
    member: Any,
    truth: Truth,
    walk_batch: WalkBatch,
    sizes: Sequence[int],
    deployed: int,
    root_seed: int,
    settings: OPIStrategySettings | None = None,
) -> pd.DataFrame:
    """Thesis OPI trained offline on the first K blocks of one random protocol walk (nested,
    so the curve over K is paired), then deployed greedily for `deployed` blocks.

    Rows per K: final regret of the recommendation after the deployed blocks, the share of
    deployed greedy steps that improved J, the offline share (greedy update from each
    training block's mean state at its parameters improves J), training failures."""
    settings = settings or OPIStrategySettings()
    n_max = int(max(sizes))
    start = tuple(float(x) for x in (0.25, 7.0, 35.0))
    schedule = random_schedule(
        ProtocolConfig(n_blocks=max(n_max, 2), initial=start),  # type: ignore[arg-type]
        stream(root_seed, DATASET_STREAM, member_index, seed),
    )[:n_max]
    blocks: list[MeasuredBlock] = []
    previous: Any = None
    for b in range(n_max):
        env = stream(root_seed, ENV_STREAM, member_index, seed, b)
        previous = walk_batch([member], schedule[b : b + 1], [env], [previous])[0]
        blocks.append(previous)
    rows = []
    for K in sorted(int(k) for k in sizes):
        row: dict[str, Any] = {"member": member_index, "seed": seed, "K": K}
        try:
            data = trainable(transition_set(blocks[:K]))
            if len(data.pairs) == 0:
                raise ValueError("no trainable transition")
            model = train(data, settings.config)
        except (ValueError, SolverError, np.linalg.LinAlgError):
            row.update(
                final_regret=np.nan, deployed_share=np.nan, offline_share=np.nan, failed=True
            )
            rows.append(row)
            continue
        # offline: greedy update from every training block
        starts, ends = [], []
        for blk in blocks[:K]:
            s = np.asarray(blk.states, float)
            if len(s):
                p = np.asarray(blk.parameters, float)
                starts.append(p)
                ends.append(settings.config.bounds.clip_update(p, model.recommend(s.mean(0), p)))
        off_imp, off_tot = one_step_share(truth, list(zip(starts, ends, strict=True)))
        # deployed: greedy from the last training block
        last = blocks[K - 1]
        steps = []
        for j in range(deployed):
            p = np.asarray(last.parameters, float)
            s = np.asarray(last.states, float)
            nxt = (
                p
                if len(s) == 0
                else settings.config.bounds.clip_update(p, model.recommend(s.mean(0), p))
            )
            steps.append((p, nxt))
            env = stream(root_seed, DEPLOY_STREAM, member_index, seed, K, j)
            last = walk_batch([member], nxt[None, :], [env], [last])[0]
        p = np.asarray(last.parameters, float)
        s = np.asarray(last.states, float)
        final = (
            p
            if len(s) == 0
            else settings.config.bounds.clip_update(p, model.recommend(s.mean(0), p))
        )
        dep_imp, dep_tot = one_step_share(truth, steps)
        row.update(
            final_regret=float(truth.regret(final[None, :])[0]),
            deployed_share=dep_imp / dep_tot if dep_tot else np.nan,
            offline_share=off_imp / off_tot if off_tot else np.nan,
            failed=False,
        )
        rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- aggregation


def bootstrap_interval(
    x: ArrayLike, level: float = 0.9, n_boot: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile-bootstrap interval of the mean of x (NaN ignored) at `level`."""
    v = np.asarray(x, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    if v.size == 1:
        return float(v[0]), float(v[0])
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    tail = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [tail, 1.0 - tail])
    return float(lo), float(hi)


def per_participant(episodes: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Participants x strategies table of a metric, averaged over seeds first."""
    return episodes.pivot_table(index="member", columns="strategy", values=metric, aggfunc="mean")


def wilcoxon_against(
    episodes: pd.DataFrame, metric: str = "final_regret", reference: str = "gp_bo"
) -> pd.DataFrame:
    """Paired two-sided Wilcoxon signed-rank test of every strategy against `reference`
    over participants (seed means). p = 1 when all paired differences are zero."""
    table = per_participant(episodes, metric)
    rows = []
    for name in [s for s in STRATEGIES if s in table.columns and s != reference]:
        if reference not in table.columns:
            break
        pair = table[[name, reference]].dropna()
        d = (pair[name] - pair[reference]).to_numpy(float)
        if len(d) == 0 or np.allclose(d, 0.0):
            stat, p = 0.0, 1.0
        else:
            res = stats.wilcoxon(pair[name].to_numpy(float), pair[reference].to_numpy(float))
            stat, p = float(res.statistic), float(res.pvalue)
        rows.append(
            {
                "strategy": name,
                "reference": reference,
                "metric": metric,
                "n": len(d),
                "median_difference": float(np.median(d)) if len(d) else float("nan"),
                "statistic": stat,
                "p_value": p,
            }
        )
    return pd.DataFrame(rows)


def summarise(
    episodes: pd.DataFrame, level: float = 0.9, n_boot: int = 2000, seed: int = 0
) -> pd.DataFrame:
    """Per strategy, over participants (seed means): mean, median and bootstrap interval of
    final regret, cumulative regret, blocks to threshold (reached episodes only) and the
    one-step improvement share; the share of episodes that reached the threshold."""
    rows = []
    for name in [s for s in STRATEGIES if s in set(episodes["strategy"])]:
        ep = episodes[episodes["strategy"] == name]
        row: dict[str, Any] = {
            "strategy": name,
            "participants": ep["member"].nunique(),
            "episodes": len(ep),
        }
        for metric in (
            "final_regret",
            "cumulative_regret",
            "blocks_to_threshold",
            "one_step_share",
        ):
            v = ep.groupby("member")[metric].mean().to_numpy(float)
            lo, hi = bootstrap_interval(v, level, n_boot, seed)
            finite = v[np.isfinite(v)]
            row[f"{metric}_mean"] = float(finite.mean()) if finite.size else float("nan")
            row[f"{metric}_median"] = float(np.median(finite)) if finite.size else float("nan")
            row[f"{metric}_lo"], row[f"{metric}_hi"] = lo, hi
        row["reached_share"] = float(ep["reached_threshold"].mean())
        rows.append(row)
    return pd.DataFrame(rows)
