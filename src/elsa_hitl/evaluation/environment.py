"""The block environment: walk a virtual participant through one block at given parameters.

`walk(member, parameters, rng)` returns what a lab would have after one block and what the
pipeline makes of it:

1. telemetry and ratings by `sim.participant.simulate_block`, the code path of `acquire`
   (`simulate_session` runs the same `_plan_block` / `_finish_block` per block), turned into
   exactly the channels `rawdata.read_raw` returns for the written CSV files
   (`contract_channels`, the arrays of `contract_frame`: the rounding of `rawdata.write_raw`,
   float64 signals, the Int8 state as floats; nothing goes to disk, and no table is made);
2. the pipeline's feature extraction, `gait.extract.cycle_columns` (what
   `extract_participant` tabulates) on the block's channels (every detected cycle, valid and
   rejected, with its reason: the cycles.parquet schema, made a table only when
   `WalkedBlock.cycles` is read);
3. states s = f - f_ref of the valid cycles with the participant's references
   (`gait.references.participant_references` of the bundled table at the participant's nominal
   stride, mass and speed; the pipeline's build_references takes the median measured stride
   instead, within about 3 % of it);
4. `WalkedBlock.measured_reward(config)`: the thesis's reward on what was measured, normalised
   with the same fixed scales as the truth (`sim.truth.truth_scales`), for the HILO baselines.

Known answer: walking the blocks of a session one after another with the session's generator
(after `random_schedule`) gives exactly the cycles `acquire` + `extract_features` produce
(tests/evaluation/test_environment.py). Ratings differ from the session's: a walked block
draws its rating noise from a child generator and anchors carry-over on the previous
parameters (see `simulate_block`).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.device import TUNED_PARAMETERS
from elsa_hitl.gait.extract import BlockChannels, ExtractSettings, cycle_columns
from elsa_hitl.gait.features import FEATURES
from elsa_hitl.gait.references import bundled_references, participant_references
from elsa_hitl.rawdata import ParticipantInfo, RawSession
from elsa_hitl.sim.cohort import Member
from elsa_hitl.sim.participant import (
    SimulatedBlock,
    VirtualParticipantConfig,
    participant_info,
    simulate_blocks,
)
from elsa_hitl.sim.truth import RewardConfig, TruthScales, prepare, reward_from, truth_scales

FloatArray = NDArray[np.float64]
Participant = Member | VirtualParticipantConfig

CONTRACT_DECIMALS = {"t_s": 6, "ankle_angle_deg": 4, "ankle_torque_nm": 3, "ankle_velocity_dps": 2}
"""Decimals `rawdata.write_raw` keeps per telemetry column."""


@dataclass(frozen=True)
class WalkedBlock:
    """One measured block, as the pipeline sees it (plus the fixed scales of the truth)."""

    participant: str
    """Participant id."""
    parameters: FloatArray
    """p of the block (d_plant, theta_trig, tau_lim), shape (3,)."""
    cycle_columns: Mapping[str, Any] = field(repr=False)
    """The columns of `cycles` (`gait.extract.cycle_columns`), one entry per detected cycle
    (the strategies read the states; the table is made on first use)."""
    states: FloatArray
    """s = f - f_ref of the valid cycles, shape (n_valid, 6), participant units of f1..f6."""
    comfort: float
    """Comfort rating 0-10 (an integer), NaN when not rated."""
    assistance: float
    """Perceived-assistance rating 0-10 (an integer), NaN when not rated."""
    references: FloatArray
    """f_ref used for the states, shape (6,)."""
    scales: TruthScales
    """The fixed normalisation of the participant's truth (state max-abs, rating mean / sd)."""

    @functools.cached_property
    def cycles(self) -> pd.DataFrame:
        """Every detected cycle (cycles.parquet schema), valid and rejected with
        reject_reason: the table `extract_participant` makes of the same columns."""
        return pd.DataFrame(dict(self.cycle_columns))

    @property
    def n_valid(self) -> int:
        """Number of valid cycles."""
        return int(self.states.shape[0])

    def measured_reward(self, config: RewardConfig | None = None) -> float:
        """The reward of this block on what was measured: (1 - lambda_h) times the mean over
        valid cycles of -sum_i w_i (s_i / c_i)^2, plus lambda_h (alpha C~ + (1 - alpha) A~) with
        the ratings standardised by the truth's mean and sd; the same formula and scales as the
        truth's J. NaN without valid cycles or ratings."""
        cfg = config or RewardConfig()
        if self.n_valid == 0 or not (np.isfinite(self.comfort) and np.isfinite(self.assistance)):
            return float("nan")
        per_cycle = reward_from(
            self.states,
            np.full(self.n_valid, self.comfort),
            np.full(self.n_valid, self.assistance),
            self.scales,
            cfg,
        )
        return float(per_cycle.mean())


def _config(participant: Participant) -> VirtualParticipantConfig:
    return participant.config if isinstance(participant, Member) else participant


def contract_frame(table: pd.DataFrame) -> pd.DataFrame:
    """A simulated block table as `rawdata.read_raw` returns it after `write_raw`: the written
    decimals (negative zero becomes zero), float64 signals and an Int8 state channel; the
    columns and index of `table`."""
    fsm = table["fsm_state"].astype("Int8")
    columns: dict[str, object] = {}
    for name in table.columns:
        if name in CONTRACT_DECIMALS:
            values = table[name].to_numpy(dtype=float)
            columns[name] = np.round(values, CONTRACT_DECIMALS[name]) + 0.0
        else:
            columns[name] = fsm if name == "fsm_state" else table[name].copy()
    # the columns are fresh arrays of this frame alone (rounded copies, the cast state)
    return pd.DataFrame(columns, index=table.index, copy=False)


def contract_channels(columns: Mapping[str, Any]) -> BlockChannels:
    """The channels of a simulated block's telemetry columns (`SimulatedBlock.telemetry_columns`)
    as `rawdata.read_raw` returns them after `write_raw`: `BlockChannels.of(contract_frame(
    table))` of their table, computed on the arrays (the written decimals, negative zero
    made zero, float64; the state channel through Int8, NaN where empty)."""

    def written(name: str) -> FloatArray:
        values = np.asarray(columns[name], dtype=float)
        return np.asarray(np.round(values, CONTRACT_DECIMALS[name]) + 0.0, dtype=float)

    fsm = pd.array(columns["fsm_state"], dtype="Int8").to_numpy(dtype=float, na_value=np.nan)
    return BlockChannels(
        t=written("t_s"),
        fsm=np.asarray(fsm, dtype=float),
        angle=written("ankle_angle_deg"),
        torque=written("ankle_torque_nm"),
        velocity=written("ankle_velocity_dps") if "ankle_velocity_dps" in columns else None,
    )


def participant_reference_values(participant: Participant) -> FloatArray:
    """f_ref (6,) of the participant: bundled references at its nominal stride [s], mass [kg]
    and speed [km/h] (computed once per such triple; a fresh array on every call)."""
    g = _config(participant).gait
    return np.array(_reference_values(g.stride_s, g.mass_kg, g.speed_kmh), dtype=float)


@functools.lru_cache(maxsize=1024)
def _reference_values(stride_s: float, mass_kg: float, speed_kmh: float) -> tuple[float, ...]:
    """f1..f6 of the bundled references at a stride [s], mass [kg] and speed [km/h]; keyed by
    exactly the values they depend on (the bundled table is a fixed package resource)."""
    ref = participant_references(bundled_references(), stride_s, mass_kg, speed_kmh)
    values = np.asarray(ref.set_index("feature").loc[list(FEATURES), "value"], dtype=float)
    return tuple(float(v) for v in values)


@functools.lru_cache(maxsize=1024)
def _scales(cfg: VirtualParticipantConfig) -> TruthScales:
    """`truth_scales` of a participant, once per configuration. Configurations are frozen
    dataclasses, hashed and compared by value, so a different configuration is a different
    key; TruthScales is frozen, so the shared value cannot be changed by a caller."""
    return truth_scales(cfg)


def raw_block(
    participant: Participant, sim: SimulatedBlock, block: int = 0, rated: bool = True
) -> RawSession:
    """The one-block RawSession that `read_raw` would return for this block's folder."""
    cfg = _config(participant)
    info = ParticipantInfo(**participant_info(cfg))
    blocks = pd.DataFrame(
        {
            "block": [int(block)],
            **{
                name: [float(np.round(sim.parameters[i], 4))]
                for i, name in enumerate(TUNED_PARAMETERS)
            },
            "comfort": pd.array([sim.comfort if rated else None], dtype="Int64"),
            "assistance": pd.array([sim.assistance if rated else None], dtype="Int64"),
        }
    )
    return RawSession(
        folder=Path(f"<memory>/{cfg.participant_id}"),
        participant=info,
        blocks=blocks,
        telemetry=[contract_frame(sim.telemetry)],
        sample_rate_hz=[cfg.sensor.sample_rate_hz],
        nan_runs=[],
    )


def measure(
    participant: Participant,
    sim: SimulatedBlock,
    block: int = 0,
    settings: ExtractSettings | None = None,
) -> WalkedBlock:
    """Feature extraction and states of one simulated block (steps 2-3 of the module): the
    cycles `extract_participant` finds in `raw_block(participant, sim, block)`, computed on
    the block's channels."""
    cfg = _config(participant)
    channels = contract_channels(sim.telemetry_columns)
    columns = cycle_columns(
        cfg.participant_id, [(int(block), channels)], settings or ExtractSettings()
    )
    ref = participant_reference_values(cfg)
    # the valid rows of the (n_cycles, 6) features, in the column-major layout pandas gives
    # `cycles[list(FEATURES)].to_numpy()` (formed column by column, without the selection)
    valid_rows = np.asarray(columns["valid"], dtype=bool)
    features = np.empty((valid_rows.size, len(FEATURES)), order="F")
    for k, name in enumerate(FEATURES):
        features[:, k] = np.asarray(columns[name], dtype=float)
    valid = np.asfortranarray(features[valid_rows])
    states = valid - ref[None, :]
    return WalkedBlock(
        participant=cfg.participant_id,
        parameters=np.asarray(sim.parameters, dtype=float).copy(),
        cycle_columns=columns,
        states=states,
        comfort=float(sim.comfort),
        assistance=float(sim.assistance),
        references=ref,
        scales=_scales(cfg),
    )


def walk_many(
    participants: list[Participant],
    parameters: ArrayLike,
    rngs: list[np.random.Generator],
    previous: ArrayLike | None = None,
    block: ArrayLike | int = 0,
    n_blocks: ArrayLike | int | None = None,
    settings: ExtractSettings | None = None,
) -> list[WalkedBlock]:
    """Walk B blocks at once: participants (B,), parameters (B, 3), one generator per block,
    previous (B, 3) parameters of each one's preceding block (NaN row / None: no carry-over),
    block / n_blocks the position in the session (fatigue drift; see `simulate_blocks`).
    The simulation is vectorised over all blocks; each result equals `walk` of that block."""
    cfgs = [_config(p) for p in participants]
    prepare(cfgs)  # the truth's fixed scales of every participant, in one integration
    sims = simulate_blocks(cfgs, parameters, rngs, previous, block, n_blocks)
    k = np.broadcast_to(np.asarray(block, dtype=int), (len(sims),))
    return [measure(cfgs[i], sims[i], int(k[i]), settings) for i in range(len(sims))]


def walk(
    participant: Participant,
    parameters: ArrayLike,
    rng: np.random.Generator,
    previous: ArrayLike | None = None,
    block: int = 0,
    n_blocks: int | None = None,
    settings: ExtractSettings | None = None,
) -> WalkedBlock:
    """Walk one block at `parameters` (3,) and measure it (module docstring)."""
    prev = None if previous is None else np.asarray(previous, dtype=float)[None, :]
    return walk_many(
        [participant],
        np.asarray(parameters, dtype=float)[None, :],
        [rng],
        prev,
        block,
        n_blocks,
        settings,
    )[0]


def with_scales(block: WalkedBlock, scales: TruthScales) -> WalkedBlock:
    """A copy of a walked block with other fixed scales (sensitivity checks)."""
    return dataclasses.replace(block, scales=scales)
