"""The stance step of the ankle model, compiled: every phase of Eq. 3.1, cycle by cycle.

`ankle_stance.integrate_stance` calls `stance_steps` once; it advances every cycle from heel
strike to toe-off with semi-implicit Euler (damping implicit) and writes its samples straight
into the cycle-major trajectories. Cycles are independent, so the kernel runs a cycle's steps
one after another in scalar code (numba, compiled once and cached on disk), the
state-independent drive of each step included; the operations and their order are those of
the former NumPy loop and its drive terms, element by element, so the trajectories are the
same to the last bit (tests/sim/test_stance_kernel.py holds a stored known answer).

Units: theta [deg], omega [deg/s], torque [N m] (plantarflexion positive), time [s].
A step from the state at t_j (``th``, ``om``) to t_{j+1} = t_j + dt:

* heel rocker (FSM 1, foot not yet flat): quasi-static Eq. 3.1 against the heel-lever
  moment, ``k_plant (theta' - theta_eq) + d_plant (theta' - theta) / dt = m_heel``, so
  ``theta' = (m_heel + k_plant theta_eq + d_plant theta / dt) / (k_plant + d_plant / dt)``;
  the foot lands (foot flat) when theta' meets the shank progression phi;
* ankle rocker (foot flat before the trigger: FSM 1 with the plantar gains, FSM 2 rollover
  with the dorsi gains): the compliant body coupling ``k_b (phi - theta') + b_b (dphi -
  (theta' - theta) / dt)`` balances Eq. 3.1:
  ``theta' = (body_drive + k theta_eq + d theta / dt) / (k_b + b_b / dt + k + d / dt)``,
  ``body_drive = k_b phi + b_b dphi + b_b theta / dt``,
  ``tau = k (theta' - theta_eq) + d (theta' - theta) / dt``;
* push-off (FSM 3, from theta >= theta_trig): the motor ramps in time from its torque at the
  trigger m0 to tau_lim over the rise time, ``min(m0 + (tau_lim - m0) clip((t' - t_trig) /
  t_rise, 0, 1), tau_lim)``, capped by the torque-speed curve ``tau_stall clip(1 -
  max(-omega, 0) / omega_0, 0, 1)``, zero once the target angle is reached; heel down, the
  body coupling balances spring plus motor, ``theta' = (body_drive - motor + k_s theta_s0) /
  (k_b + b_b / dt + k_s)`` (``(body_drive - motor) / (k_b + b_b / dt)`` below the spring's
  rest angle), ``tau = tau_s(theta') + motor``; the heel lifts when tau > m_fore (the body
  weight's forefoot moment) and the foot then plantarflexes against the vaulted inertia,
  ``omega' = (omega + c (m_fore - tau_s(theta) - motor)) / (1 + c b(w))``, limited to
  ``-omega_max``, ``theta' = theta + omega' dt``, stopping at theta_tar (bearing at most
  m_fore); it relands when it dorsiflexes again with tau < m_fore;
* missed heel strike: the swing controller holds position against the rolling load,
  ``theta' = theta_hs + m_pass / k_hold``, ``tau = m_pass``; no FSM transition.

Drive terms (they do not depend on the state): with ``u = t_{j+1} / t_stance``, ``u_c`` its
clip to [0, 1] and the load share ``w = g_load W(u_c)`` (healthy shape W, linear
interpolation as np.interp):

* the intended shank progression over the flat foot ``phi(u) = phi0 + A (P(u_c) + e
  clip((u - u_peak) / (1 - u_peak), 0, 1))`` (healthy progression shape P, the participant's
  amplitude A, post-peak share e), ``dphi = (phi(u) - phi(t_j / t_stance)) / dt``;
* ``m_heel = -w m g l_heel clip(1 - u / u_cop, 0, 1)``, the heel-lever moment (FSM 1);
* ``m_fore = w m g l_fore``, the moment of the body weight at the forefoot (FSM 3);
* ``m_pass = w m g x_cop`` with ``x_cop = -l_heel + (l_heel + l_fore) u_c``, the rolling
  load a position-holding controller meets (missed heel strike), held at
  ``theta_hs + m_pass / k_hold``;
* ``b(w) = b_po (s_u + (1 - s_u) clip(w, 0, 1))``, the load-scaled damping of the heel-off
  dynamics (unloaded share s_u).

FSM transitions after a step: foot flat when the forefoot lands; FSM 2 once the flat foot
dorsiflexes faster than the rollover onset velocity; FSM 3 when theta reaches theta_trig (the
motor ramp starts from the controller's active torque ``max(tau - tau_s, 0)``).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from elsa_hitl.device import FSM_PUSH_OFF, FSM_ROLLOVER

_ROLLOVER = np.int8(FSM_ROLLOVER)
_PUSH_OFF = np.int8(FSM_PUSH_OFF)


@numba.njit(cache=True, nogil=True)
def _stance_steps(
    t_grid: Any,
    dt: float,
    cyc: Any,
    counts: Any,
    missed: Any,
    gains: Any,
    consts: Any,
    shape: Any,
    state: Any,
    flags: Any,
    fsm_state: Any,
    theta: Any,
    omega: Any,
    tau: Any,
    fsm: Any,
) -> None:
    """Compiled body of `stance_steps` (arguments there)."""
    k_plant, theta_eq, k_dors, d_dors, den_f_dors = gains[0], gains[1], gains[2], gains[3], gains[4]
    bb, onset, ks, ts0, kb = gains[5], gains[6], gains[7], gains[8], gains[9]
    rise, stall, no_load, v_max, th_tar, c = (
        gains[10], gains[11], gains[12], gains[13], gains[14], gains[15],
    )  # fmt: skip
    u_peak, post_span, post_peak, u_cop, l_fore = (
        consts[0], consts[1], consts[2], consts[3], consts[4],
    )  # fmt: skip
    gravity, c_damp, unloaded, loaded, k_hold = (
        consts[5], consts[6], consts[7], consts[8], consts[9],
    )  # fmt: skip
    xp, load, prog, load_slope, prog_slope = shape[0], shape[1], shape[2], shape[3], shape[4]
    n = cyc.shape[1]
    for i in range(n):
        d_plant, tau_lim, th_trig, den_h, den_f_plant = (
            cyc[0, i], cyc[1, i], cyc[2, i], cyc[3, i], cyc[4, i],
        )  # fmt: skip
        t_st, g_load, mass, amp, phi0, l_heel, th_hs = (
            cyc[5, i], cyc[6, i], cyc[7, i], cyc[8, i], cyc[9, i], cyc[10, i], cyc[11, i],
        )  # fmt: skip
        n_write, n_live, n_next = counts[0, i], counts[1, i], counts[2, i]
        th, om, t_trig, t_heel, motor0, span = (
            state[0, i], state[1, i], state[2, i], state[3, i], state[4, i], state[5, i],
        )  # fmt: skip
        foot_flat, rollover, triggered = flags[0, i], flags[1, i], flags[2, i]
        heel_off, at_target, armed = flags[3, i], flags[4, i], flags[5, i]
        code = fsm_state[i]
        k_u = 0  # interval of the shapes' grid holding u (next step) and u0 (this step)
        k_0 = 0
        for j in range(n_write):
            tn = t_grid[j] + dt
            theta[i, j] = th
            omega[i, j] = om
            fsm[i, j] = code
            if j == 0:
                tau[i, 0] = 0.0 if missed[i] else k_plant * (th - theta_eq)
            # the drive of the step (module docstring, "drive terms"), at u = t_{j+1} / T
            u = tn / t_st
            uc = _clip01(u)
            k_u = _interval(uc, xp, k_u)
            w = g_load * _interp(uc, k_u, xp, load, load_slope)
            if j >= n_live:  # missed heel strike: position hold, no transition
                x_cop = -l_heel + (l_heel + l_fore) * uc
                m_pass = w * mass * gravity * x_cop
                th_h = th_hs + m_pass / k_hold
                new_th = th_h
                new_om = (th_h - th) / dt
                if j < n_next:
                    tau[i, j + 1] = m_pass
                th, om = new_th, new_om
                continue
            phi = phi0 + amp * (
                _interp(uc, k_u, xp, prog, prog_slope)
                + post_peak * _clip01((u - u_peak) / post_span)
            )
            u0 = t_grid[j] / t_st
            uc0 = _clip01(u0)
            k_0 = _interval(uc0, xp, k_0)
            phi_0 = phi0 + amp * (
                _interp(uc0, k_0, xp, prog, prog_slope)
                + post_peak * _clip01((u0 - u_peak) / post_span)
            )
            body_drive0 = kb * phi + bb * ((phi - phi_0) / dt)
            # ankle rocker with the gains of the cycle's phase
            if rollover:
                k_i, d_i, den = k_dors, d_dors, den_f_dors
            else:
                k_i, d_i, den = k_plant, d_plant, den_f_plant
            body_drive = body_drive0 + bb * th / dt
            th_f = (body_drive + k_i * theta_eq + d_i * th / dt) / den
            tau_f = k_i * (th_f - theta_eq) + d_i * (th_f - th) / dt
            new_th, new_tau = th_f, tau_f
            lands = False
            if not foot_flat:  # heel rocker
                m_heel = -w * mass * gravity * (l_heel * _clip01(1.0 - u / u_cop))
                th_h = (m_heel + k_plant * theta_eq + d_plant * th / dt) / den_h
                lands = th_h <= phi
                if not lands:
                    new_th = th_h
                    new_tau = k_plant * (th_h - theta_eq) + d_plant * (th_h - th) / dt
            new_om = (new_th - th) / dt
            lifts = reach = free = False
            if triggered:  # push-off
                m_fore = w * mass * gravity * l_fore
                ramp = _min(_max((tn - t_trig) / rise, 0.0), 1.0)
                motor = _min(_min(motor0 + span * ramp, tau_lim), _avail(om, stall, no_load))
                if at_target:
                    motor = 0.0
                net = body_drive - motor
                th_p = (net + ks * ts0) / (kb + bb / dt + ks)
                if th_p < ts0:
                    th_p = net / (kb + bb / dt)
                tau_p = ks * _max(th_p - ts0, 0.0) + motor
                lifts = (tau_p > m_fore) and not heel_off
                free = heel_off or lifts
                new_th, new_tau, new_om = th_p, tau_p, (th_p - th) / dt
                if free:  # forefoot rocker
                    den_o = 1.0 + c_damp * (unloaded + loaded * _clip01(w))
                    push = m_fore - ks * _max(th - ts0, 0.0) - motor
                    om_start = _min(om, 0.0) if lifts else om
                    om_o = _max((om_start + c * push) / den_o, -v_max)
                    th_o = th + om_o * dt
                    reach = at_target or th_o <= th_tar
                    tau_o = 0.0
                    if reach:
                        th_o = th_tar
                        om_o = 0.0
                        tau_o = _min(m_fore, ks * _max(th_o - ts0, 0.0) + motor)
                    else:
                        tau_o = ks * _max(th_o - ts0, 0.0) + motor
                    relands = om_o > 0.0 and tau_p < m_fore and not reach
                    free = not relands
                    if free:
                        new_th, new_tau, new_om = th_o, tau_o, om_o
            if j < n_next:
                tau[i, j + 1] = new_tau
            # FSM transitions
            foot_flat = foot_flat or lands
            if not rollover and foot_flat and new_om > onset:
                rollover = True
                armed = True
                code = _ROLLOVER
            if armed and new_th >= th_trig:
                motor0 = _max(tau_f - ks * _max(th_f - ts0, 0.0), 0.0)
                span = tau_lim - motor0
                t_trig = tn
                triggered = True
                armed = False
                code = _PUSH_OFF
            if lifts and np.isnan(t_heel):
                t_heel = tn
            if triggered:
                heel_off = free
                at_target = at_target or reach
            th, om = new_th, new_om
        state[0, i], state[1, i], state[2, i] = th, om, t_trig
        state[3, i], state[4, i], state[5, i] = t_heel, motor0, span
        flags[0, i], flags[1, i], flags[2, i] = foot_flat, rollover, triggered
        flags[3, i], flags[4, i], flags[5, i] = heel_off, at_target, armed
        fsm_state[i] = code


@numba.njit(cache=True, inline="always")
def _clip01(x: float) -> float:
    """np.clip(x, 0.0, 1.0) of a number that is not NaN (numpy's max, then min)."""
    lo = x if x > 0.0 else 0.0
    return lo if lo < 1.0 else 1.0


@numba.njit(cache=True, inline="always")
def _interval(x: float, xp: NDArray[np.float64], k: int) -> int:
    """The last k with xp[k] <= x for a rising grid xp and xp[0] <= x, searched from the
    guess k (u rises from one step to the next, so the interval moves forward)."""
    last = xp.shape[0] - 1
    while k < last and xp[k + 1] <= x:
        k += 1
    while k > 0 and xp[k] > x:
        k -= 1
    return k


@numba.njit(cache=True, inline="always")
def _interp(
    x: float, k: int, xp: NDArray[np.float64], fp: NDArray[np.float64], slope: NDArray[np.float64]
) -> float:
    """np.interp(x, xp, fp) of a number x in [0, 1] in interval k of xp (`_interval`), as numpy
    computes it: fp[0] below the grid, fp[k] at a grid point or at and past its end, else
    ``slope_k (x - xp_k) + fp_k`` with ``slope_k = (fp_{k+1} - fp_k) / (xp_{k+1} - xp_k)``
    (its NaN fallbacks cannot occur on finite shapes)."""
    if x < xp[0]:
        return float(fp[0])
    if k == xp.shape[0] - 1 or xp[k] == x:
        return float(fp[k])
    return float(slope[k] * (x - xp[k]) + fp[k])


@numba.njit(cache=True, inline="always")
def _max(a: float, b: float) -> float:
    """np.maximum of two numbers that are not NaN."""
    return a if a >= b else b


@numba.njit(cache=True, inline="always")
def _min(a: float, b: float) -> float:
    """np.minimum of two numbers that are not NaN."""
    return a if a <= b else b


@numba.njit(cache=True, inline="always")
def _avail(om: float, stall: float, no_load: float) -> float:
    """The motor's torque-speed cap ``tau_stall max(1 - max(-omega, 0) / omega_0, 0)`` [N m]."""
    return stall * _max(1.0 - _max(-om, 0.0) / no_load, 0.0)


CYCLE_ROWS = (
    "d_plant", "tau_lim", "theta_trig", "den_h", "den_f_plant", "t_stance", "load_gain",
    "mass_kg", "progression_amp", "phi0", "l_heel", "theta_hs",
)  # fmt: skip
"""The per-cycle constants of a step, in the order of `stance_steps`'s cycles."""
CONST_NAMES = (
    "u_peak", "post_peak_span", "post_peak_progression", "u_cop_at_ankle", "l_fore", "gravity",
    "c_push_off_damping", "unloaded_damping_share", "loaded_damping_share", "hold_stiffness",
)  # fmt: skip
"""The constants of the drive terms, in the order of `stance_steps`'s consts."""
GAIN_NAMES = (
    "k_plant", "theta_eq", "k_dors", "d_dors", "den_f_dors", "body_damping",
    "rollover_onset_velocity", "spring_k", "spring_theta0", "body_stiffness", "rise_time_s",
    "stall_torque", "no_load_velocity", "max_velocity", "theta_tar", "c",
)  # fmt: skip
"""The constants of a step, in the order of `stance_steps`'s gains."""
STATE_ROWS = ("th", "om", "t_trig", "t_heel", "motor0", "span")
"""The float state of a cycle, in the order of `stance_steps`'s state."""
FLAG_ROWS = ("foot_flat", "rollover", "triggered", "heel_off", "at_target", "armed")
"""The boolean state of a cycle, in the order of `stance_steps`'s flags."""


def stance_steps(
    t_grid: NDArray[np.float64],
    dt: float,
    cycles: NDArray[np.float64],
    counts: NDArray[np.int64],
    missed: NDArray[np.bool_],
    gains: NDArray[np.float64],
    consts: NDArray[np.float64],
    shape: NDArray[np.float64],
    state: NDArray[np.float64],
    flags: NDArray[np.bool_],
    fsm_state: NDArray[np.int8],
    out: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.int8]],
) -> None:
    """Advance every cycle over its stored steps (module docstring), in place.

    t_grid (n_steps,) [s]; cycles (12, n) the per-cycle constants (`CYCLE_ROWS`); counts
    (3, n) int64: the steps each cycle stores (t_j < t_stance), updates (0 for a missed heel
    strike) and stores the next torque of; missed (n,) bool; gains (16,) (`GAIN_NAMES`);
    consts (10,) (`CONST_NAMES`); shape (5, m): the healthy shapes' grid u, load share and
    progression at it, and the slopes of the last two between grid points (last column
    unused); state (6, n) float (`STATE_ROWS`), flags (6, n) bool (`FLAG_ROWS`) and
    fsm_state (n,) int8 hold the cycles' start and receive their end; out = (theta, omega,
    tau, fsm), each (n, n_steps), receives sample j of every stored step (and the torque of
    sample j + 1)."""
    theta, omega, tau, fsm = out
    _stance_steps(
        t_grid, dt, cycles, counts, missed, gains, consts, shape, state, flags, fsm_state,
        theta, omega, tau, fsm,
    )  # fmt: skip
