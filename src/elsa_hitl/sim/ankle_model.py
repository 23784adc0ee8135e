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

This module holds the model's data (body constants, per-cycle drive, trajectories) and
`simulate_cycles`; the stance integration loop is in `ankle_stance`, the step of each
phase, with its equation, in `stance_kernel`, and swing and the events in `ankle_phases`.
All functions are vectorised over cycles: inputs of shape (n_cycles,), outputs of shape
(n_cycles, n_steps) on a fixed local time grid starting at heel strike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import Actuator, FixedController
from elsa_hitl.healthy import StanceShapes
from elsa_hitl.sim import ankle_phases as ph
from elsa_hitl.sim import ankle_stance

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

    Arrays of shape (n_cycles, n_steps); samples past a cycle's stride time are padding (the
    swing continued: the angle held, zero velocity, the released torque), or zeros from the
    cycle's n_cols on (`simulate_cycles`). Event times are of shape (n_cycles,), NaN when
    absent.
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


def simulate_cycles(
    inputs: CycleInputs,
    shapes: StanceShapes,
    controller: FixedController,
    actuator: Actuator,
    body: BodyModel,
    dt: float = 1e-3,
    n_cols: NDArray[np.intp] | None = None,
) -> CycleTrajectories:
    """Integrate every cycle from heel strike to the next heel strike.

    Stance uses semi-implicit Euler (damping implicit) at step ``dt`` [s]
    (`ankle_stance.integrate_stance`, the phase steps in `stance_kernel`); swing is a
    minimum-jerk position trajectory (`ankle_phases.swing`). Returns noise-free trajectories
    and true events.

    n_cols (n_cycles,): how many samples of each cycle the caller keeps (cycles of several
    sets integrated in one call keep their own set's step count, `cycles._integrate`); the
    swing of cycle i is then computed on its first n_cols[i] samples only and the rest of its
    row stays zero. Each n_cols[i] must cover the cycle's stride plus two steps, the length a
    call of its own would give, i.e. at least ``ceil(stride_s[i] / dt) + 2``; the events do
    not depend on it. None: every cycle fills the whole grid.
    """
    n = inputs.stride_s.shape[0]
    n_steps = int(np.ceil(inputs.stride_s.max() / dt)) + 2
    if n_cols is not None and np.any(n_cols < np.ceil(inputs.stride_s / dt) + 2):
        raise ValueError("n_cols must cover each cycle's stride plus two steps")
    t_grid = np.asarray(np.arange(n_steps) * dt, dtype=np.float64)
    t_stance = inputs.stride_s * inputs.stance_frac
    ctl, bod = controller, body
    kb, bb = bod.body_stiffness, bod.body_damping
    k_conv = 1.0 / RAD_PER_DEG  # from rad to deg in the heel-off dynamics
    su = ankle_stance.StanceSetup(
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
    st = ankle_stance.integrate_stance(su, shapes, t_grid, (theta, omega, tau, fsm))
    t_mpa = ph.max_plantarflexion_time(theta, t_grid, st.t_trig, t_stance)
    ph.swing(theta, omega, tau, fsm, t_grid, t_stance, st.th, st.om, inputs, ctl, bod, dt, n_cols)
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
