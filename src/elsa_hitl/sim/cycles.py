"""Cycles of a virtual participant: their drive, their batched integration, their truth.

`_cycle_inputs` draws the per-cycle drive of the ankle model (stride-to-stride variability as
AR(1) across cycles, fatigue drift over the session, the adaptation transient after a
parameter change); `_integrate` runs `ankle_model.simulate_cycles` for many cycle sets in one
vectorised call, exactly as one call each; `_cycle_truth` gives the felt / true per-cycle
quantities of the noise-free trajectories. The nominal cycle (the participant's unperturbed
gait) and its truth, `nominal_cycle_truth`, serve the truth oracle and the rating carry-over.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from elsa_hitl.healthy import StanceShapes, bundled_stance_shapes
from elsa_hitl.sim.ankle_model import CycleInputs, CycleTrajectories, simulate_cycles
from elsa_hitl.sim.config import VirtualParticipantConfig
from elsa_hitl.sim.ratings import FeltGait, noise_free_scores

FloatArray = NDArray[np.float64]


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
    """Felt / true per-cycle quantities from the noise-free trajectories. Push-off window
    ``t_trigger <= t < t_po_end`` (t = j dt), power ``P = -tau omega pi / 180`` [W]: net and
    generated (P > 0) energy are its window sums times dt, the peaks the window's largest
    torque and plantarflexion velocity (`_window_sums`, compiled)."""
    dt = traj.dt
    n = traj.theta.shape[0]
    j_mpa = np.rint(np.nan_to_num(traj.t_mpa) / dt).astype(int)
    drop = traj.theta[np.arange(n), j_mpa] - traj.theta[:, 0]
    sums = np.empty((4, n))
    _window_sums(traj.tau, traj.omega, traj.t_trigger, traj.t_po_end, dt, sums)
    energy, generated = sums[0] * dt, sums[1] * dt
    peak_tau, peak_vel = sums[2], sums[3]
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


@numba.njit(cache=True, nogil=True)
def _block_sum(a: Any, lo: int, n: int) -> float:  # pragma: no cover
    """NumPy's pairwise sum of a run of at most 128 terms a[lo:lo + n]: under 8 terms one
    by one from -0.0, else 8 interleaved accumulators combined as ((r0 + r1) + (r2 + r3)) +
    ((r4 + r5) + (r6 + r7)), then the remainder one by one."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    full = n - n % 8
    while i < full:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return float(res)


@numba.njit(cache=True, nogil=True)
def _pairwise_sum(a: Any, n: int) -> float:  # pragma: no cover
    """Sum of a[:n] in NumPy's pairwise order (numpy/_core/src/umath/loops_utils.h.src,
    PW_BLOCKSIZE 128): a run of more than 128 terms is split at half its length rounded
    down to a multiple of 8 and the halves' sums added, left + right; runs of at most 128
    are `_block_sum`. The recursion is walked with an explicit stack (numba's cache cannot
    hold a recursive function)."""
    if n <= 128:
        return _block_sum(a, 0, n)
    lo_at = np.empty(64, dtype=np.int64)
    n_at = np.empty(64, dtype=np.int64)
    stage = np.zeros(64, dtype=np.int64)
    values = np.empty(64)
    top, v_top = 0, 0
    lo_at[0], n_at[0] = 0, n
    while top >= 0:
        lo, m = lo_at[top], n_at[top]
        if m <= 128:
            values[v_top] = _block_sum(a, lo, m)
            v_top += 1
            top -= 1
            continue
        half = m // 2
        half -= half % 8
        if stage[top] == 0:  # the left half first
            stage[top] = 1
            top += 1
            lo_at[top], n_at[top], stage[top] = lo, half, 0
        elif stage[top] == 1:  # then the right half
            stage[top] = 2
            top += 1
            lo_at[top], n_at[top], stage[top] = lo + half, m - half, 0
        else:  # both done: left + right
            values[v_top - 2] = values[v_top - 2] + values[v_top - 1]
            v_top -= 1
            top -= 1
    return float(values[0])


@numba.njit(cache=True, nogil=True)
def _window_sums(
    tau: Any, omega: Any, t_trig: Any, t_end: Any, dt: float, out: Any
) -> None:  # pragma: no cover
    """Per row of tau, omega (n, n_steps): out[0] the sum of P over the push-off window,
    out[1] of max(P, 0), out[2] the largest torque and out[3] the largest -omega in it
    (-inf for an empty window). The sums are NumPy's ``np.where(win, x, 0.0).sum(axis=1)``
    to the last bit: every step of the row enters (0.0 outside the window), added in
    NumPy's pairwise order onto its identity 0.0."""
    n, n_steps = tau.shape
    p_row = np.empty(n_steps)
    g_row = np.empty(n_steps)
    scale = np.pi
    for i in range(n):
        lo, hi = t_trig[i], t_end[i]
        peak_tau = -np.inf
        peak_vel = -np.inf
        for j in range(n_steps):
            t = j * dt
            if t >= lo and t < hi:
                p = -tau[i, j] * omega[i, j] * scale / 180.0
                p_row[j] = p
                g_row[j] = p if (p > 0.0 or np.isnan(p)) else 0.0
                if tau[i, j] > peak_tau:
                    peak_tau = tau[i, j]
                if -omega[i, j] > peak_vel:
                    peak_vel = -omega[i, j]
            else:
                p_row[j] = 0.0
                g_row[j] = 0.0
        out[0, i] = 0.0 + _pairwise_sum(p_row, n_steps)
        out[1, i] = 0.0 + _pairwise_sum(g_row, n_steps)
        out[2, i] = peak_tau
        out[3, i] = peak_vel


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
    the one of a separate call (the integration is elementwise over cycles); the swing of a
    set's cycles is computed on that step count only (`simulate_cycles` n_cols), not on the
    columns of the call's longest stride, which the cut drops.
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
            steps = [int(np.ceil(inputs[i].stride_s.max() / dt)) + 2 for i in ids]
            sizes = [inputs[i].stride_s.shape[0] for i in ids]
            n_cols = np.repeat(np.asarray(steps, dtype=np.intp), sizes)
            traj = simulate_cycles(
                both, shapes, c0.controller, c0.actuator, c0.body, dt=dt, n_cols=n_cols
            )
            row = 0
            for i, n, n_steps in zip(ids, sizes, steps, strict=True):
                out[i] = _slice_traj(traj, slice(row, row + n), n_steps)
                row += n
    return [t for t in out if t is not None]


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
    shapes = bundled_stance_shapes()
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
    return noise_free_block_scores_many([cfg], [parameters])[0]


def noise_free_block_scores_many(
    cfgs: list[VirtualParticipantConfig], parameters: list[ArrayLike]
) -> list[tuple[FloatArray, FloatArray]]:
    """`noise_free_block_scores` of several participants (parameters[i] (m_i, 3) for cfgs[i])
    in one vectorised integration; each result equals its own call (`_integrate`)."""
    return integrate_with_scores([], [], cfgs, parameters)[1]


def integrate_with_scores(
    inputs: list[CycleInputs],
    cfgs: list[VirtualParticipantConfig],
    score_cfgs: list[VirtualParticipantConfig],
    score_parameters: list[ArrayLike],
    shapes: StanceShapes | None = None,
) -> tuple[list[CycleTrajectories], list[tuple[FloatArray, FloatArray]]]:
    """`_integrate(inputs, cfgs)` and `noise_free_block_scores(score_cfgs[i],
    score_parameters[i])` for every i, all cycles in one vectorised integration (the stance
    loop's cost per time step is shared); every number equals that of its own call."""
    shapes = shapes or bundled_stance_shapes()
    ps = [np.atleast_2d(np.asarray(p, dtype=float)) for p in score_parameters]
    nominal = [_nominal_inputs(cfg, p) for cfg, p in zip(score_cfgs, ps, strict=True)]
    trajs = _integrate([*inputs, *nominal], [*cfgs, *score_cfgs], shapes)
    scores = []
    for cfg, p, inp, traj in zip(score_cfgs, ps, nominal, trajs[len(inputs) :], strict=True):
        tr = _absent_push_off(traj, inp, _cycle_truth(traj, inp, cfg.gait.mass_kg))
        felt = FeltGait(tr["drop_deg"], tr["onset_pct"], tr["energy_j_per_kg"])
        scores.append(noise_free_scores(p, felt, cfg.preference, cfg.scale))
    return trajs[: len(inputs)], scores
