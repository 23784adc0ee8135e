"""The stance integration of the ankle model: the driver of `simulate_cycles`.

Stance is integrated with semi-implicit Euler (damping implicit) from heel strike to each
cycle's toe-off, one step of ``dt`` at a time, in the compiled kernel
`stance_kernel.stance_steps` (every phase of Eq. 3.1, the state-independent drive terms and
the FSM transitions), which writes the samples straight into the cycle-major trajectories;
this module gathers the constants of the steps and the masks of the stored ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import FSM_EARLY_STANCE, FSM_SWING, Actuator, FixedController
from elsa_hitl.healthy import GRAVITY, StanceShapes
from elsa_hitl.sim import stance_kernel as kernel

if TYPE_CHECKING:
    from elsa_hitl.sim.ankle_model import BodyModel, CycleInputs

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StanceSetup:
    """The constants of the stance steps, computed once per `simulate_cycles` call."""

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


@dataclass(frozen=True)
class StepMasks:
    """Which cycles a step j stores and updates, as step counts per cycle (n,) (each mask is
    ``j < count``, the counts found once from the time grid with the comparisons of a step)."""

    write: NDArray[np.intp]
    """Steps with t_j < t_stance (the sample is stance: stored)."""
    live: NDArray[np.intp]
    """write, and 0 for missed heel strikes (the cycles the phase steps and FSM update)."""
    nxt: NDArray[np.intp]
    """Steps with t_j < t_stance and t_j + dt < t_stance (the next sample's torque is stored)."""

    @classmethod
    def of(cls, t_grid: FloatArray, su: StanceSetup) -> StepMasks:
        """t_grid (n_steps,) [s] rises, and so does t_grid + dt: a count of the samples below
        t_stance is the first step the comparison fails."""
        write = np.searchsorted(t_grid, su.t_stance, side="left")
        nxt = np.minimum(write, np.searchsorted(t_grid + su.dt, su.t_stance, side="left"))
        return cls(write, np.where(su.inputs.missed_hs, 0, write), nxt)


@dataclass(frozen=True)
class StanceEnd:
    """What the swing and the events need from stance, arrays of shape (n,)."""

    th: FloatArray
    """Ankle angle at the last stance sample [deg]."""
    om: FloatArray
    """Ankle velocity at the last stance sample [deg/s]."""
    t_trig: FloatArray
    """Push-off trigger time [s], NaN when it never fired."""
    t_heel: FloatArray
    """Heel-off time [s], NaN when the heel never lifted."""


def step_gains(su: StanceSetup) -> FloatArray:
    """The constants of a stance step, (16,), in the order of `stance_kernel.GAIN_NAMES`."""
    ctl, act, body = su.ctl, su.act, su.body
    values = [
        ctl.k_plant, ctl.theta_eq, ctl.k_dors, ctl.d_dors, su.den_f_dors,
        body.body_damping, body.rollover_onset_velocity, act.spring_k, act.spring_theta0,
        body.body_stiffness, ctl.rise_time_s, act.stall_torque, act.no_load_velocity,
        act.max_velocity, ctl.theta_tar, su.c,
    ]  # fmt: skip
    return np.array(values, dtype=np.float64)


def integrate_stance(
    su: StanceSetup,
    shapes: StanceShapes,
    t_grid: FloatArray,
    out: tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int8]],
) -> StanceEnd:
    """Semi-implicit Euler from heel strike to toe-off for every cycle, in the compiled kernel
    (its drive terms included). out = (theta, omega, tau, fsm), each (n, n_steps) and zero on
    entry, receives the stance samples (sample j is the state at t_j; each step solves the
    state at t_{j+1} implicitly); samples past a cycle's toe-off stay zero."""
    inputs, body = su.inputs, su.body
    n = inputs.theta_hs.shape[0]
    l_heel = body.l_heel if inputs.l_heel is None else inputs.l_heel
    masks = StepMasks.of(t_grid, su)
    rows = {
        "d_plant": inputs.d_plant,
        "tau_lim": inputs.tau_lim,
        "theta_trig": inputs.theta_trig,
        "den_h": su.den_h,
        "den_f_plant": su.den_f_plant,
        "t_stance": su.t_stance,
        "load_gain": inputs.load_gain,
        "mass_kg": inputs.mass_kg,
        "progression_amp": inputs.progression_amp,
        "phi0": inputs.theta_hs - inputs.contact_angle,
        "l_heel": l_heel,
        "theta_hs": inputs.theta_hs,
    }
    cycles = np.vstack([np.broadcast_to(rows[k], (n,)) for k in kernel.CYCLE_ROWS])
    counts = np.vstack([masks.write, masks.live, masks.nxt]).astype(np.int64)
    missed = np.ascontiguousarray(inputs.missed_hs, dtype=np.bool_)
    consts = {
        "u_peak": shapes.u_peak,
        "post_peak_span": 1.0 - shapes.u_peak,
        "post_peak_progression": body.post_peak_progression,
        "u_cop_at_ankle": shapes.u_cop_at_ankle,
        "l_fore": body.l_fore,
        "gravity": GRAVITY,
        "c_push_off_damping": su.c * body.push_off_damping,
        "unloaded_damping_share": body.unloaded_damping_share,
        "loaded_damping_share": 1.0 - body.unloaded_damping_share,
        "hold_stiffness": body.hold_stiffness,
    }
    xp = shapes.u
    slopes = [np.append((fp[1:] - fp[:-1]) / (xp[1:] - xp[:-1]), np.nan)
              for fp in (shapes.load_share, shapes.progression)]  # fmt: skip
    shape = np.vstack([xp, shapes.load_share, shapes.progression, *slopes]).astype(np.float64)
    zeros = np.zeros(n)
    state = np.vstack(
        [
            inputs.theta_hs.astype(float),
            zeros,
            np.full(n, np.nan),
            np.full(n, np.nan),
            zeros,
            inputs.tau_lim - zeros,
        ]
    )
    flags = np.zeros((len(kernel.FLAG_ROWS), n), dtype=np.bool_)
    fsm_state = np.where(missed, FSM_SWING, FSM_EARLY_STANCE).astype(np.int8)
    kernel.stance_steps(
        np.ascontiguousarray(t_grid, dtype=np.float64),
        su.dt,
        cycles.astype(np.float64),
        counts,
        missed,
        step_gains(su),
        np.array([consts[k] for k in kernel.CONST_NAMES], dtype=np.float64),
        shape,
        state,
        flags,
        fsm_state,
        out,
    )
    return StanceEnd(th=state[0], om=state[1], t_trig=state[2], t_heel=state[3])
