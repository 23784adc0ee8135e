"""The six state features of Table 5.1 from one cycle's signals and events.

Units: f1 [deg], f2 [s], f3 [deg/s], f4 [s], f5 [N m], f6 [J].
Power is P = tau * omega_pf with omega_pf = -dtheta/dt in rad/s (plantarflexion velocity;
positive when a plantarflexor moment plantarflexes the ankle, i.e. push-off generation).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from elsa_hitl.gait.windows import window_reduce

FEATURES = ("f1", "f2", "f3", "f4", "f5", "f6")
FEATURE_NAMES = {
    "f1": "plantarflexion drop after heel strike",
    "f2": "MPA to push-off delay",
    "f3": "peak plantarflexion velocity in push-off",
    "f4": "push-off duration",
    "f5": "peak torque in push-off",
    "f6": "push-off mechanical energy",
}
FEATURE_UNITS = {"f1": "deg", "f2": "s", "f3": "deg/s", "f4": "s", "f5": "N m", "f6": "J"}


def cycle_features(
    t: NDArray[np.float64],
    angle: NDArray[np.float64],
    velocity: NDArray[np.float64],
    torque: NDArray[np.float64],
    hs: int,
    mpa: int,
    po_start: int,
    po_end: int,
) -> dict[str, float]:
    """f1-f6 (Table 5.1) of one cycle; arrays (n,) in deg, deg/s, N m; events as indices.

    f1 = theta(t_MPA) - theta(t_HS); f2 = t_PO,start - t_MPA; f3 = max plantarflexion
    velocity over [t_PO,start, t_PO,end]; f4 = t_PO,end - t_PO,start; f5 = max torque over
    the window; f6 = integral of tau * omega_pf dt over the window (trapezoid rule).
    """
    win = slice(po_start, po_end + 1)
    pf_vel = -velocity[win]
    power = torque[win] * np.deg2rad(pf_vel)
    return {
        "f1": float(angle[mpa] - angle[hs]),
        "f2": float(t[po_start] - t[mpa]),
        "f3": float(np.max(pf_vel)),
        "f4": float(t[po_end] - t[po_start]),
        "f5": float(np.max(torque[win])),
        "f6": float(np.trapezoid(power, t[win])),
    }


def block_features(
    t: NDArray[np.float64],
    angle: NDArray[np.float64],
    velocity: NDArray[np.float64],
    torque: NDArray[np.float64],
    hs: NDArray[np.int64],
    mpa: NDArray[np.int64],
    po_start: NDArray[np.int64],
    po_end: NDArray[np.int64],
) -> NDArray[np.float64]:
    """f1-f6 of m cycles of one block, shape (6, m), rows in FEATURES order; signals (n,) in
    s, deg, deg/s, N m; events (m,) as sample indices, all found (po_start <= po_end).

    Bit-identical to `cycle_features` of each cycle: the differences are the same array
    operations; the plantarflexion velocity, power and trapezoid terms are formed once over
    the block by the same elementwise formulas, and each cycle's maxima (`window_reduce`) and
    trapezoid sum are reduced over its window (the same contiguous sum as `np.trapezoid`).
    """
    pf_vel = -velocity
    power = torque * np.deg2rad(pf_vel)
    # trapezoid terms of every sample step: dt * (P_k+1 + P_k) / 2, as np.trapezoid forms them
    terms = np.diff(t) * (power[1:] + power[:-1]) / 2.0
    out = np.empty((len(FEATURES), hs.size))
    out[0] = angle[mpa] - angle[hs]
    out[1] = t[po_start] - t[mpa]
    out[3] = t[po_end] - t[po_start]
    out[2] = window_reduce(np.maximum, pf_vel, po_start, po_end + 1)
    out[4] = window_reduce(np.maximum, torque, po_start, po_end + 1)
    # np.sum of each window (pairwise), not np.add.reduceat (sequential): see window_reduce
    for i, (s0, s1) in enumerate(zip(po_start.tolist(), po_end.tolist(), strict=True)):
        out[5, i] = terms[s0:s1].sum()
    return out
