"""The dataset-size study: thesis OPI trained offline on K protocol blocks, then deployed.

Random streams (see the `closed_loop` docstring): (2, member, seed) for the protocol, the
environment streams (0, member, seed, b) for its blocks, (3, member, seed, K, j) for the
environment of deployed block j after training on K blocks.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from elsa_hitl.evaluation.episodes import (
    DATASET_STREAM,
    DEPLOY_STREAM,
    ENV_STREAM,
    WalkBatch,
    stream,
)
from elsa_hitl.evaluation.metrics import FloatArray, Truth, regret_of, values_at
from elsa_hitl.evaluation.strategies import MeasuredBlock
from elsa_hitl.evaluation.strategies.opi import (
    OPIStrategySettings,
    smallest_curvature,
    train_locked,
    trainable,
    transition_set,
)
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import SolverError
from elsa_hitl.sim.protocol import ProtocolConfig, random_schedule

Steps = list[tuple[FloatArray, FloatArray]]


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
    training block's mean state at its parameters improves J), training failures, and the
    smallest eigenvalue of the model's S_aa (curvature_min, normalised units)."""
    settings = settings or OPIStrategySettings()
    key = (member_index, seed)
    blocks = _walk_protocol(key, member, walk_batch, int(max(sizes)), root_seed, walk_chunk)
    sizes_sorted = sorted(int(k) for k in sizes)
    models = _train_models(blocks, sizes_sorted, settings.config)
    ok = [K for K in sizes_sorted if K in models]
    # offline: the greedy update from every training block with valid cycles
    offline = {
        K: [
            (np.asarray(b.parameters, float), _greedy(settings.config, models[K], b))
            for b in blocks[:K]
            if len(b.states)
        ]
        for K in ok
    }
    last, deployed_steps = _deploy(
        key, member, walk_batch, blocks, models, ok, deployed, root_seed, settings.config
    )
    final = {K: _greedy(settings.config, models[K], last[K]) for K in ok}
    rows = _score_sizes(key, truth, sizes_sorted, ok, offline, deployed_steps, final)
    for row in rows:  # the curvature-collapse diagnosis over K
        K = row["K"]
        row["curvature_min"] = smallest_curvature(models[K]) if K in models else np.nan
    return pd.DataFrame(rows)


def _walk_protocol(
    key: tuple[int, int],
    member: Any,
    walk_batch: WalkBatch,
    n_max: int,
    root_seed: int,
    walk_chunk: int,
) -> list[MeasuredBlock]:
    """The first n_max blocks of one random protocol walk of (member, seed) = key."""
    member_index, seed = key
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
    return blocks


def _greedy(config: OPIConfig, model: Any, block: MeasuredBlock) -> FloatArray:
    """The model's greedy update from a block's mean state at its parameters (clipped)."""
    p = np.asarray(block.parameters, float)
    s = np.asarray(block.states, float)
    return p.copy() if len(s) == 0 else config.bounds.clip_update(p, model.recommend(s.mean(0), p))


def _train_models(
    blocks: list[MeasuredBlock], sizes_sorted: Sequence[int], config: OPIConfig
) -> dict[int, Any]:
    """A model per K trained on the first K blocks; a K whose training fails is left out."""
    models: dict[int, Any] = {}
    for K in sizes_sorted:
        try:
            data = trainable(transition_set(blocks[:K]))
            if len(data.pairs) == 0:
                raise ValueError("no trainable transition")
            models[K] = train_locked(data, config)
        except (ValueError, SolverError, np.linalg.LinAlgError):
            continue
    return models


def _deploy(
    key: tuple[int, int],
    member: Any,
    walk_batch: WalkBatch,
    blocks: Sequence[MeasuredBlock],
    models: dict[int, Any],
    ok: Sequence[int],
    deployed: int,
    root_seed: int,
    config: OPIConfig,
) -> tuple[dict[int, MeasuredBlock], dict[int, Steps]]:
    """(last walked block, deployed greedy steps) per K: greedy from the last training block,
    all K in lockstep (one batched walk per deployed block)."""
    member_index, seed = key
    last = {K: blocks[K - 1] for K in ok}
    deployed_steps: dict[int, Steps] = {K: [] for K in ok}
    for j in range(deployed):
        if not ok:
            break
        origin = np.vstack([np.asarray(last[K].parameters, float) for K in ok])
        nxt = np.vstack([_greedy(config, models[K], last[K]) for K in ok])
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
    return last, deployed_steps


def _score_sizes(
    key: tuple[int, int],
    truth: Truth,
    sizes_sorted: Sequence[int],
    ok: Sequence[int],
    offline: dict[int, Steps],
    deployed_steps: dict[int, Steps],
    final: dict[int, FloatArray],
) -> list[dict[str, Any]]:
    """One row per K, scored in one batched truth call (a failed K: NaN, failed=True)."""
    member_index, seed = key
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
        if K not in ok:
            row.update(
                final_regret=np.nan, deployed_share=np.nan, offline_share=np.nan, failed=True
            )
        else:
            i = list(ok).index(K)
            ob, oa, db, da, fv = vals[5 * i : 5 * i + 5]
            row.update(
                final_regret=float(regret_of(truth, fv)[0]),
                deployed_share=float(np.mean(da > db)) if len(da) else np.nan,
                offline_share=float(np.mean(oa > ob)) if len(oa) else np.nan,
                failed=False,
            )
        rows.append(row)
    return rows
