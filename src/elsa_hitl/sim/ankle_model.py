"""One-degree-of-freedom ankle under ELSA's finite-state impedance controller.

The model follows the three stance rockers of clinical gait analysis, each a different
mechanical contact between foot and ground, and Eq. 3.1 of the thesis per FSM phase:

* heel rocker (FSM 1, early stance / plantarflexion): the foot pivots about the heel under
  the body-load moment of the heel lever, ``-w(u) m g l_heel``; the controller resists with
  ``tau = k_plant (theta - theta_eq) + d_plant dtheta`` (Eq. 3.1). The drop ends when the
  forefoot reaches the ground (foot flat), i.e. when theta meets the shank progression.
  Low ``d_plant`` gives a fast, deep drop (foot slap); high ``d_plant`` a slow, small one.
* ankle rocker (FSM 2, rollover / dorsiflexion): the foot is flat; the body rotates the
  shank over it, so theta follows the participant's shank progression phi(u) and the
  controller returns ``tau = k_dors (theta - theta_eq) + d_dors dtheta`` (Eq. 3.1).
* forefoot rocker (FSM 3, push-off): entered when theta reaches ``theta_trig``; the motor
  torque rises in time (time-based assistance, Appendix A.2.3) to at most ``tau_lim`` and adds
  to the passive parallel spring. The heel lifts when this torque exceeds the moment the
  body weight exerts at the forefoot, ``w(u) m g l_fore``; the foot then plantarflexes under
  the torque difference against the effective inertia of the body it vaults. Motor torque
  falls with velocity (linear torque-speed curve) and the joint velocity is limited.
* swing (FSM 0): after toe-off a position controller returns the foot to the next heel-strike
  angle on a minimum-jerk path.

Sign conventions: theta dorsiflexion positive [deg]; tau plantarflexion moment positive
[N m]; mechanical power ``P = -tau * dtheta`` (positive when a plantarflexor moment
plantarflexes the ankle, the push-off generation).

All functions are vectorised over cycles: inputs of shape (n_cycles,), outputs of shape
(n_cycles, n_steps) on a fixed local time grid starting at heel strike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import (
    FSM_EARLY_STANCE,
    FSM_PUSH_OFF,
    FSM_ROLLOVER,
    FSM_SWING,
    Actuator,
    FixedController,
)
from elsa_hitl.healthy import GRAVITY, StanceShapes

FloatArray = NDArray[np.float64]

RAD_PER_DEG = np.pi / 180.0


@dataclass(frozen=True)
class BodyModel:
    """Mechanical constants of the participant-prosthesis system (documented assumptions)."""

    l_heel: float = 0.06
    """Heel lever at initial contact: horizontal distance ankle to heel contact [m]; it
    shrinks linearly to zero as the centre of pressure reaches the ankle (the healthy moment's
    sign change, `StanceShapes.u_cop_at_ankle`)."""
    l_fore: float = 0.15
    """Forefoot lever: ankle to metatarsal heads [m]; with the healthy load share it bounds
    the body-load moment near the healthy peak ankle moment (about 1.4 N m/kg)."""
    body_stiffness: float = 15.0
    """Compliance of the shank progression to ankle torque while the foot is flat: the body
    yields by tau / body_stiffness from its intended progression [N m/deg]."""
    body_damping: float = 0.05
    """Viscous part of that coupling [N m/(deg/s)]."""
    push_off_inertia: float = 0.25
    """Effective inertia about the ankle once the heel lifts (foot plus the share of the
    body the forefoot rocker vaults) [kg m^2]."""
    push_off_damping: float = 0.5
    """Resistance of the loaded limb to plantarflexion velocity once the heel lifts, at full
    load; it scales with the load share, so the unloading foot speeds up and the torque
    decays through the motor's torque-speed curve before toe-off [N m/(deg/s)]."""
    unloaded_damping_share: float = 0.5
    """Share of push_off_damping left when the limb is unloaded (the shank and thigh the
    foot still drives through pre-swing) [-]."""
    foot_inertia: float = 0.012
    """Prosthetic foot inertia about the ankle, used in swing [kg m^2]."""
    post_peak_progression: float = 0.12
    """Further shank progression after the healthy dorsiflexion peak, as a fraction of the
    progression amplitude, reached at toe-off [-]."""
    rollover_onset_velocity: float = 2.0
    """Dorsiflexion velocity that ends FSM 1 (foot flat, rollover begins) [deg/s]."""
    swing_damping: float = 0.01
    """Viscous friction of the foot in swing [N m/(deg/s)]."""
    hold_stiffness: float = 12.0
    """Position-hold stiffness of the swing controller when a heel strike is missed [N m/deg]."""


@dataclass(frozen=True)
class CycleInputs:
    """Per-cycle drive of the ankle model; every field has shape (n_cycles,)."""

    stride_s: FloatArray
    """Stride time, heel strike to next heel strike [s]."""
    stance_frac: FloatArray
    """Stance duration / stride time [-]."""
    d_plant: FloatArray
    """Plantarflexion damping [N m/(deg/s)]."""
    theta_trig: FloatArray
    """Push-off trigger angle [deg]."""
    tau_lim: FloatArray
    """Push-off motor torque limit [N m]."""
    theta_hs: FloatArray
    """Ankle angle at this heel strike [deg]."""
    theta_hs_next: FloatArray
    """Ankle angle at the next heel strike (swing target) [deg]."""
    contact_angle: FloatArray
    """Foot-to-ground angle at initial contact (toes up) [deg]."""
    progression_amp: FloatArray
    """Amplitude of shank progression over the flat foot, MPA to healthy peak [deg]."""
    load_gain: FloatArray
    """Scale of the limb load relative to body weight (fatigue, caution) [-]."""
    mass_kg: FloatArray
    """Body mass [kg]."""
    missed_hs: NDArray[np.bool_]
    """True where the controller misses this heel strike and stays in swing mode."""
    l_heel: FloatArray | None = None
    """Per-cycle heel lever overriding `BodyModel.l_heel` [m] (cycles of several participants
    integrated in one call); None uses the body model's."""


@dataclass(frozen=True)
class CycleTrajectories:
    """Noise-free simulated cycles on the local grid t = j * dt from heel strike.

    Arrays of shape (n_cycles, n_steps); samples past a cycle's stride time are padding
    (the value of the last sample). Event times are of shape (n_cycles,), NaN when absent.
    """

    dt: float
    theta: FloatArray
    """Ankle angle [deg]."""
    omega: FloatArray
    """Ankle velocity [deg/s]."""
    tau: FloatArray
    """Ankle torque, plantarflexion positive [N m]."""
    fsm: NDArray[np.int8]
    """FSM state 0-3."""
    t_mpa: FloatArray
    """Time of maximal plantarflexion after heel strike (foot flat) [s]."""
    t_trigger: FloatArray
    """Entry into push-off (theta reaches theta_trig) [s]."""
    t_heel_off: FloatArray
    """Heel lift, onset of push-off generation [s]."""
    t_po_end: FloatArray
    """End of push-off power generation (power back to <= 0) [s]."""
    t_toe_off: FloatArray
    """Toe-off, end of stance [s]."""


def _interp_rows(x: FloatArray, xp: FloatArray, fp: FloatArray) -> FloatArray:
    return np.interp(x, xp, fp)


def _interp_steps(x: FloatArray, xp: FloatArray, fp: FloatArray) -> FloatArray:
    """np.interp of a (steps, cycles) array, evaluated cycle by cycle: x then rises from one
    element to the next, which numpy's interval search exploits; the values are the same."""
    if x.ndim != 2:
        return np.asarray(np.interp(x, xp, fp), dtype=float)
    return np.asarray(np.interp(np.ascontiguousarray(x.T), xp, fp).T, dtype=float)


def _spring(theta: FloatArray, act: Actuator) -> FloatArray:
    return act.spring_k * np.maximum(theta - act.spring_theta0, 0.0)


def simulate_cycles(
    inputs: CycleInputs,
    shapes: StanceShapes,
    controller: FixedController,
    actuator: Actuator,
    body: BodyModel,
    dt: float = 1e-3,
) -> CycleTrajectories:
    """Integrate every cycle from heel strike to the next heel strike.

    Stance uses semi-implicit Euler (damping implicit) at step ``dt`` [s]; swing is a
    minimum-jerk position trajectory. Returns noise-free trajectories and true events.
    """
    n = inputs.stride_s.shape[0]
    n_steps = int(np.ceil(inputs.stride_s.max() / dt)) + 2
    t_grid = np.arange(n_steps) * dt
    t_stance = inputs.stride_s * inputs.stance_frac
    m = inputs.mass_kg
    ctl, act, bod = controller, actuator, body

    theta = np.zeros((n, n_steps))
    omega = np.zeros((n, n_steps))
    tau = np.zeros((n, n_steps))
    fsm = np.zeros((n, n_steps), dtype=np.int8)

    th = inputs.theta_hs.astype(float).copy()
    om = np.zeros(n)
    foot_flat = np.zeros(n, bool)
    rollover = np.zeros(n, bool)
    triggered = np.zeros(n, bool)
    heel_off = np.zeros(n, bool)
    at_target = np.zeros(n, bool)
    t_trig = np.full(n, np.nan)
    t_heel = np.full(n, np.nan)
    motor0 = np.zeros(n)
    phi0 = inputs.theta_hs - inputs.contact_angle
    amp = inputs.progression_amp
    hold = inputs.missed_hs
    kb, bb = bod.body_stiffness, bod.body_damping
    k_conv = 1.0 / RAD_PER_DEG  # from rad to deg in the heel-off dynamics
    n_stance_max = int(np.ceil(t_stance.max() / dt)) + 1
    l_heel = bod.l_heel if inputs.l_heel is None else inputs.l_heel

    def progression(u: FloatArray) -> FloatArray:
        base = _interp_steps(np.clip(u, 0.0, 1.0), shapes.u, shapes.progression)
        extra = bod.post_peak_progression * np.clip(
            (u - shapes.u_peak) / (1.0 - shapes.u_peak), 0.0, 1.0
        )
        return phi0 + amp * (base + extra)

    c = dt * k_conv / bod.push_off_inertia
    l_heel_c = l_heel if np.ndim(l_heel) == 0 else np.asarray(l_heel)[None, :]
    chunk = 64

    def drive_terms(j0: int, j1: int) -> dict[str, FloatArray]:
        """The state-independent terms of steps j0..j1-1 at once (rows: steps, columns:
        cycles), with the same operations in the same order as a step would do them."""
        t = t_grid[j0:j1][:, None]
        tn = t_grid[j0:j1][:, None] + dt
        u = tn / t_stance[None, :]
        uc = np.clip(u, 0.0, 1.0)
        w = inputs.load_gain[None, :] * _interp_steps(uc, shapes.u, shapes.load_share)
        phi = progression(u)
        phidot = (phi - progression(t / t_stance[None, :])) / dt
        lever = l_heel_c * np.clip(1.0 - u / shapes.u_cop_at_ankle, 0.0, 1.0)
        x_cop = -l_heel_c + (l_heel_c + bod.l_fore) * uc
        m_pass = w * m[None, :] * GRAVITY * x_cop
        return {
            "phi": phi,
            "body_drive0": kb * phi + bb * phidot,
            "m_fore": w * m[None, :] * GRAVITY * bod.l_fore,
            "m_heel": -w * m[None, :] * GRAVITY * lever,
            "den_o": 1.0
            + c
            * bod.push_off_damping
            * (
                bod.unloaded_damping_share
                + (1.0 - bod.unloaded_damping_share) * np.clip(w, 0.0, 1.0)
            ),
            "m_pass": m_pass,
            "th_hold": inputs.theta_hs[None, :] + m_pass / bod.hold_stiffness,
        }

    terms: dict[str, FloatArray] = {}
    # steps are stored in time-major tiles of `chunk` steps (a contiguous row per step) and
    # written to the cycle-major arrays tile by tile; the torque tile has one more row, since
    # a step writes the torque of the next sample
    tile_th = np.zeros((chunk, n))
    tile_om = np.zeros((chunk, n))
    tile_fsm = np.zeros((chunk, n), dtype=np.int8)
    tile_tau = np.zeros((chunk + 1, n))

    def flush(j0: int, rows: int, tau_rows: int) -> None:
        theta[:, j0 : j0 + rows] = tile_th[:rows].T
        omega[:, j0 : j0 + rows] = tile_om[:rows].T
        fsm[:, j0 : j0 + rows] = tile_fsm[:rows].T
        tau[:, j0 : j0 + tau_rows] = tile_tau[:tau_rows].T

    # per-cycle denominators of the implicit steps (same operations, same order)
    den_h = ctl.k_plant + inputs.d_plant / dt
    den_f_dors = kb + bb / dt + ctl.k_dors + ctl.d_dors / dt
    den_f_plant = kb + bb / dt + ctl.k_plant + inputs.d_plant / dt
    # sample j = state at t_j; each step solves the state at t_{j+1} implicitly
    for j in range(n_stance_max):
        if j % chunk == 0:
            terms = drive_terms(j, min(j + chunk, n_stance_max))
            if j > 0:
                flush(j - chunk, chunk, chunk)
                tile_tau[0] = tile_tau[chunk]
                for tile in (tile_th, tile_om, tile_fsm, tile_tau[1:]):
                    tile.fill(0)
        r = j % chunk
        t = t_grid[j]
        write = t < t_stance
        np.copyto(tile_th[r], th, where=write)
        np.copyto(tile_om[r], om, where=write)
        tn = t + dt
        phi = terms["phi"][r]
        m_fore = terms["m_fore"][r]

        # heel rocker (FSM 1): quasi-static Eq. 3.1 against the heel-lever moment
        kp, dp = ctl.k_plant, inputs.d_plant
        m_heel = terms["m_heel"][r]
        # cycles whose step is stored and not overridden by a missed heel strike; branches that
        # no such cycle is in are skipped (their values would be discarded: exact)
        live = write & ~hold
        heel_rocker = bool((live & ~foot_flat).any())
        if heel_rocker:
            th_h = (m_heel + kp * ctl.theta_eq + dp * th / dt) / den_h
            lands = ~foot_flat & (th_h <= phi)
        else:
            th_h = th
            lands = np.zeros(n, bool)
        flat = foot_flat | lands
        # foot flat before the trigger: Eq. 3.1 (plantar gains in FSM 1, dorsi gains in FSM 2)
        k_i = np.where(rollover, ctl.k_dors, kp)
        d_i = np.where(rollover, ctl.d_dors, dp)
        body_drive = terms["body_drive0"][r] + bb * th / dt
        den_f = np.where(rollover, den_f_dors, den_f_plant)
        th_f = (body_drive + k_i * ctl.theta_eq + d_i * th / dt) / den_f
        tau_f = k_i * (th_f - ctl.theta_eq) + d_i * (th_f - th) / dt
        tau_heel = kp * (th_h - ctl.theta_eq) + dp * (th_h - th) / dt if heel_rocker else th
        # the values every cycle outside push-off takes (what the selections below give them)
        lifts = np.zeros(n, bool)
        reach = np.zeros(n, bool)
        free = np.zeros(n, bool)
        new_th = np.where(flat, th_f, th_h)
        new_tau = np.where(flat, tau_f, tau_heel)
        new_om = (new_th - th) / dt
        po = np.flatnonzero(live & triggered)
        if po.size:
            # push-off (FSM 3) on its live cycles only: element by element the same operations
            # as on all cycles (the others' results would be discarded), scattered back
            om_s, th_s, mf_s = om[po], th[po], m_fore[po]
            m0_s, lim_s, bd_s = motor0[po], inputs.tau_lim[po], body_drive[po]
            at_s, flat_s, ho_s = at_target[po], flat[po], heel_off[po]
            # parallel spring + time-based motor torque capped at tau_lim
            ramp = np.clip((tn - t_trig[po]) / ctl.rise_time_s, 0.0, 1.0)
            motor_cmd = np.minimum(m0_s + (lim_s - m0_s) * ramp, lim_s)
            pf_vel = np.maximum(-om_s, 0.0)
            avail = act.stall_torque * np.clip(1.0 - pf_vel / act.no_load_velocity, 0.0, 1.0)
            motor = np.where(at_s, 0.0, np.minimum(motor_cmd, avail))
            ks = act.spring_k
            th_p = (bd_s - motor + ks * act.spring_theta0) / (kb + bb / dt + ks)
            th_p = np.where(th_p < act.spring_theta0, (bd_s - motor) / (kb + bb / dt), th_p)
            tau_p = _spring(th_p, act) + motor
            lifts_s = flat_s & ~ho_s & (tau_p > mf_s)
            # forefoot rocker (heel off): dynamics against the vaulted body
            free_s = ho_s | lifts_s
            drive = mf_s - _spring(th_s, act) - motor
            om_start = np.where(lifts_s, np.minimum(om_s, 0.0), om_s)
            om_o = (om_start + c * drive) / terms["den_o"][r][po]
            om_o = np.maximum(om_o, -act.max_velocity)
            th_o = th_s + om_o * dt
            reach_s = free_s & (at_s | (th_o <= ctl.theta_tar))
            th_o = np.where(reach_s, ctl.theta_tar, th_o)
            om_o = np.where(reach_s, 0.0, om_o)
            tau_so = _spring(th_o, act) + motor
            tau_o = np.where(reach_s, np.minimum(mf_s, tau_so), tau_so)
            relands = free_s & ~reach_s & (om_o > 0.0) & (tau_p < mf_s)
            free_s = free_s & ~relands
            th_new = np.where(free_s, th_o, np.where(flat_s, th_p, th_h[po]))
            new_th[po] = th_new
            new_tau[po] = np.where(free_s, tau_o, np.where(flat_s, tau_p, tau_heel[po]))
            new_om[po] = np.where(free_s, om_o, (th_new - th_s) / dt)
            lifts[po], reach[po], free[po] = lifts_s, reach_s, free_s

        # missed heel strike: the swing controller holds position against the rolling load
        m_pass = terms["m_pass"][r]
        th_hold = terms["th_hold"][r]
        new_th = np.where(hold, th_hold, new_th)
        new_om = np.where(hold, (th_hold - th) / dt, new_om)
        new_tau = np.where(hold, m_pass, new_tau)

        state = np.where(
            triggered, FSM_PUSH_OFF, np.where(rollover, FSM_ROLLOVER, FSM_EARLY_STANCE)
        )
        state = np.where(hold, FSM_SWING, state)
        np.copyto(tile_fsm[r], state, where=write, casting="unsafe")
        if j == 0:
            tile_tau[0, :] = np.where(hold, 0.0, kp * (th - ctl.theta_eq))
        nxt = write & (tn < t_stance)
        # the next sample's torque (n_stance_max < n_steps, so j + 1 is always a sample)
        np.copyto(tile_tau[r + 1], new_tau, where=nxt)

        # transitions, applied to cycles still in stance
        upd = write & ~hold
        foot_flat |= upd & lands
        rollover |= upd & foot_flat & (new_om > bod.rollover_onset_velocity)
        fire = upd & rollover & ~triggered & (new_th >= inputs.theta_trig)
        motor0 = np.where(fire, np.clip(tau_f - _spring(th_f, act), 0.0, None), motor0)
        t_trig = np.where(fire, tn, t_trig)
        triggered |= fire
        t_heel = np.where(upd & lifts & np.isnan(t_heel), tn, t_heel)
        heel_off = np.where(upd, free, heel_off)
        at_target |= upd & reach
        th = np.where(write, new_th, th)
        om = np.where(write, new_om, om)

    j_last_tile = (n_stance_max - 1) // chunk * chunk
    rows_left = n_stance_max - j_last_tile
    flush(j_last_tile, rows_left, min(rows_left + 1, n_steps - j_last_tile))

    # maximal plantarflexion after heel strike: minimum angle before the trigger (or 40 %)
    limit = np.where(np.isnan(t_trig), 0.4 * t_stance, t_trig)
    early_win = t_grid[None, :] <= limit[:, None]
    t_mpa = t_grid[np.argmin(np.where(early_win, theta, np.inf), axis=1)]

    # ---- swing: quintic return to the next heel-strike angle that starts with the toe-off
    # velocity (no velocity jump) and ends at rest: p(s) = p0 + V s + c3 s^3 + c4 s^4 + c5 s^5
    # (evaluated on the swing samples only, element by element as on the whole grid)
    th_to = th
    om_to = om
    t_sw = inputs.stride_s - t_stance
    t_move = ctl.swing_return_fraction * t_sw
    sw = t_grid[None, :] >= t_stance[:, None]
    rows, cols = np.nonzero(sw)
    tm = t_move[rows]
    s = np.clip((t_grid[cols] - t_stance[rows]) / tm, 0.0, 1.0)
    big_d = inputs.theta_hs_next - th_to
    big_v = om_to * t_move
    c3, c4, c5 = 10 * big_d - 6 * big_v, -15 * big_d + 8 * big_v, 6 * big_d - 3 * big_v
    big_v, c3, c4, c5 = big_v[rows], c3[rows], c4[rows], c5[rows]
    pos = big_v * s + c3 * s**3 + c4 * s**4 + c5 * s**5
    vel = (big_v + 3 * c3 * s**2 + 4 * c4 * s**3 + 5 * c5 * s**4) / tm
    acc = (6 * c3 * s + 12 * c4 * s**2 + 20 * c5 * s**3) / tm**2
    moving = s < 1.0
    vel = np.where(moving, vel, 0.0)
    acc = np.where(moving, acc, 0.0)
    theta[sw] = th_to[rows] + pos
    omega[sw] = vel
    tau_sw = -(bod.foot_inertia * RAD_PER_DEG * acc + bod.swing_damping * vel)
    # the low-level current loop ramps the stance torque down after toe-off
    tau_to = tau[np.arange(n), np.clip(np.rint(t_stance / dt).astype(int) - 1, 0, n_steps - 1)]
    since_to = np.maximum(t_grid[cols] - t_stance[rows], 0.0)
    tau_sw = tau_sw + tau_to[rows] * np.exp(-since_to / ctl.torque_release_s)
    tau[sw] = tau_sw
    fsm[sw] = FSM_SWING
    # end of push-off generation on the whole trajectory (the torque release after toe-off
    # included): first sample after the push-off power peak with power <= 0
    power_all = -tau * omega
    after_trig = t_grid[None, :] >= np.nan_to_num(t_trig, nan=np.inf)[:, None]
    j_peak = np.argmax(np.where(after_trig, power_all, -np.inf), axis=1)
    past_peak = np.arange(n_steps)[None, :] > j_peak[:, None]
    # stance plus the torque release (swing dorsiflexion by the motor is not push-off)
    near_stance = t_grid[None, :] <= (t_stance + 6 * ctl.torque_release_s)[:, None]
    ended = past_peak & near_stance & (power_all <= 0.0)
    j_last = np.minimum(
        np.rint((t_stance + 6 * ctl.torque_release_s) / dt).astype(int), n_steps - 1
    )
    j_end = np.where(ended.any(axis=1), np.argmax(ended, axis=1), j_last)
    t_po_end = np.where(np.isnan(t_trig), np.nan, t_grid[j_end])
    no_event = inputs.missed_hs
    return CycleTrajectories(
        dt=dt,
        theta=theta,
        omega=omega,
        tau=tau,
        fsm=fsm,
        t_mpa=np.where(no_event, np.nan, t_mpa),
        t_trigger=np.where(no_event, np.nan, t_trig),
        t_heel_off=np.where(no_event, np.nan, t_heel),
        t_po_end=np.where(no_event, np.nan, t_po_end),
        t_toe_off=t_stance,
    )
