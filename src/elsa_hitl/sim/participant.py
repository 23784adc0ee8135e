"""The virtual ELSA participant: a simulated session in the raw data contract.

A participant walks the protocol of Section 7.1.2 (``protocol.random_schedule``): blocks of
gait cycles at fixed parameters, random admissible updates between blocks, two ratings per
block over its last cycles. Each cycle is simulated by ``ankle_model.simulate_cycles`` with
stride-to-stride variability (AR(1) across cycles), slow session drift (fatigue), a short
adaptation transient after each parameter change, sensor noise and quantisation, and a few
corrupted cycles (missed or double heel strike in the state channel, telemetry dropouts)
that the feature stage has to reject. Everything is drawn from one seeded generator.

The parts live by concern: the configuration dataclasses in `sim.config`, the cycle drive,
batched integration and nominal-cycle truth in `sim.cycles`, one block's draws, sampling,
noise and corruption (and `simulate_block(s)`) in `sim.block`; this module walks the session.
Every name it exported before the split is re-exported here, so callers import from it as
before.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS
from elsa_hitl.healthy import StanceShapes, bundled_stance_shapes
from elsa_hitl.sim.ankle_model import simulate_cycles
from elsa_hitl.sim.block import (
    SimulatedBlock,
    _BlockPlan,
    _finish_block,
    _plan_block,
    _sample_block,
    simulate_block,
    simulate_blocks,
    telemetry_table,
)
from elsa_hitl.sim.config import (
    CORRUPTIONS,
    CorruptionModel,
    Drift,
    GaitConfig,
    SensorModel,
    Variability,
    VirtualParticipantConfig,
)
from elsa_hitl.sim.cycles import (
    _INPUT_FIELDS,
    FloatArray,
    _absent_push_off,
    _ar1,
    _concat_inputs,
    _cycle_inputs,
    _cycle_truth,
    _cycle_truth_empty,
    _integrate,
    _nominal_inputs,
    _slice_traj,
    noise_free_block_scores,
    nominal_cycle_truth,
    nominal_cycle_truth_many,
)
from elsa_hitl.sim.protocol import random_schedule
from elsa_hitl.sim.ratings import FeltGait, noise_free_scores, rate

__all__ = [
    "CORRUPTIONS",
    "_INPUT_FIELDS",
    "CorruptionModel",
    "Drift",
    "FloatArray",
    "GaitConfig",
    "SensorModel",
    "SimulatedBlock",
    "SimulatedSession",
    "Variability",
    "VirtualParticipantConfig",
    "_BlockPlan",
    "_absent_push_off",
    "_ar1",
    "_concat_inputs",
    "_cycle_inputs",
    "_cycle_truth",
    "_cycle_truth_empty",
    "_finish_block",
    "_integrate",
    "_nominal_inputs",
    "_plan_block",
    "_sample_block",
    "_slice_traj",
    "noise_free_block_scores",
    "nominal_cycle_truth",
    "nominal_cycle_truth_many",
    "participant_info",
    "simulate_block",
    "simulate_blocks",
    "simulate_session",
    "telemetry_table",
]


@dataclass(frozen=True)
class SimulatedSession:
    """A simulated session in the raw data contract plus its ground truth."""

    participant: dict[str, Any]
    """Content of participant.json."""
    blocks: pd.DataFrame
    """Content of blocks.csv."""
    telemetry: list[pd.DataFrame]
    """One block_NNN.csv table per block."""
    truth_blocks: pd.DataFrame
    """Per block: parameters, felt gait, latent and noise-free scores."""
    truth_cycles: pd.DataFrame
    """Per cycle: true event times (block time, s), stride, corruption kind."""
    latent: dict[str, Any]
    """The full configuration (latent model) as plain data."""


def simulate_session(cfg: VirtualParticipantConfig, progress: bool = True) -> SimulatedSession:
    """Simulate the whole protocol. Deterministic for a given configuration (seed included)."""
    rng = np.random.default_rng(cfg.seed)
    prot = cfg.protocol
    shapes: StanceShapes = bundled_stance_shapes()
    params = random_schedule(prot, rng, TABLE_5_2)
    telemetry: list[pd.DataFrame] = []
    cyc_rows: list[pd.DataFrame] = []
    felt_rows = []
    blocks = range(prot.n_blocks)
    for k in tqdm(blocks, desc="simulating blocks", disable=not progress):
        plan = _plan_block(cfg, rng, params[k], k, prot.n_blocks)
        traj = simulate_cycles(plan.inputs, shapes, cfg.controller, cfg.actuator, cfg.body)
        table, c, felt_k = _finish_block(plan, traj, rng)
        telemetry.append(telemetry_table(table))
        cyc_rows.append(pd.DataFrame(c, copy=False))
        felt_rows.append(felt_k)
    felt_arr = np.array(felt_rows)
    felt = FeltGait(felt_arr[:, 0], felt_arr[:, 1], felt_arr[:, 2])
    comfort, assistance = rate(params, felt, cfg.preference, cfg.scale, rng)
    latent_c, latent_a = noise_free_scores(params, felt, cfg.preference, cfg.scale)
    blocks_df = pd.DataFrame(
        {
            "block": np.arange(prot.n_blocks),
            **{name: np.round(params[:, i], 4) for i, name in enumerate(TUNED_PARAMETERS)},
            "comfort": comfort,
            "assistance": assistance,
        }
    )
    truth_blocks = blocks_df.copy()
    truth_blocks["felt_drop_deg"] = felt.drop_deg
    truth_blocks["felt_onset_pct"] = felt.push_off_onset_pct
    truth_blocks["felt_energy_j_per_kg"] = felt.push_off_energy_j_per_kg
    truth_blocks["comfort_noise_free"] = latent_c
    truth_blocks["assistance_noise_free"] = latent_a
    return SimulatedSession(
        participant=participant_info(cfg),
        blocks=blocks_df,
        telemetry=telemetry,
        truth_blocks=truth_blocks.round(6),
        truth_cycles=pd.concat(cyc_rows, ignore_index=True).round(6),
        latent=dataclasses.asdict(cfg),
    )


def participant_info(cfg: VirtualParticipantConfig) -> dict[str, Any]:
    """Content of participant.json for a virtual participant."""
    return {
        "id": cfg.participant_id,
        "mass_kg": cfg.gait.mass_kg,
        "side": cfg.side,
        "speed_kmh": cfg.gait.speed_kmh,
        "notes": (
            "SIMULATED virtual participant (elsa-hitl virtual_participant), seed "
            f"{cfg.seed}; not a real recording."
        ),
    }
