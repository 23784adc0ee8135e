"""Swing and the events of the ankle model's trajectories, and the helpers of stance.

`ankle_model.simulate_cycles` calls these after stance (the stance loop is in `ankle_stance`,
the step of each stance phase, with its equation, in `stance_kernel`): swing (FSM 0) on a
minimum-jerk path, the time of maximal plantarflexion and the end of push-off; and the
interpolation and spring of the stance drive terms. Arrays are vectorised over cycles.

Units: theta [deg], omega [deg/s], torque [N m] (plantarflexion positive), time [s].
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import (
    FSM_SWING,
    FixedController,
)

if TYPE_CHECKING:
    from elsa_hitl.sim.ankle_model import BodyModel, CycleInputs

FloatArray = NDArray[np.float64]

RAD_PER_DEG = np.pi / 180.0


def interp_steps(x: FloatArray, xp: FloatArray, fp: FloatArray) -> FloatArray:
    """np.interp of a (steps, cycles) array, evaluated cycle by cycle: x then rises from one
    element to the next, which numpy's interval search exploits; the values are the same."""
    if x.ndim != 2:
        return np.asarray(np.interp(x, xp, fp), dtype=float)
    return np.asarray(np.interp(np.ascontiguousarray(x.T), xp, fp).T, dtype=float)


def swing(
    theta: FloatArray,
    omega: FloatArray,
    tau: FloatArray,
    fsm: NDArray[np.int8],
    t_grid: FloatArray,
    t_stance: FloatArray,
    th_to: FloatArray,
    om_to: FloatArray,
    inputs: CycleInputs,
    ctl: FixedController,
    body: BodyModel,
    dt: float,
    n_cols: NDArray[np.intp] | None = None,
) -> None:
    """Swing (FSM 0), written into the (n, n_steps) arrays in place: a quintic return to the
    next heel-strike angle that starts with the toe-off velocity (no velocity jump) and ends
    at rest, ``p(s) = p0 + V s + c3 s^3 + c4 s^4 + c5 s^5`` with ``s = (t - t_to) / t_move``,
    ``D = theta_hs' - theta_to``, ``V = omega_to t_move``, ``c3 = 10 D - 6 V``,
    ``c4 = -15 D + 8 V``, ``c5 = 6 D - 3 V``; torque ``-(I_foot a + b_sw omega)`` plus the
    stance torque at toe-off released as ``exp(-(t - t_to) / t_release)``. Evaluated on the
    swing samples only, element by element as on the whole grid; a cycle i fills only its
    first n_cols[i] samples (n, default n_steps: all), the rest of its row is left as it is."""
    n, n_steps = theta.shape
    if not all(a.flags.c_contiguous for a in (theta, omega, tau, fsm)):
        raise ValueError("swing writes into C-contiguous trajectories")
    t_sw = inputs.stride_s - t_stance
    t_move = ctl.swing_return_fraction * t_sw
    # the swing of a row is the tail from its first sample at or past toe-off (t_grid rises)
    # to its last column; (row, column) pairs in row-major order, as np.nonzero gives them
    j_sw = np.searchsorted(t_grid, t_stance, side="left")
    end = np.full(n, n_steps) if n_cols is None else np.minimum(n_cols, n_steps)
    counts = np.maximum(end - j_sw, 0)
    rows = np.repeat(np.arange(n), counts)
    cols = np.arange(rows.shape[0]) - np.repeat(np.cumsum(counts) - counts - j_sw, counts)
    flat = rows * n_steps + cols  # the same elements by flat index
    # per-row values spread over a row's swing samples by np.repeat (the values x[rows])
    tm = np.repeat(t_move, counts)
    # t_j >= t_stance on swing samples, so since >= +0.0 and s = since / tm >= 0: the lower
    # clip of s (and a max(since, 0)) are the identity
    since = t_grid[cols] - np.repeat(t_stance, counts)
    q = since / tm
    big_d = inputs.theta_hs_next - th_to
    big_v = om_to * t_move
    c3, c4, c5 = 10 * big_d - 6 * big_v, -15 * big_d + 8 * big_v, 6 * big_d - 3 * big_v
    # once the return is done (s = 1, so s**k = 1) the angle holds its end value and the
    # velocity and acceleration are zero: the polynomial is evaluated on the moving samples,
    # where s = q < 1 (the upper clip of s is the identity too). q rises along a row, so the
    # moving samples of a row are the first ones of its swing, m_counts of them
    moving = np.flatnonzero(q < 1.0)
    starts = np.cumsum(counts) - counts
    m_counts = np.searchsorted(moving, starts + counts) - np.searchsorted(moving, starts)
    theta_sw = np.repeat(th_to + (big_v + c3 + c4 + c5), counts)
    vel = np.zeros(rows.shape[0])
    sm, tmm = q[moving], tm[moving]
    v_m, c3_m, c4_m, c5_m = (np.repeat(x, m_counts) for x in (big_v, c3, c4, c5))
    s2, s3, s4, s5 = sm**2, sm**3, sm**4, sm**5
    theta_sw[moving] = np.repeat(th_to, m_counts) + (v_m * sm + c3_m * s3 + c4_m * s4 + c5_m * s5)
    vel_m = (v_m + 3 * c3_m * s2 + 4 * c4_m * s3 + 5 * c5_m * s4) / tmm
    acc_m = (6 * c3_m * sm + 12 * c4_m * s2 + 20 * c5_m * s3) / tmm**2
    vel[moving] = vel_m
    np.ravel(theta)[flat] = theta_sw
    np.ravel(omega)[flat] = vel
    # the low-level current loop ramps the stance torque down after toe-off: the release
    # term r; where the return is done, the swing torque -(I a + b omega) is -0.0 and
    # -0.0 + r is r, so the sum is only formed on the moving samples (addition commutes)
    tau_to = tau[np.arange(n), np.clip(np.rint(t_stance / dt).astype(int) - 1, 0, n_steps - 1)]
    tau_sw = np.repeat(tau_to, counts) * np.exp(-since / ctl.torque_release_s)
    tau_sw[moving] += -(body.foot_inertia * RAD_PER_DEG * acc_m + body.swing_damping * vel_m)
    np.ravel(tau)[flat] = tau_sw
    np.ravel(fsm)[flat] = FSM_SWING


def max_plantarflexion_time(
    theta: FloatArray, t_grid: FloatArray, t_trig: FloatArray, t_stance: FloatArray
) -> FloatArray:
    """Maximal plantarflexion after heel strike: the time of the minimum angle before the
    trigger (or 40 % of stance without one) [s]. theta (n, n_steps) [deg], t_grid (n_steps,),
    t_trig and t_stance (n,) [s]; only the columns up to the latest limit are read (the first
    minimum of a row lies in its window, the rest of the row is +inf to argmin)."""
    limit = np.where(np.isnan(t_trig), 0.4 * t_stance, t_trig)
    n_win = max(int(np.searchsorted(t_grid, limit.max(), side="right")), 1)
    early_win = t_grid[None, :n_win] <= limit[:, None]
    j_min = np.argmin(np.where(early_win, theta[:, :n_win], np.inf), axis=1)
    return np.asarray(t_grid[j_min])


def push_off_end(
    omega: FloatArray,
    tau: FloatArray,
    t_grid: FloatArray,
    t_trig: FloatArray,
    t_stance: FloatArray,
    ctl: FixedController,
    dt: float,
) -> FloatArray:
    """End of push-off generation on the whole trajectory (the torque release after toe-off
    included): the first sample after the push-off power peak, ``P = -tau omega``, with
    ``P <= 0``, within stance plus six release times (swing dorsiflexion by the motor is not
    push-off); NaN without a trigger [s]. omega, tau (n, n_steps) [deg/s, N m], t_grid
    (n_steps,), t_trig and t_stance (n,) [s]; the trajectories are finite.

    The search for the end runs on the head of the grid, the columns up to the latest window
    end; of the rest of a row (after every trigger) only its largest power counts: above the
    head's peak, the row's first peak lies past its window and it has no end (the window's
    end is taken, as for a row without a sample P <= 0 after its peak). The same result as
    the argmax over the whole row. Zero columns (`simulate_cycles` n_cols) have P = 0, which
    the held end of each swing (zero velocity) has before them, so they cannot be the peak."""
    n, n_steps = tau.shape
    t_end = t_stance + 6 * ctl.torque_release_s
    n_head = min(int(np.searchsorted(t_grid, t_end.max(), side="right")), n_steps)
    head = slice(0, n_head)
    power = -tau[:, head] * omega[:, head]
    after_trig = t_grid[None, head] >= np.nan_to_num(t_trig, nan=np.inf)[:, None]
    peak_search = np.where(after_trig, power, -np.inf)
    j_peak = np.argmax(peak_search, axis=1)
    past_peak = np.arange(n_head)[None, :] > j_peak[:, None]
    near_stance = t_grid[None, head] <= t_end[:, None]
    ended = past_peak & near_stance & (power <= 0.0)
    if n_head < n_steps:
        # max(-tau omega) = -min(tau omega), bit for bit (negation is exact)
        tail_peak = -np.min(tau[:, n_head:] * omega[:, n_head:], axis=1)
        ended[tail_peak > peak_search[np.arange(n), j_peak]] = False
    j_last = np.minimum(np.rint(t_end / dt).astype(int), n_steps - 1)
    j_end = np.where(ended.any(axis=1), np.argmax(ended, axis=1), j_last)
    return np.asarray(np.where(np.isnan(t_trig), np.nan, t_grid[j_end]))
