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
    train_locked,
    trainable,
    transition_set,
)
from elsa_hitl.learn.opi import SolverError
from elsa_hitl.sim.protocol import ProtocolConfig, random_schedule

FloatArray = NDArray[np.float64]

LABELS = {
    "thesis_opi": "the thesis OPI",
    "iterated_opi": "iterated OPI",
    "gp_bo": "GP-BO",
    "cma_es": "CMA-ES",
    "random_search": "random search",
    "clinician_default": "the clinician default",
    "oracle": "the oracle",
}
"""Names of the strategies in sentences."""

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

    @property
    def j_star(self) -> float:
        """J(p*)."""
        ...

    @property
    def j_min(self) -> float:
        """The smallest J over the box."""
        ...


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


def values_at(truth: Truth, *points: ArrayLike) -> list[FloatArray]:
    """J at several point sets (each (m_i, 3)) in one truth call on their unique rows."""
    arrays = [np.asarray(p, float).reshape(-1, 3) for p in points]
    allp = np.vstack(arrays) if arrays else np.empty((0, 3))
    if len(allp) == 0:
        return [np.empty(0) for _ in arrays]
    uniq, inverse = np.unique(allp, axis=0, return_inverse=True)
    vals = np.asarray(truth.value(uniq), float)[np.ravel(inverse)]
    return np.split(vals, np.cumsum([len(a) for a in arrays])[:-1])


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
    before, after = values_at(
        truth, np.vstack([a for a, _ in steps]), np.vstack([b for _, b in steps])
    )
    return int(np.sum(after > before)), len(steps)


def regret_of(truth: Truth, values: ArrayLike) -> FloatArray:
    """Normalised regret (J* - J) / (J* - J_min) of J values, clipped to [0, 1]."""
    span = truth.j_star - truth.j_min
    v = np.asarray(values, float)
    if span <= 0:
        return np.zeros(v.shape)
    return np.asarray(np.clip((truth.j_star - v) / span, 0.0, 1.0), dtype=float)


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
    each with its own streams, so results do not depend on how episodes are grouped; then
    score them on the truth, one batched truth call per member.

    members[i], truths[i] belong to member index i of the specs."""
    settings = settings or StrategySettings()
    strategies: list[Strategy] = []
    for sp in specs:
        key = (sp.member_index, sp.seed, STRATEGIES.index(sp.strategy))
        strategies.append(
            make_strategy(
                sp.strategy,
                stream(root_seed, STRATEGY_STREAM, *key),
                reward,
                truths[sp.member_index].p_star if sp.strategy == "oracle" else None,
                settings,
            )
        )
    n = len(specs)
    walked = np.empty((n, budget, 3))
    recommended = np.empty((n, budget, 3))
    previous = np.full((n, 3), np.nan)
    active = [e for e, st in enumerate(strategies) if st.observes]
    for b in range(budget):
        for e, st in enumerate(strategies):
            walked[e, b] = st.propose()
        if active:
            blocks = walk_batch(
                [members[specs[e].member_index] for e in active],
                walked[active, b],
                [
                    stream(root_seed, ENV_STREAM, specs[e].member_index, specs[e].seed, b)
                    for e in active
                ],
                previous[active],
                b,
            )
            for e, block in zip(active, blocks, strict=True):
                strategies[e].observe(block)
            previous[active] = walked[active, b]
        for e, st in enumerate(strategies):
            recommended[e, b] = st.recommend()
    results: dict[int, EpisodeResult] = {}
    for m in sorted({sp.member_index for sp in specs}):
        mine = [e for e, sp in enumerate(specs) if sp.member_index == m]
        truth = truths[m]
        sets: list[ArrayLike] = []
        for e in mine:
            st = strategies[e]
            steps = st.greedy_steps if isinstance(st, OPIStrategy) else []
            sets += [recommended[e], walked[e]]
            sets += [np.vstack([a for a, _ in steps]) if steps else np.empty((0, 3))]
            sets += [np.vstack([c for _, c in steps]) if steps else np.empty((0, 3))]
        vals = values_at(truth, *sets)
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
            )
    return [results[e] for e in range(n)]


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
    walk_chunk: int = 50,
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
    # the protocol does not depend on what is measured: walk it in batches (each block from
    # its own stream, so batching does not change a block)
    blocks: list[MeasuredBlock] = []
    previous = np.vstack([np.full((1, 3), np.nan), schedule[:-1]])
    for first in range(0, n_max, walk_chunk):
        idx = np.arange(first, min(first + walk_chunk, n_max), dtype=np.int64)
        envs = [stream(root_seed, ENV_STREAM, member_index, seed, int(b)) for b in idx]
        blocks += list(walk_batch([member] * len(idx), schedule[idx], envs, previous[idx], idx))
    bounds = settings.config.bounds

    def greedy(model: Any, block: MeasuredBlock) -> FloatArray:
        p = np.asarray(block.parameters, float)
        s = np.asarray(block.states, float)
        return p.copy() if len(s) == 0 else bounds.clip_update(p, model.recommend(s.mean(0), p))

    sizes_sorted = sorted(int(k) for k in sizes)
    models: dict[int, Any] = {}
    for K in sizes_sorted:
        try:
            data = trainable(transition_set(blocks[:K]))
            if len(data.pairs) == 0:
                raise ValueError("no trainable transition")
            models[K] = train_locked(data, settings.config)
        except (ValueError, SolverError, np.linalg.LinAlgError):
            continue
    ok = [K for K in sizes_sorted if K in models]
    # offline: the greedy update from every training block with valid cycles
    offline = {
        K: [
            (np.asarray(b.parameters, float), greedy(models[K], b))
            for b in blocks[:K]
            if len(b.states)
        ]
        for K in ok
    }
    # deployed: greedy from the last training block, all K in lockstep (one batched walk)
    last = {K: blocks[K - 1] for K in ok}
    deployed_steps: dict[int, list[tuple[FloatArray, FloatArray]]] = {K: [] for K in ok}
    for j in range(deployed):
        if not ok:
            break
        origin = np.vstack([np.asarray(last[K].parameters, float) for K in ok])
        nxt = np.vstack([greedy(models[K], last[K]) for K in ok])
        walked = walk_batch(
            [member] * len(ok),
            nxt,
            [stream(root_seed, DEPLOY_STREAM, member_index, seed, K, j) for K in ok],
            origin,
            np.array([K + j for K in ok], dtype=np.int64),  # right after its K training blocks
        )
        for i, K in enumerate(ok):
            deployed_steps[K].append((origin[i], nxt[i]))
            last[K] = walked[i]
    final = {K: greedy(models[K], last[K]) for K in ok}
    sets: list[ArrayLike] = []
    for K in ok:
        for steps in (offline[K], deployed_steps[K]):
            sets += [np.vstack([a for a, _ in steps]) if steps else np.empty((0, 3))]
            sets += [np.vstack([c for _, c in steps]) if steps else np.empty((0, 3))]
        sets.append(final[K][None, :])
    vals = values_at(truth, *sets)
    rows = []
    for K in sizes_sorted:
        row: dict[str, Any] = {"member": member_index, "seed": seed, "K": K}
        if K not in models:
            row.update(
                final_regret=np.nan, deployed_share=np.nan, offline_share=np.nan, failed=True
            )
        else:
            i = ok.index(K)
            ob, oa, db, da, fv = vals[5 * i : 5 * i + 5]
            row.update(
                final_regret=float(regret_of(truth, fv)[0]),
                deployed_share=float(np.mean(da > db)) if len(da) else np.nan,
                offline_share=float(np.mean(oa > ob)) if len(oa) else np.nan,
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
    columns = ["strategy", "reference", "metric", "n", "median_difference", "statistic", "p_value"]
    return pd.DataFrame(rows, columns=columns)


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


def learning_curve(
    results: pd.DataFrame, level: float = 0.9, n_boot: int = 2000, seed: int = 0
) -> pd.DataFrame:
    """Per K of the dataset-size study, over participants (seed means): mean, median and
    bootstrap interval of the final regret and of the deployed and offline one-step shares,
    and the number of failed training runs."""
    rows = []
    for K in sorted(int(k) for k in results["K"].unique()):
        part = results[results["K"] == K]
        row: dict[str, Any] = {"K": K, "participants": part["member"].nunique()}
        for metric in ("final_regret", "deployed_share", "offline_share"):
            v = part.groupby("member")[metric].mean().to_numpy(float)
            finite = v[np.isfinite(v)]
            lo, hi = bootstrap_interval(v, level, n_boot, seed)
            row[f"{metric}_mean"] = float(finite.mean()) if finite.size else float("nan")
            row[f"{metric}_median"] = float(np.median(finite)) if finite.size else float("nan")
            row[f"{metric}_lo"], row[f"{metric}_hi"] = lo, hi
        row["failed"] = int(part["failed"].sum())
        rows.append(row)
    return pd.DataFrame(rows)


def headline(summary: pd.DataFrame, tests: pd.DataFrame, budget: int) -> str:
    """One plain sentence on the headline numbers: the best learning strategy by median final
    regret, the thesis OPI's median final regret, and whether the difference to GP-BO is
    significant (paired Wilcoxon, 5 %). Generated from the numbers, good or bad."""
    med = {
        str(n): float(v)
        for n, v in zip(summary["strategy"], summary["final_regret_median"], strict=True)
    }
    learners = [n for n in med if n not in ("oracle", "clinician_default")]
    if not learners:
        return "No learning strategy was run."
    best = min(learners, key=lambda n: med[n])

    def pct(name: str) -> str:
        return f"{100 * med[name]:.0f} %"

    parts = [
        f"After {budget} blocks, {LABELS.get(best, best)} leaves the median participant "
        f"{pct(best)} of J's range below their true optimum"
    ]
    if "thesis_opi" in med and best != "thesis_opi":
        t = tests[(tests["strategy"] == "thesis_opi") & (tests["metric"] == "final_regret")]
        sig = (
            f" (paired Wilcoxon against GP-BO p = {float(t['p_value'].to_numpy(float)[0]):.2g})"
            if len(t)
            else ""
        )
        parts.append(f"the thesis OPI leaves {pct('thesis_opi')}{sig}")
    if "clinician_default" in med:
        beaten = med["clinician_default"] <= med[best]
        note = " (no learning strategy does better)" if beaten else ""
        parts.append(f"the untuned mid-box default {pct('clinician_default')}{note}")
    return "; ".join(parts) + "."
