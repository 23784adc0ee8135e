"""Swing and the events of the ankle model's trajectories.

`ankle_model.simulate_cycles` calls these after stance (the stance loop is in `ankle_stance`,
the step of each stance phase, with its equation, in `stance_kernel`): swing (FSM 0) on a
minimum-jerk path (its samples formed in compiled loops, numba), the time of maximal
plantarflexion and the end of push-off. Arrays are vectorised over cycles.

Units: theta [deg], omega [deg/s], torque [N m] (plantarflexion positive), time [s].
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numba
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
    first n_cols[i] samples (n, default n_steps: all), the rest of its row is left as it is.

    The swing samples of every row (from its first sample at or past toe-off to its last
    column) are formed and written by one compiled loop (`_swing_fill`): s, the release's
    exponential (libm's exp) and, while the return moves (s < 1), the powers of s (s^2 as
    s s, which is NumPy's square; s^3..s^5 by libm's pow); the held samples after it need
    no powers."""
    n, n_steps = theta.shape
    if not all(a.flags.c_contiguous for a in (theta, omega, tau, fsm)):
        raise ValueError("swing writes into C-contiguous trajectories")
    t_sw = inputs.stride_s - t_stance
    t_move = ctl.swing_return_fraction * t_sw
    j_sw = np.searchsorted(t_grid, t_stance, side="left")
    end = np.full(n, n_steps) if n_cols is None else np.minimum(n_cols, n_steps)
    counts = np.maximum(end - j_sw, 0).astype(np.int64)
    big_d = inputs.theta_hs_next - th_to
    big_v = om_to * t_move
    c3, c4, c5 = 10 * big_d - 6 * big_v, -15 * big_d + 8 * big_v, 6 * big_d - 3 * big_v
    # t_j >= t_stance on swing samples, so since >= +0.0 and s = since / t_move >= 0; once
    # the return is done (s >= 1) the angle holds its end value, velocity and acceleration
    # are zero and the swing torque -(I a + b omega) is -0.0, which leaves the release as it is
    held = th_to + (big_v + c3 + c4 + c5)
    tau_to = tau[np.arange(n), np.clip(np.rint(t_stance / dt).astype(int) - 1, 0, n_steps - 1)]
    rows = np.vstack([th_to, held, big_v, c3, c4, c5, t_move, tau_to, t_stance])
    _swing_fill(
        np.ascontiguousarray(t_grid, dtype=np.float64), j_sw.astype(np.int64), counts,
        rows.astype(np.float64), ctl.torque_release_s, body.foot_inertia * RAD_PER_DEG,
        body.swing_damping, theta, omega, tau, fsm,
    )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _swing_fill(
    t_grid: Any,
    j_sw: Any,
    counts: Any,
    rows: Any,
    t_release: float,
    inertia: float,
    damping: float,
    theta: Any,
    omega: Any,
    tau: Any,
    fsm: Any,
) -> None:
    """The swing samples of `swing`, written into the rows; rows (9, n): th_to, the held end
    angle, V, c3, c4, c5, t_move, the toe-off torque and t_stance. With ``since = t_j -
    t_stance``, ``s = since / t_move`` and ``e = exp(-since / t_release)``: while s < 1 (the
    return moving; s rises along a row) ``theta = theta_to + (V s + c3 s^3 + c4 s^4 + c5
    s^5)``, ``omega = (V + 3 c3 s^2 + 4 c4 s^3 + 5 c5 s^4) / t_move``, ``a = (6 c3 s + 12 c4
    s^2 + 20 c5 s^3) / t_move^2`` and ``tau = tau_to e + -(I a + b omega)``; after it the held
    angle, zero velocity and ``tau_to e``."""
    for i in range(counts.shape[0]):
        th_to, held, v, c3, c4, c5 = (
            rows[0, i],
            rows[1, i],
            rows[2, i],
            rows[3, i],
            rows[4, i],
            rows[5, i],
        )
        tm, tau_to, t_st = rows[6, i], rows[7, i], rows[8, i]
        for c in range(counts[i]):
            j = j_sw[i] + c
            since = t_grid[j] - t_st
            q = since / tm
            torque = tau_to * np.exp(-since / t_release)
            if q < 1.0:
                q2 = q * q
                q3, q4, q5 = q**3.0, q**4.0, q**5.0
                theta[i, j] = th_to + (v * q + c3 * q3 + c4 * q4 + c5 * q5)
                vel = (v + 3 * c3 * q2 + 4 * c4 * q3 + 5 * c5 * q4) / tm
                acc = (6 * c3 * q + 12 * c4 * q2 + 20 * c5 * q3) / (tm * tm)
                omega[i, j] = vel
                tau[i, j] = torque + -(inertia * acc + damping * vel)
            else:
                theta[i, j] = held
                omega[i, j] = 0.0
                tau[i, j] = torque
            fsm[i, j] = FSM_SWING


@numba.njit(cache=True, nogil=True)
def _push_off_end(
    omega: Any, tau: Any, t_grid: Any, t_trig: Any, t_end: Any, j_last: Any, j_end: Any
) -> None:
    """Compiled body of `push_off_end`: j_end (n,) receives each row's end step (any step for
    a row without a trigger, whose end is NaN)."""
    for i in range(tau.shape[0]):
        trig = t_trig[i]
        j_end[i] = j_last[i]
        if np.isnan(trig):
            continue
        best, j_peak = -np.inf, 0
        for j in range(tau.shape[1]):
            if t_grid[j] >= trig:
                p = -tau[i, j] * omega[i, j]
                if p > best:
                    best, j_peak = p, j
        for j in range(j_peak + 1, tau.shape[1]):
            if t_grid[j] > t_end[i]:
                break
            if -tau[i, j] * omega[i, j] <= 0.0:
                j_end[i] = j
                break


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

    Row by row in compiled code (`_push_off_end`): the first largest power at or after the
    trigger over the whole row (np.argmax's tie rule), then the first sample past it inside
    the window with P <= 0, else the window's end. Zero columns (`simulate_cycles` n_cols)
    have P = 0, which the held end of each swing (zero velocity) has before them, so they
    cannot be the first peak."""
    t_end = t_stance + 6 * ctl.torque_release_s
    n_steps = tau.shape[1]
    j_last = np.minimum(np.rint(t_end / dt).astype(np.int64), n_steps - 1)
    j_end = np.empty(tau.shape[0], dtype=np.int64)
    _push_off_end(
        omega, tau, np.ascontiguousarray(t_grid, dtype=np.float64), t_trig, t_end, j_last, j_end
    )
    return np.asarray(np.where(np.isnan(t_trig), np.nan, t_grid[j_end]))
