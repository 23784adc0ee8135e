"""Stage `build_transitions`: states, real transitions and the all-to-all set (Eq. 7.1).

A state is s = f - f_ref per valid cycle (Eq. 5.2), in the participant's units. A real
transition links consecutive blocks k -> k+1 of one participant with the action
a_k = p_{k+1} - p_k (Eq. 5.3). The pseudo-transitions of Eq. 7.1 pair every valid cycle of
block k with every valid cycle of block k+1; they are described by their blocks and never
materialised (the fit uses per-block sums, design decision 4).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.learn.reward import zscore

STATE_COLUMNS = tuple(f"s{i + 1}" for i in range(len(FEATURES)))


@dataclass(frozen=True)
class TransitionSet:
    """The offline dataset, block-structured.

    `states[b]` holds the valid-cycle states of block b, shape (n_b, 6), physical units of
    f1-f6; `params` (B, 3) the block parameters; `comfort_z`, `assistance_z` (B,) the
    per-participant z-scored ratings (NaN when unrated); `pairs` (T, 2) the block indices
    (k, k+1) of the real transitions.
    """

    states: list[NDArray[np.float64]]
    params: NDArray[np.float64]
    comfort_z: NDArray[np.float64]
    assistance_z: NDArray[np.float64]
    pairs: NDArray[np.int64]
    participant: NDArray[np.str_]
    block: NDArray[np.int64]

    @property
    def actions(self) -> NDArray[np.float64]:
        """a_k = p_{k+1} - p_k per real transition, shape (T, 3), physical units."""
        return np.asarray(
            self.params[self.pairs[:, 1]] - self.params[self.pairs[:, 0]], dtype=float
        )

    @property
    def n_pseudo(self) -> int:
        """Number of all-to-all pseudo-transitions, sum_k n_k n_{k+1} (Eq. 7.1)."""
        return int(sum(len(self.states[k]) * len(self.states[j]) for k, j in self.pairs))

    def subset(self, transitions: NDArray[np.int64]) -> TransitionSet:
        """The same blocks with only the listed real transitions (indices into pairs)."""
        return TransitionSet(
            self.states,
            self.params,
            self.comfort_z,
            self.assistance_z,
            self.pairs[np.asarray(transitions, dtype=np.int64)],
            self.participant,
            self.block,
        )


def cycle_states(cycles: pd.DataFrame, references: pd.DataFrame) -> pd.DataFrame:
    """s = f - f_ref for every valid cycle (Eq. 5.2): participant, block, cycle, s1..s6."""
    valid = cycles[cycles["valid"]].copy()
    out = valid[["participant", "block", "cycle"]].reset_index(drop=True)
    for participant, ref in references.groupby("participant"):
        f_ref = ref.set_index("feature").loc[list(FEATURES), "value"].to_numpy(float)
        mask = (valid["participant"] == participant).to_numpy()
        vals = valid.loc[mask, list(FEATURES)].to_numpy(float) - f_ref
        for i, col in enumerate(STATE_COLUMNS):
            out.loc[mask, col] = vals[:, i]
    missing = set(valid["participant"]) - set(references["participant"])
    if missing:
        raise ValueError(f"references.csv has no reference for participant(s) {sorted(missing)}")
    return out


def states_per_block(states: pd.DataFrame) -> dict[tuple[str, int], NDArray[np.float64]]:
    """The s1..s6 rows of every (participant, block) of a states table, (n_b, 6) each, in
    table order within a block: what ``states.groupby(["participant", "block"])`` yields,
    found with one stable sort instead of a pandas group per block. The arrays are views of
    one (6, n) block of the sorted rows, laid out as the groupby's (so every reduction over
    them adds in the same order, bit for bit)."""
    if len(states) == 0:
        return {}
    who = states["participant"].to_numpy(str)
    number = states["block"].to_numpy(np.int64)
    order = np.lexsort((number, who))  # stable: rows keep their order within a block
    columns = np.ascontiguousarray(states[list(STATE_COLUMNS)].to_numpy(float)[order].T)
    who, number = who[order], number[order]
    starts = np.flatnonzero(np.r_[True, (who[1:] != who[:-1]) | (number[1:] != number[:-1])])
    ends = np.r_[starts[1:], len(order)]
    return {
        (str(who[a]), int(number[a])): columns[:, a:b].T for a, b in zip(starts, ends, strict=True)
    }


def build_transition_set(states: pd.DataFrame, blocks: pd.DataFrame) -> TransitionSet:
    """Blocks with at least one valid cycle; real transitions between consecutive blocks of a
    participant whose both blocks have valid cycles."""
    blocks = blocks.sort_values(["participant", "block"]).reset_index(drop=True)
    per_block = states_per_block(states)
    keep = [
        (p, b) in per_block for p, b in zip(blocks["participant"], blocks["block"], strict=True)
    ]
    blocks = blocks[keep].reset_index(drop=True)
    comfort = np.empty(len(blocks))
    assist = np.empty(len(blocks))
    for _, idx in blocks.groupby("participant").groups.items():
        comfort[idx] = zscore(blocks.loc[idx, "comfort"].astype(float))
        assist[idx] = zscore(blocks.loc[idx, "assistance"].astype(float))
    who = blocks["participant"].to_numpy(str)
    number = blocks["block"].to_numpy(np.int64)
    pairs = [
        (i, i + 1)
        for i in range(len(blocks) - 1)
        if who[i] == who[i + 1] and number[i + 1] == number[i] + 1
    ]
    return TransitionSet(
        states=[
            per_block[(p, b)] for p, b in zip(blocks["participant"], blocks["block"], strict=True)
        ],
        params=blocks[list(TUNED_PARAMETERS)].to_numpy(float),
        comfort_z=comfort,
        assistance_z=assist,
        pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2),
        participant=blocks["participant"].to_numpy(str),
        block=blocks["block"].to_numpy(np.int64),
    )


def save_transitions(
    out_dir: Path, states: pd.DataFrame, blocks: pd.DataFrame, data: TransitionSet
) -> pd.DataFrame:
    """Write states.parquet, blocks.parquet (with z-scored ratings) and transitions.csv."""
    out_dir.mkdir(parents=True, exist_ok=True)
    states.to_parquet(out_dir / "states.parquet", index=False)
    b = pd.DataFrame(
        {
            "participant": data.participant,
            "block": data.block,
            **{name: data.params[:, i] for i, name in enumerate(TUNED_PARAMETERS)},
            "comfort_z": data.comfort_z,
            "assistance_z": data.assistance_z,
            "n_states": [len(s) for s in data.states],
        }
    )
    b.to_parquet(out_dir / "blocks.parquet", index=False)
    a = data.actions
    t = pd.DataFrame(
        {
            "participant": data.participant[data.pairs[:, 0]],
            "block_from": data.block[data.pairs[:, 0]],
            "block_to": data.block[data.pairs[:, 1]],
            **{f"a_{name}": a[:, i] for i, name in enumerate(TUNED_PARAMETERS)},
            "n_from": [len(data.states[k]) for k in data.pairs[:, 0]],
            "n_to": [len(data.states[j]) for j in data.pairs[:, 1]],
        }
    )
    t["n_pseudo"] = t["n_from"] * t["n_to"]
    t.to_csv(out_dir / "transitions.csv", index=False, lineterminator="\n")
    return t


def load_transition_set(folder: Path) -> TransitionSet:
    """Read the stage outputs back into a TransitionSet."""
    states = pd.read_parquet(folder / "states.parquet")
    blocks = pd.read_parquet(folder / "blocks.parquet")
    blocks = blocks.rename(columns={"comfort_z": "_cz", "assistance_z": "_az"})
    per_block = states_per_block(states)
    trans = pd.read_csv(folder / "transitions.csv")
    index = {
        (p, b): i
        for i, (p, b) in enumerate(zip(blocks["participant"], blocks["block"], strict=True))
    }
    pairs = np.array(
        [
            (index[(p, f)], index[(p, t)])
            for p, f, t in zip(
                trans["participant"], trans["block_from"], trans["block_to"], strict=True
            )
        ],
        dtype=np.int64,
    ).reshape(-1, 2)
    return TransitionSet(
        states=[
            per_block[(p, b)] for p, b in zip(blocks["participant"], blocks["block"], strict=True)
        ],
        params=blocks[list(TUNED_PARAMETERS)].to_numpy(float),
        comfort_z=blocks["_cz"].to_numpy(float),
        assistance_z=blocks["_az"].to_numpy(float),
        pairs=pairs,
        participant=blocks["participant"].to_numpy(str),
        block=blocks["block"].to_numpy(np.int64),
    )
