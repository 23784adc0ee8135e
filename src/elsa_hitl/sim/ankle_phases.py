"""The steps of the ankle model, one per FSM phase and rocker (Eq. 3.1 per phase).

`ankle_model.simulate_cycles` drives these functions (the stance loop is in `ankle_stance`).
Each stance step advances the cycles of one phase by a step ``dt`` from the state at ``t_j``
(``th`` [deg], ``om`` [deg/s]) to ``t_{j+1}``, element by element over cycles (arrays of
shape (n,), or the cycles of one subset), with the damping implicit (semi-implicit Euler).
The operations and their order are those of the original single loop, so the trajectories
are bit-identical; in particular a step's caller keeps the result of every branch for every
cycle and selects afterwards.

Units: theta [deg], omega [deg/s], torque [N m] (plantarflexion positive), time [s].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import (
    FSM_SWING,
    Actuator,
    FixedController,
)

if TYPE_CHECKING:
    from elsa_hitl.sim.ankle_model import BodyModel, CycleInputs

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

RAD_PER_DEG = np.pi / 180.0


def interp_steps(x: FloatArray, xp: FloatArray, fp: FloatArray) -> FloatArray:
    """np.interp of a (steps, cycles) array, evaluated cycle by cycle: x then rises from one
    element to the next, which numpy's interval search exploits; the values are the same."""
    if x.ndim != 2:
        return np.asarray(np.interp(x, xp, fp), dtype=float)
    return np.asarray(np.interp(np.ascontiguousarray(x.T), xp, fp).T, dtype=float)


def spring(theta: FloatArray, act: Actuator) -> FloatArray:
    """Passive parallel spring, engaged in dorsiflexion past its rest angle:
    ``tau_s = k_s max(theta - theta_s0, 0)`` [N m]."""
    return act.spring_k * np.maximum(theta - act.spring_theta0, 0.0)


# ---- FSM 1: heel rocker ------------------------------------------------------------------------


def heel_rocker(
    th: FloatArray,
    m_heel: FloatArray,
    d_plant: FloatArray,
    den_h: FloatArray,
    phi: FloatArray,
    not_flat: BoolArray,
    ctl: FixedController,
    dt: float,
) -> tuple[FloatArray, BoolArray, FloatArray]:
    """Heel rocker (FSM 1): quasi-static Eq. 3.1 against the heel-lever moment,
    ``k_plant (theta' - theta_eq) + d_plant (theta' - theta) / dt = m_heel``, so
    ``theta' = (m_heel + k_plant theta_eq + d_plant theta / dt) / (k_plant + d_plant / dt)``
    (``den_h``) and ``tau = k_plant (theta' - theta_eq) + d_plant (theta' - theta) / dt``.
    The foot lands (foot flat) where it is not yet flat (not_flat) and theta' meets the shank
    progression phi. All arrays (n,). Returns (theta' [deg], lands, tau [N m])."""
    kp, dp = ctl.k_plant, d_plant
    th_h = (m_heel + kp * ctl.theta_eq + dp * th / dt) / den_h
    lands = not_flat & (th_h <= phi)
    tau_heel = kp * (th_h - ctl.theta_eq) + dp * (th_h - th) / dt
    return th_h, lands, tau_heel


# ---- FSM 1 after foot flat, FSM 2: ankle rocker ---------------------------------------------


@dataclass(frozen=True)
class RockerGains:
    """Eq. 3.1 gains of the flat foot per cycle, (n,) each: the plantar gains before rollover
    (FSM 1), the dorsi gains in it (FSM 2). They change only when a cycle enters rollover, so
    the stance loop builds them then (`of`), not every step."""

    k: FloatArray
    """Stiffness k [N m/deg]."""
    d: FloatArray
    """Damping d [N m/(deg/s)]."""
    k_theta_eq: FloatArray
    """k theta_eq [N m]."""
    den: FloatArray
    """Implicit denominator k_b + b_b / dt + k + d / dt [N m/deg]."""

    @classmethod
    def of(
        cls,
        rollover: BoolArray,
        d_plant: FloatArray,
        den_f_dors: float,
        den_f_plant: FloatArray,
        ctl: FixedController,
    ) -> RockerGains:
        """The gains of each cycle, (n,) each, given whether it is in rollover."""
        k = np.where(rollover, ctl.k_dors, ctl.k_plant)
        return cls(
            k=k,
            d=np.where(rollover, ctl.d_dors, d_plant),
            k_theta_eq=k * ctl.theta_eq,
            den=np.where(rollover, den_f_dors, den_f_plant),
        )


def ankle_rocker(
    th: FloatArray,
    body_drive0: FloatArray,
    gains: RockerGains,
    ctl: FixedController,
    body: BodyModel,
    dt: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Foot flat before the trigger (FSM 1 after foot flat, FSM 2 rollover): the compliant
    body coupling ``k_b (phi - theta') + b_b (dphi - (theta' - theta) / dt)`` balances Eq. 3.1
    with the plantar gains (FSM 1) or the dorsi gains (FSM 2) (`RockerGains`):
    ``theta' = (body_drive + k theta_eq + d theta / dt) / (k_b + b_b / dt + k + d / dt)``,
    ``body_drive = k_b phi + b_b dphi + b_b theta / dt``,
    ``tau = k (theta' - theta_eq) + d (theta' - theta) / dt``.
    All arrays (n,). Returns (theta' [deg], tau [N m], body_drive [N m]); push-off reuses
    body_drive."""
    k_i, d_i = gains.k, gains.d
    body_drive = body_drive0 + body.body_damping * th / dt
    th_f = (body_drive + gains.k_theta_eq + d_i * th / dt) / gains.den
    tau_f = k_i * (th_f - ctl.theta_eq) + d_i * (th_f - th) / dt
    return th_f, tau_f, body_drive


# ---- FSM 3: push-off, forefoot rocker -------------------------------------------------------


def push_off_motor(
    tn: float,
    t_trig: FloatArray,
    motor0: FloatArray,
    span: FloatArray,
    tau_lim: FloatArray,
    om: FloatArray,
    at_target: BoolArray,
    ctl: FixedController,
    act: Actuator,
) -> FloatArray:
    """Motor torque in push-off [N m], (n,): a time-based ramp from its value at the trigger
    ``m0`` to ``tau_lim`` over the rise time, ``cmd = min(m0 + (tau_lim - m0) clip((t' -
    t_trig) / t_rise, 0, 1), tau_lim)`` (span = tau_lim - m0, fixed from the trigger on),
    capped by the linear torque-speed curve ``avail = tau_stall clip(1 - max(-omega, 0) /
    omega_0, 0, 1)``; zero once the foot has reached the target angle.

    The clips are a maximum and a minimum: t' > t_trig in push-off, so the ramp's argument is
    positive (min(max()) and clip then agree bit for bit; they differ only on -0.0), and
    ``1 - max(-omega, 0) / omega_0`` is at most 1 (its upper clip is the identity)."""
    ramp = np.minimum(np.maximum((tn - t_trig) / ctl.rise_time_s, 0.0), 1.0)
    motor_cmd = np.minimum(motor0 + span * ramp, tau_lim)
    pf_vel = np.maximum(-om, 0.0)
    avail = act.stall_torque * np.maximum(1.0 - pf_vel / act.no_load_velocity, 0.0)
    motor = np.minimum(motor_cmd, avail)
    motor[at_target] = 0.0
    return motor


def push_off_flat(
    body_drive: FloatArray, motor: FloatArray, act: Actuator, body: BodyModel, dt: float
) -> tuple[FloatArray, FloatArray]:
    """Push-off with the heel still down: the body coupling balances spring plus motor,
    ``theta' = (body_drive - motor + k_s theta_s0) / (k_b + b_b / dt + k_s)`` (spring engaged;
    ``(body_drive - motor) / (k_b + b_b / dt)`` below its rest angle),
    ``tau = tau_s(theta') + motor``. Arrays (n,). Returns (theta' [deg], tau [N m])."""
    kb, bb = body.body_stiffness, body.body_damping
    ks = act.spring_k
    net = body_drive - motor
    th_p = (net + ks * act.spring_theta0) / (kb + bb / dt + ks)
    below = th_p < act.spring_theta0
    if below.any():
        th_p = np.where(below, net / (kb + bb / dt), th_p)
    tau_p = spring(th_p, act) + motor
    return th_p, tau_p


def forefoot_rocker(
    th: FloatArray,
    om: FloatArray,
    m_fore: FloatArray,
    motor: FloatArray,
    lifts: BoolArray,
    free: BoolArray,
    at_target: BoolArray,
    den_o: FloatArray,
    c: float,
    ctl: FixedController,
    act: Actuator,
    dt: float,
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """Forefoot rocker (heel off): the foot plantarflexes under the torque difference against
    the vaulted body's inertia I and the load-scaled damping b(w),
    ``omega' = (omega + c (m_fore - tau_s(theta) - motor)) / (1 + c b(w))`` with
    ``c = dt (180 / pi) / I`` (``den_o`` = 1 + c b(w)), limited to ``-omega_max``, and
    ``theta' = theta + omega' dt``; a foot that reaches ``theta_tar`` stops there, bearing at
    most m_fore. At heel lift the dorsiflexion velocity is dropped. Arrays (n,). Returns
    (theta' [deg], omega' [deg/s], tau [N m], reach)."""
    drive = m_fore - spring(th, act) - motor
    om_start = np.where(lifts, np.minimum(om, 0.0), om)
    om_o = (om_start + c * drive) / den_o
    om_o = np.maximum(om_o, -act.max_velocity)
    th_o = th + om_o * dt
    reach = free & (at_target | (th_o <= ctl.theta_tar))
    if not reach.any():
        return th_o, om_o, spring(th_o, act) + motor, reach
    th_o[reach] = ctl.theta_tar
    om_o[reach] = 0.0
    tau_so = spring(th_o, act) + motor
    return th_o, om_o, np.where(reach, np.minimum(m_fore, tau_so), tau_so), reach


@dataclass(frozen=True)
class PushOffCycles:
    """The per-cycle inputs of a push-off step, arrays of shape (n,) over all cycles (`mask`
    selects the cycles in push-off; the others' results are discarded)."""

    mask: BoolArray
    """The cycles in push-off (live and triggered)."""
    th: FloatArray
    """Ankle angle at t_j [deg]."""
    om: FloatArray
    """Ankle velocity at t_j [deg/s]."""
    m_fore: FloatArray
    """Body-weight moment at the forefoot [N m]."""
    body_drive: FloatArray
    """Body coupling drive of the flat foot (`ankle_rocker`) [N m]."""
    den_o: FloatArray
    """Implicit denominator of the heel-off dynamics [-]."""
    motor0: FloatArray
    """Motor torque at the trigger [N m]."""
    span: FloatArray
    """tau_lim - motor0 [N m]."""
    tau_lim: FloatArray
    """Motor torque limit [N m]."""
    t_trig: FloatArray
    """Trigger time [s]."""
    heel_off: BoolArray
    """Heel lifted before this step (only ever in push-off)."""
    at_target: BoolArray
    """Target angle reached before this step (only ever in push-off)."""


def push_off(
    tn: float,
    cyc: PushOffCycles,
    c: float,
    ctl: FixedController,
    act: Actuator,
    body: BodyModel,
    dt: float,
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray, BoolArray, BoolArray]:
    """Push-off (FSM 3): motor torque (`push_off_motor`), heel down (`push_off_flat`) or heel
    off (`forefoot_rocker`); the foot of a cycle in push-off is flat. The heel lifts when
    spring plus motor exceed the body weight's forefoot moment, ``tau_p > m_fore``, and
    relands when the foot dorsiflexes again with ``tau_p < m_fore``. Evaluated on all n
    cycles, element by element as on the push-off ones alone; lifts, reach and free are False
    outside `cyc.mask`. Returns (theta' [deg], tau [N m], omega' [deg/s], lifts, reach, free),
    (n,) each, free = heel off after the step."""
    th, om, m_fore = cyc.th, cyc.om, cyc.m_fore
    motor = push_off_motor(
        tn, cyc.t_trig, cyc.motor0, cyc.span, cyc.tau_lim, om, cyc.at_target, ctl, act
    )
    th_p, tau_p = push_off_flat(cyc.body_drive, motor, act, body, dt)
    lifts = (tau_p > m_fore) & cyc.mask
    lifts &= ~cyc.heel_off
    free = cyc.heel_off & cyc.mask
    free |= lifts
    if not free.any():
        return th_p, tau_p, (th_p - th) / dt, lifts, free, free
    th_o, om_o, tau_o, reach = forefoot_rocker(
        th, om, m_fore, motor, lifts, free, cyc.at_target, cyc.den_o, c, ctl, act, dt
    )
    relands = (om_o > 0.0) & (tau_p < m_fore)
    relands &= ~reach
    free &= ~relands
    th_new = np.where(free, th_o, th_p)
    tau_new = np.where(free, tau_o, tau_p)
    om_new = np.where(free, om_o, (th_new - th) / dt)
    return th_new, tau_new, om_new, lifts, reach, free


# ---- missed heel strike and the FSM state ---------------------------------------------------


def missed_heel_strike(
    hold: NDArray[np.intp],
    th_hold: FloatArray,
    m_pass: FloatArray,
    th: FloatArray,
    new_th: FloatArray,
    new_om: FloatArray,
    new_tau: FloatArray,
    dt: float,
) -> None:
    """Missed heel strike: the swing controller holds position against the rolling load,
    ``theta' = theta_hs + m_pass / k_hold``, ``tau = m_pass``. Written in place into the
    cycles `hold` (indices) of new_th [deg], new_om [deg/s] and new_tau [N m], (n,) each;
    the other cycles keep their step."""
    th_h = th_hold[hold]
    new_th[hold] = th_h
    new_om[hold] = (th_h - th[hold]) / dt
    new_tau[hold] = m_pass[hold]


# ---- FSM 0: swing and the events of the whole trajectory ---------------------------------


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
