"""The virtual ELSA participant: a simulated session in the raw data contract.

A participant walks the protocol of Section 7.1.2 (``protocol.random_schedule``): blocks of
gait cycles at fixed parameters, random admissible updates between blocks, two ratings per
block over its last cycles. Each cycle is simulated by ``ankle_model.simulate_cycles`` with
stride-to-stride variability (AR(1) across cycles), slow session drift (fatigue), a short
adaptation transient after each parameter change, sensor noise and quantisation, and a few
corrupted cycles (missed or double heel strike in the state channel, telemetry dropouts)
that the feature stage has to reject. Everything is drawn from one seeded generator.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from tqdm import tqdm

from elsa_hitl.device import TABLE_5_2, TUNED_PARAMETERS, Actuator, FixedController
from elsa_hitl.healthy import StanceShapes, bundled_healthy_curves, stance_shapes
from elsa_hitl.sim.ankle_model import BodyModel, CycleInputs, CycleTrajectories, simulate_cycles
from elsa_hitl.sim.protocol import ProtocolConfig, random_schedule
from elsa_hitl.sim.ratings import (
    FeltGait,
    Preference,
    RatingScale,
    noise_free_scores,
    rate,
    rate_block,
)

FloatArray = NDArray[np.float64]

CORRUPTIONS = ("missed_hs", "double_hs", "dropout")


@dataclass(frozen=True)
class GaitConfig:
    """The participant's unperturbed gait."""

    mass_kg: float = 75.0
    """Body mass [kg]."""
    speed_kmh: float = 1.0
    """Treadmill speed [km/h]; 1.0 km/h is the speed of the bundled healthy reference."""
    stride_s_at_ref: float = 1.8
    """Stride time at the reference speed of 1 km/h [s]."""
    stride_speed_exponent: float = 0.45
    """Stride time scales as (speed / 1 km/h)^-exponent (stride frequency rises with roughly
    the square root of speed at slow walking) [-]."""
    stance_frac: float = 0.64
    """Stance share of the cycle; 0.64 is the healthy toe-off at 1 km/h (Moreira P1 GRF)."""
    theta_hs_deg: float = 0.5
    """Ankle angle at heel strike [deg]."""
    contact_angle_deg: float = 16.0
    """Foot-to-ground angle at initial contact [deg]."""
    progression_amp_deg: float = 32.0
    """Shank progression over the flat foot, MPA to the healthy dorsiflexion peak [deg]."""

    @property
    def stride_s(self) -> float:
        """Mean stride time at the configured speed [s]."""
        return float(self.stride_s_at_ref * (self.speed_kmh / 1.0) ** (-self.stride_speed_exponent))


@dataclass(frozen=True)
class Variability:
    """Stride-to-stride variability: AR(1) across consecutive cycles with coefficient ``ar``."""

    ar: float = 0.5
    """Lag-one autocorrelation of the cycle perturbations [-]."""
    stride_cv: float = 0.025
    """Coefficient of variation of stride time [-]."""
    stance_frac_sd: float = 0.008
    """Sd of the stance share [-]."""
    progression_cv: float = 0.02
    """Coefficient of variation of the progression amplitude [-]."""
    load_cv: float = 0.02
    """Coefficient of variation of limb load [-]."""
    theta_hs_sd_deg: float = 0.8
    """Sd of the heel-strike angle [deg]."""
    contact_sd_deg: float = 1.0
    """Sd of the foot-ground contact angle [deg]."""


@dataclass(frozen=True)
class Drift:
    """Slow changes across the session and after each parameter change."""

    fatigue_stride: float = 0.03
    """Relative stride-time increase from the first to the last cycle of the session [-]."""
    fatigue_load: float = -0.03
    """Relative limb-load change over the session [-]."""
    adaptation_cycles: float = 6.0
    """Time constant of the re-adaptation after a parameter change [cycles]."""
    adaptation_stride: float = 0.04
    """Relative stride-time increase on the first cycle after a change (caution) [-]."""
    adaptation_progression: float = -0.05
    """Relative progression change on the first cycle after a change [-]."""


@dataclass(frozen=True)
class SensorModel:
    """Telemetry acquisition: sampling, noise and quantisation."""

    sample_rate_hz: float = 500.0
    """Telemetry sample rate (ELSA-like) [Hz]."""
    angle_noise_deg: float = 0.05
    """White noise on the joint angle [deg]."""
    angle_lsb_deg: float = 360.0 / 16384
    """Angle quantisation step (14-bit absolute encoder) [deg]."""
    torque_noise_nm: float = 0.6
    """White noise on the torque reconstructed from actuation [N m]."""
    torque_lsb_nm: float = 0.01
    """Torque quantisation step [N m]."""
    velocity_noise_dps: float = 1.5
    """White noise on the encoder velocity [deg/s]."""
    lead_s: float = 0.4
    """Recording before the first heel strike of a block [s]."""
    tail_s: float = 0.3
    """Recording after the last heel strike of a block [s]."""


@dataclass(frozen=True)
class CorruptionModel:
    """Rates of corrupted cycles, drawn independently per cycle (one kind at most)."""

    p_missed_hs: float = 0.012
    """Heel strike missed by the controller: it stays in swing mode for the stance."""
    p_double_hs: float = 0.015
    """Spurious second heel-strike detection shortly after the real one (state-channel glitch)."""
    p_dropout: float = 0.02
    """Telemetry dropout: a run of empty samples inside the cycle."""
    dropout_s: tuple[float, float] = (0.03, 0.15)
    """Range of dropout durations [s]."""
    double_hs_delay_s: tuple[float, float] = (0.05, 0.12)
    """Range of delays of the spurious heel strike [s]."""
    double_hs_gap_s: tuple[float, float] = (0.016, 0.04)
    """Range of the spurious swing blip before it [s]."""


@dataclass(frozen=True)
class VirtualParticipantConfig:
    """Everything that defines one simulated session (the `acquire` section maps onto it)."""

    participant_id: str = "VP01"
    side: str = "right"
    seed: int = 20240601
    gait: GaitConfig = field(default_factory=GaitConfig)
    variability: Variability = field(default_factory=Variability)
    drift: Drift = field(default_factory=Drift)
    sensor: SensorModel = field(default_factory=SensorModel)
    corruption: CorruptionModel = field(default_factory=CorruptionModel)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    preference: Preference = field(default_factory=Preference)
    scale: RatingScale = field(default_factory=RatingScale)
    controller: FixedController = field(default_factory=FixedController)
    actuator: Actuator = field(default_factory=Actuator)
    body: BodyModel = field(default_factory=BodyModel)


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


def _ar1(rng: np.random.Generator, n: int, rho: float) -> FloatArray:
    """Unit-variance AR(1) sequence of length n."""
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    s = np.sqrt(1.0 - rho**2)
    for i in range(1, n):
        x[i] = rho * x[i - 1] + s * e[i]
    return x


def _cycle_inputs(
    cfg: VirtualParticipantConfig,
    rng: np.random.Generator,
    params: FloatArray,
    n_total: int,
    session_pos: FloatArray,
    since_change: FloatArray,
    missed: NDArray[np.bool_],
) -> CycleInputs:
    g, v, d = cfg.gait, cfg.variability, cfg.drift
    n = params.shape[0]
    adapt = np.exp(-since_change / d.adaptation_cycles)
    stride = g.stride_s * (1 + v.stride_cv * _ar1(rng, n, v.ar))
    stride *= (1 + d.fatigue_stride * session_pos) * (1 + d.adaptation_stride * adapt)
    stance = g.stance_frac + v.stance_frac_sd * _ar1(rng, n, v.ar)
    amp = g.progression_amp_deg * (1 + v.progression_cv * _ar1(rng, n, v.ar))
    amp *= 1 + d.adaptation_progression * adapt
    load = (1 + v.load_cv * _ar1(rng, n, v.ar)) * (1 + d.fatigue_load * session_pos)
    hs = g.theta_hs_deg + v.theta_hs_sd_deg * _ar1(rng, n + 1, v.ar)
    contact = g.contact_angle_deg + v.contact_sd_deg * _ar1(rng, n, v.ar)
    return CycleInputs(
        stride_s=stride,
        stance_frac=stance,
        d_plant=params[:, 0].copy(),
        theta_trig=params[:, 1].copy(),
        tau_lim=params[:, 2].copy(),
        theta_hs=hs[:-1],
        theta_hs_next=hs[1:],
        contact_angle=contact,
        progression_amp=amp,
        load_gain=load,
        mass_kg=np.full(n, g.mass_kg),
        missed_hs=missed,
    )


def _cycle_truth(
    traj: CycleTrajectories, inputs: CycleInputs, mass: float
) -> dict[str, FloatArray]:
    """Felt / true per-cycle quantities from the noise-free trajectories."""
    dt = traj.dt
    n, n_steps = traj.theta.shape
    t = np.arange(n_steps) * dt
    j_mpa = np.rint(np.nan_to_num(traj.t_mpa) / dt).astype(int)
    drop = traj.theta[np.arange(n), j_mpa] - traj.theta[:, 0]
    win = (t[None, :] >= traj.t_trigger[:, None]) & (t[None, :] < traj.t_po_end[:, None])
    power = -traj.tau * traj.omega * np.pi / 180.0
    energy = np.where(win, power, 0.0).sum(axis=1) * dt
    generated = np.where(win, np.maximum(power, 0.0), 0.0).sum(axis=1) * dt
    peak_tau = np.where(win, traj.tau, -np.inf).max(axis=1)
    peak_vel = np.where(win, -traj.omega, -np.inf).max(axis=1)
    bad = np.isnan(traj.t_trigger)
    return {
        "drop_deg": np.where(bad, np.nan, drop),
        "delay_s": traj.t_trigger - traj.t_mpa,
        "peak_pf_velocity_dps": np.where(bad, np.nan, peak_vel),
        "push_off_s": traj.t_po_end - traj.t_trigger,
        "peak_torque_nm": np.where(bad, np.nan, peak_tau),
        "energy_net_j": np.where(bad, np.nan, energy),
        "energy_generated_j": np.where(bad, np.nan, generated),
        "energy_j_per_kg": np.where(bad, np.nan, generated / mass),
        "onset_pct": 100.0 * traj.t_trigger / inputs.stride_s,
    }


def _sample_block(
    traj: CycleTrajectories, hs_times: FloatArray, t_out: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int8]]:
    """Resample concatenated cycles at the block times t_out (linear interpolation)."""
    idx = np.clip(np.searchsorted(hs_times, t_out, side="right") - 1, 0, len(hs_times) - 2)
    local = (t_out - hs_times[idx]) / traj.dt
    j0 = np.clip(np.floor(local).astype(int), 0, traj.theta.shape[1] - 2)
    frac = local - j0
    out = []
    n_col = traj.theta.shape[1]
    flat0 = idx * n_col + j0  # the same elements as arr[idx, j0], by flat index
    for arr in (traj.theta, traj.omega, traj.tau):
        flat = np.ravel(arr)
        out.append(flat.take(flat0) * (1 - frac) + flat.take(flat0 + 1) * frac)
    fsm = np.ravel(traj.fsm).take(
        idx * n_col + np.clip(np.rint(local).astype(int), 0, traj.fsm.shape[1] - 1)
    )
    return out[0], out[1], out[2], fsm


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
) -> tuple[pd.DataFrame, pd.DataFrame, tuple[float, float, float]]:
    """Sample, add sensor noise and corruption: (block_NNN.csv table, true cycles, felt gait)."""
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
    table = pd.DataFrame(
        {
            "t_s": t_block,
            "ankle_angle_deg": np.round(theta, 4),
            "ankle_torque_nm": np.round(tau, 3),
            "fsm_state": pd.array(fsm, dtype="Int8"),
            "ankle_velocity_dps": np.round(omega, 2),
        }
    )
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
    c = pd.DataFrame(cols)
    # felt gait: mean over the rated cycles that had a heel strike
    r = prot.rated_cycles
    rated = slice(n_c - r, n_c) if 0 < r <= n_c else slice(0, n_c)  # as iloc[-r:]
    clean = kinds[sel][rated] != "missed_hs"
    felt = (
        float(np.nanmean(truth["drop_deg"][sel][rated][clean])),
        float(np.nanmean(truth["onset_pct"][sel][rated][clean])),
        float(np.nanmean(truth["energy_j_per_kg"][sel][rated][clean])),
    )
    return table, c, felt


_INPUT_FIELDS = tuple(f.name for f in dataclasses.fields(CycleInputs))


def _concat_inputs(parts: list[CycleInputs], l_heel: list[float]) -> CycleInputs:
    """Stack the cycles of several blocks, with each block's heel lever as a per-cycle array."""
    cols: dict[str, Any] = {}
    for name in _INPUT_FIELDS:
        if name == "l_heel":
            cols[name] = np.concatenate(
                [np.full(p.stride_s.shape[0], lh) for p, lh in zip(parts, l_heel, strict=True)]
            )
        else:
            cols[name] = np.concatenate([getattr(p, name) for p in parts])
    return CycleInputs(**cols)


def _slice_traj(traj: CycleTrajectories, rows: slice, n_steps: int) -> CycleTrajectories:
    """Rows of one block, cut to the step count its own integration would have had."""
    return CycleTrajectories(
        dt=traj.dt,
        theta=traj.theta[rows, :n_steps],
        omega=traj.omega[rows, :n_steps],
        tau=traj.tau[rows, :n_steps],
        fsm=traj.fsm[rows, :n_steps],
        t_mpa=traj.t_mpa[rows],
        t_trigger=traj.t_trigger[rows],
        t_heel_off=traj.t_heel_off[rows],
        t_po_end=traj.t_po_end[rows],
        t_toe_off=traj.t_toe_off[rows],
    )


def _integrate(
    inputs: list[CycleInputs],
    cfgs: list[VirtualParticipantConfig],
    shapes: StanceShapes,
    max_cycles: int = 4096,
) -> list[CycleTrajectories]:
    """simulate_cycles for several cycle sets at once, exactly as one call each would give.

    Sets that share the device (controller, actuator) and body model up to the heel lever are
    integrated in one vectorised call (the heel lever travels per cycle), in chunks of at most
    `max_cycles` cycles. Each set's rows are cut to its own step count, so every number equals
    the one of a separate call (the integration is elementwise over cycles).
    """
    dt = 1e-3
    out: list[CycleTrajectories | None] = [None] * len(inputs)
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, cfg in enumerate(cfgs):
        key = (cfg.controller, cfg.actuator, dataclasses.replace(cfg.body, l_heel=0.0))
        groups.setdefault(key, []).append(i)
    for members in groups.values():
        # similar stance durations share a chunk: the stance loop runs to the chunk's longest
        members = sorted(
            members, key=lambda i: float(np.max(inputs[i].stride_s * inputs[i].stance_frac))
        )
        chunk: list[int] = []
        count = 0
        chunks: list[list[int]] = []
        for i in members:
            n = inputs[i].stride_s.shape[0]
            if chunk and count + n > max_cycles:
                chunks.append(chunk)
                chunk, count = [], 0
            chunk.append(i)
            count += n
        if chunk:
            chunks.append(chunk)
        for ids in chunks:
            c0 = cfgs[ids[0]]
            both = _concat_inputs([inputs[i] for i in ids], [cfgs[i].body.l_heel for i in ids])
            traj = simulate_cycles(both, shapes, c0.controller, c0.actuator, c0.body, dt=dt)
            row = 0
            for i in ids:
                n = inputs[i].stride_s.shape[0]
                n_steps = int(np.ceil(inputs[i].stride_s.max() / dt)) + 2
                out[i] = _slice_traj(traj, slice(row, row + n), n_steps)
                row += n
    return [t for t in out if t is not None]


def simulate_session(cfg: VirtualParticipantConfig, progress: bool = True) -> SimulatedSession:
    """Simulate the whole protocol. Deterministic for a given configuration (seed included)."""
    rng = np.random.default_rng(cfg.seed)
    prot = cfg.protocol
    shapes: StanceShapes = stance_shapes(bundled_healthy_curves())
    params = random_schedule(prot, rng, TABLE_5_2)
    telemetry: list[pd.DataFrame] = []
    cyc_rows: list[pd.DataFrame] = []
    felt_rows = []
    blocks = range(prot.n_blocks)
    for k in tqdm(blocks, desc="simulating blocks", disable=not progress):
        plan = _plan_block(cfg, rng, params[k], k, prot.n_blocks)
        traj = simulate_cycles(plan.inputs, shapes, cfg.controller, cfg.actuator, cfg.body)
        table, c, felt_k = _finish_block(plan, traj, rng)
        telemetry.append(table)
        cyc_rows.append(c)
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


# --------------------------------------------------------------------------- one block at a time


@dataclass(frozen=True)
class SimulatedBlock:
    """One walked block: its telemetry and ratings as the raw data contract holds them, plus
    the ground truth of the block (for evaluation only)."""

    parameters: FloatArray
    """p of the block (d_plant, theta_trig, tau_lim), shape (3,)."""
    telemetry: pd.DataFrame
    """The block_NNN.csv table, as `simulate_session` makes it (see `contract_telemetry`)."""
    comfort: int
    """Comfort rating, 0-10."""
    assistance: int
    """Perceived-assistance rating, 0-10."""
    truth_cycles: pd.DataFrame
    """Per cycle: true event times (block time, s), stride, corruption kind (truth only)."""
    felt: tuple[float, float, float]
    """Felt drop [deg], push-off onset [% cycle], push-off energy [J/kg] over the rated cycles."""
    latent: tuple[float, float]
    """Noise-free comfort and assistance scores of this block (no carry-over) [points]."""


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
    shapes = stance_shapes(bundled_healthy_curves())
    plans = [_plan_block(cfgs[i], rngs[i], p[i], int(k_arr[i]), int(n_arr[i])) for i in range(n_b)]
    trajs = _integrate([pl.inputs for pl in plans], cfgs, shapes)
    # carry-over anchors: the noise-free scores at the previous block's parameters
    has_prev = np.isfinite(prev).all(axis=1)
    anchors: dict[int, tuple[float, float]] = {}
    for j in np.flatnonzero(has_prev).tolist():
        c_prev, a_prev = noise_free_block_scores(cfgs[j], prev[j][None, :])
        anchors[j] = (float(c_prev[0]), float(a_prev[0]))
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
                telemetry=table,
                comfort=comfort,
                assistance=assistance,
                truth_cycles=cyc.round(6),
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


def _nominal_inputs(cfg: VirtualParticipantConfig, q: FloatArray) -> CycleInputs:
    """The nominal cycle (module docstring of `nominal_cycle_truth`) at each p of q (m, 3)."""
    g = cfg.gait
    m = q.shape[0]
    ones = np.ones(m)
    return CycleInputs(
        stride_s=g.stride_s * ones,
        stance_frac=g.stance_frac * ones,
        d_plant=q[:, 0].copy(),
        theta_trig=q[:, 1].copy(),
        tau_lim=q[:, 2].copy(),
        theta_hs=g.theta_hs_deg * ones,
        theta_hs_next=g.theta_hs_deg * ones,
        contact_angle=g.contact_angle_deg * ones,
        progression_amp=g.progression_amp_deg * ones,
        load_gain=ones.copy(),
        mass_kg=g.mass_kg * ones,
        missed_hs=np.zeros(m, bool),
    )


def nominal_cycle_truth_many(
    cfgs: list[VirtualParticipantConfig], parameters: list[FloatArray], chunk: int = 512
) -> list[dict[str, FloatArray]]:
    """`nominal_cycle_truth` of several participants at once: parameters[i] (m_i, 3) for
    cfgs[i]; all cycles go through one vectorised integration (`_integrate`)."""
    shapes = stance_shapes(bundled_healthy_curves())
    sets: list[CycleInputs] = []
    owners: list[int] = []
    for i, (cfg, p) in enumerate(zip(cfgs, parameters, strict=True)):
        q = np.atleast_2d(np.asarray(p, dtype=float))
        for lo in range(0, q.shape[0], chunk):
            sets.append(_nominal_inputs(cfg, q[lo : lo + chunk]))
            owners.append(i)
    trajs = _integrate(sets, [cfgs[i] for i in owners], shapes, max_cycles=2048)
    parts: list[list[dict[str, FloatArray]]] = [[] for _ in cfgs]
    for inp, traj, i in zip(sets, trajs, owners, strict=True):
        parts[i].append(_absent_push_off(traj, inp, _cycle_truth(traj, inp, cfgs[i].gait.mass_kg)))
    out = []
    for got in parts:
        got = got or [_cycle_truth_empty()]
        out.append({key: np.concatenate([d[key] for d in got]) for key in got[0]})
    return out


def _absent_push_off(
    traj: CycleTrajectories, inputs: CycleInputs, truth: dict[str, FloatArray]
) -> dict[str, FloatArray]:
    """Nominal cycles whose dorsiflexion never reaches theta_trig have no push-off: their
    drop is the drop to the deepest angle of early stance, push-off "starts" at toe-off
    (delay = toe-off - MPA, onset = toe-off in % of the cycle) and its velocity, duration,
    torque and energies are zero (instead of the session truth's NaN)."""
    none = np.isnan(traj.t_trigger)
    if not none.any():
        return truth
    out = dict(truth)
    n = traj.theta.shape[0]
    j_mpa = np.rint(np.nan_to_num(traj.t_mpa) / traj.dt).astype(int)
    drop = traj.theta[np.arange(n), j_mpa] - traj.theta[:, 0]
    out["drop_deg"] = np.where(none, drop, truth["drop_deg"])
    out["delay_s"] = np.where(none, traj.t_toe_off - traj.t_mpa, truth["delay_s"])
    out["onset_pct"] = np.where(none, 100.0 * traj.t_toe_off / inputs.stride_s, truth["onset_pct"])
    for key in (
        "peak_pf_velocity_dps",
        "push_off_s",
        "peak_torque_nm",
        "energy_net_j",
        "energy_generated_j",
        "energy_j_per_kg",
    ):
        out[key] = np.where(none, 0.0, truth[key])
    return out


def _cycle_truth_empty() -> dict[str, FloatArray]:
    keys = (
        "drop_deg",
        "delay_s",
        "peak_pf_velocity_dps",
        "push_off_s",
        "peak_torque_nm",
        "energy_net_j",
        "energy_generated_j",
        "energy_j_per_kg",
        "onset_pct",
    )
    return {k: np.zeros(0) for k in keys}


def nominal_cycle_truth(
    cfg: VirtualParticipantConfig, parameters: ArrayLike
) -> dict[str, FloatArray]:
    """True per-cycle quantities (`_cycle_truth` keys) of the nominal cycle at each p (m, 3).

    The nominal cycle is the participant's unperturbed gait: mean stride, stance share,
    progression, contact and heel-strike angles, unit load, no fatigue drift, no adaptation
    transient, no corruption, no sensor noise. Vectorised over p (one cycle per row). Where
    the trigger angle is never reached the push-off is absent (`_absent_push_off`).
    """
    p = np.atleast_2d(np.asarray(parameters, dtype=float))
    return nominal_cycle_truth_many([cfg], [p])[0]


def noise_free_block_scores(
    cfg: VirtualParticipantConfig, parameters: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Noise-free comfort and assistance [points] at each p (m, 3): the latent scores of the
    rating model on the nominal cycle's felt gait (no carry-over, no noise, no rounding)."""
    p = np.atleast_2d(np.asarray(parameters, dtype=float))
    tr = nominal_cycle_truth(cfg, p)
    felt = FeltGait(tr["drop_deg"], tr["onset_pct"], tr["energy_j_per_kg"])
    return noise_free_scores(p, felt, cfg.preference, cfg.scale)
