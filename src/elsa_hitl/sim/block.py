"""Walking blocks: cycle drive and corruption draws, sampling, sensor noise, ratings.

A block is planned (`_plan_block`: corruption kinds, then the cycle drive, from the block's
generator), its cycles integrated (`cycles._integrate`, many blocks at once) and finished
(`_finish_block`: resampled at the telemetry rate, state-channel glitches, sensor noise and
quantisation, dropouts, the true cycles and the felt gait of the rated cycles).
`simulate_blocks` / `simulate_block` walk blocks on their own (the closed-loop environment);
`participant.simulate_session` walks a whole session with the same two steps.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.device import TABLE_5_2
from elsa_hitl.healthy import bundled_stance_shapes
from elsa_hitl.sim.ankle_model import CycleInputs, CycleTrajectories
from elsa_hitl.sim.config import CORRUPTIONS, VirtualParticipantConfig
from elsa_hitl.sim.cycles import (
    _cycle_inputs,
    _cycle_truth,
    integrate_with_scores,
)
from elsa_hitl.sim.ratings import FeltGait, noise_free_scores, rate_block

FloatArray = NDArray[np.float64]


def _sample_block(
    traj: CycleTrajectories, hs_times: FloatArray, t_out: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int8]]:
    """Resample concatenated cycles at the block times t_out (n_out,) [s], rising: sample k
    lies in the cycle i whose heel strike hs_times[i] is the last at or before it (clipped to
    the cycles), at the local step ``x = (t_k - hs_i) / dt`` between steps ``j = floor(x)``
    (clipped to the row) and j + 1, ``y = y_j (1 - f) + y_{j+1} f`` with ``f = x - j``; the
    state channel takes the nearest step, ``rint(x)`` (clipped). Returns theta, omega, tau
    (n_out,) and the state codes (n_out,) int8."""
    n_out = t_out.shape[0]
    out = np.empty((3, n_out))
    fsm = np.empty(n_out, dtype=np.int8)
    _sample_steps(
        np.ascontiguousarray(hs_times, dtype=np.float64),
        np.ascontiguousarray(t_out, dtype=np.float64),
        traj.dt,
        traj.theta,
        traj.omega,
        traj.tau,
        traj.fsm,
        out,
        fsm,
    )
    return out[0], out[1], out[2], fsm


@numba.njit(cache=True, nogil=True)
def _sample_steps(
    hs: Any,
    t_out: Any,
    dt: float,
    theta: Any,
    omega: Any,
    tau: Any,
    fsm_in: Any,
    out: Any,
    fsm: Any,
) -> None:
    """Compiled body of `_sample_block` (linear interpolation; the cycle index searched
    forward, as t_out rises)."""
    n_col = theta.shape[1]
    last = hs.shape[0] - 1
    i = 0  # the number of heel strikes at or before t, less one, as searchsorted(side="right")
    for k in range(t_out.shape[0]):
        t = t_out[k]
        while i < last + 1 and hs[i] <= t:
            i += 1
        row = min(max(i - 1, 0), last - 1)
        local = (t - hs[row]) / dt
        j0 = min(max(int(np.floor(local)), 0), n_col - 2)
        frac = local - j0
        out[0, k] = theta[row, j0] * (1 - frac) + theta[row, j0 + 1] * frac
        out[1, k] = omega[row, j0] * (1 - frac) + omega[row, j0 + 1] * frac
        out[2, k] = tau[row, j0] * (1 - frac) + tau[row, j0 + 1] * frac
        fsm[k] = fsm_in[row, min(max(int(np.rint(local)), 0), n_col - 1)]


def _int8_with_na(values: FloatArray) -> pd.api.extensions.ExtensionArray:
    """FSM states 0-3 as floats, NaN where missing (n,) -> a nullable Int8 array, as
    ``pd.array(values, dtype="Int8")`` makes it (NaN masked, 1 stored under the mask), without
    its checks that the floats are integers (they are)."""
    missing = np.isnan(values)
    return pd.arrays.IntegerArray(np.where(missing, 1, values).astype(np.int8), missing)


def telemetry_table(columns: Mapping[str, Any]) -> pd.DataFrame:
    """The block_NNN.csv table of a finished block's telemetry columns (`_finish_block`):
    t_s, ankle_angle_deg, ankle_torque_nm, fsm_state (nullable Int8), ankle_velocity_dps, each
    (n_samples,), in that order. The table holds the arrays themselves (no copy): they are
    fresh arrays of one block, and neither the table nor its readers write into them."""
    return pd.DataFrame(dict(columns), copy=False)


@dataclass(frozen=True)
class _BlockPlan:
    """The random draws of one block made before its cycles are integrated."""

    cfg: VirtualParticipantConfig
    block: int
    kinds: NDArray[np.object_]
    inputs: CycleInputs


def _plan_block(
    cfg: VirtualParticipantConfig,
    rng: np.random.Generator,
    p: FloatArray,
    block: int,
    n_blocks: int,
) -> _BlockPlan:
    """Corruption kinds and cycle drive of block `block` of an `n_blocks` session at p (3,)."""
    n_c = cfg.protocol.cycles_per_block
    n_sim = n_c + 2  # one cycle before (lead-in swing) and one after (last heel strike)
    total = n_blocks * n_sim
    corr = cfg.corruption
    pos = (block * n_sim + np.arange(n_sim)) / max(total - 1, 1)
    since = np.concatenate([[n_c], np.arange(n_c + 1)]).astype(float)
    kinds = np.full(n_sim, "none", dtype=object)
    draw = rng.random(n_sim)
    edges = np.cumsum([corr.p_missed_hs, corr.p_double_hs, corr.p_dropout])
    for name, lo, hi in zip(CORRUPTIONS, np.r_[0, edges[:-1]], edges, strict=True):
        kinds[(draw >= lo) & (draw < hi)] = name
    kinds[[0, -1]] = "none"
    # a missed heel strike needs a clean neighbour on each side
    missed = kinds == "missed_hs"
    inputs = _cycle_inputs(
        cfg, rng, np.repeat(np.asarray(p, float)[None, :], n_sim, 0), total, pos, since, missed
    )
    return _BlockPlan(cfg, block, kinds, inputs)


def _finish_block(
    plan: _BlockPlan, traj: CycleTrajectories, rng: np.random.Generator
) -> tuple[dict[str, Any], dict[str, Any], tuple[float, float, float]]:
    """Sample, add sensor noise and corruption: (the block_NNN.csv table's columns, one array
    of n_samples each, in the order of `telemetry_table`; the true cycles' columns, one array
    of n_cycles per column of `SimulatedBlock.truth_cycles`; felt gait)."""
    cfg, k, kinds, inputs = plan.cfg, plan.block, plan.kinds, plan.inputs
    prot = cfg.protocol
    n_c = prot.cycles_per_block
    fs = cfg.sensor.sample_rate_hz
    corr = cfg.corruption
    truth = _cycle_truth(traj, inputs, cfg.gait.mass_kg)
    hs = np.concatenate([[0.0], np.cumsum(inputs.stride_s)])
    t0 = hs[1] - cfg.sensor.lead_s
    t1 = hs[n_c + 1] + cfg.sensor.tail_s
    n_out = int(np.floor((t1 - t0) * fs)) + 1
    t_out = t0 + np.arange(n_out) / fs
    theta, omega, tau, fsm_i = _sample_block(traj, hs, t_out)
    fsm = fsm_i.astype(float)
    # state-channel glitch: spurious heel strike shortly after the real one
    for i in np.flatnonzero(kinds == "double_hs"):
        at = hs[i] + rng.uniform(*corr.double_hs_delay_s)
        gap = rng.uniform(*corr.double_hs_gap_s)
        fsm[(t_out >= at) & (t_out < at + gap)] = 0.0
    s = cfg.sensor
    theta = np.round((theta + rng.normal(0, s.angle_noise_deg, n_out)) / s.angle_lsb_deg)
    theta *= s.angle_lsb_deg
    tau = np.round((tau + rng.normal(0, s.torque_noise_nm, n_out)) / s.torque_lsb_nm)
    tau *= s.torque_lsb_nm
    omega = omega + rng.normal(0, s.velocity_noise_dps, n_out)
    for i in np.flatnonzero(kinds == "dropout"):
        dur = rng.uniform(*corr.dropout_s)
        start = hs[i] + rng.uniform(0.0, inputs.stride_s[i] - dur)
        gone = (t_out >= start) & (t_out < start + dur)
        theta[gone] = omega[gone] = tau[gone] = fsm[gone] = np.nan
    t_block = np.round(np.arange(n_out) / fs, 6)
    table = {
        "t_s": t_block,
        "ankle_angle_deg": np.round(theta, 4),
        "ankle_torque_nm": np.round(tau, 3),
        "fsm_state": _int8_with_na(fsm),
        "ankle_velocity_dps": np.round(omega, 2),
    }
    sel = slice(1, n_c + 1)
    cols: dict[str, Any] = {"block": np.full(n_c, k, dtype=np.int64), "cycle": np.arange(n_c)}
    cols.update({key: val[sel] for key, val in truth.items()})
    cols["t_hs"] = hs[sel] - t0
    for name, arr in (
        ("t_mpa", traj.t_mpa),
        ("t_po_start", traj.t_trigger),
        ("t_heel_off", traj.t_heel_off),
        ("t_po_end", traj.t_po_end),
        ("t_toe_off", traj.t_toe_off),
    ):
        cols[name] = hs[sel] - t0 + arr[sel]
    cols["stride_s"] = inputs.stride_s[sel]
    cols["corruption"] = kinds[sel]
    # the stride before a missed heel strike loses its end event too
    cols["next_hs_missed"] = np.r_[kinds[2 : n_c + 2] == "missed_hs"]
    # felt gait: mean over the rated cycles that had a heel strike
    r = prot.rated_cycles
    rated = slice(n_c - r, n_c) if 0 < r <= n_c else slice(0, n_c)  # as iloc[-r:]
    clean = kinds[sel][rated] != "missed_hs"
    felt = (
        float(np.nanmean(truth["drop_deg"][sel][rated][clean])),
        float(np.nanmean(truth["onset_pct"][sel][rated][clean])),
        float(np.nanmean(truth["energy_j_per_kg"][sel][rated][clean])),
    )
    return table, cols, felt


@dataclass(frozen=True)
class SimulatedBlock:
    """One walked block: its telemetry and ratings as the raw data contract holds them, plus
    the ground truth of the block (for evaluation only)."""

    parameters: FloatArray
    """p of the block (d_plant, theta_trig, tau_lim), shape (3,)."""
    telemetry_columns: Mapping[str, Any] = field(repr=False)
    """The columns of `telemetry`, one array of n_samples each (the environment measures them
    as arrays; the table is made on first use)."""
    comfort: int
    """Comfort rating, 0-10."""
    assistance: int
    """Perceived-assistance rating, 0-10."""
    truth_columns: Mapping[str, Any] = field(repr=False)
    """The columns of `truth_cycles`, one array of n_cycles each (made into a table on first
    use: the closed-loop study walks thousands of blocks and never reads it)."""
    felt: tuple[float, float, float]
    """Felt drop [deg], push-off onset [% cycle], push-off energy [J/kg] over the rated cycles."""
    latent: tuple[float, float]
    """Noise-free comfort and assistance scores of this block (no carry-over) [points]."""

    @functools.cached_property
    def telemetry(self) -> pd.DataFrame:
        """The block_NNN.csv table, as `simulate_session` makes it (`telemetry_table`)."""
        return telemetry_table(self.telemetry_columns)

    @functools.cached_property
    def truth_cycles(self) -> pd.DataFrame:
        """Per cycle: true event times (block time, s), stride, corruption kind (truth only),
        at 6 decimals as the session's cycles.csv holds them."""
        return pd.DataFrame(dict(self.truth_columns), copy=False).round(6)


def simulate_blocks(
    cfgs: list[VirtualParticipantConfig],
    parameters: ArrayLike,
    rngs: list[np.random.Generator],
    previous: ArrayLike | None = None,
    block: ArrayLike | int = 0,
    n_blocks: ArrayLike | int | None = None,
) -> list[SimulatedBlock]:
    """Walk many blocks at once, each one exactly as `simulate_block` walks it alone.

    cfgs: one participant per block (the same one repeated, or a cohort); parameters (B, 3);
    rngs: one generator per block (each block draws only from its own, so the result of a
    block does not depend on what else is in the batch); previous: (B, 3) parameters of the
    block walked before each one (NaN rows or None: no carry-over); block / n_blocks: position of
    each block in its session (fatigue drift), scalars or (B,) arrays; n_blocks defaults to the
    participant's protocol length. The cycles of all blocks are integrated in one vectorised
    call (`_integrate`), which is where the speed comes from.
    """
    p = np.atleast_2d(np.asarray(parameters, dtype=float))
    n_b = p.shape[0]
    if len(cfgs) != n_b or len(rngs) != n_b:
        raise ValueError(f"{len(cfgs)} participants, {len(rngs)} generators for {n_b} blocks")
    bad = TABLE_5_2.violations(p).any(axis=-1) if n_b else np.zeros(0, bool)
    if np.any(bad):
        raise ValueError(f"parameters outside Table 5.2 bounds: {p[bad].tolist()}")
    prev = (
        np.full((n_b, 3), np.nan)
        if previous is None
        else np.atleast_2d(np.asarray(previous, dtype=float))
    )
    k_arr = np.broadcast_to(np.asarray(block, dtype=int), (n_b,))
    if n_blocks is None:
        n_arr = np.array([c.protocol.n_blocks for c in cfgs], dtype=int)
    else:
        n_arr = np.broadcast_to(np.asarray(n_blocks, dtype=int), (n_b,))
    shapes = bundled_stance_shapes()
    plans = [_plan_block(cfgs[i], rngs[i], p[i], int(k_arr[i]), int(n_arr[i])) for i in range(n_b)]
    # the blocks' cycles and the carry-over anchors (the noise-free scores at each block's
    # previous parameters) in one integration, each exactly as its own call
    with_prev = np.flatnonzero(np.isfinite(prev).all(axis=1)).tolist()
    trajs, scores = integrate_with_scores(
        [pl.inputs for pl in plans],
        cfgs,
        [cfgs[j] for j in with_prev],
        [prev[j][None, :] for j in with_prev],
        shapes,
    )
    anchors = {
        j: (float(c_prev[0]), float(a_prev[0]))
        for j, (c_prev, a_prev) in zip(with_prev, scores, strict=True)
    }
    out = []
    for i in range(n_b):
        table, cyc, felt = _finish_block(plans[i], trajs[i], rngs[i])
        fg = FeltGait(np.array([felt[0]]), np.array([felt[1]]), np.array([felt[2]]))
        lc, la = noise_free_scores(p[i][None, :], fg, cfgs[i].preference, cfgs[i].scale)
        # the rating noise comes from a child of the block's generator (spawning draws nothing
        # from its stream), so the telemetry stream is exactly the session's
        comfort, assistance = rate_block(
            (float(lc[0]), float(la[0])), anchors.get(i), cfgs[i].scale, rngs[i].spawn(1)[0]
        )
        out.append(
            SimulatedBlock(
                parameters=p[i].copy(),
                telemetry_columns=table,
                comfort=comfort,
                assistance=assistance,
                truth_columns=cyc,
                felt=felt,
                latent=(float(lc[0]), float(la[0])),
            )
        )
    return out


def simulate_block(
    cfg: VirtualParticipantConfig,
    parameters: ArrayLike,
    rng: np.random.Generator,
    previous: ArrayLike | None = None,
    block: int = 0,
    n_blocks: int | None = None,
) -> SimulatedBlock:
    """Walk ONE block of `cfg.protocol.cycles_per_block` cycles at `parameters` (3,).

    Same physics, stride-to-stride variability, drift (at position `block` of an `n_blocks`
    session), adaptation transient, sensor noise, corruption and rating model as
    `simulate_session`. Carry-over: with `previous` (the parameters of the block walked before),
    the felt score is (1 - c) latent + c anchor, with the anchor the noise-free score at
    `previous` (the session carries the previous block's realised felt score instead; both are
    the same to within the previous block's cycle variability).

    Random draws: the telemetry draws from `rng` in the session's order (corruption kinds,
    cycle perturbations, glitches, sensor noise, dropouts), so walking the blocks of a session
    one after the other with the session's generator (after `random_schedule`) reproduces its
    telemetry exactly; the rating noise comes from `rng.spawn(1)[0]`, which leaves that stream
    untouched (the session draws all ratings at its end instead).
    """
    return simulate_blocks(
        [cfg],
        np.asarray(parameters, dtype=float)[None, :],
        [rng],
        None if previous is None else np.asarray(previous, dtype=float)[None, :],
        block,
        n_blocks,
    )[0]
