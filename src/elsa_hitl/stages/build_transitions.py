"""Stage `build_transitions`: states s = f - f_ref, blocks and real transitions
(data/transitions/)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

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


def run_build_transitions(min_cycles_per_block: int, root: Path | None = None) -> TransitionsResult:
    """Stage `build_transitions`: states from valid cycles, blocks with enough of them, real
    transitions (Eq. 7.1's pseudo-transitions are described by their blocks).

    Blocks with fewer than min_cycles_per_block valid cycles are left out (and with them the
    transitions that touch them); the excluded blocks are listed in excluded_blocks.csv.
    """
    base = data_root(root)
    cycles = pd.read_parquet(base / "features" / "cycles.parquet")
    blocks = pd.read_parquet(base / "features" / "blocks.parquet")
    refs = pd.read_csv(base / "references" / "references.csv")
    states = cycle_states(cycles, refs)
    counts = states.groupby(["participant", "block"]).size()
    enough = counts[counts >= min_cycles_per_block].index
    key = pd.MultiIndex.from_frame(states[["participant", "block"]])
    states = states[key.isin(enough)].reset_index(drop=True)
    bkey = pd.MultiIndex.from_frame(blocks[["participant", "block"]])
    excluded = blocks.loc[~bkey.isin(enough), ["participant", "block", "n_valid"]]
    data = build_transition_set(states, blocks[bkey.isin(enough)])
    out = base / "transitions"
    table = save_transitions(out, states, blocks, data)
    excluded.to_csv(out / "excluded_blocks.csv", index=False, lineterminator="\n")
    return TransitionsResult(data, states, excluded, table)
