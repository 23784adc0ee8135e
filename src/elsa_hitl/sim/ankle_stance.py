"""The stance integration of the ankle model: the chunked driver of `simulate_cycles`.

Stance is integrated with semi-implicit Euler (damping implicit) from heel strike to each
cycle's toe-off, one step of ``dt`` at a time. What does not depend on the state (the
body-load moments and the shank progression, below) is computed here with NumPy for `chunk`
steps at a time; the steps themselves, every phase of Eq. 3.1 and the FSM transitions, run in
the compiled kernel `stance_kernel.stance_steps`, which writes the samples straight into the
cycle-major trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import FSM_EARLY_STANCE, FSM_SWING, Actuator, FixedController
from elsa_hitl.healthy import GRAVITY, StanceShapes
from elsa_hitl.sim import ankle_phases as ph
from elsa_hitl.sim import stance_kernel as kernel

if TYPE_CHECKING:
    from elsa_hitl.sim.ankle_model import BodyModel, CycleInputs

FloatArray = NDArray[np.float64]


# ---- body load: the state-independent drive of the stance steps ------------------------------


def shank_progression(
    u: FloatArray, shapes: StanceShapes, body: BodyModel, phi0: FloatArray, amp: FloatArray
) -> FloatArray:
    """Intended shank progression over the flat foot at stance fraction u [deg]:
    ``phi(u) = phi0 + A (P(u) + e clip((u - u_peak) / (1 - u_peak), 0, 1))`` with P the
    healthy progression shape, A the participant's amplitude and e the post-peak share."""
    base = ph.interp_steps(np.clip(u, 0.0, 1.0), shapes.u, shapes.progression)
    extra = body.post_peak_progression * np.clip(
        (u - shapes.u_peak) / (1.0 - shapes.u_peak), 0.0, 1.0
    )
    return phi0 + amp * (base + extra)


def drive_terms(
    t: FloatArray,
    dt: float,
    inputs: CycleInputs,
    shapes: StanceShapes,
    body: BodyModel,
    t_stance: FloatArray,
    phi0: FloatArray,
    l_heel: FloatArray | float,
    c: float,
) -> dict[str, FloatArray]:
    """The state-independent terms of the steps at times t (a column (steps, 1)) for every
    cycle (rows: steps, columns: cycles), with the same operations in the same order as a
    step would do them. With ``u = t_{j+1} / t_stance`` and the load share
    ``w = g_load W(u)`` (healthy shape W):

    * ``m_heel = -w m g l_heel clip(1 - u / u_cop, 0, 1)``, the heel-lever moment (FSM 1);
    * ``m_fore = w m g l_fore``, the moment of the body weight at the forefoot (FSM 3);
    * ``body_drive0 = k_b phi + b_b dphi/dt``, the shank progression's pull on the flat foot;
    * ``m_pass = w m g x_cop`` with ``x_cop = -l_heel + (l_heel + l_fore) u``, the rolling
      load a position-holding controller meets (missed heel strike), ``th_hold`` its angle;
    * ``den_o``, the implicit denominator of the heel-off dynamics (load-scaled damping).
    """
    m = inputs.mass_kg
    tn = t + dt
    u = tn / t_stance[None, :]
    uc = np.clip(u, 0.0, 1.0)
    w = inputs.load_gain[None, :] * ph.interp_steps(uc, shapes.u, shapes.load_share)
    amp = inputs.progression_amp
    phi = shank_progression(u, shapes, body, phi0, amp)
    phidot = (phi - shank_progression(t / t_stance[None, :], shapes, body, phi0, amp)) / dt
    lever = l_heel * np.clip(1.0 - u / shapes.u_cop_at_ankle, 0.0, 1.0)
    x_cop = -l_heel + (l_heel + body.l_fore) * uc
    m_pass = w * m[None, :] * GRAVITY * x_cop
    return {
        "phi": phi,
        "body_drive0": body.body_stiffness * phi + body.body_damping * phidot,
        "m_fore": w * m[None, :] * GRAVITY * body.l_fore,
        "m_heel": -w * m[None, :] * GRAVITY * lever,
        "den_o": 1.0
        + c
        * body.push_off_damping
        * (
            body.unloaded_damping_share + (1.0 - body.unloaded_damping_share) * np.clip(w, 0.0, 1.0)
        ),
        "m_pass": m_pass,
        "th_hold": inputs.theta_hs[None, :] + m_pass / body.hold_stiffness,
    }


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
    hold: NDArray[np.intp]
    """Indices of the cycles whose heel strike is missed."""

    @classmethod
    def of(cls, t_grid: FloatArray, su: StanceSetup) -> StepMasks:
        """t_grid (n_steps,) [s] rises, and so does t_grid + dt: a count of the samples below
        t_stance is the first step the comparison fails."""
        write = np.searchsorted(t_grid, su.t_stance, side="left")
        nxt = np.minimum(write, np.searchsorted(t_grid + su.dt, su.t_stance, side="left"))
        hold = su.inputs.missed_hs
        return cls(write, np.where(hold, 0, write), nxt, np.flatnonzero(hold))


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
    chunk: int = 64,
) -> StanceEnd:
    """Semi-implicit Euler from heel strike to toe-off for every cycle: the state-independent
    drive terms are computed `chunk` steps at a time and the compiled kernel takes the steps.
    out = (theta, omega, tau, fsm), each (n, n_steps) and zero on entry, receives the stance
    samples (sample j is the state at t_j; each step solves the state at t_{j+1} implicitly);
    samples past a cycle's toe-off stay zero."""
    inputs, body, dt = su.inputs, su.body, su.dt
    n = inputs.theta_hs.shape[0]
    n_stance_max = int(np.ceil(su.t_stance.max() / dt)) + 1
    l_heel = body.l_heel if inputs.l_heel is None else inputs.l_heel
    l_heel_c = l_heel if np.ndim(l_heel) == 0 else np.asarray(l_heel)[None, :]
    phi0 = inputs.theta_hs - inputs.contact_angle
    masks = StepMasks.of(t_grid, su)
    cycles = np.vstack(
        [
            inputs.d_plant,
            inputs.tau_lim,
            inputs.theta_trig,
            np.broadcast_to(su.den_h, (n,)),
            np.broadcast_to(su.den_f_plant, (n,)),
        ]
    ).astype(np.float64)
    counts = np.vstack([masks.write, masks.live, masks.nxt]).astype(np.int64)
    missed = np.ascontiguousarray(inputs.missed_hs, dtype=np.bool_)
    gains = step_gains(su)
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
    grid = np.ascontiguousarray(t_grid, dtype=np.float64)
    for j0 in range(0, n_stance_max, chunk):
        j1 = min(j0 + chunk, n_stance_max)
        terms = drive_terms(
            grid[j0:j1][:, None], dt, inputs, shapes, body, su.t_stance, phi0, l_heel_c, su.c
        )
        drive = np.stack([np.broadcast_to(terms[k], (j1 - j0, n)) for k in kernel.DRIVE_ROWS])
        kernel.stance_steps(
            j0, j1, grid, dt, drive, cycles, counts, missed, gains, state, flags, fsm_state, out
        )
    return StanceEnd(th=state[0], om=state[1], t_trig=state[2], t_heel=state[3])
