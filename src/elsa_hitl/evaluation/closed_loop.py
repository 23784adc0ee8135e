"""Closed-loop episodes of a tuning strategy on a virtual participant, scored on the truth.

An episode is one (participant, seed, strategy): `budget` blocks, each proposed by the
strategy, walked in the block environment and observed; after every block the strategy's
current recommendation is scored by the truth oracle. Randomness (design: same noise for
every strategy) comes from numpy SeedSequences keyed by integers only:

- the environment's noise of block b: SeedSequence(root, spawn_key=(0, member, seed, b)),
  the same for every strategy (common random numbers: paired comparisons);
- the strategy's own draws: SeedSequence(root, spawn_key=(1, member, seed, strategy index));
  with `StrategySettings.shared_protocol` (the deployment study) the OPI strategies instead
  draw their exploration protocol from (4, member, seed), the same for all of them, so they
  learn from the same walked blocks (each walked once);
- the dataset-size study: (2, member, seed) for its protocol, (3, member, seed, K, j) for the
  environment of deployed block j after training on K blocks.

Metrics per episode (`EpisodeResult`): normalised regret of the recommendation after every
block; blocks until it is <= `threshold`; final regret; cumulative regret of the blocks
actually walked (what the user lives through); for OPI strategies the share of greedy
one-step updates that improved the true J. `summarise` aggregates over participants (seeds
averaged within a participant first): mean, median, 90 % percentile-bootstrap interval of the
mean; `wilcoxon_against` pairs participants against a reference strategy.

The code lives in `episodes` (running and tabulating episodes), `metrics` (scoring,
aggregation, tests, the headline) and `dataset_size` (the dataset-size study); every name
stays importable from here.
"""

from __future__ import annotations

from elsa_hitl.evaluation.dataset_size import dataset_size_episode
from elsa_hitl.evaluation.episodes import (
    DATASET_STREAM,
    DEPLOY_STREAM,
    ENV_STREAM,
    PROTOCOL_STREAM,
    STRATEGY_STREAM,
    EpisodeResult,
    EpisodeSpec,
    WalkBatch,
    episode_tables,
    run_episodes,
    strategy_stream,
    stream,
)
from elsa_hitl.evaluation.metrics import (
    LABELS,
    FloatArray,
    Truth,
    blocks_to_threshold,
    bootstrap_interval,
    headline,
    learning_curve,
    one_step_share,
    per_participant,
    regret_of,
    summarise,
    values_at,
    wilcoxon_against,
)

__all__ = [
    "DATASET_STREAM",
    "DEPLOY_STREAM",
    "ENV_STREAM",
    "LABELS",
    "PROTOCOL_STREAM",
    "STRATEGY_STREAM",
    "EpisodeResult",
    "EpisodeSpec",
    "FloatArray",
    "Truth",
    "WalkBatch",
    "blocks_to_threshold",
    "bootstrap_interval",
    "dataset_size_episode",
    "episode_tables",
    "headline",
    "learning_curve",
    "one_step_share",
    "per_participant",
    "regret_of",
    "run_episodes",
    "strategy_stream",
    "stream",
    "summarise",
    "values_at",
    "wilcoxon_against",
]
