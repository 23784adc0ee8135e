"""The stance integration of the ankle model: the chunked driver of `simulate_cycles`.

Stance is integrated with semi-implicit Euler (damping implicit) for all cycles at once, one
step of ``dt`` per loop iteration (`stance_step`), from heel strike to each cycle's toe-off.
What does not depend on the state (the body-load moments and the shank progression, below) is
computed for `chunk` steps at a time, and the samples are stored in time-major tiles written
to the cycle-major trajectories tile by tile. The step of each phase is in `ankle_phases`;
this module selects which one each cycle is in and applies the FSM transitions. The
operations and their order are those of the original single loop (bit-identical output).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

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
from elsa_hitl.sim import ankle_phases as ph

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


@dataclass
class StanceState:
    """The integration state of every cycle at the current sample (arrays of shape (n,)), with
    what the loop derives from it only when it changes (gains, ramp span, FSM state)."""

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
    span: FloatArray
    """tau_lim - motor0, the rise of the push-off ramp [N m]."""
    armed: NDArray[np.bool_]
    """In rollover and not yet triggered (the cycles that can fire)."""
    fsm: NDArray[np.int8]
    """FSM state of the sample: 3 after the trigger, 2 in rollover, else 1; 0 (swing mode)
    where the heel strike was missed."""
    gains: ph.RockerGains
    """Eq. 3.1 gains of the flat foot (`ankle_phases.RockerGains`), rebuilt at rollover."""
    heel_rocker: bool = True
    """Some cycle may still be in the heel rocker (False once none is: it stays so)."""
    rolling_in: bool = True
    """Some cycle may still enter rollover (False once every live one has: it stays so)."""

    @classmethod
    def at_heel_strike(cls, su: StanceSetup) -> StanceState:
        inputs = su.inputs
        n = inputs.theta_hs.shape[0]
        no = np.zeros(n, bool)
        return cls(
            th=inputs.theta_hs.astype(float).copy(),
            om=np.zeros(n),
            foot_flat=no.copy(),
            rollover=no.copy(),
            triggered=no.copy(),
            heel_off=no.copy(),
            at_target=no.copy(),
            t_trig=np.full(n, np.nan),
            t_heel=np.full(n, np.nan),
            motor0=np.zeros(n),
            span=inputs.tau_lim - np.zeros(n),
            armed=no.copy(),
            fsm=np.where(inputs.missed_hs, FSM_SWING, FSM_EARLY_STANCE).astype(np.int8),
            gains=ph.RockerGains.of(no, inputs.d_plant, su.den_f_dors, su.den_f_plant, su.ctl),
        )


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


@dataclass
class Tiles:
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


def stance_step(
    j: int,
    tn: float,
    st: StanceState,
    su: StanceSetup,
    masks: StepMasks,
    terms: dict[str, FloatArray],
    r: int,
    tiles: Tiles,
) -> None:
    """One stance step of every cycle, sample j to j + 1 (time tn = t_j + dt [s]): the phase
    steps of `ankle_phases`, the selection of each cycle's phase, the missed heel strike
    override, the stored samples and the FSM transitions. Branches no live cycle is in are
    skipped, and the branch results of cycles not in them are not used (exact)."""
    inputs, ctl, dt = su.inputs, su.ctl, su.dt
    th, om = st.th, st.om
    write = masks.write > j
    live = masks.live > j
    np.copyto(tiles.th[r], th, where=write)
    np.copyto(tiles.om[r], om, where=write)
    np.copyto(tiles.state[r], st.fsm, where=write)
    if j == 0:
        tiles.torque[0, :] = np.where(inputs.missed_hs, 0.0, ctl.k_plant * (th - ctl.theta_eq))

    th_f, tau_f, body_drive = ph.ankle_rocker(
        th, terms["body_drive0"][r], st.gains, ctl, su.body, dt
    )
    lands: NDArray[np.bool_] | None = None
    if st.heel_rocker:
        not_flat = ~st.foot_flat
        if (live & not_flat).any():
            th_h, lands, tau_heel = ph.heel_rocker(
                th, terms["m_heel"][r], inputs.d_plant, su.den_h, terms["phi"][r], not_flat, ctl, dt
            )
            flat = st.foot_flat | lands
            new_th = np.where(flat, th_f, th_h)
            new_tau = np.where(flat, tau_f, tau_heel)
        else:
            st.heel_rocker = False
    if lands is None:
        # every live foot is flat; new_th / new_tau alias th_f / tau_f, whose push-off and
        # missed heel strike entries advance never reads (those cycles cannot fire)
        new_th, new_tau = th_f, tau_f
    new_om = (new_th - th) / dt
    push = None
    po = live & st.triggered
    if po.any():
        cycles = ph.PushOffCycles(
            po, th, om, terms["m_fore"][r], body_drive, terms["den_o"][r], st.motor0, st.span,
            inputs.tau_lim, st.t_trig, st.heel_off, st.at_target,
        )  # fmt: skip
        th_p, tau_p, om_p, lifts, reach, free = ph.push_off(
            tn, cycles, su.c, ctl, su.act, su.body, dt
        )
        np.copyto(new_th, th_p, where=po)
        np.copyto(new_tau, tau_p, where=po)
        np.copyto(new_om, om_p, where=po)
        push = (lifts, reach, free)
    if masks.hold.size:
        ph.missed_heel_strike(
            masks.hold, terms["th_hold"][r], terms["m_pass"][r], th, new_th, new_om, new_tau, dt
        )
    # the next sample's torque (n_stance_max < n_steps, so j + 1 is always a sample)
    np.copyto(tiles.torque[r + 1], new_tau, where=masks.nxt > j)
    advance(st, live, write, tn, new_th, new_om, th_f, tau_f, lands, push, su)


def advance(
    st: StanceState,
    live: NDArray[np.bool_],
    write: NDArray[np.bool_],
    tn: float,
    new_th: FloatArray,
    new_om: FloatArray,
    th_f: FloatArray,
    tau_f: FloatArray,
    lands: NDArray[np.bool_] | None,
    push: tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]] | None,
    su: StanceSetup,
) -> None:
    """The FSM transitions of a step, applied to the cycles still in stance (live; missed heel
    strikes excluded), all arrays (n,): foot flat when the forefoot lands (lands, None outside
    the heel rocker); FSM 2 once the flat foot dorsiflexes faster than the rollover onset
    velocity; FSM 3 when theta reaches theta_trig (the motor ramp starts from the controller's
    active torque then, ``max(tau - tau_s, 0)``); heel off and target reached as the push-off
    step found (push: lifts, reach, free; None without a cycle in push-off, when they are all
    False). The stored cycles (write) take the step."""
    if lands is not None:
        st.foot_flat |= live & lands
    if st.rolling_in:
        enter = live & ~st.rollover
        if enter.any():
            enter &= st.foot_flat
            enter &= new_om > su.body.rollover_onset_velocity
            if enter.any():
                st.rollover |= enter
                st.armed |= enter
                st.fsm[enter] = FSM_ROLLOVER
                st.gains = ph.RockerGains.of(
                    st.rollover, su.inputs.d_plant, su.den_f_dors, su.den_f_plant, su.ctl
                )
        else:
            st.rolling_in = False
    fire = st.armed & live
    fire &= new_th >= su.inputs.theta_trig
    if fire.any():
        np.copyto(st.motor0, np.maximum(tau_f - ph.spring(th_f, su.act), 0.0), where=fire)
        st.span = su.inputs.tau_lim - st.motor0
        np.copyto(st.t_trig, tn, where=fire)
        st.triggered |= fire
        st.armed &= ~fire
        st.fsm[fire] = FSM_PUSH_OFF
    if push is not None:
        lifts, reach, free = push
        np.copyto(st.t_heel, tn, where=lifts & np.isnan(st.t_heel))
        np.copyto(st.heel_off, free, where=live)
        st.at_target |= reach
    np.copyto(st.th, new_th, where=write)
    np.copyto(st.om, new_om, where=write)


def integrate_stance(
    su: StanceSetup,
    shapes: StanceShapes,
    t_grid: FloatArray,
    tiles: Tiles,
) -> StanceState:
    """The chunked integration driver of stance: semi-implicit Euler from heel strike to
    toe-off for every cycle; the state-independent drive terms are computed `chunk` steps at
    a time and the samples are written tile by tile. Sample j is the state at t_j; each step
    solves the state at t_{j+1} implicitly."""
    inputs, body, dt = su.inputs, su.body, su.dt
    n_stance_max = int(np.ceil(su.t_stance.max() / dt)) + 1
    l_heel = body.l_heel if inputs.l_heel is None else inputs.l_heel
    l_heel_c = l_heel if np.ndim(l_heel) == 0 else np.asarray(l_heel)[None, :]
    phi0 = inputs.theta_hs - inputs.contact_angle
    st = StanceState.at_heel_strike(su)
    masks = StepMasks.of(t_grid, su)
    chunk = tiles.chunk
    terms: dict[str, FloatArray] = {}
    for j, t in enumerate(t_grid[:n_stance_max].tolist()):
        if j % chunk == 0:
            t_rows = t_grid[j : min(j + chunk, n_stance_max)][:, None]
            terms = drive_terms(t_rows, dt, inputs, shapes, body, su.t_stance, phi0, l_heel_c, su.c)
            if j > 0:
                tiles.next_tile(j)
        stance_step(j, t + dt, st, su, masks, terms, j % chunk, tiles)
    j_last_tile = (n_stance_max - 1) // chunk * chunk
    rows_left = n_stance_max - j_last_tile
    n_steps = tiles.theta.shape[1]
    tiles.flush(j_last_tile, rows_left, min(rows_left + 1, n_steps - j_last_tile))
    return st
