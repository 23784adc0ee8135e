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

This module holds the model's data (body constants, per-cycle drive, trajectories) and the
integration driver `simulate_cycles`; the step of each phase, with its equation, is in
`ankle_phases`. All functions are vectorised over cycles: inputs of shape (n_cycles,),
outputs of shape (n_cycles, n_steps) on a fixed local time grid starting at heel strike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import Actuator, FixedController
from elsa_hitl.healthy import StanceShapes
from elsa_hitl.sim import ankle_phases as ph

FloatArray = NDArray[np.float64]

RAD_PER_DEG = ph.RAD_PER_DEG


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


@dataclass
class _StanceState:
    """The integration state of every cycle at the current sample (arrays of shape (n,))."""

    th: FloatArray
    """Ankle angle [deg]."""
    om: FloatArray
    """Ankle velocity [deg/s]."""
    foot_flat: NDArray[np.bool_]
    """The forefoot has landed (end of the heel rocker)."""
    rollover: NDArray[np.bool_]
    """FSM 2 entered (dorsiflexion over the flat foot)."""
    triggered: NDArray[np.bool_]
    """FSM 3 entered (theta reached theta_trig)."""
    heel_off: NDArray[np.bool_]
    """The heel is lifted (forefoot rocker)."""
    at_target: NDArray[np.bool_]
    """The foot reached the push-off target angle."""
    t_trig: FloatArray
    """Trigger time [s], NaN before."""
    t_heel: FloatArray
    """Heel-off time [s], NaN before."""
    motor0: FloatArray
    """Motor torque at the trigger, start of the push-off ramp [N m]."""

    @classmethod
    def at_heel_strike(cls, theta_hs: FloatArray) -> _StanceState:
        n = theta_hs.shape[0]
        return cls(
            th=theta_hs.astype(float).copy(),
            om=np.zeros(n),
            foot_flat=np.zeros(n, bool),
            rollover=np.zeros(n, bool),
            triggered=np.zeros(n, bool),
            heel_off=np.zeros(n, bool),
            at_target=np.zeros(n, bool),
            t_trig=np.full(n, np.nan),
            t_heel=np.full(n, np.nan),
            motor0=np.zeros(n),
        )


@dataclass(frozen=True)
class _StanceSetup:
    """Per-cycle constants of the stance steps (same operations, same order as before)."""

    inputs: CycleInputs
    ctl: FixedController
    act: Actuator
    body: BodyModel
    dt: float
    t_stance: FloatArray
    den_h: FloatArray
    """Implicit denominator of the heel rocker, k_plant + d_plant / dt."""
    den_f_dors: float
    """Implicit denominator of rollover, k_b + b_b / dt + k_dors + d_dors / dt."""
    den_f_plant: FloatArray
    """Implicit denominator of FSM 1 on the flat foot, k_b + b_b / dt + k_plant + d_plant / dt."""
    c: float
    """dt (180 / pi) / I of the heel-off dynamics."""


@dataclass
class _Tiles:
    """Stance samples in time-major tiles of `chunk` steps (a contiguous row per step), written
    to the cycle-major arrays tile by tile; the torque tile has one more row, since a step
    writes the torque of the next sample."""

    theta: FloatArray
    omega: FloatArray
    tau: FloatArray
    fsm: NDArray[np.int8]
    chunk: int

    def __post_init__(self) -> None:
        n = self.theta.shape[0]
        self.th = np.zeros((self.chunk, n))
        self.om = np.zeros((self.chunk, n))
        self.state = np.zeros((self.chunk, n), dtype=np.int8)
        self.torque = np.zeros((self.chunk + 1, n))

    def flush(self, j0: int, rows: int, tau_rows: int) -> None:
        self.theta[:, j0 : j0 + rows] = self.th[:rows].T
        self.omega[:, j0 : j0 + rows] = self.om[:rows].T
        self.fsm[:, j0 : j0 + rows] = self.state[:rows].T
        self.tau[:, j0 : j0 + tau_rows] = self.torque[:tau_rows].T

    def next_tile(self, j: int) -> None:
        """Write the full tile that ends before step j and start the next one."""
        self.flush(j - self.chunk, self.chunk, self.chunk)
        self.torque[0] = self.torque[self.chunk]
        for tile in (self.th, self.om, self.state, self.torque[1:]):
            tile.fill(0)


def _stance_step(
    j: int,
    t: float,
    st: _StanceState,
    su: _StanceSetup,
    terms: dict[str, FloatArray],
    r: int,
    tiles: _Tiles,
) -> None:
    """One stance step of every cycle, sample j (time t) to j + 1: the phase steps of
    `ankle_phases`, the selection of each cycle's phase, the missed heel strike override, the
    stored samples and the FSM transitions. Branches no stored cycle is in are skipped (their
    values would be discarded: exact)."""
    inputs, ctl, act, dt = su.inputs, su.ctl, su.act, su.dt
    th, om = st.th, st.om
    hold = inputs.missed_hs
    write = t < su.t_stance
    np.copyto(tiles.th[r], th, where=write)
    np.copyto(tiles.om[r], om, where=write)
    tn = t + dt
    phi = terms["phi"][r]
    n = th.shape[0]

    # cycles whose step is stored and not overridden by a missed heel strike
    live = write & ~hold
    heel_rocker = bool((live & ~st.foot_flat).any())
    if heel_rocker:
        th_h, lands, tau_heel = ph.heel_rocker(
            th, terms["m_heel"][r], inputs.d_plant, su.den_h, phi, st.foot_flat, ctl, dt
        )
    else:
        th_h, lands, tau_heel = th, np.zeros(n, bool), th
    flat = st.foot_flat | lands
    th_f, tau_f, body_drive = ph.ankle_rocker(
        th,
        terms["body_drive0"][r],
        st.rollover,
        inputs.d_plant,
        su.den_f_dors,
        su.den_f_plant,
        ctl,
        su.body,
        dt,
    )
    # the values every cycle outside push-off takes (what the selections below give them)
    lifts = np.zeros(n, bool)
    reach = np.zeros(n, bool)
    free = np.zeros(n, bool)
    new_th = np.where(flat, th_f, th_h)
    new_tau = np.where(flat, tau_f, tau_heel)
    new_om = (new_th - th) / dt
    po = np.flatnonzero(live & st.triggered)
    if po.size:
        # push-off on its live cycles only: element by element the same operations as on all
        # cycles (the others' results would be discarded), scattered back
        cycles = ph.PushOffCycles(
            th, om, terms["m_fore"][r], body_drive, terms["den_o"][r], st.motor0,
            inputs.tau_lim, st.t_trig, flat, st.heel_off, st.at_target, th_h, tau_heel,
        )  # fmt: skip
        new_th[po], new_tau[po], new_om[po], lifts[po], reach[po], free[po] = ph.push_off(
            tn, cycles.take(po), su.c, ctl, act, su.body, dt
        )
    new_th, new_om, new_tau = ph.missed_heel_strike(
        hold, terms["th_hold"][r], terms["m_pass"][r], th, new_th, new_om, new_tau, dt
    )
    state = ph.fsm_state(st.triggered, st.rollover, hold)
    np.copyto(tiles.state[r], state, where=write, casting="unsafe")
    if j == 0:
        tiles.torque[0, :] = np.where(hold, 0.0, ctl.k_plant * (th - ctl.theta_eq))
    nxt = write & (tn < su.t_stance)
    # the next sample's torque (n_stance_max < n_steps, so j + 1 is always a sample)
    np.copyto(tiles.torque[r + 1], new_tau, where=nxt)

    _advance(
        st, write & ~hold, write, tn, new_th, new_om, th_f, tau_f, lands, lifts, reach, free, su
    )


def _advance(
    st: _StanceState,
    upd: NDArray[np.bool_],
    write: NDArray[np.bool_],
    tn: float,
    new_th: FloatArray,
    new_om: FloatArray,
    th_f: FloatArray,
    tau_f: FloatArray,
    lands: NDArray[np.bool_],
    lifts: NDArray[np.bool_],
    reach: NDArray[np.bool_],
    free: NDArray[np.bool_],
    su: _StanceSetup,
) -> None:
    """The FSM transitions of a step, applied to the cycles still in stance (upd; missed heel
    strikes excluded): foot flat when the forefoot lands; FSM 2 once the flat foot dorsiflexes
    faster than the rollover onset velocity; FSM 3 when theta reaches theta_trig (the motor
    ramp starts from the controller's active torque then, ``max(tau - tau_s, 0)``); heel off
    and target reached as the push-off step found. The stored cycles (write) take the step."""
    st.foot_flat |= upd & lands
    st.rollover |= upd & st.foot_flat & (new_om > su.body.rollover_onset_velocity)
    fire = upd & st.rollover & ~st.triggered & (new_th >= su.inputs.theta_trig)
    st.motor0 = np.where(fire, np.clip(tau_f - ph.spring(th_f, su.act), 0.0, None), st.motor0)
    st.t_trig = np.where(fire, tn, st.t_trig)
    st.triggered |= fire
    st.t_heel = np.where(upd & lifts & np.isnan(st.t_heel), tn, st.t_heel)
    st.heel_off = np.where(upd, free, st.heel_off)
    st.at_target |= upd & reach
    st.th = np.where(write, new_th, st.th)
    st.om = np.where(write, new_om, st.om)


def _integrate_stance(
    su: _StanceSetup,
    shapes: StanceShapes,
    t_grid: FloatArray,
    tiles: _Tiles,
) -> _StanceState:
    """The chunked integration driver of stance: semi-implicit Euler from heel strike to
    toe-off for every cycle; the state-independent drive terms are computed `chunk` steps at
    a time and the samples are written tile by tile. Sample j is the state at t_j; each step
    solves the state at t_{j+1} implicitly."""
    inputs, body, dt = su.inputs, su.body, su.dt
    n_stance_max = int(np.ceil(su.t_stance.max() / dt)) + 1
    l_heel = body.l_heel if inputs.l_heel is None else inputs.l_heel
    l_heel_c = l_heel if np.ndim(l_heel) == 0 else np.asarray(l_heel)[None, :]
    phi0 = inputs.theta_hs - inputs.contact_angle
    st = _StanceState.at_heel_strike(inputs.theta_hs)
    chunk = tiles.chunk
    terms: dict[str, FloatArray] = {}
    for j in range(n_stance_max):
        if j % chunk == 0:
            t_rows = t_grid[j : min(j + chunk, n_stance_max)][:, None]
            terms = ph.drive_terms(
                t_rows, dt, inputs, shapes, body, su.t_stance, phi0, l_heel_c, su.c
            )
            if j > 0:
                tiles.next_tile(j)
        _stance_step(j, t_grid[j], st, su, terms, j % chunk, tiles)
    j_last_tile = (n_stance_max - 1) // chunk * chunk
    rows_left = n_stance_max - j_last_tile
    n_steps = tiles.theta.shape[1]
    tiles.flush(j_last_tile, rows_left, min(rows_left + 1, n_steps - j_last_tile))
    return st


def simulate_cycles(
    inputs: CycleInputs,
    shapes: StanceShapes,
    controller: FixedController,
    actuator: Actuator,
    body: BodyModel,
    dt: float = 1e-3,
) -> CycleTrajectories:
    """Integrate every cycle from heel strike to the next heel strike.

    Stance uses semi-implicit Euler (damping implicit) at step ``dt`` [s] (`_integrate_stance`,
    the phase steps in `ankle_phases`); swing is a minimum-jerk position trajectory
    (`ankle_phases.swing`). Returns noise-free trajectories and true events.
    """
    n = inputs.stride_s.shape[0]
    n_steps = int(np.ceil(inputs.stride_s.max() / dt)) + 2
    t_grid = np.asarray(np.arange(n_steps) * dt, dtype=np.float64)
    t_stance = inputs.stride_s * inputs.stance_frac
    ctl, bod = controller, body
    kb, bb = bod.body_stiffness, bod.body_damping
    k_conv = 1.0 / RAD_PER_DEG  # from rad to deg in the heel-off dynamics
    su = _StanceSetup(
        inputs=inputs,
        ctl=ctl,
        act=actuator,
        body=bod,
        dt=dt,
        t_stance=t_stance,
        den_h=ctl.k_plant + inputs.d_plant / dt,
        den_f_dors=kb + bb / dt + ctl.k_dors + ctl.d_dors / dt,
        den_f_plant=kb + bb / dt + ctl.k_plant + inputs.d_plant / dt,
        c=dt * k_conv / bod.push_off_inertia,
    )
    theta = np.zeros((n, n_steps))
    omega = np.zeros((n, n_steps))
    tau = np.zeros((n, n_steps))
    fsm = np.zeros((n, n_steps), dtype=np.int8)
    st = _integrate_stance(su, shapes, t_grid, _Tiles(theta, omega, tau, fsm, chunk=64))
    t_mpa = ph.max_plantarflexion_time(theta, t_grid, st.t_trig, t_stance)
    ph.swing(theta, omega, tau, fsm, t_grid, t_stance, st.th, st.om, inputs, ctl, bod, dt)
    t_po_end = ph.push_off_end(omega, tau, t_grid, st.t_trig, t_stance, ctl, dt)
    no_event = inputs.missed_hs
    return CycleTrajectories(
        dt=dt,
        theta=theta,
        omega=omega,
        tau=tau,
        fsm=fsm,
        t_mpa=np.where(no_event, np.nan, t_mpa),
        t_trigger=np.where(no_event, np.nan, st.t_trig),
        t_heel_off=np.where(no_event, np.nan, st.t_heel),
        t_po_end=np.where(no_event, np.nan, t_po_end),
        t_toe_off=t_stance,
    )
