"""Stage `build_transitions`: states s = f - f_ref, blocks and real transitions
(data/transitions/)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from elsa_hitl.learn.transitions import (
    TransitionSet,
    build_transition_set,
    cycle_states,
    save_transitions,
)
from elsa_hitl.stages.common import (
    data_root,
)


class TransitionsResult(NamedTuple):
    """The transition set, the per-cycle states, the excluded blocks and transitions.csv."""

    data: TransitionSet
    states: pd.DataFrame
    excluded: pd.DataFrame
    table: pd.DataFrame
    notes: list[str]
    """Plain-language warnings: blocks left out, blocks that dominate the pseudo-transitions."""


def run_build_transitions(
    min_cycles_per_block: int, max_share_ratio: float, root: Path | None = None
) -> TransitionsResult:
    """Stage `build_transitions`: states from valid cycles, blocks with enough of them, real
    transitions (Eq. 7.1's pseudo-transitions are described by their blocks).

    Blocks with fewer than min_cycles_per_block valid cycles are left out (and with them the
    transitions that touch them); the excluded blocks are listed in excluded_blocks.csv and
    named in a warning. A block that takes part in more than `max_share_ratio` times the
    median block's share of the pseudo-transitions (a block far longer than the others: the
    all-to-all pairing of Eq. 7.1 weights a transition by n_k x n_{k+1}) is named in a
    warning; the weighting is the thesis's and is not changed.
    """
    base = data_root(root)
    cycles = pd.read_parquet(base / "features" / "cycles.parquet")
    blocks = pd.read_parquet(base / "features" / "blocks.parquet")
    refs = pd.read_csv(base / "references" / "references.csv")
    data, states, excluded, notes = select_transitions(
        cycles,
        blocks,
        refs,
        min_cycles_per_block,
        max_share_ratio,
        base / "features" / "blocks.parquet",
    )
    for note in notes:
        warnings.warn(note, stacklevel=2)
    out = base / "transitions"
    table = save_transitions(out, states, blocks, data)
    excluded.to_csv(out / "excluded_blocks.csv", index=False, lineterminator="\n")
    return TransitionsResult(data, states, excluded, table, notes)


def select_transitions(
    cycles: pd.DataFrame,
    blocks: pd.DataFrame,
    refs: pd.DataFrame,
    min_cycles_per_block: int,
    max_share_ratio: float,
    source: Path,
) -> tuple[TransitionSet, pd.DataFrame, pd.DataFrame, list[str]]:
    """The transition set of the blocks with enough valid cycles (`run_build_transitions`),
    the per-cycle states kept, the excluded blocks (participant, block, n_valid) and the
    plain-language notes; `source` names the blocks' file in the error raised when no real
    transition is left."""
    states = cycle_states(cycles, refs)
    counts = states.groupby(["participant", "block"]).size()
    enough = counts[counts >= min_cycles_per_block].index
    key = pd.MultiIndex.from_frame(states[["participant", "block"]])
    states = states[key.isin(enough)].reset_index(drop=True)
    bkey = pd.MultiIndex.from_frame(blocks[["participant", "block"]])
    excluded = blocks.loc[~bkey.isin(enough), ["participant", "block", "n_valid"]]
    notes = [
        f"{p} block {b} left out: {counts.get((p, b), 0)} valid cycles (< {min_cycles_per_block})"
        for p, b in excluded[["participant", "block"]].itertuples(index=False)
    ]
    data = build_transition_set(states, blocks[bkey.isin(enough)])
    if len(data.pairs) == 0:
        raise ValueError(
            f"{source}: no real transition to learn from; it needs "
            f"two consecutive blocks with >= {min_cycles_per_block} valid cycles each "
            f"(kept blocks: {list(zip(data.participant, data.block.tolist(), strict=True))})"
        )
    notes += dominant_blocks(data, max_share_ratio)
    return data, states, excluded, notes


def dominant_blocks(data: TransitionSet, max_ratio: float) -> list[str]:
    """Blocks taking part in more than `max_ratio` x the median block's share of the
    pseudo-transitions (a block's share: its transitions' n_k n_{k+1} over all of them)."""
    n = np.array([len(s) for s in data.states], dtype=float)
    pair_n = n[data.pairs[:, 0]] * n[data.pairs[:, 1]]
    share = np.zeros(len(n))
    np.add.at(share, data.pairs[:, 0], pair_n)
    np.add.at(share, data.pairs[:, 1], pair_n)
    share /= pair_n.sum()
    return [
        f"{data.participant[i]} block {data.block[i]} ({int(n[i])} cycles, median "
        f"{int(np.median(n))}) takes part in {100 * share[i]:.0f} % of the pseudo-transitions "
        f"({share[i] / np.median(share):.1f} x the median block's share)"
        for i in np.flatnonzero(share > max_ratio * np.median(share))
    ]
