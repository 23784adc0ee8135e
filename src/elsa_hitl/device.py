"""The ELSA prosthesis as the learning layer sees it: tuned parameters, bounds, fixed settings.

Sources: Table 4.1 (tunable mid-level parameters and their ranges) and Table 5.2 (admissible
bounds of the three tuned parameters) of the thesis; Eqs. 5.3-5.5 (incremental actions,
admissible action box and clipped update).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: The three tuned parameters, in the order used everywhere (vectors p, a; Eq. 5.3).
TUNED_PARAMETERS: tuple[str, str, str] = ("d_plant", "theta_trig", "tau_lim")

#: Units of the tuned parameters (Table 5.2).
PARAMETER_UNITS: dict[str, str] = {
    "d_plant": "N m/(deg/s)",
    "theta_trig": "deg",
    "tau_lim": "N m",
}


@dataclass(frozen=True)
class ParameterBounds:
    """Admissible bounds p_min <= p <= p_max of the tuned parameters (Table 5.2)."""

    d_plant: tuple[float, float] = (0.0, 0.5)
    """Plantarflexion damping range [N m/(deg/s)]."""
    theta_trig: tuple[float, float] = (3.0, 11.0)
    """Push-off trigger (dorsiflexion) angle range [deg]."""
    tau_lim: tuple[float, float] = (10.0, 60.0)
    """Push-off motor torque limit range [N m]."""

    @property
    def lower(self) -> NDArray[np.float64]:
        """p_min, shape (3,), in the order of TUNED_PARAMETERS."""
        return np.array([self.d_plant[0], self.theta_trig[0], self.tau_lim[0]])

    @property
    def upper(self) -> NDArray[np.float64]:
        """p_max, shape (3,), in the order of TUNED_PARAMETERS."""
        return np.array([self.d_plant[1], self.theta_trig[1], self.tau_lim[1]])

    @property
    def half_range(self) -> NDArray[np.float64]:
        """Half of each physical range, shape (3,): the action normaliser of design decision 2."""
        return (self.upper - self.lower) / 2.0

    def action_box(self, p: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Admissible action box of Eq. 5.4 for current parameters p, shape (..., 3).

        Returns (a_min, a_max) = (p_min - p, p_max - p), same shape as p.
        """
        p_arr = np.asarray(p, dtype=float)
        return self.lower - p_arr, self.upper - p_arr

    def clip_update(self, p: ArrayLike, a: ArrayLike) -> NDArray[np.float64]:
        """p_{k+1} = clip(p_k + a_k, p_min, p_max) (Eq. 5.5); shapes (..., 3)."""
        out = np.clip(np.asarray(p, float) + np.asarray(a, float), self.lower, self.upper)
        return np.asarray(out, dtype=float)

    def violations(self, p: ArrayLike) -> NDArray[np.bool_]:
        """Boolean mask, shape (..., 3): True where p lies outside [p_min, p_max]."""
        p_arr = np.asarray(p, dtype=float)
        bad = (p_arr < self.lower) | (p_arr > self.upper) | ~np.isfinite(p_arr)
        return np.asarray(bad, dtype=bool)


TABLE_5_2 = ParameterBounds()
"""The thesis's admissible bounds (Table 5.2)."""


@dataclass(frozen=True)
class FixedController:
    """Mid-level FSM impedance settings that the thesis keeps fixed (Table 4.1, Section 5.1).

    Values are chosen inside the Table 4.1 ranges; the thesis does not report the values used
    in its campaign, so these are our documented assumptions.
    """

    d_dors: float = 0.02
    """Damping in dorsiflexion [N m/(deg/s)], Table 4.1 range (0; 0.5)."""
    k_plant: float = 0.8
    """Stiffness modulation in plantarflexion [N m/deg], Table 4.1 range (0; 7)."""
    k_dors: float = 3.5
    """Stiffness modulation in dorsiflexion [N m/deg], Table 4.1 range (0; 7)."""
    theta_eq: float = 0.0
    """Impedance equilibrium angle theta_ref of Eq. 3.1 in stance [deg]."""
    theta_tar: float = -15.0
    """Target angle at the end of push-off [deg], Table 4.1 range (-10; -20)."""
    rise_time_s: float = 0.12
    """Time-based push-off: delay for the motor torque to reach tau_lim [s] (Appendix A.2.3)."""
    torque_release_s: float = 0.015
    """Time constant of the torque decay after toe-off (low-level current loop) [s]."""
    swing_return_fraction: float = 0.55
    """Fraction of swing over which the position controller returns the foot [-]."""


@dataclass(frozen=True)
class Actuator:
    """Actuation limits and passive elements of the ankle (assumptions, sources in the fields)."""

    spring_k: float = 1.6
    """Passive parallel spring (ELSA's lockable spring) engaged in dorsiflexion [N m/deg].

    Chosen so that the peak push-off torque at tau_lim = 60 N m is 70-80 % of the healthy
    reference for a 75 kg user, as Section 8.1.2 reports for powered ankles."""
    spring_theta0: float = 0.0
    """Angle above which the parallel spring is loaded [deg]."""
    stall_torque: float = 66.0
    """Motor torque available at zero velocity, at the joint [N m]."""
    no_load_velocity: float = 240.0
    """Joint velocity at which the motor torque vanishes (linear torque-speed curve) [deg/s];
    the peak push-off velocity saturates below it at high tau_lim.

    Appendix A.2.1 reports 115 deg/s as a limiting motor velocity of ELSA 3.0; later versions
    were improved; we assume a faster 3.1 drive."""
    max_velocity: float = 250.0
    """Hard joint velocity limit of the drive [deg/s]."""


# --- The controller's state channel (`fsm_state` of the raw data contract) -------------------

FSM_SWING, FSM_EARLY_STANCE, FSM_ROLLOVER, FSM_PUSH_OFF = 0, 1, 2, 3
"""The FSM state codes of ELSA's mid-level controller, as exported in `fsm_state`."""

FSM_STATES = (FSM_SWING, FSM_EARLY_STANCE, FSM_ROLLOVER, FSM_PUSH_OFF)


def fsm_heel_strike_indices(fsm: NDArray[np.float64]) -> NDArray[np.int64]:
    """Indices where the state channel goes from swing to early stance."""
    prev, cur = fsm[:-1], fsm[1:]
    return np.flatnonzero((prev == FSM_SWING) & (cur == FSM_EARLY_STANCE)) + 1


def fsm_heel_strikes(t_s: NDArray[np.float64], fsm: NDArray[np.float64]) -> NDArray[np.float64]:
    """Times [s] where the state channel goes from swing (0) to early stance (1).

    Empty samples (NaN) never count as a transition. Shapes: t_s, fsm (n,) -> (n_hs,).
    """
    return np.asarray(t_s[fsm_heel_strike_indices(fsm)], dtype=float)


def clean_cycles(
    t_s: NDArray[np.float64],
    fsm: NDArray[np.float64],
    signals: NDArray[np.float64],
    rel_tolerance: float = 0.3,
) -> list[tuple[int, int]]:
    """(start, stop) sample ranges of cycles whose stride is within rel_tolerance of the
    median and whose signals (n, m) hold no empty sample. A plotting helper, not the
    reliability screening of Section 5.3.2."""
    hs_t = fsm_heel_strikes(t_s, fsm)
    idx = np.searchsorted(t_s, hs_t)
    if idx.size < 2:
        return []
    strides = np.diff(hs_t)
    med = float(np.median(strides))
    out = []
    for k in range(idx.size - 1):
        a, b = int(idx[k]), int(idx[k + 1])
        if abs(strides[k] - med) > rel_tolerance * med:
            continue
        if np.isnan(signals[a:b]).any():
            continue
        out.append((a, b))
    return out
